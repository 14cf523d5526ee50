"""Index formulas J1-J4, P_s, P_p (thesis Sections 3.7.3-3.7.4, Eq. 3.100-3.114).

From the stationary output covariance on the stochastic track and the peaks
on the railway gradient (whatever route computed them, see
:mod:`railopt.evaluator`) to the index table; the names, columns and units of
the indices are declared in :mod:`railopt.vocabulary` (``docs/INDICES.md``).

* J1L, J1M, J1T: RMS body acceleration at leading, middle, trailing positions
  (positive frequencies), in %g; J1sup the worst of the three (Eq. 3.100).
* J2 = max_i (peak |z_Di| on the gradient + 3 sigma_Di)   (Eq. 3.101-3.104)
* J3 = max_i (peak |F_ci| on the gradient + 3 sigma_Fci)  (Eq. 3.105-3.107);
  J3c from the commanded, J3ac from the applied actuator force; J3c1, J3c2,
  J3ac1, J3ac2 the terms of the max for the two actuators.
* J4 = E[F_a1 z'_D1 + F_a2 z'_D2] (Eq. 3.114), positive = mean power extracted
  by the actuators (equals F_c for ideal actuators).
* P_s = E[sum_i F_si z'_Di], mean power dissipated in the passive secondary;
  P_p = c_p sum_j E[e'_pj^2], mean power dissipated in the primary.

Internally SI; the table columns carry the edge units (%g, cm, kN, W).
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
from numba import njit

try:                                        # pandas >= 3: a frame from its blocks, without the constructor's checks
    from pandas.api.internals import create_dataframe_from_blocks
except ImportError:                         # pragma: no cover - pandas 2
    create_dataframe_from_blocks = None

from ..linear import maximum
from ..vocabulary import G, INDEX_COLUMNS, SE_COLUMNS

__all__ = ["G", "INDEX_COLUMNS", "SE_COLUMNS", "STOCHASTIC_OUTPUTS", "GRADIENT_OUTPUTS", "COVARIANCE_PAIRS", "indices_from_stats",
           "sampling_errors"]

#: closed-loop outputs whose stationary covariance the indices need (order of ``Y``)
STOCHASTIC_OUTPUTS = ["acc_L", "acc_M", "acc_T", "zD1", "zD2", "zDdot1", "zDdot2", "Fc1", "Fc2", "Fa1", "Fa2",
                      "Fs1", "Fs2", "epdot1", "epdot2", "epdot3", "epdot4"]
#: closed-loop outputs whose peak on the gradient the indices need (order of ``peak``)
GRADIENT_OUTPUTS = ["zD1", "zD2", "Fc1", "Fc2", "Fa1", "Fa2"]
#: off-diagonal covariances the formulas use (J4, P_s): what a route that estimates ``Y`` must provide
COVARIANCE_PAIRS = [("Fa1", "zDdot1"), ("Fa2", "zDdot2"), ("Fs1", "zDdot1"), ("Fs2", "zDdot2")]


def indices_from_stats(Y: np.ndarray, peak: np.ndarray, c_p: np.ndarray, ok: np.ndarray) -> pd.DataFrame:
    """Index table from the output covariances and the gradient peaks.

    Parameters
    ----------
    Y : ndarray, shape (P, 17, 17)
        Stationary covariance of :data:`STOCHASTIC_OUTPUTS` on the stochastic
        track (positive-frequency convention), SI units.
    peak : ndarray, shape (P, 6)
        Peak absolute value of :data:`GRADIENT_OUTPUTS` on the gradient, SI.
    c_p : ndarray, shape (P,)
        Primary damping (N s/m), for P_p.
    ok : ndarray of bool, shape (P,)
        Stable, realisable designs; the other rows get NaN indices.

    Returns
    -------
    DataFrame
        Columns :data:`railopt.vocabulary.INDEX_COLUMNS` (``stable`` last).

    Notes
    -----
    ``J1 = sigma_acc / g`` (Eq. 3.100), ``J2 = max_i (peak z_Di + 3 sigma_zDi)``
    (Eq. 3.104), ``J3 = max_i (peak F_ci + 3 sigma_Fci)`` (Eq. 3.107),
    ``J4 = E[F_a1 z'_D1] + E[F_a2 z'_D2]`` (Eq. 3.114): the expectations of
    products are covariance entries.

    References
    ----------
    Matamoros-Sanchez (2013), Sections 3.7.3-3.7.4; ``docs/INDICES.md``.
    """
    Y, peak, ok = (np.ascontiguousarray(a, dtype=t) for a, t in ((Y, float), (peak, float), (ok, np.bool_)))
    c_p = np.ascontiguousarray(np.broadcast_to(np.asarray(c_p, dtype=float), ok.shape))
    M = np.empty((len(_FLOAT_COLUMNS), ok.shape[0]))        # column by column, as the frame holds them
    _index_rows(Y, peak, c_p, ok, _IY, _IG, _COL, M)
    if create_dataframe_from_blocks is None:
        df = pd.DataFrame(M.T, columns=_FLOAT_COLUMNS)
        df.insert(len(_FLOAT_COLUMNS), "stable", ok.copy())
        return df
    return create_dataframe_from_blocks([(M, _FLOAT_PLACE), (ok.copy()[None, :], _STABLE_PLACE)],
                                        index=pd.RangeIndex(ok.shape[0]), columns=_COLUMNS)


@njit(cache=True, nogil=True)
def _index_rows(Y, peak, c_p, ok, iy, ig, col, M):
    """The formulas of :func:`indices_from_stats` (its Notes), design by design, into ``M[col[k], d]``;
    NaN in every column of a design that is not ``ok``.

    ``iy``: positions in ``Y`` of acc_L, acc_M, acc_T, zD1, zD2, Fc1, Fc2, Fa1,
    Fa2, zDdot1, zDdot2, Fs1, Fs2, epdot1..4 (:data:`_IY`); ``ig``: positions in
    ``peak`` of zD1, zD2, Fc1, Fc2, Fa1, Fa2 (:data:`_IG`); ``col``: the column
    of each result, in the order of :data:`_FORMULAS`.  Compiled: the NumPy
    expressions cost some sixty calls per population.
    """
    nan = np.nan
    s = np.empty(9)                                    # sigma = sqrt(max(var, 0)) of the first nine
    for d in range(Y.shape[0]):
        if not ok[d]:
            for k in range(col.shape[0]):
                M[col[k], d] = nan
            continue
        for k in range(9):
            v = Y[d, iy[k], iy[k]]
            s[k] = math.sqrt(maximum(v, 0.0))
        j1 = (100 * s[0] / G, 100 * s[1] / G, 100 * s[2] / G)          # Eq. 3.100
        D1, D2 = peak[d, ig[0]] + 3 * s[3], peak[d, ig[1]] + 3 * s[4]    # Eq. 3.104
        Fc1, Fc2 = peak[d, ig[2]] + 3 * s[5], peak[d, ig[3]] + 3 * s[6]  # Eq. 3.107
        Fa1, Fa2 = peak[d, ig[4]] + 3 * s[7], peak[d, ig[5]] + 3 * s[8]
        pp = 0.0 + Y[d, iy[13], iy[13]]                # E[e'_p1^2] + ... + E[e'_p4^2]
        for k in range(14, 17):
            pp = pp + Y[d, iy[k], iy[k]]
        r = (j1[0], j1[1], j1[2], maximum(maximum(j1[0], j1[1]), j1[2]),
             100 * maximum(D1, D2),
             maximum(Fc1, Fc2) / 1e3, maximum(Fc1, Fc2) / 1e3, maximum(Fa1, Fa2) / 1e3,
             Y[d, iy[7], iy[9]] + Y[d, iy[8], iy[10]],   # J4 = E[F_a1 z'_D1] + E[F_a2 z'_D2]   (Eq. 3.114)
             Y[d, iy[11], iy[9]] + Y[d, iy[12], iy[10]],  # P_s = E[F_s1 z'_D1] + E[F_s2 z'_D2]
             c_p[d] * pp,
             1e3 * s[3], 1e3 * s[4], 1e3 * peak[d, ig[0]], 1e3 * peak[d, ig[1]],
             Fc1 / 1e3, Fc2 / 1e3, Fa1 / 1e3, Fa2 / 1e3)
        for k in range(col.shape[0]):
            M[col[k], d] = r[k]


_IX = {name: i for i, name in enumerate(STOCHASTIC_OUTPUTS)}
_GX = {name: i for i, name in enumerate(GRADIENT_OUTPUTS)}
#: the results of :func:`_index_rows`, in the order it writes them (J3 is J3c)
_FORMULAS = ["J1L_pct_g", "J1M_pct_g", "J1T_pct_g", "J1sup_pct_g", "J2_cm", "J3_kN", "J3c_kN", "J3ac_kN", "J4_W",
             "Ps_W", "Pp_W", "sigmaD1_mm", "sigmaD2_mm", "peakD1_mm", "peakD2_mm", "J3c1_kN", "J3c2_kN", "J3ac1_kN",
             "J3ac2_kN"]
_IY = np.array([_IX[n] for n in ("acc_L", "acc_M", "acc_T", "zD1", "zD2", "Fc1", "Fc2", "Fa1", "Fa2", "zDdot1",
                                 "zDdot2", "Fs1", "Fs2", "epdot1", "epdot2", "epdot3", "epdot4")], dtype=np.int64)
_IG = np.array([_GX[n] for n in ("zD1", "zD2", "Fc1", "Fc2", "Fa1", "Fa2")], dtype=np.int64)
#: the float columns as one prebuilt Index (pandas 3 takes 90 us to turn the list into one, every call)
_FLOAT_COLUMNS = pd.Index(INDEX_COLUMNS[:-1])
_COL = np.array([INDEX_COLUMNS.index(c) for c in _FORMULAS], dtype=np.int64)
_COLUMNS = pd.Index(INDEX_COLUMNS)
_FLOAT_PLACE, _STABLE_PLACE = np.arange(len(INDEX_COLUMNS) - 1), np.array([len(INDEX_COLUMNS) - 1])


def sampling_errors(df: pd.DataFrame, Y: np.ndarray, batches: np.ndarray, ok: np.ndarray) -> pd.DataFrame:
    """Add the sampling-error columns of a simulated estimate to its index table.

    Parameters
    ----------
    df : DataFrame
        Index table of :func:`indices_from_stats` for the estimated ``Y``.
    Y : ndarray, shape (P, 17, 17)
        Estimated covariance of :data:`STOCHASTIC_OUTPUTS`.
    batches : ndarray, shape (P, n_batch, 17 + 4)
        Batch estimates of the variances of :data:`STOCHASTIC_OUTPUTS` and of
        the products :data:`COVARIANCE_PAIRS`.
    ok : ndarray of bool, shape (P,)
        Designs with a valid estimate.

    Returns
    -------
    DataFrame
        ``df`` with :data:`railopt.vocabulary.SE_COLUMNS` inserted before ``stable``.

    Notes
    -----
    Batch means: the standard error of an estimate is ``std(batches) / sqrt(n_batch)``.
    For ``J1 = sigma / g`` the error of the variance propagates as
    ``se_J1 = se_var / (2 sigma g)``; J1sup takes the error of the worst
    position; J4 is the batch sum of its two products (Eq. 3.114).
    """
    p = len(STOCHASTIC_OUTPUTS)
    j4 = batches[:, :, p + COVARIANCE_PAIRS.index(("Fa1", "zDdot1"))] + \
        batches[:, :, p + COVARIANCE_PAIRS.index(("Fa2", "zDdot2"))]
    b = np.concatenate([batches, j4[:, :, None]], axis=2)
    se = b.std(axis=1, ddof=1) / np.sqrt(b.shape[1])
    ix = _IX
    for pos in "LMT":
        var = np.diagonal(Y, axis1=1, axis2=2)[:, ix[f"acc_{pos}"]]
        with np.errstate(divide="ignore", invalid="ignore"):
            df[f"J1{pos}_se_pct_g"] = 100 * se[:, ix[f"acc_{pos}"]] / (2 * np.sqrt(var)) / G
    worst = np.argmax(df[["J1L_pct_g", "J1M_pct_g", "J1T_pct_g"]].fillna(-1).to_numpy(), axis=1)
    df["J1sup_se_pct_g"] = df[["J1L_se_pct_g", "J1M_se_pct_g", "J1T_se_pct_g"]].to_numpy()[np.arange(len(df)), worst]
    df["J4_se_W"] = se[:, -1]
    df.loc[~ok, SE_COLUMNS] = np.nan
    return df[INDEX_COLUMNS[:-1] + SE_COLUMNS + ["stable"]]
