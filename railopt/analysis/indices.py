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
"""
from __future__ import annotations

from typing import Mapping

import numpy as np
import pandas as pd

from ..controllers import STRATEGIES
from ..system import ClosedLoop, Config, build
from ..vehicle import delays
from . import gradient, stochastic

__all__ = ["G", "INDEX_COLUMNS", "evaluate", "indices_from_closed_loop", "STOCHASTIC_OUTPUTS"]

G = 9.81
INDEX_COLUMNS = ["J1L_pct_g", "J1M_pct_g", "J1T_pct_g", "J1sup_pct_g", "J2_cm", "J3_kN", "J3c_kN", "J3ac_kN",
                 "J4_W", "Ps_W", "Pp_W", "sigmaD1_mm", "sigmaD2_mm", "peakD1_mm", "peakD2_mm", "stable"]

STOCHASTIC_OUTPUTS = ["acc_L", "acc_M", "acc_T", "zD1", "zD2", "zDdot1", "zDdot2", "Fc1", "Fc2", "Fa1", "Fa2",
                      "Fs1", "Fs2", "epdot1", "epdot2", "epdot3", "epdot4"]
GRADIENT_OUTPUTS = ["zD1", "zD2", "Fc1", "Fc2", "Fa1", "Fa2"]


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


def indices_from_closed_loop(cl: ClosedLoop, method: str = "covariance") -> pd.DataFrame:
    """All indices of a closed-loop population (``method``: covariance or frequency)."""
    tau = _tau(cl)
    track = cl.config.track
    if method == "covariance":
        Y, _, ok = stochastic.covariance(cl.sys, track, tau, STOCHASTIC_OUTPUTS)
    elif method == "frequency":
        Y, ok = stochastic.spectral(cl.sys, track, tau, STOCHASTIC_OUTPUTS)
    else:
        raise ValueError(f"unknown method {method!r}; allowed: covariance, frequency")
    ok = ok & cl.ok
    peak = np.full((cl.sys.size, len(GRADIENT_OUTPUTS)), np.nan)
    if ok.any():
        peak[ok] = gradient.peaks(cl.sys.take(np.flatnonzero(ok)), track, tau, GRADIENT_OUTPUTS)
    return indices_from_stats(Y, peak, cl.values["c_p"], ok)


def evaluate(values: Mapping[str, np.ndarray], config: Config, method: str = "covariance") -> pd.DataFrame:
    """Indices for a population of designs given by ``values`` (name -> array or scalar).

    Linear strategies go through the closed-loop batch; a nonlinear strategy
    (``StrategySpec.linear`` False) supplies its own time-domain evaluator.
    """
    spec = STRATEGIES[config.strategy]
    if not spec.linear:
        return spec.evaluate(values, config)
    return indices_from_closed_loop(build(values, config), method)
