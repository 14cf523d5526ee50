"""The index formulas (Eq. 3.100-3.114) computed two ways: the compiled table against a NumPy transcription."""
import numpy as np
import pandas as pd
import pytest

from railopt.analysis.indices import GRADIENT_OUTPUTS, STOCHASTIC_OUTPUTS, indices_from_stats
from railopt.vocabulary import G, INDEX_COLUMNS


def numpy_indices(Y, peak, c_p, ok) -> dict:
    """The formulas on whole columns, as NumPy evaluates them (NaN rows where not ``ok``)."""
    ix = {n: i for i, n in enumerate(STOCHASTIC_OUTPUTS)}
    gx = {n: i for i, n in enumerate(GRADIENT_OUTPUTS)}
    var = lambda a: Y[:, ix[a], ix[a]]
    cov = lambda a, b: Y[:, ix[a], ix[b]]
    with np.errstate(invalid="ignore"):
        sig = lambda a: np.sqrt(np.maximum(var(a), 0.0))
        out = {f"J1{p}_pct_g": 100 * sig(f"acc_{p}") / G for p in "LMT"}
        out["J1sup_pct_g"] = np.maximum(np.maximum(out["J1L_pct_g"], out["J1M_pct_g"]), out["J1T_pct_g"])
        D = [peak[:, gx[f"zD{i}"]] + 3 * sig(f"zD{i}") for i in (1, 2)]
        Fc = [peak[:, gx[f"Fc{i}"]] + 3 * sig(f"Fc{i}") for i in (1, 2)]
        Fa = [peak[:, gx[f"Fa{i}"]] + 3 * sig(f"Fa{i}") for i in (1, 2)]
        out["J2_cm"] = 100 * np.maximum(*D)
        out["J3_kN"] = out["J3c_kN"] = np.maximum(*Fc) / 1e3
        out["J3ac_kN"] = np.maximum(*Fa) / 1e3
        for i in (1, 2):
            out[f"J3c{i}_kN"], out[f"J3ac{i}_kN"] = Fc[i - 1] / 1e3, Fa[i - 1] / 1e3
            out[f"sigmaD{i}_mm"] = 1e3 * sig(f"zD{i}")
            out[f"peakD{i}_mm"] = 1e3 * peak[:, gx[f"zD{i}"]]
        out["J4_W"] = cov("Fa1", "zDdot1") + cov("Fa2", "zDdot2")
        out["Ps_W"] = cov("Fs1", "zDdot1") + cov("Fs2", "zDdot2")
        out["Pp_W"] = c_p * sum(var(f"epdot{j}") for j in range(1, 5))
    return {k: np.where(ok, v, np.nan) for k, v in out.items()}


def _same(a, b) -> np.ndarray:
    """Bit for bit, any NaN equal to any NaN."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return (a.view(np.int64) == b.view(np.int64)) | (np.isnan(a) & np.isnan(b))


@pytest.mark.parametrize("seed", range(6))
def test_index_table_is_the_numpy_transcription_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    P = 1 + 13 * seed
    Z = rng.standard_normal((P, 20, 20)) * 10.0 ** rng.uniform(-6, 6, (P, 1, 1))
    Y = (Z @ Z.transpose(0, 2, 1))[:, :17, :17]          # a view, as with comfort outputs after the 17
    Y[rng.random(Y.shape) < 0.03] *= -1                     # negative variances (sigma 0), NaN, inf
    Y[rng.random(Y.shape) < 0.01] = np.nan
    Y[rng.random(Y.shape) < 0.01] = np.inf
    peak = rng.random((P, 6)) * 10.0 ** rng.uniform(-3, 3)
    peak[rng.random(peak.shape) < 0.05] = np.nan
    peak[rng.random(peak.shape) < 0.05] = -0.0
    c_p = rng.random(P) * 4e4 if seed % 2 else np.array([2e4])
    ok = rng.random(P) < 0.8
    df = indices_from_stats(Y, peak, c_p, ok)
    assert list(df.columns) == INDEX_COLUMNS
    assert df["stable"].dtype == bool and np.array_equal(df["stable"], ok)
    ref = numpy_indices(Y, peak, np.broadcast_to(c_p, (P,)), ok)
    assert set(ref) == set(INDEX_COLUMNS[:-1])
    for col, v in ref.items():
        assert _same(df[col], v).all(), col
    assert df.loc[~ok, INDEX_COLUMNS[:-1]].isna().all().all()


def test_index_table_of_a_known_covariance():
    """One design by hand: unit variances except the named ones."""
    ix = {n: i for i, n in enumerate(STOCHASTIC_OUTPUTS)}
    Y = np.eye(17)[None].copy()
    Y[0, ix["acc_M"], ix["acc_M"]] = 4.0                  # sigma 2 m/s^2 at the middle
    Y[0, ix["Fa1"], ix["zDdot1"]] = 7.0
    Y[0, ix["Fs2"], ix["zDdot2"]] = -3.0
    peak = np.arange(1.0, 7.0)[None]
    df = indices_from_stats(Y, peak, np.array([10.0]), np.array([True]))
    row = df.iloc[0]
    assert row["J1sup_pct_g"] == row["J1M_pct_g"] == pytest.approx(200 / G)
    assert row["J2_cm"] == pytest.approx(100 * (2 + 3))      # zD2: peak 2 + 3 sigma
    assert row["J3c_kN"] == row["J3_kN"] == pytest.approx((4 + 3) / 1e3)
    assert row["J3ac1_kN"] == pytest.approx((5 + 3) / 1e3)
    assert row["J4_W"] == 7.0 and row["Ps_W"] == -3.0 and row["Pp_W"] == 40.0


def test_index_table_is_an_ordinary_frame_of_its_own():
    """Built from its blocks: the caller's arrays are not shared, and the usual edits and joins work."""
    ok = np.array([True, False, True])
    Y = np.tile(np.eye(17), (3, 1, 1))
    df = indices_from_stats(Y, np.ones((3, 6)), np.array([1.0]), ok)
    df.loc[0, "stable"] = False
    df["J2_cm"] = 0.0
    assert ok.tolist() == [True, False, True]
    both = pd.concat([df, df], ignore_index=True)
    assert both.shape == (6, len(INDEX_COLUMNS)) and both["stable"].dtype == bool
    assert list(df.dtypes[:-1]) == [np.float64] * (len(INDEX_COLUMNS) - 1)
    assert df.index.equals(pd.RangeIndex(3))
