"""Lateral study files, the index table, the CLI back ends and the plots."""
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from railopt.cli import app
from railopt.evaluator import evaluate_study
from railopt.lateral.evaluate import INDEX_COLUMNS
from railopt.study import FreeParam, Optimizer, StudyError, load_study, parse_study

STUDIES = ["lateral_passive", "lateral_abs", "lateral_abs_l1", "lateral_abs_l2"]


def _raw(name):
    return yaml.safe_load(Path(f"configs/{name}.yaml").read_text())


@pytest.mark.parametrize("name", STUDIES)
def test_shipped_studies_load_with_the_optimiser_interface(name):
    st = load_study(f"configs/{name}.yaml")
    assert st.kind == "lateral" and st.name == name
    assert all(isinstance(f, FreeParam) for f in st.free) and st.free
    assert isinstance(st.optimizer, Optimizer)
    lo, hi = st.bounds
    assert np.all(lo < hi)
    assert set(st.objective_columns) <= set(INDEX_COLUMNS)
    assert st.constraints == {"zeta_min": {"min": 0.05}}
    assert st.resolved["kind"] == "lateral" and st.resolved["track"]["curve"]["R"] == 1000.0
    vals = st.design_values(np.array([0.5 * (lo + hi), lo]))
    assert all(np.shape(v) == (2,) for v in vals.values())


def test_index_table_over_a_population():
    st = load_study("configs/lateral_abs.yaml")
    X = np.array([[1e5], [4e6], [8e6]])
    df = evaluate_study(st, X)
    assert list(df.columns) == INDEX_COLUMNS and len(df) == 3
    assert df["stable"].tolist() == [False, True, True]
    # unstable: NaN response indices but finite stability measures (for ranking)
    assert df.loc[0, ["tau_kNm", "Fx_peak_kN"]].isna().all()
    assert np.isfinite(df[["zeta_min", "V_crit_m_per_s", "zeta_V"]].to_numpy()).all()
    assert df.loc[0, "zeta_min"] < 0 < df.loc[1, "zeta_min"] < df.loc[2, "zeta_min"]
    # batched rows equal the one-design evaluation
    one = evaluate_study(st, X[1:2]).iloc[0]
    np.testing.assert_allclose(df.iloc[1][INDEX_COLUMNS[:-1]].to_numpy(float), one[INDEX_COLUMNS[:-1]].to_numpy(float),
                               rtol=1e-9)
    # the design torque max_i (peak_i + 3 sigma_i) lies between its parts' maxima and their sum
    for _, row in df[df["stable"]].iterrows():
        assert max(row["tau_peak_kNm"], 3 * row["tau_rms_kNm"]) <= row["tau_kNm"] + 1e-12
        assert row["tau_kNm"] <= row["tau_peak_kNm"] + 3 * row["tau_rms_kNm"] + 1e-12
        assert row["tau_kNm"] > row["tau_peak_kNm"]          # the irregularity adds to the curve


def test_passive_study_has_zero_torque_and_set_a_critical_speed_in_range():
    st = load_study("configs/lateral_passive.yaml")
    row = evaluate_study(st).iloc[0]
    assert row["tau_kNm"] == 0.0
    assert 40 < row["V_crit_m_per_s"] < 100
    assert row["Fx_steady_kN"] > 1.0


@pytest.mark.parametrize("patch,key,match", [
    ({"layout": {"type": "L9"}}, "layout.type", "allowed: none, L1, L2, custom"),
    ({"layout": {"type": "custom", "network": "k1 - x1"}}, "layout.network", "names start with"),
    ({"layout": {"type": "L1", "network": "k1"}}, "layout.network", "only a custom layout"),
    ({"layout": {"type": "L1", "k2": 1.0}}, "layout.k2", "unknown key"),
    ({"strategy": {"type": "lqg"}}, "strategy.type", "allowed: passive, absolute_stiffness"),
    ({"vehicle": {"k_zz": 1.0}}, "vehicle.k_zz", "unknown key"),
    ({"vehicle": {"m_w": -1.0}}, "vehicle.m_w", "must be > 0"),
    ({"track": {"curve": {"R": 0}}}, "track.curve.R", "must be > 0"),
    ({"track": {"curve": {"radius": 500}}}, "track.curve.radius", "unknown key"),
    ({"track": {"speeds": {"min": 50, "max": 10}}}, "track.speeds", "must not be below"),
    ({"free": {"layout.k1": [1, 2]}}, "free.layout.k1", "not a parameter"),
    ({"free": {"vehicle.l_wx": [1, 2]}}, "free.vehicle.l_wx", "cannot be free"),
    ({"objectives": ["comfort"]}, "objectives", "allowed: torque"),
    ({"constraints": {"zeta": {"min": 0.05}}}, "constraints.zeta", "unknown index column"),
    ({"constraints": {"zeta_min": {"least": 0.05}}}, "constraints.zeta_min.least", "unknown key"),
    ({"optimizer": {"algorithm": "cmaes"}}, "optimizer.algorithm", "allowed: ga, nsga2"),
    ({"actuator": {"type": "electromechanical"}}, "actuator.type", "allowed: ideal"),
])
def test_bad_input_is_one_line_naming_file_and_key(patch, key, match):
    raw = _raw("lateral_abs")
    for k, v in patch.items():
        raw[k] = {**raw[k], **v} if isinstance(v, dict) and isinstance(raw.get(k), dict) and k != "layout" else v
    with pytest.raises(StudyError, match=match) as exc:
        parse_study(raw, "x.yaml")
    assert exc.value.key == key and str(exc.value).startswith(f"x.yaml: {key}: ") and "\n" not in str(exc.value)


def test_passive_study_cannot_minimise_torque():
    raw = _raw("lateral_passive")
    raw["objectives"] = ["torque"]
    with pytest.raises(StudyError, match="no control torque"):
        parse_study(raw, "p.yaml")


def test_custom_network_study(tmp_path):
    raw = _raw("lateral_abs")
    raw["layout"] = {"type": "custom", "network": "k5 - b5", "k5": 3e6, "b5": 2000}
    raw["free"] = {"layout.b5": [10, 1e4], "strategy.K_u": [1e5, 1e7]}
    st = parse_study(raw, "c.yaml")
    assert st.units["b5"] == "kg" and [f.column for f in st.free] == ["b5_kg", "K_u_Nm_per_rad"]
    df = evaluate_study(st, np.array([[100.0, 4e6]]))
    assert df["stable"].iloc[0]


def test_cli_eval_and_modes_json():
    runner = CliRunner()
    r = runner.invoke(app, ["eval", "configs/lateral_abs.yaml", "--json", "--set", "strategy.K_u=5e6"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert out["kind"] == "lateral" and out["stable"] and out["zeta_min"] > 0.05
    r = runner.invoke(app, ["modes", "configs/lateral_passive.yaml", "--json", "--speeds", "10:70:4"])
    assert r.exit_code == 0, r.output
    rows = json.loads(r.output)
    assert [x["speed_m_per_s"] for x in rows] == [10.0, 30.0, 50.0, 70.0]
    f = [x["kinematic_freq_hz"] for x in rows]
    assert all(b > a for a, b in zip(f, f[1:]))                       # kinematic frequency rises with speed
    assert rows[-1]["least_damping"] < 0 < rows[0]["least_damping"]  # Set A hunts above its critical speed


def test_cli_bad_speeds_and_bad_study():
    runner = CliRunner()
    r = runner.invoke(app, ["modes", "configs/lateral_abs.yaml", "--speeds", "5:80"])
    assert r.exit_code == 2 and "a:b:n" in r.output
    r = runner.invoke(app, ["eval", "configs/lateral_abs.yaml", "--set", "layout.type=L7"])
    assert r.exit_code == 2 and "layout.type" in r.output


def test_plots_are_written(tmp_path):
    from railopt.lateral.plots import plot_curve, plot_damping
    studies = [load_study(f"configs/{n}.yaml") for n in ("lateral_passive", "lateral_abs")]
    p1 = plot_damping(studies, np.linspace(10, 60, 4), out=tmp_path)
    p2 = plot_curve(studies[1], out=tmp_path)
    for p in (p1, p2):
        assert Path(p).stat().st_size > 10_000
