"""Performance indices J1–J4, P_s, P_p (thesis 3.7.3–3.7.4, Eq. 4.2–4.3).

* J1L, J1M, J1T: RMS body acceleration at leading, middle, trailing positions
  (positive frequencies), in %g; J1sup the worst of the three.
* J2 = max_i (peak |z_Di| on the gradient + 3 sigma_Di)   (Eq. 3.101–3.104)
* J3 = max_i (peak |F_ci| on the gradient + 3 sigma_Fci)  (Eq. 3.105–3.107);
  J3c from the commanded, J3ac from the applied actuator force.
* J4 = E[F_a1 z'_D1 + F_a2 z'_D2] (Eq. 3.114), positive = mean power extracted
  by the actuators (equals F_c for ideal actuators).
* P_s = E[sum_i F_si z'_Di], mean power dissipated in the passive secondary;
  P_p = c_p sum_j E[e'_pj^2], mean power dissipated in the primary.

Internally SI; the table columns carry the edge units (%g, cm, kN, W).

Routes (``method``): ``covariance`` (default) computes the covariances by the
Lyapunov equation and the gradient peaks by exact zero-order hold, with the
compiled, population-batched kernels of :mod:`railopt.fast` for populations
of at least :data:`FAST_MIN_POP` designs (bounce/pitch decoupling where it is
exact, LAPACK in threads) and the plain reference code below that;
``reference`` forces the reference code (:mod:`.stochastic`,
:mod:`.gradient`), ``fast`` the kernels; ``frequency`` integrates the spectra
instead of solving the Lyapunov equation.  The routes agree to ~1e-10.
Environment ``RAILOPT_FAST=0`` turns the kernels off.
"""
from __future__ import annotations

import os
from typing import Mapping

import numpy as np
import pandas as pd

from ..controllers import STRATEGIES
from ..system import ClosedLoop, Config, build
from ..vehicle import delays
from . import gradient, stochastic

__all__ = ["G", "INDEX_COLUMNS", "evaluate", "indices_from_closed_loop", "STOCHASTIC_OUTPUTS", "METHODS",
           "FAST_MIN_POP", "EVAL_STATS"]

G = 9.81
INDEX_COLUMNS = ["J1L_pct_g", "J1M_pct_g", "J1T_pct_g", "J1sup_pct_g", "J2_cm", "J3_kN", "J3c_kN", "J3ac_kN",
                 "J4_W", "Ps_W", "Pp_W", "sigmaD1_mm", "sigmaD2_mm", "peakD1_mm", "peakD2_mm", "stable"]

STOCHASTIC_OUTPUTS = ["acc_L", "acc_M", "acc_T", "zD1", "zD2", "zDdot1", "zDdot2", "Fc1", "Fc2", "Fa1", "Fa2",
                      "Fs1", "Fs2", "epdot1", "epdot2", "epdot3", "epdot4"]
GRADIENT_OUTPUTS = ["zD1", "zD2", "Fc1", "Fc2", "Fa1", "Fa2"]
METHODS = ("covariance", "reference", "fast", "frequency")
#: smallest population for which ``covariance`` uses the compiled kernels
FAST_MIN_POP = 8
#: designs per thread task in :func:`evaluate` (building and evaluating overlap across threads)
CHUNK = 128
#: cumulative wall time and designs spent in :func:`evaluate` (read by ``make bench``)
EVAL_STATS = {"calls": 0, "designs": 0, "seconds": 0.0}


def _fast_enabled() -> bool:
    return os.environ.get("RAILOPT_FAST", "1") not in ("0", "false", "no", "off")


def _tau(cl: ClosedLoop) -> np.ndarray:
    v = cl.values
    if not (np.allclose(v["l_v"], v["l_v"][0]) and np.allclose(v["l_b"], v["l_b"][0])):
        raise ValueError("the wheelbase and bogie spacing must be the same for a whole population")
    return delays(float(v["l_v"][0]), float(v["l_b"][0]), cl.config.track.V)


def indices_from_stats(Y: np.ndarray, peak: np.ndarray, c_p: np.ndarray, ok: np.ndarray) -> pd.DataFrame:
    """Index table from the stochastic output covariance ``Y`` (order STOCHASTIC_OUTPUTS) and gradient peaks."""
    ix = {name: i for i, name in enumerate(STOCHASTIC_OUTPUTS)}
    gx = {name: i for i, name in enumerate(GRADIENT_OUTPUTS)}
    var = lambda a: np.diagonal(Y, axis1=1, axis2=2)[:, ix[a]]
    cov = lambda a, b: Y[:, ix[a], ix[b]]
    with np.errstate(invalid="ignore"):
        sig = {a: np.sqrt(np.maximum(var(a), 0.0)) for a in STOCHASTIC_OUTPUTS}
    out = {}
    for pos in "LMT":
        out[f"J1{pos}_pct_g"] = 100 * sig[f"acc_{pos}"] / G
    out["J1sup_pct_g"] = np.maximum.reduce([out["J1L_pct_g"], out["J1M_pct_g"], out["J1T_pct_g"]])
    D = [peak[:, gx[f"zD{i}"]] + 3 * sig[f"zD{i}"] for i in (1, 2)]
    out["J2_cm"] = 100 * np.maximum(*D)
    Fc = [peak[:, gx[f"Fc{i}"]] + 3 * sig[f"Fc{i}"] for i in (1, 2)]
    Fa = [peak[:, gx[f"Fa{i}"]] + 3 * sig[f"Fa{i}"] for i in (1, 2)]
    out["J3c_kN"] = np.maximum(*Fc) / 1e3
    out["J3ac_kN"] = np.maximum(*Fa) / 1e3
    out["J3_kN"] = out["J3c_kN"]
    with np.errstate(invalid="ignore"):          # unstable rows (inf) are replaced by NaN below
        out["J4_W"] = cov("Fa1", "zDdot1") + cov("Fa2", "zDdot2")
        out["Ps_W"] = cov("Fs1", "zDdot1") + cov("Fs2", "zDdot2")
        out["Pp_W"] = c_p * sum(var(f"epdot{j}") for j in range(1, 5))
    for i in (1, 2):
        out[f"sigmaD{i}_mm"] = 1e3 * sig[f"zD{i}"]
        out[f"peakD{i}_mm"] = 1e3 * peak[:, gx[f"zD{i}"]]
    df = pd.DataFrame(out)
    df.loc[~ok, :] = np.nan
    df["stable"] = ok
    return df[INDEX_COLUMNS]


def _reference_stats(cl: ClosedLoop, tau: np.ndarray, method: str):
    track = cl.config.track
    if method == "frequency":
        Y, ok = stochastic.spectral(cl.sys, track, tau, STOCHASTIC_OUTPUTS)
    else:
        Y, _, ok = stochastic.covariance(cl.sys, track, tau, STOCHASTIC_OUTPUTS)
    ok = ok & cl.ok
    peak = np.full((cl.sys.size, len(GRADIENT_OUTPUTS)), np.nan)
    if ok.any():
        peak[ok] = gradient.peaks(cl.sys.take(np.flatnonzero(ok)), track, tau, GRADIENT_OUTPUTS)
    return Y, peak, ok


def _fast_stats(cl: ClosedLoop, tau: np.ndarray, threads: int | None = None):
    """Covariances and peaks by the compiled kernels; designs a LAPACK step failed on go the reference way."""
    from ..fast import kernels
    from ..fast.evaluator import fast_stats
    Y, peak, info = fast_stats(cl.sys, cl.config.track, tau, STOCHASTIC_OUTPUTS, GRADIENT_OUTPUTS,
                               run=cl.ok, threads=threads)
    redo = np.flatnonzero(cl.ok & ~np.isin(info, (kernels.OK, kernels.UNSTABLE, kernels.SKIPPED)))
    if redo.size:
        sub = ClosedLoop(cl.sys.take(redo), cl.ok[redo], {k: np.asarray(v)[redo] for k, v in cl.values.items()},
                         cl.config)
        Y[redo], peak[redo], ok_r = _reference_stats(sub, tau, "covariance")
        info[redo] = np.where(ok_r, kernels.OK, kernels.UNSTABLE)
    return Y, peak, cl.ok & (info == kernels.OK)


def _use_fast(cl: ClosedLoop, method: str) -> bool:
    if method == "fast":
        return True
    return method == "covariance" and cl.sys.size >= FAST_MIN_POP and _fast_enabled()


def indices_from_closed_loop(cl: ClosedLoop, method: str = "covariance", threads: int | None = None) -> pd.DataFrame:
    """All indices of a closed-loop population (``method``: one of :data:`METHODS`)."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; allowed: {', '.join(METHODS)}")
    tau = _tau(cl)
    if _use_fast(cl, method):
        Y, peak, ok = _fast_stats(cl, tau, threads)
    else:
        Y, peak, ok = _reference_stats(cl, tau, method)
    return indices_from_stats(Y, peak, cl.values["c_p"], ok)


def _chunk_values(values: Mapping[str, np.ndarray], P: int, idx: np.ndarray) -> dict:
    return {k: (np.asarray(v)[idx] if np.ndim(v) >= 1 and np.shape(v)[0] == P else v) for k, v in values.items()}


def evaluate(values: Mapping[str, np.ndarray], config: Config, method: str = "covariance") -> pd.DataFrame:
    """Indices for a population of designs given by ``values`` (name -> array or scalar).

    Linear strategies go through the closed-loop batch; a nonlinear strategy
    (``StrategySpec.linear`` False) supplies its own time-domain evaluator.
    With the compiled route a large population is cut into chunks that are
    built and evaluated on the worker threads (numpy and the kernels release
    the GIL), so that building the closed loops runs in parallel too.
    """
    import time
    t0 = time.perf_counter()
    spec = STRATEGIES[config.strategy]
    if not spec.linear:
        out = spec.evaluate(values, config)
    else:
        P = max([np.size(v) for v in values.values()] or [1])
        from ..fast.evaluator import THREADS, pool
        if method in ("covariance", "fast") and _fast_enabled() and THREADS > 1 and P >= 2 * CHUNK:
            parts = np.array_split(np.arange(P), max(2, -(-P // CHUNK)))
            run = lambda idx: indices_from_closed_loop(build(_chunk_values(values, P, idx), config), "fast", threads=1)
            out = pd.concat(list(pool().map(run, parts)), ignore_index=True)
        else:
            out = indices_from_closed_loop(build(values, config), method)
    EVAL_STATS["calls"] += 1
    EVAL_STATS["designs"] += len(out)
    EVAL_STATS["seconds"] += time.perf_counter() - t0
    return out
