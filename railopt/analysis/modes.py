"""Modal analysis of the side-view vehicle (thesis Table 3.3, Fig. 3.9).

Eigenvalues of the closed loop (track inputs removed) are named by where the
mode's kinetic energy sits: body bounce (z_v), body pitch (beta_v), bogie
bounce (z_b1, z_b2) and bogie pitch (beta_b1, beta_b2).  The two bogies give
two nearly equal modes of each bogie kind; both are listed (``bogie bounce``
is the lower-damped one's partner ordering by frequency).
"""
from __future__ import annotations

import numpy as np

from ..linear import SSBatch
from ..vehicle import COORDS, MECH_STATES

__all__ = ["modes", "MODE_NAMES"]

MODE_NAMES = ("body bounce", "body pitch", "bogie bounce", "bogie pitch")
_GROUP = {"body bounce": ("z_v",), "body pitch": ("beta_v",), "bogie bounce": ("z_b1", "z_b2"),
          "bogie pitch": ("beta_b1", "beta_b2")}


def _inertias(values, k: int) -> dict[str, float]:
    mv, Iv, mb, Ib = (float(np.atleast_1d(values[key])[k]) for key in ("m_v", "I_vy", "m_b", "I_by"))
    return {"z_v": mv, "beta_v": Iv, "z_b1": mb, "beta_b1": Ib, "z_b2": mb, "beta_b2": Ib}


def modes(sys: SSBatch, values, k: int = 0, mech_share: float = 0.5) -> list[dict]:
    """Modes of design ``k``: name, natural and damped frequency (Hz), damping ratio, energy share.

    A mode belongs to the vehicle when the vehicle states (deflections and
    velocities) carry at least ``mech_share`` of its participation factors
    ``|v_ki w_ik|`` (right times left eigenvector: independent of state scaling);
    filter, network and estimator modes are left out.  A vehicle mode is named
    after the coordinate group holding most of its kinetic energy; the first mode
    of each of the four groups gets the plain name, further ones a number
    ("bogie bounce 2").
    """
    lam, vec = np.linalg.eig(sys.A[k])
    left = np.linalg.inv(vec)
    part = np.abs(vec * left.T)
    mech = [i for i, s in enumerate(sys.states) if s in MECH_STATES]
    vel = [sys.states.index(f"{c}_dot") for c in COORDS]
    inert = _inertias(values, k)
    rows = []
    for i in np.argsort(np.abs(lam)):
        l = lam[i]
        if l.imag <= 1e-9:
            continue
        if part[mech, i].sum() < mech_share * part[:, i].sum():
            continue
        v = vec[vel, i]
        energy = np.array([inert[c] * abs(v[j]) ** 2 for j, c in enumerate(COORDS)])
        total = energy.sum()
        if total <= 0:
            continue
        share = {g: sum(energy[COORDS.index(c)] for c in cs) / total for g, cs in _GROUP.items()}
        name = max(share, key=share.get)
        wn = abs(l)
        rows.append({"name": name, "freq_hz": wn / (2 * np.pi), "damped_freq_hz": l.imag / (2 * np.pi),
                     "damping_ratio": -l.real / wn, "energy_share": share[name]})
    rows.sort(key=lambda r: r["freq_hz"])
    seen: dict[str, int] = {}
    out = []
    for r in rows:
        if r["energy_share"] < 0.5:
            continue
        seen[r["name"]] = seen.get(r["name"], 0) + 1
        if seen[r["name"]] > 1:
            r["name"] = f"{r['name']} {seen[r['name']]}"
        out.append(r)
    return out
