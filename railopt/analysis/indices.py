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

import numpy as np
import pandas as pd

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
    ix, gx = _IX, _GX
    diag = np.diagonal(Y, axis1=1, axis2=2)
    var = lambda a: diag[:, ix[a]]
    cov = lambda a, b: Y[:, ix[a], ix[b]]
    with np.errstate(invalid="ignore"):
        sd = np.sqrt(np.maximum(diag, 0.0))         # every output's sigma in one call
    sig = {a: sd[:, ix[a]] for a in STOCHASTIC_OUTPUTS}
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
    for i in (1, 2):                 # per-actuator terms of the max (J3 = max_i; smooth in the parameters)
        out[f"J3c{i}_kN"] = Fc[i - 1] / 1e3
        out[f"J3ac{i}_kN"] = Fa[i - 1] / 1e3
    with np.errstate(invalid="ignore"):          # unstable rows (inf) are replaced by NaN below
        out["J4_W"] = cov("Fa1", "zDdot1") + cov("Fa2", "zDdot2")
        out["Ps_W"] = cov("Fs1", "zDdot1") + cov("Fs2", "zDdot2")
        out["Pp_W"] = c_p * sum(var(f"epdot{j}") for j in range(1, 5))
    for i in (1, 2):
        out[f"sigmaD{i}_mm"] = 1e3 * sig[f"zD{i}"]
        out[f"peakD{i}_mm"] = 1e3 * peak[:, gx[f"zD{i}"]]
    ok = np.asarray(ok, bool)
    M = np.empty((ok.shape[0], len(_FLOAT_COLUMNS)))
    for j, c in enumerate(INDEX_COLUMNS[:-1]):    # column by column (np.column_stack: 10 times slower here)
        M[:, j] = out[c]
    M[~ok] = np.nan
    df = pd.DataFrame(M, columns=_FLOAT_COLUMNS)
    df.insert(len(_FLOAT_COLUMNS), "stable", ok.copy())
    return df


_IX = {name: i for i, name in enumerate(STOCHASTIC_OUTPUTS)}
_GX = {name: i for i, name in enumerate(GRADIENT_OUTPUTS)}
#: the float columns as one prebuilt Index (pandas 3 takes 90 us to turn the list into one, every call)
_FLOAT_COLUMNS = pd.Index(INDEX_COLUMNS[:-1])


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
    ix = {nm: i for i, nm in enumerate(STOCHASTIC_OUTPUTS)}
    for pos in "LMT":
        var = np.diagonal(Y, axis1=1, axis2=2)[:, ix[f"acc_{pos}"]]
        with np.errstate(divide="ignore", invalid="ignore"):
            df[f"J1{pos}_se_pct_g"] = 100 * se[:, ix[f"acc_{pos}"]] / (2 * np.sqrt(var)) / G
    worst = np.argmax(df[["J1L_pct_g", "J1M_pct_g", "J1T_pct_g"]].fillna(-1).to_numpy(), axis=1)
    df["J1sup_se_pct_g"] = df[["J1L_se_pct_g", "J1M_se_pct_g", "J1T_se_pct_g"]].to_numpy()[np.arange(len(df)), worst]
    df["J4_se_W"] = se[:, -1]
    df.loc[~ok, SE_COLUMNS] = np.nan
    return df[INDEX_COLUMNS[:-1] + SE_COLUMNS + ["stable"]]
