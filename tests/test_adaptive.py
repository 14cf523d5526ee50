"""HPF skyhook with adaptive stiffness (thesis Eq. 5.18–5.25) and its time-domain evaluator.

* kappa = 0: the plain seeded simulation reproduces the Lyapunov covariance of
  the linear local HPF skyhook within its stated sampling error, and the
  simulated gradient reproduces :mod:`railopt.analysis.gradient` exactly.
* The nonlinear force in the loop is exactly kappa |z'_v,i| z_D,i (sign and wiring).
* kappa > 0 stiffens the suspension on the gradient (smaller deflection and force).
* The control-variate estimate agrees with the plain one within their errors.
* The compiled kernel equals the pure-Python reference, and its lane-blocked form the
  one-design form to the last bit; a population equals
  its designs evaluated one by one; an unstable design is infeasible, not a crash.
"""
import glob

import numpy as np
import pytest
import yaml

from railopt.analysis import gradient, timesim
from railopt.controllers import STRATEGIES
from railopt.evaluator import evaluate, evaluate_study
from railopt.linear import SSBatch
from railopt.networks import LAYOUTS
from railopt.study import load_study
from railopt.system import Config, build
from railopt.vehicle import delays
from railopt.vocabulary import INDEX_COLUMNS, SE_COLUMNS

VEHICLE = {k: float(v) for k, v in yaml.safe_load(open("configs/vehicle/reference.yaml")).items()}
TAU = delays(VEHICLE["l_v"], VEHICLE["l_b"], 55.0)
J1_S0 = 3.596


def design(layout="S0", n=1, **fixed):
    v = {k: np.full(n, x) for k, x in VEHICLE.items()}
    for p in LAYOUTS[layout].params + STRATEGIES["local_skyhook_as"].params:
        v[p.name] = np.full(n, float(VEHICLE[p.default] if isinstance(p.default, str) else p.default))
    v.update({k: np.broadcast_to(np.asarray(x, float), (n,)).copy() for k, x in fixed.items()})
    return v


def linear_reference(layout, v):
    """Covariance-route indices of the linear HPF skyhook with the same K_l, f_c (kappa = 0)."""
    return evaluate(v, Config(layout=layout, strategy="local_skyhook")).iloc[0]


@pytest.mark.parametrize("layout", ["S0", "S4"])
def test_kappa_zero_reproduces_the_covariance_within_the_sampling_error(layout):
    v = design(layout, kappa=0.0, T_sim=240.0, sim_seed=3)
    sim = evaluate(v, Config(layout=layout, strategy="local_skyhook_as"), control_variate=False).iloc[0]
    ref = linear_reference(layout, v)
    assert sim["stable"]
    for pos in ("L", "M", "T", "sup"):
        se = sim[f"J1{pos}_se_pct_g"]
        assert 0 < se < 0.05 * ref[f"J1{pos}_pct_g"]                 # a stated, useful error ...
        assert abs(sim[f"J1{pos}_pct_g"] - ref[f"J1{pos}_pct_g"]) < 3 * se, pos   # ... that covers the truth
    assert abs(sim["J4_W"] - ref["J4_W"]) < 3 * sim["J4_se_W"]
    # deterministic part: identical gradient peaks
    for col in ("peakD1_mm", "peakD2_mm"):
        assert sim[col] == pytest.approx(ref[col], rel=1e-6)


def test_simulated_gradient_with_kappa_zero_is_the_linear_gradient():
    v = design("S2", kappa=0.0)
    cfg = Config(layout="S2", strategy="local_skyhook_as")
    sys = build(v, cfg).sys
    outs = ["zD1", "zD2", "Fc1", "Fc2"]
    t, y, ok = timesim.gradient_response(sys, cfg.track, TAU, outs, np.zeros(1))
    t0, y0 = gradient.simulate(build(v, Config(layout="S2", strategy="local_skyhook")).sys, cfg.track, TAU, outs)
    assert ok.all()
    m = int(round((t0[1] - t0[0]) / (t[1] - t[0])))
    np.testing.assert_allclose(y[:, ::m][:, :y0.shape[1]], y0, rtol=1e-7, atol=1e-9 * np.abs(y0).max(axis=1).max())


def test_the_nonlinear_force_is_kappa_abs_velocity_times_deflection():
    """With K_l = 0 the commanded force is the adaptive term alone: F_c,i = kappa |z'_v,i| z_D,i (Eq. 5.22-5.25)."""
    kappa = 3e6
    v = design("S0", K_l=0.0, kappa=kappa)
    cfg = Config(strategy="local_skyhook_as")
    sys = build(v, cfg).sys
    outs = ["Fc1", "Fc2", "vel_L", "vel_T", "zD1", "zD2", "Fa1"]
    _, y, ok = timesim.gradient_response(sys, cfg.track, TAU, outs, np.array([kappa]))
    y = y[0]
    assert ok.all() and np.abs(y[:, 0]).max() > 100.0         # a real force (N) on the gradient
    np.testing.assert_allclose(y[:, 0], kappa * np.abs(y[:, 2]) * y[:, 4], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(y[:, 1], kappa * np.abs(y[:, 3]) * y[:, 5], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(y[:, 6], y[:, 0])              # ideal actuator


def test_adaptive_stiffness_reduces_gradient_deflection_and_force():
    cfg = Config(strategy="local_skyhook_as")
    rows = evaluate(design(n=3, kappa=[0.0, 1e6, 1e7], T_sim=60.0), cfg)
    assert rows["stable"].all()
    assert np.all(np.diff(rows["peakD1_mm"]) < 0) and np.all(np.diff(rows["peakD2_mm"]) < 0)
    assert np.all(np.diff(rows["J2_cm"]) < 0)
    # a moderate kappa also lowers the force index (the stiffening replaces the skyhook's large gradient force);
    # a very stiff one costs force again: the J2/J3 trade-off the optimiser explores
    assert rows["J3_kN"][1] < 0.7 * rows["J3_kN"][0] and rows["J3_kN"][2] > rows["J3_kN"][1]


def test_control_variate_agrees_with_the_plain_estimate():
    v = design("S2", kappa=2e6, T_sim=240.0, sim_seed=5)
    cfg = Config(layout="S2", strategy="local_skyhook_as")
    plain = evaluate(v, cfg, control_variate=False).iloc[0]
    cv = evaluate(v, cfg, control_variate=True).iloc[0]
    for pos in ("L", "M", "T"):
        col, se = f"J1{pos}_pct_g", f"J1{pos}_se_pct_g"
        assert abs(plain[col] - cv[col]) < 3 * np.hypot(plain[se], cv[se]), pos
        assert cv[se] < 0.5 * plain[se]                        # the variance reduction is real
    for col in ("peakD1_mm", "peakD2_mm"):
        assert cv[col] == plain[col]                           # deterministic: the same gradient simulation
    assert abs(plain["J4_W"] - cv["J4_W"]) < 3 * np.hypot(plain["J4_se_W"], cv["J4_se_W"])
    for col in ("sigmaD1_mm", "sigmaD2_mm"):
        assert cv[col] == pytest.approx(plain[col], rel=0.1)


def _random_loop(rng, A, mu, p):
    """A random batch with state matrices ``A``: ``mu`` track inputs and two nonlinear-force inputs, the four
    outputs the nonlinear law reads (no feedthrough) and ``p`` more."""
    P, n = A.shape[:2]
    return SSBatch(A, rng.normal(size=(P, n, mu + 2)), rng.normal(size=(P, 4 + p, n)),
                   np.concatenate([np.zeros((P, 4, mu + 2)), rng.normal(size=(P, p, mu + 2))], axis=1),
                   tuple(f"x{i}" for i in range(n)), ("a", "b", "c", "d", "Fnl1", "Fnl2"),
                   ("vel_L", "vel_T", "zD1", "zD2") + tuple(f"y{i}" for i in range(p)))


def test_compiled_kernel_equals_reference_kernel():
    rng = np.random.default_rng(0)
    P, n, mu, p = 3, 6, 4, 5
    sys = _random_loop(rng, rng.normal(size=(P, n, n)) - 4 * np.eye(n), mu, p)
    U = rng.normal(size=(400, mu))
    outs = [f"y{i}" for i in range(p)]
    args = dict(kappa=np.array([0.0, 0.3, 1.0]), n_warm=40, n_batch=4, pairs=[("y0", "y1"), ("y2", "y4")])
    mom, _, ok = timesim.simulate_inputs(sys, U, 0.01, outs, **args)
    kern = timesim._kernel
    try:
        timesim._kernel = timesim._kernel_py
        mom_py, _, ok_py = timesim.simulate_inputs(sys, U, 0.01, outs, **args)
    finally:
        timesim._kernel = kern
    np.testing.assert_allclose(mom, mom_py, rtol=1e-10)
    assert (ok == ok_py).all()


@pytest.mark.parametrize("store, n_batch", [(False, 4), (True, 0), (True, 4)])
def test_lane_kernel_is_the_one_design_kernel_to_the_last_bit(store, n_batch):
    """Blocks of LANES designs side by side (threads over blocks, a padded block, a diverging design)
    give exactly the one-design kernel's numbers."""
    rng = np.random.default_rng(1)
    P, n, mu, p = timesim.LANES + 3, 5, 4, 4
    A = rng.normal(size=(P, n, n)) - 4 * np.eye(n)
    A[2] += 8 * np.eye(n)                                      # unstable: diverges inside a block
    sys = _random_loop(rng, A, mu, p)
    U = rng.normal(size=(600, mu))
    outs = [f"y{i}" for i in range(p)]
    args = dict(kappa=rng.random(P), n_warm=40 if n_batch else 0, n_batch=n_batch, pairs=[("y0", "y1")], store=store)
    lanes = timesim.simulate_inputs(sys, U, 0.01, outs, **args)
    kern = timesim._kernel
    try:
        timesim._kernel = timesim._kernel_one
        one = timesim.simulate_inputs(sys, U, 0.01, outs, **args)
        timesim._kernel = lambda *a: kern(*a, threads=2)
        two = timesim.simulate_inputs(sys, U, 0.01, outs, **args)
    finally:
        timesim._kernel = kern
    assert list(one[2]) == [k != 2 for k in range(P)]
    for a, b, c in zip(one, lanes, two):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)


def test_population_equals_designs_one_by_one_and_is_seeded():
    cfg = Config(layout="S2", strategy="local_skyhook_as")
    v = design("S2", n=3, K_l=[2e4, 3e4, 5e4], kappa=[5e5, 1e6, 4e6], T_sim=40.0)
    pop = evaluate(v, cfg)
    for k in range(3):
        one = evaluate({key: val[k:k + 1] for key, val in v.items()}, cfg)
        np.testing.assert_allclose(pop.iloc[k].to_numpy(float), one.iloc[0].to_numpy(float), rtol=1e-9)
    again = evaluate(v, cfg)
    np.testing.assert_array_equal(pop.to_numpy(float), again.to_numpy(float))
    other = evaluate({**v, "sim_seed": np.full(3, 2.0)}, cfg)
    assert not np.allclose(other["J1sup_pct_g"], pop["J1sup_pct_g"], rtol=1e-9)


def test_unstable_or_divergent_designs_are_infeasible():
    cfg = Config(strategy="local_skyhook_as")
    v = design(n=2, K_l=[-3e5, 3e4], kappa=[1e6, 1e6], T_sim=30.0)
    df = evaluate(v, cfg)
    assert list(df["stable"]) == [False, True]
    assert df.iloc[0].drop("stable").isna().all() and df.iloc[1].drop("stable").notna().all()


def test_columns_and_registry_route():
    df = evaluate(design(T_sim=30.0), Config(strategy="local_skyhook_as"))   # the evaluator's time-domain route
    assert list(df.columns) == INDEX_COLUMNS[:-1] + SE_COLUMNS + ["stable"]
    assert set(INDEX_COLUMNS) <= set(df.columns)


ADAPTIVE = sorted(glob.glob("configs/adaptive_s*.yaml"))


@pytest.mark.parametrize("path", ADAPTIVE, ids=[p.split("/")[-1] for p in ADAPTIVE])
def test_shipped_adaptive_study_is_stable_and_improves_on_passive_s0(path):
    st = load_study(path)
    row = evaluate_study(st).iloc[0]
    assert row["stable"]
    assert row["J1sup_pct_g"] + 3 * row["J1sup_se_pct_g"] < J1_S0
    assert row["J1sup_se_pct_g"] < 0.01 * row["J1sup_pct_g"]
    assert st.objectives == ("J1sup", "J3", "J2") and st.optimizer.algorithm == "nsga2"
    assert {f.key for f in st.free} >= {"K_l", "kappa"}
