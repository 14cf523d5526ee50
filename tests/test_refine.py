"""Criterion refinement (railopt.optimize.refine) and what it feeds: criteria.csv, front.csv, run.json, --seeds."""
import json
import threading
import time
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from railopt.optimize import criteria as cr
from railopt.optimize.problem import Bound
from railopt.optimize.refine import Batcher, RefineBudget, components, near_bounds, refine, refine_many
from railopt.optimize.runner import merge_front, relabel_rows, run_study
from railopt.optimize.summary import seed_spread
from railopt.study import StudyError, load_study, parse_study, with_overrides

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"


def _table(cols: dict) -> pd.DataFrame:
    n = len(next(iter(cols.values())))
    return pd.DataFrame({**cols, "stable": np.ones(n, bool)})


def test_synthetic_quadratic_with_an_active_linear_bound_to_1e6():
    # min (z0-2)^2 + (z1-1)^2 + 0.1 z2^2  s.t. z0 + z1 <= 2: the projection of (2, 1, 0), z* = (1.5, 0.5, 0), f* = 0.5
    ev = lambda Z: _table({"f": (Z[:, 0] - 2) ** 2 + (Z[:, 1] - 1) ** 2 + 0.1 * Z[:, 2] ** 2,
                           "h": Z[:, 0] + Z[:, 1]})
    r = refine(ev, np.full(3, -3.0), np.full(3, 3.0), "f", Bound("h", "max", 2.0),
               budget=RefineBudget(pop=20, gens=15, ftol=1e-14), seed=2)
    assert r.met
    np.testing.assert_allclose(r.z, [1.5, 0.5, 0.0], atol=1e-6)
    assert r.value == pytest.approx(0.5, abs=1e-9)
    assert r.row["h"] <= 2.0                                   # the bound is met exactly, not approximately
    assert r.stages["held_rel_gap"] < 1e-6                      # and it is active (landed)


def test_synthetic_max_type_objective_with_a_tie_at_the_optimum():
    # J3 = max(J3c1, J3c2), J3c1 = (z0-1)^2 + z1^2 + 1, J3c2 = (z0+1)^2 + z1^2 + 1, s.t. -z1 <= -0.5:
    # by symmetry z* = (0, 0.5), where the two terms tie (a kink of the max), J3* = 2.25
    def ev(Z):
        a = (Z[:, 0] - 1) ** 2 + Z[:, 1] ** 2 + 1
        b = (Z[:, 0] + 1) ** 2 + Z[:, 1] ** 2 + 1
        return _table({"J3c1_kN": a, "J3c2_kN": b, "J3_kN": np.maximum(a, b), "g": -Z[:, 1]})
    r = refine(ev, np.array([-2.0, -2.0]), np.array([2.0, 2.0]), "J3_kN", Bound("g", "max", -0.5),
               budget=RefineBudget(pop=16, gens=10, ftol=1e-14), seed=1)
    np.testing.assert_allclose(r.z, [0.0, 0.5], atol=1e-6)
    assert r.value == pytest.approx(2.25, abs=1e-9)
    assert components(ev(r.z[None, :]), "J3_kN").shape == (1, 2)


def _counting(ev):
    calls = []

    def f(Z):
        calls.append(len(Z))
        return ev(Z)
    return f, calls


def test_criteria_solved_side_by_side_give_what_each_gives_alone_in_fewer_calls():
    # three constrained problems on one evaluator (each row depends on its own design only)
    ev = lambda Z: _table({"f": (Z[:, 0] - 2) ** 2 + (Z[:, 1] - 1) ** 2, "g": Z[:, 0] ** 2 + Z[:, 1] ** 2,
                           "h": Z[:, 0] + Z[:, 1]})
    jobs = [dict(xl=np.full(2, -3.0), xu=np.full(2, 3.0), objective=o, held=Bound(h, "max", v),
                 budget=RefineBudget(pop=12, gens=6, polish_iter=20, ftol=1e-14), seed=s)
            for o, h, v, s in (("f", "h", 2.0, 1), ("g", "h", -1.0, 2), ("f", "g", 1.0, 3))]
    alone, together = [], None
    n_alone = 0
    for j in jobs:
        f, calls = _counting(ev)
        alone.append(refine(f, **j))
        n_alone += len(calls)
    f, calls = _counting(ev)
    together = refine_many(f, jobs)
    for a, t in zip(alone, together):
        np.testing.assert_array_equal(a.z, t.z)                # the same path, to the last bit
        assert a.value == t.value and a.evaluations == t.evaluations
    assert len(calls) < n_alone and max(calls) > max(len(j["Z0"]) if j.get("Z0") is not None else 12 for j in jobs)


def test_batcher_hands_an_evaluator_error_to_every_waiting_client_and_lets_them_leave():
    def bad(Z):
        raise RuntimeError("evaluator down")
    jobs = [dict(xl=np.zeros(1), xu=np.ones(1), objective="f", held=Bound("f", "max", 1.0),
                 budget=RefineBudget(pop=8, gens=2)) for _ in range(2)]
    with pytest.raises(RuntimeError, match="evaluator down"):
        refine_many(bad, jobs)
    b = Batcher(lambda Z: _table({"f": Z[:, 0]}), clients=2)
    b.leave()                                                   # one client gone: the other is served alone
    assert b.evaluate(np.ones((3, 1)))["f"].tolist() == [1.0, 1.0, 1.0] and b.calls == 1


def _python_overlap(turn: bool, monkeypatch) -> tuple[int, list]:
    """Most side-by-side tasks (two levels: three tasks, the last running two of its own) inside their
    Python between evaluator calls at once, and the designs each task got back."""
    from railopt.optimize import refine as rf
    if not turn:
        monkeypatch.setattr(rf._TURN, "take", lambda: None)
        monkeypatch.setattr(rf._TURN, "give", lambda: False)
    inside, most, lock = [0], [0], threading.Lock()

    def busy(evaluate, tag, rounds=4):
        got = []
        for k in range(rounds):
            with lock:
                inside[0] += 1
                most[0] = max(most[0], inside[0])
            t0 = time.perf_counter()
            while time.perf_counter() - t0 < 0.012:     # pure Python for longer than the GIL's switch interval
                pass
            with lock:
                inside[0] -= 1
            got.append(evaluate(np.array([[tag + k]]))["f"].tolist())
        return got

    def nested(evaluate):
        with lock:
            inside[0] -= 1                               # its own children run while it waits for them
        out = rf.side_by_side(evaluate, [partial(busy, tag=20.0), partial(busy, tag=30.0)])
        with lock:
            inside[0] += 1
        return out

    def outer(evaluate):
        with lock:
            inside[0] += 1
        try:
            return nested(evaluate)
        finally:
            with lock:
                inside[0] -= 1
    ev = lambda Z: _table({"f": Z[:, 0]})
    out = rf.side_by_side(ev, [partial(busy, tag=0.0), partial(busy, tag=10.0), outer])
    return most[0], out


def test_side_by_side_tasks_run_their_python_one_at_a_time_and_get_their_own_designs(monkeypatch):
    """One task at a time runs Python (the turn is handed on at each wait, nested side by side too); without
    the turn the tasks' Python overlaps, with the same designs back."""
    most, out = _python_overlap(True, monkeypatch)
    want = [[[t + k] for k in range(4)] for t in (0.0, 10.0)] + [[[[t + k] for k in range(4)] for t in (20.0, 30.0)]]
    assert most == 1 and out == want
    most_free, out_free = _python_overlap(False, monkeypatch)
    assert most_free > 1 and out_free == want


def test_trust_polish_walks_box_by_box_from_a_far_start_to_1e6():
    # the quadratic above, polished from the far corner with every SLSQP run confined to a box of half-width
    # 0.1 (normalised): the optimum lies ~0.6 away, so it is reached only by restarting run after run
    ev = lambda Z: _table({"f": (Z[:, 0] - 2) ** 2 + (Z[:, 1] - 1) ** 2 + 0.1 * Z[:, 2] ** 2,
                           "h": Z[:, 0] + Z[:, 1]})
    r = refine(ev, np.full(3, -3.0), np.full(3, 3.0), "f", Bound("h", "max", 2.0), Z0=np.array([[-2.9, -2.9, 2.9]]),
               budget=RefineBudget(pop=8, gens=1, ftol=1e-14, starts=1, trust=True), seed=2)
    np.testing.assert_allclose(r.z, [1.5, 0.5, 0.0], atol=1e-6)
    assert len(r.stages["polish_values"]) == 1                  # one (boxed) polish per start, no free one


@pytest.mark.parametrize("value", [2, -1, True, "yes"])
def test_refine_trust_flag_is_0_or_1(value):
    with pytest.raises(StudyError) as e:
        parse_study(_raw(optimizer={"algorithm": "nsga2", "pop": 8, "gens": 2, "refine": {"trust": value}}), "x.yaml")
    assert e.value.key == "optimizer.refine.trust" and "0 or 1" in str(e.value)
    st = parse_study(_raw(optimizer={"algorithm": "nsga2", "pop": 8, "gens": 2, "refine": {"trust": 1}}), "x.yaml")
    assert st.optimizer.refine["trust"] == 1
    assert "trust" not in parse_study(_raw(), "x.yaml").optimizer.refine        # unset: not recorded


def test_unreachable_target_is_not_met_with_the_reason():
    ev = lambda Z: _table({"f": Z[:, 0] ** 2, "h": 1.0 + Z[:, 0] ** 2})
    r = refine(ev, np.array([-1.0]), np.array([1.0]), "f", Bound("h", "max", 0.5, "h <= 0.5"),
               budget=RefineBudget(pop=8, gens=3))
    assert not r.met and "h <= 0.5" in r.note


def test_components_of_the_max_type_indices_are_the_terms_of_the_max():
    from railopt.evaluator import evaluate_study
    st = load_study(ROOT / "configs" / "modal_s2.yaml")
    t = evaluate_study(st, np.array([[3e4, 2e3, 4e4, 4e4], [1e4, 500, 1e4, 9e4]]))
    for col in ("J1sup_pct_g", "J2_cm", "J3_kN", "J3ac_kN"):
        np.testing.assert_allclose(components(t, col).max(axis=1), t[col].to_numpy(float), rtol=1e-12)


def test_near_bounds_names_a_coordinate_within_1_percent_of_its_range():
    names = near_bounds(np.array([0.005, 0.5, 0.995]), np.zeros(3), np.ones(3), ["a", "b", "c"])
    assert names == ["a (min)", "c (max)"]
    assert near_bounds(np.array([0.02]), np.zeros(1), np.ones(1), ["a"]) == []


def test_spreadsheet_rows_count_from_the_header_row_1():
    assert cr.spreadsheet_rows("0") == "2" and cr.spreadsheet_rows("3;4") == "5;6"
    assert cr.spreadsheet_rows("3;4", {3: 0, 4: 1}) == "2;3"
    assert cr.spreadsheet_rows("3", {4: 0}) == ""           # the design left the front
    crit = pd.DataFrame({"criterion": ["I", "I"], "pick": ["refined", "front"], "front_rows": ["", "3"],
                         "note": ["", "x"]})
    out = relabel_rows(crit, {0: 0, 1: 1})
    assert out["front_rows"].tolist() == ["", ""] and "left front.csv" in out["note"].iloc[1]


def test_refined_designs_join_the_front_and_push_out_what_they_dominate():
    st = load_study(DATA / "active_small.yaml")
    params = [f.column for f in st.free]
    front = pd.DataFrame({params[0]: [1.0, 2.0, 3.0], params[1]: [1.0, 2.0, 3.0], params[2]: [1.0, 2.0, 3.0],
                          "J1sup_pct_g": [2.0, 2.5, 3.0], "J3_kN": [9.0, 5.0, 2.0], "J2_cm": [3.0, 3.0, 3.0]})
    crit = pd.DataFrame({"criterion": ["I", "II"], "pick": ["refined", "refined"], "met": [True, True],
                         params[0]: [9.0, 8.0], params[1]: [9.0, 8.0], params[2]: [9.0, 8.0],
                         "J1sup_pct_g": [2.4, 2.2], "J3_kN": [4.0, 9.5], "J2_cm": [3.0, 3.0]})
    merged, mapping, added = merge_front(st, front, crit)
    # (2.4, 4.0) dominates row 1 (2.5, 5.0) and joins; (2.2, 9.5) is dominated by row 0 (2.0, 9.0)
    assert len(merged) == 3 and added == [2] and mapping == {0: 0, 2: 1}
    assert merged.iloc[2]["J3_kN"] == 4.0


def test_seed_spread_is_max_minus_min_over_min():
    t = lambda v: pd.DataFrame({"criterion": ["I"], "pick": ["refined"], "minimised": ["J3_kN"], "met": [True],
                                "J3_kN": [v]})
    s = seed_spread({1: t(3.0), 2: t(3.03), 3: t(3.01)})
    assert s.iloc[0]["spread_pct"] == pytest.approx(1.0) and s.iloc[0]["n_met"] == 3


def _raw(**kw):
    data = yaml.safe_load((DATA / "active_small.yaml").read_text())
    data.update(kw)
    return data


@pytest.mark.parametrize("bad, key", [
    ("x", "criteria"),
    ([{"name": "I", "held": "J1sup", "target": 1.0, "tolerance": 0.1}], "criteria[0].minimised"),
    ([{"name": "I", "held": "J9", "target": 1.0, "tolerance": 0.1, "minimised": "J3"}], "criteria[0].held"),
    ([{"name": "I", "held": "J1sup", "target": "0.7 of S0", "tolerance": 0.1, "minimised": "J3"}],
     "criteria[0].target"),
    ([{"name": "I", "held": "J1sup", "target": -1, "tolerance": 0.1, "minimised": "J3"}], "criteria[0].target"),
    ([{"name": "I", "held": "J3", "target": 5, "tolerance": 0.1, "minimised": "J3"}], "criteria[0].minimised"),
    ([{"name": "I", "held": "J1sup", "target": 1, "tolerance": 0.1, "minimised": "J3", "colour": 1}],
     "criteria[0].colour"),
])
def test_criteria_section_errors_are_one_line(bad, key):
    with pytest.raises(StudyError) as e:
        parse_study(_raw(criteria=bad), "x.yaml")
    assert e.value.key == key and "\n" not in str(e.value)


def test_criteria_section_relative_target_resolves_and_loads_back():
    st = parse_study(_raw(criteria=[{"name": "A", "held": "J1sup", "target": "0.8 x S0", "tolerance": 0.02,
                                     "minimised": "J3"}]), "x.yaml")
    assert st.criteria == ({"name": "A", "held": "J1sup", "target": 0.8, "relative_to": "S0", "tolerance": 0.02,
                            "minimised": "J3"},)
    assert parse_study(st.resolved, "y.yaml").criteria == st.criteria
    crits, missing = cr.criteria_of(st.criteria, st.index_column, {"J1sup_pct_g": 3.0})
    assert crits[0].target == pytest.approx(2.4) and crits[0].minimise == "J3_kN" and not missing
    assert cr.criteria_of(st.criteria, st.index_column, None)[1].keys() == {"A"}


def test_real_actuator_sizes_on_the_applied_force():
    st = load_study(DATA / "active_small.yaml", ["actuator.type=electromechanical"])
    assert st.objective_columns == ["J1sup_pct_g", "J3ac_kN", "J2_cm"]
    crits, _ = cr.criteria_of(st.criteria, st.index_column, {"J1sup_pct_g": 3.6})
    assert [c.minimise for c in crits][0] == "J3ac_kN" and crits[2].column == "J3ac_kN"
    ideal = load_study(DATA / "active_small.yaml")
    assert cr.criteria_of(ideal.criteria, ideal.index_column, {"J1sup_pct_g": 3.6})[0][0].minimise == "J3_kN"


def test_run_refines_every_criterion_and_records_the_evidence(tmp_path):
    st = with_overrides(load_study(DATA / "active_small.yaml", ["optimizer.refine.gens=4", "optimizer.refine.pop=12"]),
                        output=str(tmp_path / "active_small"), pop=12, gens=4)
    res = run_study(st, progress=False)
    c = res.criteria
    info = json.loads((tmp_path / "active_small" / "run.json").read_text())
    front = pd.read_csv(tmp_path / "active_small" / "front.csv")
    hist = pd.read_csv(tmp_path / "active_small" / "history.csv")
    for name, e in info["refinement"]["criteria"].items():
        row = c[(c["criterion"] == name) & (c["pick"] == "refined")].iloc[0]
        assert row["method"] == "refined"
        if not e["met"]:
            continue
        held, target = row["target_column"], row["target"]
        # the refined design meets its held bound and lands on it (active) to 1e-3 relative
        assert row[held] <= target and (target - row[held]) / target < 1e-3
        # and it is the design evaluated exactly at its parameters
        from railopt.evaluator import evaluate_study
        params = [f.column for f in st.free]
        again = evaluate_study(st, row[params].to_numpy(float)[None, :]).iloc[0]
        assert again[row["minimised"]] == pytest.approx(row[row["minimised"]], rel=1e-9)
        fr = c[(c["criterion"] == name) & (c["pick"] == "front")].iloc[0]
        if fr["met"]:
            assert e["gap_pct"] == pytest.approx(100 * (fr[row["minimised"]] - e["value"]) / e["value"])
    # hypervolume per generation against the recorded fixed reference point, recomputed from the history minima
    ref = info["hypervolume"]["reference_point"]
    assert set(ref) == set(st.objective_columns) and "hypervolume" in hist and (hist["hypervolume"] >= 0).all()
    # HV of the written NSGA-II front (rows before the refined ones) equals the last generation's value
    from pymoo.indicators.hv import HV
    n_nsga = len(front) - len(info["refinement"]["front_rows_added"])
    F = front.iloc[:n_nsga][st.objective_columns].to_numpy(float)
    r = np.array([ref[k] for k in st.objective_columns])
    if n_nsga == info["front_size"] - len(info["refinement"]["front_rows_added"]) and not any(
            "left front.csv" in str(n) for n in c["note"]):
        assert HV(ref_point=r)(F[np.all(F < r, axis=1)]) == pytest.approx(hist["hypervolume"].iloc[-1], rel=1e-9)
    assert info["s0"]["study_hash"] is None and info["s0"]["source"] == "reference.s0_J1sup"
    assert "bounds_binding" in info


def test_cli_seeds_report_the_spread(tmp_path):
    from typer.testing import CliRunner
    from railopt.cli import app
    out = tmp_path / "r" / "active_small"
    result = CliRunner().invoke(app, ["run", str(DATA / "active_small.yaml"), "--out", str(out), "--seeds", "2",
                                      "--pop", "8", "--gens", "2", "--set", "optimizer.refine.gens=2",
                                      "--set", "optimizer.refine.pop=8", "--set", "optimizer.refine.polish=5"])
    assert result.exit_code == 0, result.output
    spread = pd.read_csv(out / "seeds.csv")
    assert {"seed_3", "seed_4", "spread_pct"} <= set(spread.columns)
    assert (out / "seed_3" / "criteria.csv").is_file() and (out / "seed_4" / "criteria.csv").is_file()
    assert "spread" in result.output


def test_default_criteria_on_a_weighted_study_hold_and_minimise_its_comfort_index(tmp_path):
    # the thesis's three criteria on a study whose comfort index is the W_b-weighted J1wb: criterion I holds
    # J1wb <= 0.70 x S0's J1wb (S0 evaluated on its own, with the same weighting); II and III minimise J1wb
    raw = yaml.safe_load((DATA / "active_small.yaml").read_text())
    raw.update(name="weighted_small", layout={"type": "S0"}, comfort=["Wb"], objectives=["J1wb", "J3", "J2"],
               reference={"passive_J1sup": 3.05})
    raw["free"] = {k: v for k, v in raw["free"].items() if k.startswith("strategy.")}
    raw["optimizer"] = {"algorithm": "nsga2", "pop": 8, "gens": 2, "refine": {"pop": 8, "gens": 2, "polish": 0}}
    path = tmp_path / "weighted_small.yaml"
    path.write_text(yaml.safe_dump(raw))
    st = with_overrides(load_study(path), output=str(tmp_path / "out" / "weighted_small"))
    assert st.comfort_column != "J1sup_pct_g"
    c = run_study(st, progress=False).criteria
    from railopt.evaluator import evaluate_study
    from railopt.optimize.references import s0_study
    s0_value = float(evaluate_study(s0_study(st)[0]).iloc[0][st.comfort_column])
    by = {(r["criterion"], r["pick"]): r for _, r in c.iterrows()}
    assert by[("I", "front")]["target_column"] == st.comfort_column
    assert by[("I", "front")]["target"] == pytest.approx(0.70 * s0_value, rel=1e-9)
    for name in ("II", "III"):
        assert by[(name, "front")]["minimised"] == st.comfort_column
    refined = by[("I", "refined")]
    if refined["met"]:
        assert refined[st.comfort_column] <= refined["target"]


def test_boxed_polish_restarts_box_after_box_after_its_free_first_run(monkeypatch):
    # the quadratic above from the far corner, every SLSQP run cut to 3 iterations (as when SLSQP stops early on
    # a line-search failure): the boxed polish reaches the optimum only through its restarts.  Its first run is
    # free (last = inf); inf - ftol * inf is NaN, which once made that run count as no improvement, so the boxed
    # polish never restarted outside the trust mode.
    import scipy.optimize as so

    from railopt.optimize import refine as rf
    real, runs = so.minimize, []

    def capped(*args, options, **kw):
        runs.append(options["maxiter"])
        return real(*args, options={**options, "maxiter": min(options["maxiter"], 3)}, **kw)
    monkeypatch.setattr(so, "minimize", capped)
    ev = lambda Z: _table({"f": (Z[:, 0] - 2) ** 2 + (Z[:, 1] - 1) ** 2 + 0.1 * Z[:, 2] ** 2,
                           "h": Z[:, 0] + Z[:, 1]})
    z = rf._polish(ev, np.full(3, -3.0), np.full(3, 3.0), "f", [Bound("h", "max", 2.0)], np.array([-2.9, -2.9, 2.9]),
                   RefineBudget(ftol=1e-14), {"evaluations": 0, "calls": 0}, boxed=True)
    assert len(runs) > 1
    np.testing.assert_allclose(z, [1.5, 0.5, 0.0], atol=1e-6)
