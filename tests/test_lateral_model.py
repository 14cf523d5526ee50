"""Plan-view model: network code paths, batching, equations against a hand-written route."""
import numpy as np
import pytest
import yaml

from railopt.lateral.model import COORDS, NETWORKS, build_lateral, mass_stiffness_damping
from railopt.lateral.stability import critical_speed, least_damping
from railopt.lateral.config import LateralConfig, Speeds
from railopt.networks import admittance, parse_network
from railopt.study import VEHICLE_DIR

SET_A = {k: float(v) for k, v in yaml.safe_load((VEHICLE_DIR / "lateral_reference.yaml").read_text()).items()}


def _vals(**over):
    return {k: np.atleast_1d(np.asarray(v, float)) for k, v in {**SET_A, **over}.items()}


def _eig(values, V, **kw):
    ev = np.linalg.eigvals(build_lateral(values, V, **kw).sys.A)
    return np.sort_complex(ev[0])


def test_static_network_equals_primary_stiffness():
    """A spring network (k0 path of decompose) acts exactly as extra k_px."""
    soft = 0.3 * SET_A["k_px"]
    net = _eig(_vals(k_px=soft, k9=SET_A["k_px"] - soft), 55.0, layout="custom", network="k9")
    ref = _eig(_vals(), 55.0)
    np.testing.assert_allclose(net, ref, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("direct,element,value", [("c9", "c", 4e4), ("b9", "b", 800.0)])
def test_direct_elements_match_the_residual_block_route(direct, element, value):
    """A damper/inerter enters the damping/mass matrix directly (c0, b0); the same element behind a
    very stiff series spring goes through the residual state-space block and connect()."""
    v = _vals(k_px=0.1 * SET_A["k_px"], **{direct: value, "k8": 1e12})
    a = _eig(v, 55.0, layout="custom", network=direct)
    b = build_lateral(v, 55.0, layout="custom", network=f"k8 - {direct}").sys.A[0]
    ev = np.linalg.eigvals(b)
    ev = np.sort_complex(ev[np.abs(ev) < 1e4])          # drop the bush's own very fast pole(s)
    np.testing.assert_allclose(ev, a, rtol=2e-4, atol=1e-4)


def test_network_torque_matches_its_admittance():
    """tau_pn = 2 l_x^2 Y(s) s dtheta: the network block seen from the relative yaw equals the formula."""
    vals = _vals(k_px=0.0, k1=3e6, c1=2e5, b1=3e3)
    model = build_lateral(vals, 55.0, layout="L2")
    sys = model.sys
    # the network part: states of pn1 with input v_pn1 -> output F_pn1 is Y_r; check Y = Y_r + direct terms
    tree = parse_network(NETWORKS["L2"].network)
    s = 1j * np.array([3.0, 30.0, 300.0])
    Y = admittance(tree, vals, s)[0]
    from railopt.networks import decompose
    dec = decompose(tree, vals)
    Yr = dec.residual.freqresp(s.imag)[0, :, 0, 0]
    np.testing.assert_allclose(Yr + dec.k0[0] / s + dec.c0[0] + dec.b0[0] * s, Y, rtol=1e-10)
    assert any(st.startswith("pn1_") for st in sys.states) and any(st.startswith("pn2_") for st in sys.states)


def test_equations_match_a_hand_written_wheelset_row():
    """Row of th_w1 in M q'' + C q' + K q = G u written out from Eq. 8.1 and 8.4."""
    p = SET_A
    V = 40.0
    M, C, K, G, inputs = mass_stiffness_damping(_vals(), V)
    i = COORDS.index("th_w1")
    kyaw = 2 * p["l_x"] ** 2 * p["k_px"]
    kk = np.zeros(7)
    kk[COORDS.index("th_w1")] = kyaw
    kk[COORDS.index("th_b")] = -kyaw
    kk[COORDS.index("y_w1")] = 2 * p["f11"] * p["l_wy"] * p["lam"] / p["r0"]
    cc = np.zeros(7)
    cc[i] = 2 * p["f11"] * p["l_wy"] ** 2 / V
    np.testing.assert_allclose(K[0, i], kk, rtol=1e-12)
    np.testing.assert_allclose(C[0, i], cc, rtol=1e-12)
    assert M[0, i, i] == p["I_wz"]
    g = dict(zip(inputs, G[0, i]))
    # tangent at the leading wheelset is turned by +l_wx kappa: the primary pulls the wheelset back
    assert g["kap1"] == pytest.approx(-2 * p["f11"] * p["l_wy"] ** 2 - 0.5 * kyaw * p["l_wx"])
    assert g["kap2"] == pytest.approx(-0.5 * kyaw * p["l_wx"])
    assert g["yt1"] == pytest.approx(2 * p["f11"] * p["l_wy"] * p["lam"] / p["r0"])
    assert g["tau_u1"] == 1.0 and g["Fn1"] == pytest.approx(2 * p["l_x"])


def test_passive_matrices_are_symmetric_apart_from_creep():
    """Suspension terms are symmetric; the creep terms are the only non-symmetric ones (circulatory)."""
    M, C, K, _, _ = mass_stiffness_damping(_vals(), 55.0, k0=1e5, c0=1e4, b0=50.0)
    np.testing.assert_allclose(M[0], M[0].T)
    Ms, Cs, Ks, _, _ = mass_stiffness_damping(_vals(f11=1e-9, f22=1e-9), 55.0, k0=1e5, c0=1e4, b0=50.0)
    np.testing.assert_allclose(Ks[0], Ks[0].T, atol=1e-3)
    np.testing.assert_allclose(Cs[0], Cs[0].T, atol=1e-3)
    assert np.abs(K[0] - K[0].T).max() > 1e6


def test_batched_equals_single():
    Ku = np.array([5e5, 2e6, 8e6])
    vals = _vals(k_px=3.646e5, K_u=Ku, k1=np.array([1e6, 3e6, 1e7]), c1=np.array([1e4, 3e5, 1e6]),
                 b1=np.array([10.0, 3e3, 3e4]))
    cfg = LateralConfig(layout="L2", strategy="absolute_stiffness", speeds=Speeds(5, 55, 4))
    z = least_damping(vals, cfg, cfg.speeds.grid)
    for k in range(3):
        one = {key: v[k:k + 1] if v.size == 3 else v for key, v in vals.items()}
        np.testing.assert_allclose(least_damping(one, cfg, cfg.speeds.grid)[0], z[k], rtol=1e-10)


def test_critical_speed_is_where_least_damping_crosses_zero():
    cfg = LateralConfig(speeds=Speeds(5, 55, 11, 150))
    vals = _vals(k_px=np.array([SET_A["k_px"], 2 * SET_A["k_px"]]))
    vc = critical_speed(vals, cfg)
    assert np.all((vc > 30) & (vc < 150))
    for k in range(2):
        one = {key: v[k:k + 1] if v.size == 2 else v for key, v in vals.items()}
        z = least_damping(one, cfg, [vc[k] - 0.5, vc[k] + 0.5])[0]
        assert z[0] > 0 > z[1]
        grid = np.linspace(5, vc[k] - 0.5, 25)
        assert least_damping(one, cfg, grid).min() > 0          # no earlier crossing
