"""Index table of a lateral study, vectorised over a population (thesis Ch. 8).

Columns (edge units in the names; all maxima over the two wheelsets):

* ``zeta_min`` — least damping ratio of all modes over the speed grid (constraint);
  ``V_crit_m_per_s`` — critical speed (least damping crosses zero; capped at the
  search limit); ``zeta_V``, ``f_kin_Hz`` — damping ratio and frequency of the
  kinematic mode at the running speed.
* ``tau_rms_kNm`` — RMS active torque on the irregularity; ``tau_peak_kNm`` — peak
  torque through the curve transition; ``tau_steady_kNm`` — in the constant curve;
  ``tau_kNm = max_i (peak_i + 3 sigma_i)`` — the design torque (as J3, Eq. 3.105).
* ``Fx_peak_kN``, ``Fx_steady_kN`` — longitudinal creep force per wheel (the creep
  yaw moment over the gauge, M_x / 2 l_wy) through the transition and in the curve;
  ``Fy_peak_kN``, ``Fy_steady_kN`` — lateral creep force per wheelset;
  ``sigma_Fx_kN``, ``sigma_Fy_kN`` — their RMS on the irregularity.
* ``yw_peak_mm``, ``yw_steady_mm`` — wheelset lateral displacement relative to the rails
  in the curve; ``sigma_yw_mm`` on the irregularity; ``yw_max_mm = max_i (peak_i + 3 sigma_i)``
  (flange clearance used).
* ``stable`` — stable at the running speed and realisable; other rows hold NaN in the
  response indices (the stability columns stay finite so an optimiser can rank them).
"""
from __future__ import annotations

from typing import Mapping

import numpy as np
import pandas as pd

from .. import population_size
from ..analysis.stochastic import is_stable
from ..vocabulary import LATERAL_COLUMNS, LATERAL_OBJECTIVES
from .config import LateralConfig
from .model import build_lateral
from .response import covariance, simulate_curve, steady_curve, wheelset_delays
from .stability import critical_speed, kinematic_batch, least_damping

__all__ = ["INDEX_COLUMNS", "OBJECTIVES", "lateral_indices", "evaluate_lateral", "RESPONSE_OUTPUTS"]

#: columns of the lateral index table (:data:`railopt.vocabulary.LATERAL`)
INDEX_COLUMNS = LATERAL_COLUMNS
#: objective name -> index column (all minimised)
OBJECTIVES = LATERAL_OBJECTIVES

RESPONSE_OUTPUTS = ["tau1", "tau2", "Fx1", "Fx2", "Fy1", "Fy2", "yr1", "yr2"]


def _pair_max(a: np.ndarray, name: str, ix: dict) -> np.ndarray:
    return np.maximum(a[:, ix[f"{name}1"]], a[:, ix[f"{name}2"]])


def lateral_indices(values: Mapping[str, np.ndarray], config: LateralConfig) -> pd.DataFrame:
    """Index table (one row per design) for flat values ``(P,)`` and a configuration."""
    P = population_size(values)
    values = {k: np.broadcast_to(np.asarray(v, float), (P,)).copy() for k, v in values.items()}
    V = config.track.V
    zeta = least_damping(values, config, config.speeds.grid)
    out = {"zeta_min": zeta.min(axis=1), "V_crit_m_per_s": critical_speed(values, config)}
    model = build_lateral(values, np.full(P, V), config.layout, config.network, config.strategy)
    f_kin, z_kin = kinematic_batch(model.sys.A, values, V)
    out["zeta_V"], out["f_kin_Hz"] = z_kin, f_kin
    stable = model.ok & is_stable(np.where(np.isfinite(model.sys.A), model.sys.A, 0.0)) \
        & np.all(np.isfinite(model.sys.A), axis=(1, 2))
    cols = {c: np.full(P, np.nan) for c in INDEX_COLUMNS[4:-1]}
    ix = {n: i for i, n in enumerate(RESPONSE_OUTPUTS)}
    for l_wx in np.unique(values["l_wx"][stable]):
        rows = np.flatnonzero(stable & (values["l_wx"] == l_wx))
        sys = model.sys.take(rows)
        Y, ok = covariance(sys, config.track, wheelset_delays(float(l_wx), V), RESPONSE_OUTPUTS)
        sig = np.sqrt(np.maximum(np.diagonal(Y, axis1=1, axis2=2), 0.0))
        _, y = simulate_curve(sys, config.curve, V, float(l_wx), RESPONSE_OUTPUTS)
        ss = np.abs(steady_curve(sys, config.curve, RESPONSE_OUTPUTS))
        peak = np.maximum(np.abs(y).max(axis=1), ss)
        scale = {"tau": 1e-3, "Fx": 1e-3, "Fy": 1e-3, "yr": 1e3}
        res = {}
        for name in ("tau", "Fx", "Fy", "yr"):
            s = scale[name]
            res[f"{name}_peak"] = s * _pair_max(peak, name, ix)
            res[f"{name}_steady"] = s * _pair_max(ss, name, ix)
            res[f"{name}_sigma"] = s * _pair_max(sig, name, ix)
            res[f"{name}_design"] = s * _pair_max(peak + 3 * sig, name, ix)
        for col, key in (("tau_kNm", "tau_design"), ("tau_rms_kNm", "tau_sigma"), ("tau_peak_kNm", "tau_peak"),
                         ("tau_steady_kNm", "tau_steady"), ("Fx_peak_kN", "Fx_peak"), ("Fx_steady_kN", "Fx_steady"),
                         ("Fy_peak_kN", "Fy_peak"), ("Fy_steady_kN", "Fy_steady"), ("sigma_Fx_kN", "Fx_sigma"),
                         ("sigma_Fy_kN", "Fy_sigma"), ("yw_peak_mm", "yr_peak"), ("yw_steady_mm", "yr_steady"),
                         ("sigma_yw_mm", "yr_sigma"), ("yw_max_mm", "yr_design")):
            cols[col][rows] = np.where(ok, res[key], np.nan)
        stable[rows] &= ok
    out.update(cols)
    out["stable"] = stable
    return pd.DataFrame({c: out[c] for c in INDEX_COLUMNS})


def evaluate_lateral(study, X: np.ndarray | None = None) -> pd.DataFrame:
    """Index table of a lateral study for the population ``X`` (P x k, ``study.free`` order)."""
    return lateral_indices(study.design_values(X), study.config)
