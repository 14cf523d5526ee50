"""railopt run: the pymoo problem, reproducibility, checkpoint/resume, Dask, result files."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from railopt.cli import app
from railopt.evaluator import evaluate_study
from railopt.optimize import problem as pb
from railopt.optimize.runner import KILL_AFTER_ENV, run_study
from railopt.journal import load_journal
from railopt.study import load_study, with_overrides

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"


def small_passive(tmp, name="p", pop=8, gens=4, seed=1):
    return with_overrides(load_study(ROOT / "configs" / "passive_s4.yaml"), pop=pop, gens=gens, seed=seed,
                          output=str(tmp / name))


def small_active(tmp, name="a", **kw):
    return with_overrides(load_study(DATA / "active_small.yaml"), output=str(tmp / name), **kw)


# ----------------------------------------------------------------------------- problem

def test_encode_decode_roundtrip_and_log_space():
    st = load_study(DATA / "active_small.yaml")
    lo, hi = st.bounds
    X = np.array([lo, hi, np.sqrt(lo * hi)])
    Z = pb.encode(st, X)
    assert np.allclose(pb.decode(st, Z), X, rtol=1e-12)
    # all three are log-scaled: the geometric mean sits half-way in decision space
    assert np.allclose(Z[2], 0.5 * (Z[0] + Z[1]))
    prob = pb.StudyProblem(st)
    assert np.allclose(prob.xl, np.log10(lo)) and np.allclose(prob.xu, np.log10(hi))


def test_vectorised_problem_equals_row_by_row():
    st = load_study(DATA / "active_small.yaml")
    prob = pb.StudyProblem(st, penalty_J1sup=3.0)
    rng = np.random.default_rng(5)
    Z = rng.uniform(prob.xl, prob.xu, size=(6, prob.n_var))     # row 3 is an unstable closed loop
    F, G = prob.evaluate(Z, return_values_of=["F", "G"])
    for i in range(len(Z)):
        Fi, Gi = prob.evaluate(Z[i:i + 1], return_values_of=["F", "G"])
        assert np.array_equal(Fi[0], F[i]) and np.array_equal(Gi[0], G[i])
    # objectives are the study's columns of the evaluator's table; its unstable rows are infeasible
    table = evaluate_study(st, pb.decode(st, Z))
    ok = table["stable"].to_numpy(bool)
    assert ok.any() and (~ok).any()
    assert np.allclose(F[ok], table[st.objective_columns].to_numpy()[ok])
    assert np.all(np.isfinite(F)) and np.all(np.isfinite(G))
    assert np.all(G[~ok, 0] > 0) and np.all(G[ok, 0] <= 0)


def test_unstable_rows_are_constraint_violations_never_nan():
    table = pd.DataFrame({"J1sup_pct_g": [2.0, np.nan, 3.2], "J3_kN": [5.0, np.nan, 1.0],
                          "J2_cm": [3.0, np.nan, 2.0], "stable": [True, False, True]})
    bounds = [pb.Bound("J2_cm", "max", 2.5), pb.Bound("J1sup_pct_g", "max", 3.0)]
    ok = pb.feasible_rows(table, ["J1sup_pct_g", "J3_kN", "J2_cm"])
    F = pb.objective_matrix(table, ["J1sup_pct_g", "J3_kN", "J2_cm"], ok)
    G = pb.constraint_matrix(table, bounds, ok, penalty_last=True)
    assert np.all(np.isfinite(F)) and np.all(np.isfinite(G))
    cv = np.maximum(G, 0).sum(axis=1)
    assert cv[1] > 0 and G[1, 0] == len(bounds) + 1            # unstable
    assert G[0, 1] > 0 and G[0, 2] <= 0                          # J2 3.0 > 2.5 violated, J1 fine
    assert G[2, 1] <= 0 and G[2, 2] > 0                          # penalty: 3.2 > 3.0
    assert cv[1] > cv[0] and cv[1] > cv[2]                       # unstable is worst
    assert np.all(G[:, 1:] < 1)                                  # bounded violations


def test_columns_read_at_once_give_the_same_matrices_as_the_table():
    table = pd.DataFrame({"J1sup_pct_g": [2.0, np.nan, 3.2, 1.5], "J3_kN": [5.0, np.nan, 1.0, np.inf],
                          "J2_cm": [3.0, np.nan, 2.0, 1.0], "stable": [True, False, True, True]})
    bounds = [pb.Bound("J2_cm", "max", 2.5), pb.Bound("J1sup_pct_g", "max", 3.0)]
    cols = ["J1sup_pct_g", "J3_kN", "J2_cm"]
    with_text = table.assign(note=["a", "b", "c", "d"])            # a text column: read column by column
    for t in (table, with_text):
        c = pb.table_columns(t, ["stable"] + cols)
        assert list(c) == ["stable"] + cols and all(v.dtype == float for v in c.values())
        for way in (t, c):
            ok = pb.feasible_rows(way, cols)
            assert ok.tolist() == [True, False, True, False]        # unstable and infinite rows are out
            F = pb.objective_matrix(way, cols, ok)
            G = pb.constraint_matrix(way, bounds, ok, penalty_last=True)
            assert np.array_equal(F, pb.objective_matrix(table, cols, ok))
            assert np.array_equal(G, pb.constraint_matrix(table, bounds, ok, penalty_last=True))
    with pytest.raises(KeyError):
        pb.table_columns(table, ["J4_W"])


def test_problem_outputs_are_the_plain_matrices_bit_for_bit():
    """``StudyProblem.outputs`` (one compiled call) gives the ``F`` and ``G`` of :func:`feasible_rows`,
    :func:`objective_matrix` and :func:`constraint_matrix` on the columns it needs, bit for bit: on an
    evaluated population with unstable rows, and with a NaN and an infinity put in a needed column, a
    bound met exactly and a NaN in a column it does not read (which must not make a design infeasible)."""
    from railopt.analysis.indices import indices_from_stats
    st = load_study(DATA / "active_small.yaml", sets=["constraints.J2_cm.max=4.0", "constraints.J3_kN.min=0.5",
                                                       "constraints.J3_kN.max=9.0"])
    rng = np.random.default_rng(12)
    P = 40
    Y = rng.random((P, 17, 17))
    table = indices_from_stats(Y @ Y.transpose(0, 2, 1), rng.random((P, 6)), np.full(P, 1.0e5),
                               rng.random(P) > 0.2)
    table.loc[3, "J2_cm"] = np.nan
    table.loc[4, "J3_kN"] = np.inf
    table.loc[5, "J2_cm"] = 4.0
    table.loc[6, "J4_W"] = np.nan
    for penalty in (None, 3.0):
        prob = pb.StudyProblem(st, penalty_J1sup=penalty)
        assert len(prob.limits) == 3 + (penalty is not None) and "J4_W" not in prob.needed_columns
        out = prob.outputs(table)
        ok = pb.feasible_rows(table, prob.needed_columns)
        assert not ok[[3, 4]].any() and ok[[5, 6]].all() and (~ok).sum() > 5
        F = pb.objective_matrix(table, prob.columns, ok)
        G = pb.constraint_matrix(table, prob.limits, ok, penalty_last=penalty is not None)
        assert out["F"].shape == F.shape and out["G"].shape == G.shape
        assert out["F"].tobytes() == np.ascontiguousarray(F).tobytes()
        assert out["G"].tobytes() == np.ascontiguousarray(G).tobytes()
        assert (G[:, 1:] > 0).any() and (G[ok, 1:] <= 0).any()


def test_index_table_read_from_its_blocks_is_the_conversion_bit_for_bit():
    """table_matrix copies the columns from pandas' blocks where it can: the same values and layout as
    ``to_numpy(dtype=float)``, also after the table was edited in place, a column replaced or two tables
    joined; a column pandas keeps otherwise (a nullable or integer dtype) is read by the conversion."""
    from railopt.analysis.indices import indices_from_stats
    rng = np.random.default_rng(3)
    P = 9
    Y = rng.random((P, 17, 17))
    Y = Y @ Y.transpose(0, 2, 1)
    ok = rng.random(P) > 0.3
    table = indices_from_stats(Y, rng.random((P, 6)), rng.random(P), ok)
    cols = ["stable", "J2_cm", "J1sup_pct_g", "J3_kN", "J4_W"]

    def same(t, fast=True):
        where = [t.columns.get_loc(c) for c in cols]
        assert (pb._block_rows(t, where) is not None) == fast
        got, ref = pb.table_matrix(t, cols), t.to_numpy(dtype=float)[:, where]
        assert got.strides == ref.strides and np.array_equal(got, ref, equal_nan=True)
        return got

    assert np.array_equal(same(table)[:, 0], ok.astype(float))
    edited = table.copy()
    edited.loc[1, "J2_cm"] = 7.0
    edited["J3_kN"] = np.arange(P, dtype=float)
    got = same(edited)
    assert got[1, 1] == 7.0 and np.array_equal(got[:, 3], np.arange(P))
    same(pd.concat([table, edited], ignore_index=True))
    for dtype in ("Float64", "int64"):
        other = table.assign(J4_W=np.arange(P)).astype({"J4_W": dtype})
        same(other, fast=False)


def test_penalty_excludes_designs_worse_than_the_passive_optimum(tmp_path):
    # threshold below most of the space: every design on the front must respect it
    st = with_overrides(load_study(DATA / "active_small.yaml", ["reference.passive_J1sup=2.6"]), output=str(tmp_path),
                        pop=10, gens=3)
    res = run_study(st, progress=False)
    assert len(res.front) > 0
    assert (res.front["J1sup_pct_g"] <= 2.6 + 1e-12).all()
    assert res.info["penalty"]["J1sup_passive_pct_g"] == 2.6


def test_study_constraints_bound_the_front(tmp_path):
    st = with_overrides(load_study(DATA / "active_small.yaml", ["constraints.J2.max=3.0"]), output=str(tmp_path),
                        pop=12, gens=3)
    assert st.constraints == {"J2_cm": {"max": 3.0}}
    res = run_study(st, progress=False)
    assert len(res.front) > 0 and (res.front["J2_cm"] <= 3.0).all()


# ----------------------------------------------------------------------------- runs and files

def test_run_writes_all_files_with_units_and_no_nan(tmp_path):
    st = small_active(tmp_path)
    res = run_study(st, progress=False)
    out = Path(st.output)
    for f in ("front.csv", "criteria.csv", "run.json", "study.resolved.yaml", "history.csv"):
        assert (out / f).is_file(), f
    front = pd.read_csv(out / "front.csv")
    assert list(front.columns[:3]) == ["K_b_Ns_per_m", "K_rho_Ns_per_m", "b1_kg"]
    for col in ("J1L_pct_g", "J1M_pct_g", "J1T_pct_g", "J1sup_pct_g", "J2_cm", "J3_kN", "J4_W", "Ps_W"):
        assert col in front
    assert not front.isna().any().any()
    # every row is non-dominated in the objectives
    F = front[st.objective_columns].to_numpy()
    for i in range(len(F)):
        dominated = np.all(F <= F[i], axis=1) & np.any(F < F[i], axis=1)
        assert not dominated.any()
    info = json.loads((out / "run.json").read_text())
    for k in ("versions", "seed", "generations", "evaluations", "wall_time_s", "evaluations_per_s"):
        assert k in info
    assert info["generations"] == 4 and info["evaluations"] >= 12
    assert info["versions"]["pymoo"]
    resolved = yaml.safe_load((out / "study.resolved.yaml").read_text())
    assert resolved["optimizer"]["pop"] == 12 and resolved["seed"] == 3
    assert load_study(out / "study.resolved.yaml").free == st.free        # the resolved study loads back
    assert res.criteria["criterion"].tolist() == ["I", "I", "II", "II", "III", "III"]
    assert res.criteria["pick"].tolist() == ["refined", "front"] * 3


def test_same_seed_gives_identical_front_and_other_seed_differs(tmp_path):
    a = run_study(small_passive(tmp_path, "a", pop=6, gens=3, seed=7), progress=False)
    b = run_study(small_passive(tmp_path, "b", pop=6, gens=3, seed=7), progress=False)
    c = run_study(small_passive(tmp_path, "c", pop=6, gens=3, seed=8), progress=False)
    assert (a.out / "front.csv").read_bytes() == (b.out / "front.csv").read_bytes()
    assert (a.out / "front.csv").read_bytes() != (c.out / "front.csv").read_bytes()


@pytest.mark.parametrize("which", ["passive_ga", "active_nsga2"])
def test_interrupted_and_resumed_equals_uninterrupted(tmp_path, which):
    make = (lambda n: small_passive(tmp_path, n, pop=8, gens=5)) if which == "passive_ga" else \
        (lambda n: small_active(tmp_path, n, pop=8, gens=4))
    full = run_study(make("full"), progress=False)
    part = run_study(make("part"), progress=False, stop_after=2)
    assert not part.completed and not (part.out / "front.csv").exists()
    assert len(load_journal(part.out / "checkpoint.journal").generations) == 2
    resumed = run_study(make("part"), progress=False, resume=True)
    assert resumed.info["resumed_from_generation"] == 2
    assert (full.out / "front.csv").read_bytes() == (resumed.out / "front.csv").read_bytes()
    h_full = pd.read_csv(full.out / "history.csv").drop(columns="elapsed_s")
    h_res = pd.read_csv(resumed.out / "history.csv").drop(columns="elapsed_s")
    pd.testing.assert_frame_equal(h_full, h_res)
    assert resumed.info["evaluations"] == full.info["evaluations"]


def test_resume_refuses_a_changed_study(tmp_path):
    run_study(small_passive(tmp_path, "x", pop=8, gens=3), progress=False, stop_after=1)
    r = CliRunner().invoke(app, ["run", str(ROOT / "configs" / "passive_s4.yaml"), "--pop", "10", "--gens", "3",
                                 "--out", str(tmp_path / "x"), "--resume"])
    assert r.exit_code == 2
    assert "--resume" in r.stderr and "different study" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_killed_process_resumes_to_the_uninterrupted_front(tmp_path):
    """A real SIGKILL after generation 2 (test hook), then ``railopt run --resume`` in a new process."""
    args = [sys.executable, "-m", "railopt.cli", "run", str(ROOT / "configs" / "passive_s4.yaml"),
            "--pop", "8", "--gens", "4", "--no-progress"]
    env = {**os.environ, KILL_AFTER_ENV: "2"}
    killed = subprocess.run(args + ["--out", str(tmp_path / "k")], env=env, capture_output=True, text=True,
                            cwd=ROOT, timeout=120)
    assert killed.returncode == -9
    assert not (tmp_path / "k" / "front.csv").exists()
    assert len(load_journal(tmp_path / "k" / "checkpoint.journal").generations) == 2
    env.pop(KILL_AFTER_ENV)
    r = subprocess.run(args + ["--out", str(tmp_path / "k"), "--resume"], env=env, capture_output=True, text=True,
                       cwd=ROOT, timeout=120)
    assert r.returncode == 0, r.stderr
    full = run_study(small_passive(tmp_path, "full", pop=8, gens=4), progress=False)
    assert (tmp_path / "k" / "front.csv").read_bytes() == (full.out / "front.csv").read_bytes()


def test_dask_local_cluster_two_workers_gives_the_serial_front(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    serial = run_study(small_active(tmp_path, "serial", pop=8, gens=2), progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            assert len(client.scheduler_info()["workers"]) == 2
        st = small_active(tmp_path, "dask", pop=8, gens=2, dask=cluster.scheduler_address)
        res = run_study(st, progress=False)
    assert res.info["dask"] == cluster.scheduler_address
    assert (serial.out / "front.csv").read_bytes() == (res.out / "front.csv").read_bytes()


def test_cli_run_summary_and_overrides(tmp_path):
    r = CliRunner().invoke(app, ["run", str(ROOT / "configs" / "passive_s2.yaml"), "--pop", "6", "--gens", "2",
                                 "--seed", "4", "--out", str(tmp_path / "s2")])
    assert r.exit_code == 0, r.output
    assert "passive_s2: 2 generations" in r.stdout and "wall" in r.stdout and "criterion optimum" in r.stdout
    info = json.loads((tmp_path / "s2" / "run.json").read_text())
    assert info["seed"] == 4 and info["pop"] == 6 and info["generations"] == 2
    bad = CliRunner().invoke(app, ["run", str(ROOT / "configs" / "passive_s2.yaml"), "--pop", "2"])
    assert bad.exit_code == 2 and "--pop" in bad.stderr and ">= 4" in bad.stderr


def test_progress_plain_lines_off_a_terminal_and_none_when_off(tmp_path, capsys):
    run_study(small_passive(tmp_path, "q", pop=6, gens=2), progress=None)   # pytest: not a TTY: plain lines
    err = capsys.readouterr().err
    assert "gen 1/2 (50 %)" in err and "gen 2/2 (100 %)" in err and "\r" not in err
    run_study(small_passive(tmp_path, "v", pop=6, gens=2), progress=False)
    assert "gen " not in capsys.readouterr().err


def test_failed_evaluations_are_infeasible_rows_not_a_crash(monkeypatch):
    st = load_study(DATA / "active_small.yaml")
    real = pb.evaluate_study

    def flaky(study, X):
        X = np.atleast_2d(X)
        if np.any(X[:, 0] > 1e5):
            raise ValueError("model error in this corner")
        return real(study, X)

    monkeypatch.setattr(pb, "evaluate_study", flaky)
    lo, hi = st.bounds
    X = np.array([lo * 2, hi / 2, lo * 3])                     # row 1 has K_b = 5e5 > 1e5
    table, failed, message = pb.evaluate_chunk(st, X)
    assert failed == 1 and "model error" in message
    assert table["stable"].tolist() == [True, False, True]
    prob = pb.StudyProblem(st)
    F, G = prob.evaluate(pb.encode(st, X), return_values_of=["F", "G"])
    assert np.all(np.isfinite(F)) and G[1, 0] > 0 and G[0, 0] <= 0 and prob.failures == 1
    with pytest.raises(ValueError, match="model error"):
        pb.evaluate_chunk(st, X[[1]])                           # nothing evaluates: the error is raised


def test_sweep_order_passive_then_fs0_then_rest_then_lateral():
    r = CliRunner().invoke(app, ["sweep", str(ROOT / "configs"), "--dry-run"])
    assert r.exit_code == 0, r.output
    names = [l.split("(")[-1].rstrip(")") for l in r.stdout.splitlines() if l.startswith("== ")]
    kinds = []
    for n in names:
        st = load_study(ROOT / "configs" / f"{n}.yaml")
        kinds.append(3 if st.kind != "vertical" else 0 if st.config.strategy == "passive" else
                     1 if st.config.layout == "S0" else 2)
    assert kinds == sorted(kinds) and kinds[0] == 0
    assert "skip" in r.stdout and "quarter_reference" in r.stdout          # no free parameters


def test_history_hypervolume_is_pymoo_hv():
    """The history's hypervolume (pymoo's ``HV`` without its call wrapper) against ``HV(ref)(F)`` itself, with
    points beyond the reference point left out, on 2 and 3 objectives."""
    from pymoo.indicators.hv import HV
    from railopt.optimize.runner import hypervolume
    rng = np.random.default_rng(4)
    for t in range(40):
        m = 2 + t % 2
        cols = [f"c{j}" for j in range(m)]
        F = rng.random((int(rng.integers(1, 60)), m)) * 1.2
        ref = {c: 1.0 for c in cols}
        inside = F[(F < 1.0).all(axis=1)]
        want = HV(ref_point=np.ones(m))(inside) if len(inside) else 0.0
        assert hypervolume(F, ref, cols) == want
    assert np.isnan(hypervolume(np.zeros((0, 2)), {"a": 1, "b": 1}, ["a", "b"]))


def test_history_hypervolume_is_that_of_each_generation(tmp_path, monkeypatch):
    """The hypervolumes the history gets after the run are those of each generation's feasible objectives,
    taken from the algorithm as each generation ends (not the last one's, nor shifted by one)."""
    from railopt.optimize import runner
    live, notify = [], runner.Recorder.notify

    def watched(self, algorithm):
        a = runner.algorithm_arrays(algorithm)
        live.append(runner.hypervolume(a["F"][a["CV"][:, 0] <= 0], self.meta["hv_ref"], self.problem.columns))
        return notify(self, algorithm)

    monkeypatch.setattr(runner.Recorder, "notify", watched)
    st = small_active(tmp_path, gens=6)
    run_study(st, progress=False)
    hist = pd.read_csv(Path(st.output) / "history.csv")
    assert len(live) == 6 and len(set(live)) > 1 and all(np.isfinite(live))
    assert np.allclose(hist["hypervolume"], live, rtol=1e-11, atol=0)


def test_violations_are_the_bound_formulas_bit_for_bit():
    """The compiled ``G`` against each bound's formula written out (module docstring), rows on, inside and
    outside every bound, a bound met exactly (+0.0, not -0.0), NaN and unstable rows."""
    from railopt.optimize.problem import Bound, bound_scales, violations
    bounds = [Bound("a", "min", 2.5, ""), Bound("b", "max", 0.3, ""), Bound("c", "max", 3.05, "")]
    rng = np.random.default_rng(8)
    B = np.column_stack([rng.uniform(0, 5, 40), rng.uniform(0, 1, 40), rng.uniform(2, 4, 40)])
    B[0] = [2.5, 0.3, 3.05]
    B[1, 1] = np.nan
    ok = np.isfinite(B).all(axis=1)
    ok[2] = False
    for penalty in (False, True):
        G = violations(B, *bound_scales(bounds, penalty), ok)
        for i in range(len(B)):
            assert G[i, 0] == (0.0 if ok[i] else 4.0)
            for j, b in enumerate(bounds):
                v = B[i, j]
                if penalty and j == 2:
                    g = (v - b.value) / b.value
                else:
                    s = max(abs(b.value), 1.0)
                    g = (b.value - v) / s if b.kind == "min" else (v - b.value) / s
                want = (g / (1.0 + abs(g)) if g > 0 else g) if ok[i] else 0.0
                assert np.array([G[i, 1 + j]]).tobytes() == np.array([want]).tobytes(), (i, j, penalty)
    assert np.signbit(violations(B, *bound_scales(bounds), ok)[0, 1:]).sum() == 0
