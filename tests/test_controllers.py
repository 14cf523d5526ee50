"""Active control strategies (thesis 5.3; docs/MODEL.md Section 4): tests that would catch a wrong controller.

* Pure skyhook on a track of constant velocity leaves the deflection offset of
  Eq. 5.3 (K V / k_static, k_static from the network decomposition); every
  high-passed law (local, complementary filtering, modal, LQG) returns to zero.
* Complementary filters: G_HPF + G_LPF = 1; the CF law is a relative damper
  below f_c and a skyhook above it.
* Modal skyhook with K_rho = 0 leaves the pitch response of the passive vehicle
  unchanged (the symmetric vehicle decouples bounce and pitch exactly); modal
  with K_b = K_rho and equal filters is the local HPF skyhook.
* J4 equals the mean of F_c z'_D from a long simulation (within its sampling error).
* LQG: stable for every rho in 0.25..1e4, J3 falls monotonically, and a very
  expensive control tends to the passive vehicle.
* Covariance vs frequency-domain routes (< 0.5 %) for every linear strategy at
  random gains and layouts (a larger sweep is marked slow).
* The shipped studies evaluate stable and improve J1sup over passive S0.
"""
import glob

import numpy as np
import pytest
import yaml

from railopt.analysis import gradient, stochastic, timesim
from railopt.analysis.indices import STOCHASTIC_OUTPUTS
from railopt.evaluator import evaluate
from railopt.analysis.modes import modes
from railopt.controllers import (ACTUATORS, STRATEGIES, butterworth_hpf, complementary_lpf, local_cf_block, s_times_lpf,
                                 second_order_block)
from railopt.evaluator import evaluate_study
from railopt.networks import LAYOUTS, decompose
from railopt.study import StudyError, load_study, parse_study
from railopt.system import Config, build, secondary_network
from railopt.track import Track
from railopt.vehicle import delays

VEHICLE = {k: float(v) for k, v in yaml.safe_load(open("configs/vehicle/reference.yaml")).items()}
TAU = delays(VEHICLE["l_v"], VEHICLE["l_b"], 55.0)
LINEAR = ["skyhook", "local_skyhook", "local_skyhook_cf", "modal_skyhook", "lqg"]
J1_S0 = 3.596            # %g, passive S0 (calibration, docs/MODEL.md Section 9)


def design(layout="S0", strategy="passive", n=1, seed=None, actuator="ideal", **fixed) -> dict:
    """Reference vehicle, layout, strategy and actuator defaults (with ``seed``: random free values in the bounds)."""
    rng = np.random.default_rng(seed) if seed is not None else None
    v = {k: np.full(n, x) for k, x in VEHICLE.items()}
    for p in LAYOUTS[layout].params + STRATEGIES[strategy].params + ACTUATORS[actuator].params:
        default = VEHICLE[p.default] if isinstance(p.default, str) else p.default
        if rng is not None and not p.fixed:
            lo, hi = p.bounds
            v[p.name] = np.exp(rng.uniform(np.log(lo), np.log(hi), n)) if p.log else rng.uniform(lo, hi, n)
        else:
            v[p.name] = np.full(n, float(default))
    v.update({k: np.broadcast_to(np.asarray(x, float), (n,)).copy() for k, x in fixed.items()})
    return v


# -- filters --------------------------------------------------------------------------------

def test_complementary_filters_sum_to_one_and_hpf_is_butterworth():
    f_c = np.array([0.23, 1.0])
    w = 2 * np.pi * np.logspace(-3, 2, 200)
    resp = {}
    for name, fn in (("hp", butterworth_hpf), ("lp", complementary_lpf), ("slp", s_times_lpf)):
        a1, a0, num = fn(f_c)
        resp[name] = second_order_block(a1, a0, [num], ["u"], "y", "x").freqresp(w)[:, :, 0, 0]
    np.testing.assert_allclose(resp["hp"] + resp["lp"], 1.0, atol=1e-12)
    np.testing.assert_allclose(resp["slp"], 1j * w * resp["lp"], rtol=1e-10)
    # 2nd-order Butterworth high-pass: |G|^2 = x^4 / (1 + x^4), x = w / w_c (so |G(j w_c)| = 1/sqrt2)
    x = w[None, :] / (2 * np.pi * f_c[:, None])
    np.testing.assert_allclose(np.abs(resp["hp"]) ** 2, x ** 4 / (1 + x ** 4), rtol=1e-8)


def test_complementary_filtering_is_relative_damper_below_and_skyhook_above_fc():
    v = design(strategy="local_skyhook_cf", K_l=5e4, f_c=0.3)
    blk = local_cf_block(v)
    lo, hi = 2 * np.pi * 1e-4, 2 * np.pi * 1e5
    H = blk.freqresp(np.array([lo, hi]))[0]              # (w, out Fc1/Fc2, in vel_L, zD1, vel_T, zD2)
    i_vel, i_zD = blk.inputs.index("vel_L"), blk.inputs.index("zD1")
    i_F = blk.outputs.index("Fc1")
    # below f_c: F -> K_l z'_D  (deflection path ~ K_l s), no body-velocity feedback
    assert H[0, i_F, i_zD] / (1j * lo) == pytest.approx(5e4, rel=1e-3)
    assert abs(H[0, i_F, i_vel]) < 1e-6 * 5e4
    # above f_c: F -> -K_l z'_v (skyhook)
    assert H[1, i_F, i_vel] == pytest.approx(-5e4, rel=1e-5)
    # each suspension only sees its own signals
    assert H[1, blk.outputs.index("Fc2"), i_vel] == 0.0


# -- gradient: Eq. 5.3 offset and its removal ----------------------------------------------

def gradient_run(layout, strategy, **gains):
    v = design(layout, strategy, **gains)
    cfg = Config(layout=layout, strategy=strategy, track=Track(t_end=60.0))
    cl = build(v, cfg)
    t, y = gradient.simulate(cl.sys, cfg.track, TAU, ["zD1", "zD2"])
    return v, cfg, t, y[0]


@pytest.mark.parametrize("layout", ["S0", "S3"])
def test_pure_skyhook_leaves_the_eq53_offset(layout):
    """Constant track velocity V: z_D,ss = K V / k_static (Eq. 5.3), k_static = k0 of the whole secondary."""
    K = 5e4
    v, cfg, t, y = gradient_run(layout, "skyhook", K_l=K)
    k_static = decompose(secondary_network(cfg), v, 1, prefix="x").k0[0]
    V_end = cfg.track.grad_accel * cfg.track.grad_duration
    np.testing.assert_allclose(y[-1], K * V_end / k_static, rtol=1e-6)
    assert K * V_end / k_static > 0.02                    # a large offset: 2.8 cm at these values


@pytest.mark.parametrize("strategy", ["local_skyhook", "local_skyhook_cf", "modal_skyhook", "lqg"])
def test_high_passed_laws_return_the_deflection_to_zero(strategy):
    v, cfg, t, y = gradient_run("S2", strategy)
    peak = np.abs(y).max()
    assert peak > 5e-3                                    # the transition does deflect the suspension
    assert np.abs(y[-1]).max() < 1e-3 * peak              # ... and the offset is gone at the end


# -- modal skyhook ---------------------------------------------------------------------------

def _track_response(layout, strategy, outputs, **gains):
    cl = build(design(layout, strategy, **gains), Config(layout=layout, strategy=strategy))
    w = 2 * np.pi * np.logspace(-1, 1.5, 60)
    return cl.sys.select([f"vw{j}" for j in range(1, 5)], outputs).freqresp(w)[0]


def test_modal_skyhook_without_pitch_gain_leaves_pitch_unchanged():
    passive = _track_response("S4", "passive", ["beta_v_dot", "z_v_dot"])
    bounce_only = _track_response("S4", "modal_skyhook", ["beta_v_dot", "z_v_dot"], K_b=6e4, K_rho=0.0)
    with_pitch = _track_response("S4", "modal_skyhook", ["beta_v_dot", "z_v_dot"], K_b=6e4, K_rho=6e4)
    scale = np.abs(passive[:, 0]).max()
    np.testing.assert_allclose(bounce_only[:, 0], passive[:, 0], rtol=0, atol=1e-9 * scale)
    assert np.abs(bounce_only[:, 1] - passive[:, 1]).max() > 0.1 * np.abs(passive[:, 1]).max()
    assert np.abs(with_pitch[:, 0] - passive[:, 0]).max() > 0.1 * scale
    np.testing.assert_allclose(with_pitch[:, 1], bounce_only[:, 1], rtol=0, atol=1e-9 * np.abs(passive[:, 1]).max())


def test_modal_with_equal_gains_and_filters_is_the_local_skyhook():
    K, f = 5e4, 0.2
    outs = ["acc_L", "acc_M", "acc_T", "zD1", "zD2", "Fc1", "Fc2"]
    modal = _track_response("S2", "modal_skyhook", outs, K_b=K, K_rho=K, f_cb=f, f_crho=f)
    local = _track_response("S2", "local_skyhook", outs, K_l=K, f_c=f)
    np.testing.assert_allclose(modal, local, rtol=1e-8, atol=1e-12 * np.abs(local).max())


def test_skyhook_forces_oppose_the_body_motion():
    """The sign check: each law lowers J1sup; the same law with the gain's sign flipped is worse than passive."""
    base = evaluate(design("S0"), Config())["J1sup_pct_g"][0]
    for strategy, gains, flipped in (("local_skyhook", {"K_l": 4e4}, {"K_l": -4e4}),
                                     ("modal_skyhook", {"K_b": 4e4, "K_rho": 4e4}, {"K_b": -4e4, "K_rho": -4e4})):
        cfg = Config(strategy=strategy)
        good = evaluate(design("S0", strategy, **gains), cfg).iloc[0]
        bad = evaluate(design("S0", strategy, **flipped), cfg).iloc[0]
        assert good["J1sup_pct_g"] < 0.8 * base
        assert not bad["stable"] or bad["J1sup_pct_g"] > base
        assert good["J4_W"] > 0                            # a skyhook damper extracts power on average


# -- J4 against a long simulation -------------------------------------------------------------

def test_J4_equals_mean_actuator_power_from_simulation():
    """J4 = E[F_a1 z'_D1 + F_a2 z'_D2] (Eq. 3.114): Lyapunov vs the sample mean of a 600 s seeded record."""
    v = design("S2", "local_skyhook_cf", K_l=6e4, f_c=0.3)
    cfg = Config(layout="S2", strategy="local_skyhook_cf")
    row = evaluate(v, cfg).iloc[0]
    sys = build(v, cfg).sys
    pairs = [("Fa1", "zDdot1"), ("Fa2", "zDdot2"), ("Fs1", "zDdot1"), ("Fs2", "zDdot2")]
    outs = ["Fa1", "Fa2", "zDdot1", "zDdot2", "Fs1", "Fs2"]
    batches, ok = timesim.stochastic_moments(sys, cfg.track, TAU, outs, 600.0, seed=7, pairs=pairs)
    assert ok.all()
    j4 = batches[:, :, 6] + batches[:, :, 7]
    ps = batches[:, :, 8] + batches[:, :, 9]
    mean, se = timesim.batch_stats(np.stack([j4, ps], axis=2))
    (m4, mp), (s4, sp) = mean[0], se[0]
    assert abs(m4 - row["J4_W"]) < 3 * s4 + 0.01 * abs(row["J4_W"])
    assert abs(mp - row["Ps_W"]) < 3 * sp + 0.01 * abs(row["Ps_W"])
    assert s4 < 0.1 * abs(row["J4_W"])                     # the check is sharp enough to mean something


# -- LQG -----------------------------------------------------------------------------------

@pytest.mark.parametrize("layout", ["S0", "S4"])
def test_lqg_stable_over_the_rho_sweep_and_J3_falls(layout):
    rhos = np.logspace(np.log10(0.25), 4, 10)
    v = design(layout, "lqg", n=rhos.size, rho=rhos)
    df = evaluate(v, Config(layout=layout, strategy="lqg"))
    assert df["stable"].all()
    assert np.all(np.diff(df["J3_kN"].to_numpy()) < 0)
    assert np.all(np.diff(df["J1sup_pct_g"].to_numpy()) > 0)     # the trade-off: cheaper control, better ride
    # expensive control tends to the passive vehicle
    passive = evaluate(design(layout), Config(layout=layout)).iloc[0]
    assert df["J1sup_pct_g"].iloc[-1] == pytest.approx(passive["J1sup_pct_g"], rel=3e-3)
    assert df["J3_kN"].iloc[-1] < 0.02 * df["J3_kN"].iloc[0]


def test_lqg_design_without_a_riccati_solution_is_an_infeasible_design_not_an_error(monkeypatch):
    """A design whose estimator Riccati equation SciPy cannot solve (ordqz's reordering fails on some random
    designs) is marked not realisable; the other designs of the batch are evaluated exactly as alone."""
    import railopt.controllers as ctl
    v = design("S4", "lqg", n=3, rho=np.array([1.0, 10.0, 100.0]))
    cfg = Config(layout="S4", strategy="lqg")
    alone = evaluate({k: (x[[0, 2]] if np.ndim(x) and np.shape(x)[0] == 3 else x) for k, x in v.items()}, cfg)
    real = ctl.lqg_design

    def failing(plant, k, *args):
        if k == 1:
            raise ValueError("Reordering of (A, B) failed")
        return real(plant, k, *args)
    monkeypatch.setattr(ctl, "lqg_design", failing)
    cl = build(v, cfg)
    assert cl.ok.tolist() == [True, False, True]
    df = evaluate(v, cfg)
    assert df["stable"].tolist() == [True, False, True]
    assert df.drop(columns="stable").iloc[1].isna().all()
    np.testing.assert_allclose(df.iloc[[0, 2]].drop(columns="stable").to_numpy(float),
                               alone.drop(columns="stable").to_numpy(float), rtol=1e-12)


def test_lqg_regulator_gain_is_the_riccati_solution():
    """control.lqr's gain against the stationarity of the Riccati equation solved by SciPy (no cross term bug)."""
    import scipy.linalg as sla

    from railopt.controllers import lqg_design
    from railopt.system import build_plant
    v = design("S2", "lqg")
    plant, _ = build_plant(v, Config(layout="S2"))
    K, L = lqg_design(plant, 0, 3.0, 0.35, 0.01, 4e3, 2.4e-4, 1e-8)
    n = plant.nstates
    # rebuild the augmented problem independently and solve with scipy's CARE incl. the cross term
    iu = plant.input_index(["Fu1", "Fu2"])
    A = np.zeros((n + 2, n + 2))
    A[:n, :n] = plant.A[0]
    A[n:, :n] = plant.C[0][plant.output_index(["zD1", "zD2"])]
    B = np.vstack([plant.B[0][:, iu], np.zeros((2, 2))])
    Cx = np.zeros((4, n + 2))
    Cx[:2, :n] = plant.C[0][plant.output_index(["acc_L", "acc_T"])]
    Cx[2:, n:] = np.eye(2)
    Dx = np.zeros((4, 2))
    Dx[:2] = plant.D[0][plant.output_index(["acc_L", "acc_T"])][:, iu]
    Q = np.diag([0.35 ** -2] * 2 + [0.01 ** -2] * 2)
    R = Dx.T @ Q @ Dx + 3.0 * np.eye(2) / 4e3 ** 2
    N = Cx.T @ Q @ Dx
    X = sla.solve_continuous_are(A, B, Cx.T @ Q @ Cx, R, s=N)
    np.testing.assert_allclose(K, np.linalg.solve(R, B.T @ X + N.T), rtol=1e-6, atol=1e-9 * np.abs(K).max())
    # the estimator is stable and the regulator stabilises the augmented plant
    assert np.max(np.linalg.eigvals(plant.A[0] - L @ plant.C[0][plant.output_index(["acc_L", "acc_M", "acc_T"])]).real) < 0
    assert np.max(np.linalg.eigvals(A - B @ K).real) < 0


# -- covariance vs frequency ---------------------------------------------------------------------

def _coarse_grid():
    f = np.unique(np.concatenate([np.logspace(-4, 0, 400), np.arange(1.0, 120.0, 0.02),
                                  np.logspace(np.log10(120.0), 5, 1200)]))
    w = np.zeros_like(f)
    w[:-1] += np.diff(f) / 2
    w[1:] += np.diff(f) / 2
    return f, w


ROUTE_COLUMNS = ["J1L_pct_g", "J1M_pct_g", "J1T_pct_g", "sigmaD1_mm", "sigmaD2_mm", "J4_W", "Ps_W", "Pp_W"]


def _routes_agree(layout, strategy, seed, actuator="ideal"):
    """Both routes on the first stable design of a seeded random draw inside the default bounds."""
    cfg = Config(layout=layout, strategy=strategy, actuator=actuator)
    v = design(layout, strategy, n=8, seed=seed, actuator=actuator)
    cl = build(v, cfg)
    stable = stochastic.is_stable(stochastic.with_track_filter(cl.sys, cfg.track).A)
    assert stable.mean() >= 0.5, f"{strategy} {layout}: most random designs unstable"
    cl = build({k: x[[int(np.argmax(stable))]] for k, x in v.items()}, cfg)
    Yc, _, ok = stochastic.covariance(cl.sys, cfg.track, TAU, STOCHASTIC_OUTPUTS)
    Yf, okf = stochastic.spectral(cl.sys, cfg.track, TAU, STOCHASTIC_OUTPUTS)
    assert ok.all() and okf.all()
    dc, df = np.diagonal(Yc, axis1=1, axis2=2), np.diagonal(Yf, axis1=1, axis2=2)
    rel = np.abs(np.sqrt(df / dc) - 1)
    assert rel.max() < 5e-3, f"{strategy} {layout}: {dict(zip(STOCHASTIC_OUTPUTS, rel[0].round(5)))}"
    ix = STOCHASTIC_OUTPUTS.index
    for a, b in (("Fa1", "zDdot1"), ("Fa2", "zDdot2")):
        scale = np.sqrt(dc[0, ix(a)] * dc[0, ix(b)])
        assert abs(Yf[0, ix(a), ix(b)] - Yc[0, ix(a), ix(b)]) < 5e-3 * scale


CASES = [("skyhook", "S1"), ("local_skyhook", "S5"), ("local_skyhook_cf", "S6"), ("modal_skyhook", "S3"),
         ("lqg", "S2")]


@pytest.mark.parametrize("strategy,layout", CASES, ids=[f"{s}-{l}" for s, l in CASES])
def test_covariance_and_frequency_routes_agree_for_active_designs(strategy, layout, monkeypatch):
    monkeypatch.setattr(stochastic, "frequency_grid", _coarse_grid)
    _routes_agree(layout, strategy, seed=11 + LINEAR.index(strategy))


def test_covariance_and_frequency_routes_agree_with_the_electromechanical_actuator(monkeypatch):
    monkeypatch.setattr(stochastic, "frequency_grid", _coarse_grid)
    _routes_agree("S4", "modal_skyhook", seed=5, actuator="electromechanical")


@pytest.mark.slow
@pytest.mark.parametrize("layout", list(LAYOUTS))
@pytest.mark.parametrize("strategy", LINEAR)
def test_covariance_and_frequency_routes_agree_everywhere(strategy, layout):
    for seed in (1, 2):
        _routes_agree(layout, strategy, seed=100 * seed + LINEAR.index(strategy))


# -- shipped studies -------------------------------------------------------------------------------

ACTIVE_STUDIES = sorted(f for f in glob.glob("configs/*_s[0-9].yaml")
                        if not f.split("/")[-1].startswith(("passive", "adaptive", "lateral")))


@pytest.mark.parametrize("path", ACTIVE_STUDIES, ids=[p.split("/")[-1] for p in ACTIVE_STUDIES])
def test_shipped_study_is_stable_and_improves_on_passive_s0(path):
    st = load_study(path)
    row = evaluate_study(st).iloc[0]
    assert row["stable"]
    assert row["J1sup_pct_g"] < J1_S0
    assert st.objectives == ("J1sup", "J3", "J2")
    assert st.optimizer.algorithm == "nsga2"
    assert any(f.path.startswith("strategy.") for f in st.free)
    for f in st.free:
        assert f.lo <= st.values[f.key] <= f.hi, f"{path}: default {f.key} outside its bounds"


def test_modes_of_a_closed_loop():
    st = load_study("configs/modal_s0.yaml")
    cl = build(st.design_values(), st.config)
    rows = {r["name"]: r for r in modes(cl.sys, cl.values)}
    passive = {r["name"]: r for r in modes(build(design("S0"), Config()).sys, design("S0"))}
    assert rows["body bounce"]["damping_ratio"] > passive["body bounce"]["damping_ratio"] + 0.1
    assert rows["bogie bounce"]["freq_hz"] == pytest.approx(passive["bogie bounce"]["freq_hz"], rel=0.1)


def test_bad_strategy_parameter_is_a_one_line_error():
    with pytest.raises(StudyError, match=r"strategy\.K_x: unknown key; allowed: type, K_b, K_rho"):
        parse_study({"strategy": {"type": "modal_skyhook", "K_x": 1.0}}, "x.yaml")
    with pytest.raises(StudyError, match=r"strategy\.type: unknown strategy 'sky'; allowed: passive, skyhook"):
        parse_study({"strategy": {"type": "sky"}}, "x.yaml")
