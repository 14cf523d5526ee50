"""Criterion I/II/III picks (thesis 6.1) on synthetic fronts whose answers are known by construction."""
import numpy as np
import pandas as pd
import pytest

from railopt.optimize import criteria as cr

PARAMS = ["x_m"]
INDEX = ["J1sup_pct_g", "J2_cm", "J3_kN"]


def model(x):
    """A one-parameter trade-off: J1 falls and J3 rises with x; J2 = 2 + x."""
    x = np.asarray(x, float).ravel()
    return pd.DataFrame({"J1sup_pct_g": 3.0 - x, "J2_cm": 2.0 + x, "J3_kN": 10.0 * x ** 2, "stable": True})


def front_of(xs):
    t = model(xs)
    return pd.concat([pd.DataFrame({"x_m": xs}), t.drop(columns="stable")], axis=1)


def test_criterion_targets():
    c = {k.name: k for k in cr.criteria_for(3.6)}
    assert c["I"].target == pytest.approx(0.7 * 3.6) and c["I"].tol == 0.01 and c["I"].minimise == "J3_kN"
    assert (c["II"].column, c["II"].target, c["II"].tol, c["II"].minimise) == ("J2_cm", 3.5, 0.1, "J1sup_pct_g")
    assert (c["III"].column, c["III"].target, c["III"].tol, c["III"].minimise) == ("J3_kN", 10.0, 0.2,
                                                                                  "J1sup_pct_g")


def test_picks_the_best_point_inside_the_band():
    # several points inside the J2 band 3.5 +/- 0.1: the one with the smallest J1sup is x = 1.6
    front = front_of(np.array([0.2, 1.41, 1.5, 1.6, 1.7, 2.5]))
    row = cr.pick(front, cr.Criterion("II", "J2_cm", 3.5, 0.1, "J1sup_pct_g"), PARAMS, INDEX)
    assert row["met"] and row["method"] == "front point"
    assert row["x_m"] == pytest.approx(1.6) and row["J1sup_pct_g"] == pytest.approx(1.4)
    # criterion I minimises J3 inside a J1 band: 2.1 +/- 0.01 -> x in [0.89, 0.91]; smallest J3 at x = 0.89
    front = front_of(np.array([0.5, 0.89, 0.9, 0.91, 1.2]))
    row = cr.pick(front, cr.Criterion("I", "J1sup_pct_g", 2.1, 0.01, "J3_kN"), PARAMS, INDEX)
    assert row["x_m"] == pytest.approx(0.89) and row["J3_kN"] == pytest.approx(10 * 0.89 ** 2)


def test_unmet_criterion_says_so_with_empty_values():
    front = front_of(np.array([0.1, 0.2, 0.3]))          # J3 at most 0.9 kN: criterion III cannot be met
    row = cr.pick(front, cr.Criterion("III", "J3_kN", 10.0, 0.2, "J1sup_pct_g"), PARAMS, INDEX, evaluate=model)
    assert not row["met"] and row["method"] == "not met"
    assert "outside the front" in row["note"]
    assert np.isnan(row["x_m"]) and np.isnan(row["J1sup_pct_g"])


def test_interpolation_between_neighbours_is_evaluated_and_labelled():
    # no point inside J3 = 10 +/- 0.2 (x = 1 exactly); neighbours x = 0.5 and 1.5 bracket it
    front = front_of(np.array([0.0, 0.5, 1.5, 2.0]))
    crit = cr.Criterion("III", "J3_kN", 10.0, 0.2, "J1sup_pct_g")
    row = cr.pick(front, crit, PARAMS, INDEX, evaluate=model)
    assert row["met"] and row["method"] == "interpolated" and row["front_rows"] == "1;2"
    assert abs(row["J3_kN"] - 10.0) <= 0.2
    # the reported indices are the model's at the reported parameter, not interpolated numbers
    assert row["J3_kN"] == pytest.approx(10 * row["x_m"] ** 2)
    assert row["J1sup_pct_g"] == pytest.approx(3.0 - row["x_m"])
    # without an evaluator the interpolation is linear and says it was not evaluated
    lin = cr.pick(front, crit, PARAMS, INDEX)
    w = (10.0 - 2.5) / (22.5 - 2.5)
    assert lin["x_m"] == pytest.approx(0.5 + w) and "not evaluated" in lin["note"]


def test_interpolation_that_misses_the_band_is_not_met():
    # an evaluator that is unstable everywhere between the neighbours
    front = front_of(np.array([0.5, 1.5]))
    bad = lambda X: pd.DataFrame({"J1sup_pct_g": [np.nan] * len(X), "J2_cm": np.nan, "J3_kN": np.nan,
                                  "stable": False})
    row = cr.pick(front, cr.Criterion("III", "J3_kN", 10.0, 0.2, "J1sup_pct_g"), PARAMS, INDEX, evaluate=bad)
    assert not row["met"] and np.isnan(row["J3_kN"]) and "not met" in row["note"]


def test_log_coordinates_used_for_interpolation():
    front = front_of(np.array([0.5, 1.5]))
    crit = cr.Criterion("III", "J3_kN", 10.0, 0.2, "J1sup_pct_g")
    row = cr.pick(front, crit, PARAMS, INDEX, to_z=np.log10, from_z=lambda Z: 10 ** Z)
    w = (10.0 - 2.5) / (22.5 - 2.5)
    assert row["x_m"] == pytest.approx(10 ** ((1 - w) * np.log10(0.5) + w * np.log10(1.5)))


def test_tradeoff_curve_is_the_2d_nondominated_set():
    c = np.array([1.0, 2.0, 3.0, 2.5, 1.5])
    m = np.array([5.0, 3.0, 1.0, 4.0, 6.0])
    assert cr.tradeoff_curve(c, m).tolist() == [0, 1, 2]


def test_percentages_against_s0_and_fs0():
    row = {"J1sup_pct_g": 2.4, "J2_cm": 3.0, "J3_kN": 8.0}
    fs0 = pd.Series({"J1sup_pct_g": 3.0, "J2_cm": 3.5, "J3_kN": 10.0})
    p = cr.percentages(row, 3.6, fs0)
    assert p["improvement_J1_vs_S0_pct"] == pytest.approx(100 * (3.6 - 2.4) / 3.6)
    assert p["improvement_J1_vs_FS0_pct"] == pytest.approx(20.0)
    assert p["change_J3_vs_FS0_pct"] == pytest.approx(-20.0)
    assert p["change_J2_vs_FS0_pct"] == pytest.approx(100 * (3.0 - 3.5) / 3.5)
    none = cr.percentages(row, None, None)
    assert all(np.isnan(v) for v in none.values())


def test_pick_all_reports_missing_fs0_in_the_note_and_uses_it_when_present():
    front = front_of(np.linspace(0.0, 2.0, 41))
    table = cr.pick_all(front, 2.0 / 0.7, PARAMS, INDEX, fs0_table=None,
                        fs0_note="F&S0 results not found (results/x_s0/criteria.csv); run its study first")
    assert table["criterion"].tolist() == ["I", "II", "III"]
    assert table["met"].all()
    assert table["note"].str.contains("F&S0 results not found").all()
    assert table["change_J3_vs_FS0_pct"].isna().all()
    again = cr.pick_all(front, 2.0 / 0.7, PARAMS, INDEX, fs0_table=table.astype({"met": str}))
    assert np.allclose(again["change_J3_vs_FS0_pct"], 0.0) and np.allclose(again["improvement_J1_vs_FS0_pct"], 0)


def test_passive_optimum_row():
    front = front_of(np.array([0.3]))
    t = cr.passive_optimum_row(front, 3.6, PARAMS, INDEX)
    assert t["criterion"].tolist() == ["optimum"] and bool(t["met"].iloc[0])
    assert t["improvement_J1_vs_S0_pct"].iloc[0] == pytest.approx(100 * (3.6 - 2.7) / 3.6)


def test_in_band_point_on_a_dominated_branch_loses_to_the_tradeoff_curve():
    xs = np.array([np.sqrt(0.9), np.sqrt(1.05)])       # J3 = 9.0 and 10.5 kN, on the model's trade-off
    front = front_of(xs)
    off = pd.DataFrame({"x_m": [5.0], "J1sup_pct_g": [3.5], "J2_cm": [1.0], "J3_kN": [9.9]})   # another branch
    front = pd.concat([front, off], ignore_index=True)
    crit = cr.Criterion("III", "J3_kN", 10.0, 0.2, "J1sup_pct_g")
    row = cr.pick(front, crit, PARAMS, INDEX, evaluate=model)
    assert row["met"] and row["method"] == "interpolated" and "off the trade-off curve" in row["note"]
    assert abs(row["J3_kN"] - 10.0) <= 0.2 and row["J1sup_pct_g"] < 2.1
    # an in-band point on the curve is taken as it is, without evaluating anything
    def never(X):
        raise AssertionError("evaluated")
    on = cr.pick(front_of(np.array([0.5, 1.0, 1.5])), crit, PARAMS, INDEX, evaluate=never)
    assert on["method"] == "front point" and on["x_m"] == pytest.approx(1.0)


def test_sweep_summary_table(tmp_path):
    from types import SimpleNamespace
    from railopt.optimize.summary import format_summary, summary_table
    from railopt.system import Config
    rows = pd.DataFrame({"criterion": ["I", "II", "III"], "met": [True, True, False], "method": "front point",
                         "J1sup_pct_g": [2.5, 1.9, np.nan], "J3_kN": [4.0, 11.0, np.nan], "J2_cm": [2.9, 3.5, np.nan],
                         "improvement_J1_vs_S0_pct": [30.0, 47.0, np.nan],
                         "improvement_J1_vs_FS0_pct": [0.1, 3.0, np.nan],
                         "change_J3_vs_FS0_pct": [-20.0, -5.0, np.nan]})
    (tmp_path / "m_s4").mkdir()
    rows.to_csv(tmp_path / "m_s4" / "criteria.csv", index=False)
    st = SimpleNamespace(name="m_s4", kind="vertical", output=str(tmp_path / "m_s4"),
                         config=Config(layout="S4", strategy="modal_skyhook"))
    passive = SimpleNamespace(name="p", kind="vertical", output=str(tmp_path / "p"), config=Config(layout="S4"))
    t = summary_table([st, passive])
    assert t["study"].tolist() == ["m_s4"]
    r = t.iloc[0]
    assert r["I_J3_kN"] == 4.0 and r["I_change_J3_vs_FS0_pct"] == -20.0
    assert r["II_improvement_J1_vs_S0_pct"] == 47.0 and np.isnan(r["III_J1sup_pct_g"])   # III not met: empty
    lines = format_summary(t)
    assert len(lines) == 2 and "-20.0" in lines[1]


def test_fs0_pick_reads_the_met_rows_of_the_criterion_as_written():
    """The F&S0 pick: the criterion's met rows with a finite comfort value, the requested kind first, as the
    CSV reads back (met as bool or text in any case, a non-default index, the comfort column missing)."""
    table = pd.DataFrame({"criterion": ["I", "I", "I", "II", "II", "III"],
                          "pick": ["refined", "front", "front", "refined", "front", "front"],
                          "met": [False, "TRUE", True, "true", "False", True],
                          "J1sup_pct_g": [1.0, np.nan, 1.2, 1.3, 1.4, 1.5]}, index=[10, 11, 12, 13, 14, 15])
    assert cr.fs0_pick(table, "I", "refined").name == 12          # refined row not met, the NaN row skipped
    assert cr.fs0_pick(table, "I", "front").name == 12
    assert cr.fs0_pick(table, "II", "front").name == 13           # no met front row: the met refined one
    assert cr.fs0_pick(table, "III", "refined").name == 15
    assert cr.fs0_pick(table, "IV") is None
    assert cr.fs0_pick(table, "I", comfort="J1wbsup_pct_g") is None
    assert cr.fs0_pick(table.drop(columns="pick"), "II").name == 13
    assert cr.fs0_pick(None, "I") is None
    row = cr.fs0_pick(table, "III", "front")
    assert row["J1sup_pct_g"] == 1.5 and row["pick"] == "front"
