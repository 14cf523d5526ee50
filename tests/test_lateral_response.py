"""Lateral irregularity and curve responses, each against an independent route."""
import numpy as np
import pytest
import yaml

from railopt.lateral.model import build_lateral
from railopt.lateral.response import (Curve, LateralTrack, covariance, curve_profile, simulate_curve, spectral,
                                      steady_curve, wheelset_delays)
from railopt.study import VEHICLE_DIR

SET_A = {k: float(v) for k, v in yaml.safe_load((VEHICLE_DIR / "lateral_reference.yaml").read_text()).items()}
OUTS = ["tau1", "tau2", "Fx1", "Fx2", "Fy1", "Fy2", "yr1", "yr2"]


@pytest.fixture(scope="module")
def active_l2():
    vals = {k: np.array([v]) for k, v in SET_A.items()}
    vals.update(k_px=np.array([3.646e5]), K_u=np.array([2.0e6]), k1=np.array([3.2e6]), c1=np.array([3.2e5]),
                b1=np.array([3.2e4]))
    return build_lateral(vals, 55.0, layout="L2", strategy="absolute_stiffness").sys


def test_covariance_matches_frequency_domain(active_l2):
    track = LateralTrack()
    tau = wheelset_delays(SET_A["l_wx"], track.V)
    Y, ok = covariance(active_l2, track, tau, OUTS)
    Ys, _ = spectral(active_l2, track, tau, OUTS)
    assert ok.all()
    np.testing.assert_allclose(np.diag(Ys[0]), np.diag(Y[0]), rtol=2e-3)
    # the cross-covariance of the two wheelsets carries the delay: both routes agree on it too
    i, j = OUTS.index("Fx1"), OUTS.index("Fx2")
    assert Ys[0, i, j] == pytest.approx(Y[0, i, j], rel=5e-3, abs=1e-3 * np.sqrt(Y[0, i, i] * Y[0, j, j]))


def test_delay_matters(active_l2):
    """Same input at both wheelsets without the delay gives a different answer (the test can fail)."""
    track = LateralTrack()
    Y, _ = covariance(active_l2, track, wheelset_delays(SET_A["l_wx"], track.V), OUTS)
    Y0, _ = covariance(active_l2, track, np.zeros(2), OUTS)
    assert abs(Y0[0, 0, 0] / Y[0, 0, 0] - 1) > 0.05


def test_leaky_integrator_is_negligible(active_l2):
    """Indices do not depend on the cut-on wavelength of the irregularity (1 km vs 10 km)."""
    tau = wheelset_delays(SET_A["l_wx"], 55.0)
    a, _ = covariance(active_l2, LateralTrack(cuton=1000.0), tau, OUTS)
    b, _ = covariance(active_l2, LateralTrack(cuton=10000.0), tau, OUTS)
    np.testing.assert_allclose(np.sqrt(np.diag(a[0])), np.sqrt(np.diag(b[0])), rtol=5e-3)


def test_variance_scales_with_roughness(active_l2):
    tau = wheelset_delays(SET_A["l_wx"], 55.0)
    a, _ = covariance(active_l2, LateralTrack(Omega=1e-8), tau, OUTS)
    b, _ = covariance(active_l2, LateralTrack(Omega=4e-8), tau, OUTS)
    np.testing.assert_allclose(np.diag(b[0]), 4 * np.diag(a[0]), rtol=1e-9)


def test_curve_profile_geometry():
    c = Curve(R=800.0, transition=80.0, cant_deficiency=0.5, start=0.2, settle=1.0, dt=0.001)
    t, u = curve_profile(c, 40.0, 1.0)
    assert u[-1, 0] == pytest.approx(1 / 800.0) and u[-1, 5] == pytest.approx(0.5)
    # the rate integrates to the curvature, and wheelset 2 lags by 2 l_wx / V
    np.testing.assert_allclose(np.cumsum(u[:, 2]) * c.dt, u[:, 0], atol=2 * 40.0 / (800 * 80) * c.dt)
    k = np.searchsorted(t, 1.0)
    lag = int(round(2.0 / 40.0 / c.dt))
    assert u[k, 1] == pytest.approx(u[k - lag, 0], abs=1e-9)


def test_simulation_settles_on_the_static_gain(active_l2):
    curve = Curve(settle=8.0)
    t, y = simulate_curve(active_l2, curve, 55.0, SET_A["l_wx"], OUTS)
    ss = steady_curve(active_l2, curve, OUTS)
    np.testing.assert_allclose(y[0, -1], ss[0], rtol=2e-3, atol=1e-6 * np.abs(ss).max())


def test_quasi_static_transition_follows_the_ramp(active_l2):
    """A very long transition is quasi-static: half way along, the outputs are half the steady ones."""
    curve = Curve(transition=2000.0, settle=0.5, dt=0.01)
    t, y = simulate_curve(active_l2, curve, 55.0, SET_A["l_wx"], ["Fy1", "yr1"])
    ss = steady_curve(active_l2, curve, ["Fy1", "yr1"])[0]
    k = np.searchsorted(t, curve.start + 1000.0 / 55.0)
    np.testing.assert_allclose(y[0, k], 0.5 * ss, rtol=0.02)


def test_lateral_creep_balances_the_cant_deficiency():
    """In the steady curve the lateral creep forces carry the whole half vehicle: sum F_y = m a_d."""
    vals = {k: np.array([v]) for k, v in SET_A.items()}
    sys = build_lateral(vals, 55.0).sys
    c = Curve(cant_deficiency=0.65)
    fy = steady_curve(sys, c, ["Fy1", "Fy2"])[0]
    m = 2 * SET_A["m_w"] + SET_A["m_b"] + SET_A["m_v"]
    assert fy.sum() == pytest.approx(m * 0.65, rel=1e-9)
