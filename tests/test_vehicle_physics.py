"""Side-view vehicle checked against closed forms, limits, symmetry and an energy balance (thesis Ch. 3).

Every test computes one result two ways: the model (state space, Lyapunov,
modes) and something derived here by hand from Newton's laws or a symmetry.
"""
import numpy as np
import pytest
import yaml

from railopt.analysis import stochastic
from railopt.analysis.gradient import simulate
from railopt.evaluator import evaluate
from railopt.analysis.modes import modes
from railopt.linear import rename
from railopt.system import Config, build, build_plant
from railopt.track import Track
from railopt.vehicle import delays

VEHICLE = {k: float(v) for k, v in yaml.safe_load(open("configs/vehicle/reference.yaml")).items()}
S2_DESIGN = {"k1": 2.5e6, "c1": 4.0e4, "b1": 900.0}


def k_static_airspring(v=VEHICLE) -> float:
    """K_s0 = k_a + k_s k_r / (k_s + k_r)  (Eq. 3.12, Nishimura and inerter-based alike)."""
    return v["k_a"] + v["k_s"] * v["k_r"] / (v["k_s"] + v["k_r"])


def tau_of(track: Track = Track()) -> np.ndarray:
    return delays(VEHICLE["l_v"], VEHICLE["l_b"], track.V)


def steady_state(plant, u: np.ndarray, extra_B: np.ndarray | None = None) -> np.ndarray:
    """x with A x + B u (+ extra_B) = 0, design 0."""
    rhs = plant.B[0] @ u
    if extra_B is not None:
        rhs = rhs + extra_B
    return np.linalg.solve(plant.A[0], -rhs)


def body_displacement(plant, x: np.ndarray) -> tuple[float, float]:
    """z_v and beta_v from the deflections with the track at rest (z_w = 0):
    z_b1 = (ep1 + ep2)/2, z_b2 = (ep3 + ep4)/2, z_Di = z_bi - z_v -+ l_v beta_v (Eq. 3.24, 3.102)."""
    g = {n: x[plant.states.index(n)] for n in ("ep1", "ep2", "ep3", "ep4", "zD1", "zD2")}
    zb1, zb2 = (g["ep1"] + g["ep2"]) / 2, (g["ep3"] + g["ep4"]) / 2
    zv = ((zb1 - g["zD1"]) + (zb2 - g["zD2"])) / 2
    beta = ((zb1 - g["zD1"]) - (zb2 - g["zD2"])) / (2 * VEHICLE["l_v"])
    return zv, beta


# -- statics --------------------------------------------------------------------------
@pytest.mark.parametrize("layout, network, extra, k_extra", [
    ("S0", None, {}, 0.0),
    ("S2", None, S2_DESIGN, 0.0),                       # series k1-c1-b1: no static stiffness
    ("S3", None, {"k1": 2.5e6, "b1": 500.0, "c1": 2e4, "k2": 3e5}, 0.0),
    ("custom", "k9 | c9", {"k9": 4.0e5, "c9": 1e4}, 4.0e5),   # a parallel spring adds its stiffness
])
def test_actuator_force_static_deflection(layout, network, extra, k_extra):
    """F on Fu1 = Fu2 acts between body and bogie: z_D = -F/K, body up by F/K, primaries unloaded."""
    F = 1.0e4
    plant, ok = build_plant({**VEHICLE, **extra}, Config(layout=layout, network=network))
    assert ok.all()
    u = np.array([0, 0, 0, 0, F, F], dtype=float)
    x = steady_state(plant, u)
    K = k_static_airspring() + k_extra
    y = plant.C[0] @ x + plant.D[0] @ u
    out = dict(zip(plant.outputs, y))
    np.testing.assert_allclose([out["zD1"], out["zD2"]], -F / K, rtol=1e-9)
    np.testing.assert_allclose([out[f"ep{j}"] for j in range(1, 5)], 0.0, atol=1e-12 * F / K)
    zv, beta = body_displacement(plant, x)
    assert zv == pytest.approx(F / K, rel=1e-9)
    assert abs(beta) < 1e-12
    # the passive secondary force balances the actuator: Fs = -F (body in equilibrium)
    np.testing.assert_allclose([out["Fs1"], out["Fs2"]], -F, rtol=1e-9)


@pytest.mark.parametrize("layout, network, extra, k_extra", [
    ("S0", None, {}, 0.0),
    ("S2", None, S2_DESIGN, 0.0),
    ("custom", "k9 | c9", {"k9": 4.0e5, "c9": 1e4}, 4.0e5),
])
def test_body_load_static_deflection(layout, network, extra, k_extra):
    """A load f on the body (not through the inputs): each bogie carries f/2 through the secondary
    in series with its two primaries, z_v = f / (2 (K^-1 + (2 k_p)^-1)^-1); a pitching moment M
    gives beta_v = M / (2 l_v^2 (K^-1 + (2 k_p)^-1)^-1).  (No inerter in the mass matrix here, so
    the load enters as e_{z_v}/m_v and e_{beta_v}/I_vy.)"""
    plant, ok = build_plant({**VEHICLE, **extra}, Config(layout=layout, network=network))
    K = k_static_airspring() + k_extra
    k_end = 1.0 / (1.0 / K + 1.0 / (2 * VEHICLE["k_p"]))
    f, M = 2.0e4, 5.0e4
    col = np.zeros(plant.nstates)
    col[plant.states.index("z_v_dot")] = f / VEHICLE["m_v"]
    zv, beta = body_displacement(plant, steady_state(plant, np.zeros(6), col))
    assert zv == pytest.approx(f / (2 * k_end), rel=1e-9)
    assert abs(beta) < 1e-12 * zv
    col = np.zeros(plant.nstates)
    col[plant.states.index("beta_v_dot")] = M / VEHICLE["I_vy"]
    x = steady_state(plant, np.zeros(6), col)
    zv, beta = body_displacement(plant, x)
    assert beta == pytest.approx(M / (2 * VEHICLE["l_v"] ** 2 * k_end), rel=1e-9)
    assert abs(zv) < 1e-9 * beta * VEHICLE["l_v"]
    # primary deflections: each wheelset of bogie 1 carries M/(4 l_v) up, of bogie 2 down
    ep = x[[plant.states.index(f"ep{j}") for j in range(1, 5)]]
    np.testing.assert_allclose(ep, np.array([1, 1, -1, -1]) * M / (2 * VEHICLE["l_v"]) / (2 * VEHICLE["k_p"]),
                               rtol=1e-9)


# -- symmetry ---------------------------------------------------------------------------
def reversed_running(sys):
    """The same vehicle running backwards: wheelset 4 meets the track first.

    Input j of the returned system (delay tau_j) is physical wheelset 5 - j.
    """
    sel = sys.select(inputs=["vw4", "vw3", "vw2", "vw1"])
    return rename(sel, inputs={"vw4": "vw1", "vw3": "vw2", "vw2": "vw3", "vw1": "vw4"})


MIRROR = {"acc_L": "acc_T", "acc_M": "acc_M", "acc_T": "acc_L", "zD1": "zD2", "zD2": "zD1",
          "zDdot1": "zDdot2", "zDdot2": "zDdot1", "epdot1": "epdot4", "epdot2": "epdot3",
          "epdot3": "epdot2", "epdot4": "epdot1", "Fs1": "Fs2", "Fs2": "Fs1"}


@pytest.mark.parametrize("layout, extra", [("S0", {}), ("S2", S2_DESIGN)])
def test_running_backwards_swaps_leading_and_trailing(layout, extra):
    """Fore-aft mirror (x -> -x, beta -> -beta, wheelset j <-> 5 - j): J1L <-> J1T, z_D1 <-> z_D2."""
    cl = build({**VEHICLE, **extra}, Config(layout=layout))
    track, tau = cl.config.track, tau_of()
    fwd_names = list(MIRROR)
    rev_names = [MIRROR[n] for n in fwd_names]
    Yf, _, _ = stochastic.covariance(cl.sys, track, tau, fwd_names)
    Yr, _, _ = stochastic.covariance(reversed_running(cl.sys), track, tau, rev_names)
    # signed: mirrored pairs keep their sign (all outputs are vertical quantities)
    np.testing.assert_allclose(Yr, Yf, rtol=1e-8, atol=1e-12 * np.abs(Yf).max())
    # the test is not vacuous: forward, leading and trailing differ by more than the tolerance
    i, j = fwd_names.index("acc_L"), fwd_names.index("acc_T")
    assert abs(Yf[0, i, i] / Yf[0, j, j] - 1) > 0.05
    # gradient: deterministic peaks mirror as well
    _, yf = simulate(cl.sys, track, tau, ["zD1", "zD2"])
    _, yr = simulate(reversed_running(cl.sys), track, tau, ["zD2", "zD1"])
    np.testing.assert_allclose(yr, yf, rtol=1e-8, atol=1e-12)


def test_pitch_inertia_only_affects_the_antisymmetric_part():
    """Middle-of-body acceleration comes from bounce only: with the delays of a point vehicle
    (l_v -> tau equal pairs) the body pitch inertia cannot change acc_M; control: it changes acc_L."""
    track = Track()
    tau = np.zeros(4)
    res = []
    for Iv in (1.5e6, 3.0e6):
        cl = build({**VEHICLE, "I_vy": Iv}, Config())
        Y, _, _ = stochastic.covariance(cl.sys, track, tau, ["acc_M", "acc_L"])
        res.append(np.diag(Y[0]))
    assert res[0][0] == pytest.approx(res[1][0], rel=1e-9)
    # all wheelsets in phase: nothing excites pitch, so acc_L = acc_M as well
    assert res[0][1] == pytest.approx(res[0][0], rel=1e-9)


# -- energy balance -----------------------------------------------------------------------
def track_power(cl, track: Track, tau: np.ndarray) -> np.ndarray:
    """Mean power the track puts into the vehicle, sum_j E[-(k_p e_pj + c_p e_pj') v_wj].

    The primary at wheelset j has extension e_pj = z_bj - z_wj (Eq. 3.24) and tension
    T_j = k_p e_pj + c_p e_pj'; it pulls the wheelset up, so the track (the wheelset
    follows it) pushes down with -T_j at velocity v_wj.  v_wj is the low-pass state
    trk_j of the filtered system; E[y v_wj] = C_y X e_trkj.
    """
    full = stochastic.with_track_filter(cl.sys, track)
    Y, X, ok = stochastic.covariance(cl.sys, track, tau, None)
    assert ok.all()
    kp, cp = cl.values["k_p"], cl.values["c_p"]
    power = np.zeros(cl.sys.size)
    for j in range(1, 5):
        t = full.states.index(f"trk{j}")
        c_ep = full.C[:, full.outputs.index(f"ep{j}")]
        c_epd = full.C[:, full.outputs.index(f"epdot{j}")]
        e_v = np.einsum("pn,pn->p", c_ep, X[:, :, t])
        ed_v = np.einsum("pn,pn->p", c_epd, X[:, :, t])
        power -= kp * e_v + cp * ed_v
    return power


@pytest.mark.parametrize("layout, network, airspring, extra", [
    ("S0", None, "nishimura", {}),
    ("S2", None, "nishimura", S2_DESIGN),
    ("S4", None, "nishimura", {"k1": 2.5e6, "b1": 800.0, "c1": 2e4, "b2": 300.0}),
    ("custom", "b1 | c9", "nishimura", {"b1": 600.0, "c9": 5e3}),       # ideal inerter in the mass matrix
    ("S0", None, "inerter_based", {}),
])
def test_energy_balance_track_power_equals_dissipation(layout, network, airspring, extra):
    """Stationary: mean power in from the track = P_p + P_s (+ J4 = 0, passive)."""
    config = Config(layout=layout, network=network, airspring=airspring)
    values = {**VEHICLE, **extra}
    cl = build(values, config)
    p_in = track_power(cl, config.track, tau_of())
    row = evaluate(values, config).iloc[0]
    assert row["Ps_W"] > 0 and row["Pp_W"] > 0 and row["J4_W"] == 0
    assert p_in[0] == pytest.approx(row["Pp_W"] + row["Ps_W"] + row["J4_W"], rel=1e-7)


# -- limits -------------------------------------------------------------------------------
def test_stiff_primary_gives_body_modes_of_closed_form():
    """k_p -> inf, no damping, c_r = 0 (airspring = pure spring K_s0): the body bounces on 2 K_s0,
    omega^2 = 2 K_s0 / m_v, and pitches on 2 K_s0 l_v^2, omega^2 = 2 K_s0 l_v^2 / I_vy."""
    v = {**VEHICLE, "k_p": 1e11, "c_p": 0.0, "c_r": 0.0}
    cl = build(v, Config())
    rows = {r["name"]: r for r in modes(cl.sys, cl.values)}
    K = k_static_airspring()
    f_bounce = np.sqrt(2 * K / VEHICLE["m_v"]) / (2 * np.pi)
    f_pitch = np.sqrt(2 * K * VEHICLE["l_v"] ** 2 / VEHICLE["I_vy"]) / (2 * np.pi)
    assert rows["body bounce"]["freq_hz"] == pytest.approx(f_bounce, rel=1e-4)
    assert rows["body pitch"]["freq_hz"] == pytest.approx(f_pitch, rel=1e-4)
    assert abs(rows["body bounce"]["damping_ratio"]) < 1e-9


def test_stiff_primary_with_a_damper_gives_closed_form_damping_ratio():
    """With a damper c in parallel at each bogie: zeta_bounce = c / sqrt(2 K m_v),
    zeta_pitch = c l_v / sqrt(2 K I_vy)  (2 dampers, one-DOF closed form)."""
    c = 2.0e4
    v = {**VEHICLE, "k_p": 1e11, "c_p": 0.0, "c_r": 0.0, "c9": c}
    cl = build(v, Config(layout="custom", network="c9"))
    rows = {r["name"]: r for r in modes(cl.sys, cl.values)}
    K = k_static_airspring()
    assert rows["body bounce"]["damping_ratio"] == pytest.approx(c / np.sqrt(2 * K * VEHICLE["m_v"]), rel=1e-4)
    assert rows["body pitch"]["damping_ratio"] == pytest.approx(c * VEHICLE["l_v"] / np.sqrt(2 * K * VEHICLE["I_vy"]),
                                                                rel=1e-4)
    zb = rows["body bounce"]["damping_ratio"]
    assert rows["body bounce"]["damped_freq_hz"] == pytest.approx(rows["body bounce"]["freq_hz"] * np.sqrt(1 - zb ** 2),
                                                                  rel=1e-9)


def test_rigid_body_gives_bogie_modes_of_closed_form():
    """m_v, I_vy -> inf: bogie bounce omega^2 = (2 k_p + K_s0)/m_b, bogie pitch 2 k_p l_b^2 / I_by."""
    v = {**VEHICLE, "m_v": 1e12, "I_vy": 1e14, "c_p": 0.0, "c_r": 0.0}
    rows = {r["name"]: r for r in modes(build(v, Config()).sys, v)}
    K = k_static_airspring()
    f_b = np.sqrt((2 * VEHICLE["k_p"] + K) / VEHICLE["m_b"]) / (2 * np.pi)
    f_p = np.sqrt(2 * VEHICLE["k_p"] * VEHICLE["l_b"] ** 2 / VEHICLE["I_by"]) / (2 * np.pi)
    for name in ("bogie bounce", "bogie bounce 2"):
        assert rows[name]["freq_hz"] == pytest.approx(f_b, rel=1e-6)
    for name in ("bogie pitch", "bogie pitch 2"):
        assert rows[name]["freq_hz"] == pytest.approx(f_p, rel=1e-6)


INDEX_CHECK = ["J1L_pct_g", "J1M_pct_g", "J1T_pct_g", "sigmaD1_mm", "sigmaD2_mm", "Ps_W", "Pp_W", "peakD1_mm",
               "peakD2_mm"]


def test_vanishing_inerter_in_s2_reproduces_s0():
    """S2 with b1 -> 0: Y = k1 s/(s^2 + (k1/c1) s + k1/b1) -> b1 s, a perturbation of the dynamic
    stiffness of relative size b1 w^2 / K_s0 (= 1.4e-4 at 50 Hz for b1 = 1e-3 kg, the band that
    carries the body acceleration after the 20 Hz low-pass).  So J1 and the deflections of S0 are
    reproduced to 1e-4, and the difference is linear in b1 (the first-order term of the limit)."""
    s0 = evaluate(VEHICLE, Config())[INDEX_CHECK].iloc[0]
    d = {}
    for b1 in (1e-2, 1e-3):
        r = evaluate({**VEHICLE, "k1": 2.5e6, "c1": 3e4, "b1": b1}, Config(layout="S2"))[INDEX_CHECK].iloc[0]
        d[b1] = (r / s0 - 1).abs().max()
    assert d[1e-3] < 1e-4
    assert 7 < d[1e-2] / d[1e-3] < 13


def test_vanishing_parallel_inerter_reproduces_s0():
    """The same limit through the mass-matrix route (custom network 'b1', b0 = b1)."""
    s0 = evaluate(VEHICLE, Config())[INDEX_CHECK].iloc[0]
    r = evaluate({**VEHICLE, "b1": 1e-3}, Config(layout="custom", network="b1"))[INDEX_CHECK].iloc[0]
    assert (r / s0 - 1).abs().max() < 1e-4
    r2 = evaluate({**VEHICLE, "b1": 1e-2}, Config(layout="custom", network="b1"))[INDEX_CHECK].iloc[0]
    assert 7 < (r2 / s0 - 1).abs().max() / (r / s0 - 1).abs().max() < 13


FR_OUT = ["acc_L", "acc_M", "acc_T", "zD1", "zD2"]


def test_parallel_inerter_mass_matrix_equals_stiff_series_spring_network():
    """'b1' (ideal inerter, in the mass matrix) vs 'k9 - b1' (state-space network block):
    at fixed frequencies below the spring-inerter resonance sqrt(k9/b1) the responses converge
    like b1 w^2/k9 (factor ~10 per decade of k9)."""
    b1 = 600.0
    w = 2 * np.pi * np.logspace(-1, 1.5, 40)
    H0 = build({**VEHICLE, "b1": b1}, Config(layout="custom", network="b1")).sys.select(outputs=FR_OUT).freqresp(w)
    err = {}
    for k9 in (1e9, 1e10):
        sys = build({**VEHICLE, "b1": b1, "k9": k9}, Config(layout="custom", network="k9 - b1")).sys
        H = sys.select(outputs=FR_OUT).freqresp(w)
        err[k9] = np.abs(H / H0 - 1).max()
    assert err[1e10] < 5e-3
    assert 5 < err[1e9] / err[1e10] < 20


def test_parallel_inerter_indices_equal_damped_stiff_bush_network():
    """Indices: 'b1' vs '(k9 | c9) - b1' with c9 = sqrt(k9 b1), a stiff but well damped bush.

    (An undamped stiff spring in series, 'k9 - b1', is NOT a valid comparison for J1: it adds a
    lightly damped mode at ~sqrt(k9/b1) whose share of the body acceleration does not vanish as
    k9 grows; deflections still converge, which is checked too.)
    """
    b1 = 600.0
    ref = evaluate({**VEHICLE, "b1": b1}, Config(layout="custom", network="b1"))[INDEX_CHECK].iloc[0]
    err = []
    for k9 in (1e9, 1e11):
        r = evaluate({**VEHICLE, "b1": b1, "k9": k9, "c9": np.sqrt(k9 * b1)},
                     Config(layout="custom", network="(k9 | c9) - b1"))[INDEX_CHECK].iloc[0]
        err.append((r / ref - 1).abs().max())
    assert err[1] < 1e-3 and err[1] < err[0] / 5
    r = evaluate({**VEHICLE, "b1": b1, "k9": 1e10}, Config(layout="custom", network="k9 - b1")).iloc[0]
    for col in ["sigmaD1_mm", "sigmaD2_mm", "peakD1_mm", "peakD2_mm", "Ps_W"]:
        assert r[col] == pytest.approx(ref[col], rel=1e-3), col


def _vehicle_population(rng, P: int, varied=()):
    """The reference vehicle for ``P`` designs, the ``varied`` values up to 20 % apart, and a static
    stiffness and direct damping per design."""
    from railopt.vehicle import VEHICLE_KEYS
    p = {k: np.full(P, float(VEHICLE[k])) for k in VEHICLE_KEYS if k in VEHICLE}
    for k in varied:
        p[k] = p[k] * (1 + 0.2 * rng.random(P))
    return p, 1e5 * (1 + rng.random(P)), 1e4 * (1 + rng.random(P))


@pytest.mark.parametrize("shared", [True, False])
def test_side_view_of_a_population_is_that_of_each_design_alone(shared):
    """Bit for bit, whether the mass matrix is formed once for the population (the same vehicle and direct
    inertance in every design) or design by design (vehicle values that differ)."""
    from railopt.vehicle import side_view
    rng = np.random.default_rng(8)
    P = 5
    p, k0, c0 = _vehicle_population(rng, P, () if shared else ("m_v", "l_v", "c_p"))
    b0 = np.full(P, 250.0) if shared else 250.0 * rng.random(P)
    whole = side_view(p, k0, c0, b0)
    for d in range(P):
        alone = side_view({k: v[d:d + 1] for k, v in p.items()}, k0[d:d + 1], c0[d:d + 1], b0[d:d + 1])
        for X, Y in zip((whole.A, whole.B, whole.C, whole.D), (alone.A, alone.B, alone.C, alone.D)):
            np.testing.assert_array_equal(X[d].view(np.int64), Y[0].view(np.int64))


def test_side_view_keeps_the_mass_terms_of_the_vehicle_asked_for():
    """The mass-matrix terms kept for a population that shares its vehicle are keyed on every value they
    depend on and on the population size: after the reference vehicle, a population with one of those
    values 10 % larger (or another size) gets its own side view, bit for bit that of one design alone."""
    from railopt.vehicle import _MASS_KEYS, side_view
    rng = np.random.default_rng(3)
    p, k0, c0 = _vehicle_population(rng, 6)
    b0 = np.full(6, 250.0)
    for key in ("none",) + _MASS_KEYS + ("b0", "size"):
        q, b, P = dict(p), b0, 4 if key == "size" else 6
        if key in p:
            q[key] = p[key] * 1.1
        elif key == "b0":
            b = b0 * 1.1
        q = {k: v[:P] for k, v in q.items()}
        side_view(p, k0, c0, b0)                            # the reference vehicle's terms kept
        whole = side_view(q, k0[:P], c0[:P], b[:P])
        alone = side_view({k: v[-1:] for k, v in q.items()}, k0[P - 1:P], c0[P - 1:P], b[P - 1:P])
        for X, Y in zip((whole.A, whole.B, whole.C, whole.D), (alone.A, alone.B, alone.C, alone.D)):
            assert X.shape[0] == P
            np.testing.assert_array_equal(X[-1].view(np.int64), Y[0].view(np.int64), err_msg=key)


@pytest.mark.parametrize("shared", [True, False])
def test_side_view_outputs_are_the_numpy_rows_of_its_state_equations(shared):
    """The compiled assembly against NumPy on whole arrays: the geometry blocks and -I_4 of A and B by hand,
    then every output row from A and B (accelerations at L/M/T, z_D'' = T_s q'', F_k = k0 z_D + c0 z_D'),
    bit for bit."""
    from railopt.vehicle import COORDS, SIDE_VIEW_OUTPUTS, side_view
    P = 4
    p, k0, c0 = _vehicle_population(np.random.default_rng(9), P, () if shared else ("l_v", "l_b", "k_p"))
    sv = side_view(p, k0, c0, np.full(P, 120.0))
    A, B, C, D = sv.A, sv.B, sv.C, sv.D
    l_v, l_b = p["l_v"], p["l_b"]
    Tp = np.zeros((P, 4, 6))
    for j, (col, s) in enumerate(((2, 1), (2, -1), (4, 1), (4, -1))):      # e_p: bogie bounce -/+ l_b pitch
        Tp[:, j, col], Tp[:, j, col + 1] = 1.0, s * l_b
    Ts = np.zeros((P, 2, 6))
    for i, (col, s) in enumerate(((2, 1), (4, -1))):                      # z_D: bogie - body at +/- l_v
        Ts[:, i, 0], Ts[:, i, 1], Ts[:, i, col] = -1.0, -s * l_v, 1.0
    np.testing.assert_array_equal(A[:, 0:4, 6:], Tp)
    np.testing.assert_array_equal(A[:, 4:6, 6:], Ts)
    assert not A[:, :6, :6].any() and not B[:, 4:6].any() and not B[:, 0:4, 4:].any()
    np.testing.assert_array_equal(B[:, 0:4, 0:4].view(np.int64), np.broadcast_to(-np.eye(4), (P, 4, 4)).view(np.int64))
    R = {name: r for r, name in enumerate(SIDE_VIEW_OUTPUTS)}
    qA, qB = A[:, 6:], B[:, 6:]
    want_C, want_D = np.zeros_like(C), np.zeros_like(D)
    for name, s in (("acc_L", 1.0), ("acc_M", 0.0), ("acc_T", -1.0)):
        want_C[:, R[name]] = qA[:, 0] + s * l_v[:, None] * qA[:, 1]
        want_D[:, R[name]] = qB[:, 0] + s * l_v[:, None] * qB[:, 1]
    for i in range(2):
        want_C[:, R[f"zD{i + 1}"], 4 + i] = 1.0
        want_C[:, R[f"zDdot{i + 1}"]] = A[:, 4 + i]
        want_C[:, R[f"zDddot{i + 1}"]] = np.einsum("pk,pkn->pn", Ts[:, i], qA)
        want_D[:, R[f"zDddot{i + 1}"]] = np.einsum("pk,pkm->pm", Ts[:, i], qB)
        want_C[:, R[f"Fk{i + 1}"]] = k0[:, None] * np.eye(12)[4 + i] + c0[:, None] * A[:, 4 + i]
    for j in range(4):
        want_C[:, R[f"ep{j + 1}"], j] = 1.0
        want_C[:, R[f"epdot{j + 1}"]] = A[:, j]
        want_D[:, R[f"epdot{j + 1}"]] = B[:, j]
    for name, s in (("vel_L", 1.0), ("vel_T", -1.0)):
        want_C[:, R[name], 6], want_C[:, R[name], 7] = 1.0, s * l_v
    for k, coord in enumerate(COORDS):
        want_C[:, R[f"{coord}_dot"], 6 + k] = 1.0
    np.testing.assert_array_equal(C.view(np.int64), want_C.view(np.int64))
    np.testing.assert_array_equal(D.view(np.int64), want_D.view(np.int64))


@pytest.mark.parametrize("study, sets, network", [
    ("modal_s4", [], None), ("local_cf_s2", [], None), ("adaptive_s2", [], None), ("passive_s6", [], None),
    ("modal_s4", ["actuator.type=electromechanical"], None),
    ("local_cf_s2", ["actuator.type=electromechanical"], "(k1 - b1) | c1 | (k2 - (b2 | c2))")])
def test_closed_loop_in_one_connect_equals_plant_first_then_loop(study, sets, network, monkeypatch):
    """build connects the plant's blocks, the controller and the actuator at once; connecting the plant
    first (build_plant) and then the loop around it, as for an LQG design, gives the same system: the
    same signals and, entry by entry, the same numbers (not merely close ones)."""
    import dataclasses
    from railopt.controllers import STRATEGIES
    from railopt.study import load_study, random_designs
    st = load_study(f"configs/{study}.yaml", sets)
    values, config = st.design_values(random_designs(st, 12, 4)), st.config
    if network:
        config = dataclasses.replace(config, layout="custom", network=network)
        values = dict(values, k1=8e5, b1=np.linspace(1e3, 3e4, 12), c1=2e4, k2=1e6, b2=5e3,
                      c2=np.linspace(1e3, 1e4, 12))
    once = build(values, config)
    spec = STRATEGIES[config.strategy]
    assert not spec.needs_plant
    monkeypatch.setitem(STRATEGIES, config.strategy, dataclasses.replace(spec, needs_plant=True))
    nested = build(values, config)
    assert (once.sys.states, once.sys.inputs, once.sys.outputs) == (nested.sys.states, nested.sys.inputs,
                                                                    nested.sys.outputs)
    for X in "ABCD":
        a, b = getattr(once.sys, X), getattr(nested.sys, X)
        assert np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b)), X
    assert np.array_equal(once.ok, nested.ok)
    assert np.abs(once.sys.A).max() > 0 and once.sys.nstates > 12 + 4           # the loop's states are in it


def test_lqg_design_reads_the_plant_connected_first():
    """The LQG strategy designs from the plant's matrices, so build hands its controller the plant."""
    from railopt.controllers import STRATEGIES
    assert STRATEGIES["lqg"].needs_plant
    assert [name for name, spec in STRATEGIES.items() if spec.needs_plant] == ["lqg"]
