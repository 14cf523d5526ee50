"""Stability of the plan-view model against speed (thesis Ch. 8: kinematic stability).

The damping ratio of an eigenvalue ``l`` is ``zeta = -Re l / |l|`` (1 for a real
stable pole, -1 for a real unstable one, 0 for a pole at the origin).  Indices:

* ``zeta_min``: least damping ratio of all modes over the speed grid;
* the critical speed: lowest speed at which it crosses zero (grid scan, then bisection);
* the kinematic mode: at each speed the least-damped oscillatory mode whose kinetic
  energy is mostly in the bogie and wheelsets (not in the body).
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from .. import population_size
from .config import LateralConfig
from .model import COORDS, build_lateral

__all__ = ["damping_ratios", "least_damping", "critical_speed", "kinematic_mode", "modes_at"]

_INERTIA = {"y_w1": "m_w", "y_w2": "m_w", "th_w1": "I_wz", "th_w2": "I_wz", "y_b": "m_b", "th_b": "I_bz",
            "y_v": "m_v"}


def damping_ratios(ev: np.ndarray) -> np.ndarray:
    """``-Re l / |l|`` elementwise, 0 at the origin."""
    mag = np.abs(ev)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(mag > 1e-9, -ev.real / np.where(mag > 0, mag, 1.0), 0.0)
    return z


def _tile(values: Mapping[str, np.ndarray], P: int, nV: int) -> dict[str, np.ndarray]:
    return {k: np.repeat(np.broadcast_to(np.asarray(v, float), (P,)), nV) for k, v in values.items()}


def least_damping(values: Mapping[str, np.ndarray], config: LateralConfig, speeds: np.ndarray) -> np.ndarray:
    """Least damping ratio of all modes at each speed, shape ``(P, nV)``; NaN-free (-1 if not realisable)."""
    P, speeds = population_size(values), np.atleast_1d(np.asarray(speeds, float))
    m = build_lateral(_tile(values, P, speeds.size), np.tile(speeds, P), config.layout, config.network,
                      config.strategy)
    z = np.full(P * speeds.size, -1.0)
    good = m.ok & np.all(np.isfinite(m.sys.A), axis=(1, 2))
    if good.any():
        z[good] = damping_ratios(np.linalg.eigvals(m.sys.A[good])).min(axis=1)
    return z.reshape(P, speeds.size)


def critical_speed(values: Mapping[str, np.ndarray], config: LateralConfig, iterations: int = 12) -> np.ndarray:
    """Lowest speed in ``[speeds.min, speeds.search_max]`` with zeta_min < 0 (capped at search_max)."""
    sp = config.speeds
    grid = np.linspace(float(sp.min), float(sp.search_max), max(8, int(np.ceil((sp.search_max - sp.min) / 5.0)) + 1))
    z = least_damping(values, config, grid)
    P = z.shape[0]
    neg = z < 0
    first = np.where(neg.any(axis=1), neg.argmax(axis=1), -1)
    out = np.full(P, float(sp.search_max))
    unstable_at_min = first == 0
    out[unstable_at_min] = sp.min
    todo = np.flatnonzero(first > 0)
    if todo.size:
        lo, hi = grid[first[todo] - 1], grid[first[todo]]
        sub = {k: np.broadcast_to(np.asarray(v, float), (P,))[todo] for k, v in values.items()}
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            zm = _least_at(sub, config, mid)
            lo, hi = np.where(zm < 0, lo, mid), np.where(zm < 0, mid, hi)
        out[todo] = 0.5 * (lo + hi)
    return out


def _least_at(values, config: LateralConfig, V: np.ndarray) -> np.ndarray:
    """Least damping ratio of design k at speed V[k]."""
    m = build_lateral(values, V, config.layout, config.network, config.strategy)
    z = np.full(V.size, -1.0)
    good = m.ok & np.all(np.isfinite(m.sys.A), axis=(1, 2))
    if good.any():
        z[good] = damping_ratios(np.linalg.eigvals(m.sys.A[good])).min(axis=1)
    return z


def _shares(vec: np.ndarray, states: tuple[str, ...], inertia: dict[str, float]) -> dict[str, float]:
    vel = [states.index(f"{c}_dot") for c in COORDS]
    e = np.array([inertia[c] * abs(vec[j]) ** 2 for j, c in zip(vel, COORDS)])
    tot = e.sum() or 1.0
    return {"wheelsets": e[:4].sum() / tot, "bogie": e[4:6].sum() / tot, "body": e[6] / tot}


def modes_at(values: Mapping[str, np.ndarray], config: LateralConfig, V: float, k: int = 0) -> list[dict]:
    """Oscillatory modes of design ``k`` at speed ``V``: frequency (Hz), damping ratio, energy shares."""
    vals = {key: np.atleast_1d(np.broadcast_to(np.asarray(v, float), (population_size(values),)))[k:k + 1]
            for key, v in values.items()}
    m = build_lateral(vals, np.array([V]), config.layout, config.network, config.strategy)
    lam, vec = np.linalg.eig(m.sys.A[0])
    inertia = {c: float(vals[key][0]) for c, key in _INERTIA.items()}
    rows = []
    for i in np.flatnonzero(lam.imag > 1e-9):
        sh = _shares(vec[:, i], m.sys.states, inertia)
        rows.append({"speed_m_per_s": float(V), "freq_hz": float(abs(lam[i]) / (2 * np.pi)),
                     "damped_freq_hz": float(lam[i].imag / (2 * np.pi)),
                     "damping_ratio": float(damping_ratios(lam[i])), "dominant": max(sh, key=sh.get),
                     **{f"share_{g}": float(v) for g, v in sh.items()}})
    rows.sort(key=lambda r: r["damping_ratio"])
    return rows


def kinematic_band(values: Mapping[str, np.ndarray], V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Band of kinematic frequencies (rad/s): rigid bogie (check 2) to free wheelset (Klingel, check 1)."""
    g = {k: np.asarray(values[k], float) for k in ("lam", "r0", "l_wy", "l_wx", "f11", "f22")}
    free = V * np.sqrt(g["lam"] / (g["r0"] * g["l_wy"]))
    rigid = free / np.sqrt(1 + (g["f22"] / g["f11"]) * (g["l_wx"] / g["l_wy"]) ** 2)
    return rigid, free


def kinematic_batch(sysA: np.ndarray, values: Mapping[str, np.ndarray], V) -> tuple[np.ndarray, np.ndarray]:
    """Kinematic (hunting) mode of every system of a batch: damped frequency (Hz) and damping ratio.

    The kinematic mode is the oscillatory mode whose frequency lies in (or, failing
    that, nearest in log-frequency to) the band between the rigid-bogie and the
    free-wheelset kinematic frequencies at that speed; of several in the band, the
    least damped.  NaN where a system has no oscillatory mode or A is not finite.
    """
    P = sysA.shape[0]
    V = np.broadcast_to(np.asarray(V, float), (P,))
    vals = {k: np.broadcast_to(np.asarray(values[k], float), (P,)) for k in ("lam", "r0", "l_wy", "l_wx", "f11", "f22")}
    lo, hi = kinematic_band(vals, V)
    freq, zeta = np.full(P, np.nan), np.full(P, np.nan)
    good = np.all(np.isfinite(sysA), axis=(1, 2))
    if not good.any():
        return freq, zeta
    lam = np.linalg.eigvals(sysA[good])
    w = np.abs(lam.imag)
    lw = np.log(np.maximum(w, 1e-300))
    dist = np.maximum(np.log(lo[good])[:, None] - lw, 0) + np.maximum(lw - np.log(hi[good])[:, None], 0)
    z = damping_ratios(lam)
    osc = lam.imag > 1e-9
    key = np.where(osc, dist * 1e3 + z, np.inf)           # in the band first, then least damped
    i = np.argmin(key, axis=1)
    r = np.arange(lam.shape[0])
    has = np.isfinite(key[r, i])
    idx = np.flatnonzero(good)
    freq[idx[has]] = lam[r, i].imag[has] / (2 * np.pi)
    zeta[idx[has]] = z[r, i][has]
    return freq, zeta


def kinematic_mode(values: Mapping[str, np.ndarray], config: LateralConfig, speeds, k: int = 0) -> list[dict]:
    """Kinematic mode of design ``k`` at each speed: frequency (Hz) and damping ratio, with the least
    damping ratio of all modes and the body group holding most energy of the least-damped mode."""
    speeds = np.atleast_1d(np.asarray(speeds, float))
    P = population_size(values)
    one = {key: np.broadcast_to(np.asarray(v, float), (P,))[k:k + 1] for key, v in values.items()}
    tiled = _tile(one, 1, speeds.size)
    m = build_lateral(tiled, speeds, config.layout, config.network, config.strategy)
    f, z = kinematic_batch(m.sys.A, tiled, speeds)
    least = least_damping(one, config, speeds)[0]
    out = []
    for j, V in enumerate(speeds):
        rows = modes_at(one, config, float(V))
        out.append({"speed_m_per_s": float(V), "kinematic_freq_hz": float(f[j]), "kinematic_damping": float(z[j]),
                    "least_damping": float(least[j]), "least_damped_mode": rows[0]["dominant"] if rows else ""})
    return out
