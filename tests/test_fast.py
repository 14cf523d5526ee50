"""The compiled population evaluator (railopt.fast) against the reference routes.

Every check compares two independent computations: the kernels against the
plain SciPy/numpy reference code, the bounce/pitch-decoupled solution against
the full model, a badly scaled realisation against the same system well
scaled, the Schur route on a defective (Jordan) matrix against the reference.
No timing is asserted anywhere.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import scipy.linalg as sla

from railopt import evaluator
from railopt.analysis import gradient, indices, stochastic
from railopt.analysis.indices import GRADIENT_OUTPUTS, STOCHASTIC_OUTPUTS
from railopt.fast import evaluator as fe
from railopt.fast import kernels
from railopt.fast.expm import expm, solve
from railopt.fast.lapack import from_f, schur_f, to_f, trevc_f, trsyl_f
from railopt.fast.symmetry import find_mirror, mirror_residual, mirror_residual_compiled
from railopt.linear import SSBatch
from railopt.study import load_study, parse_study, random_designs
from railopt.system import build
from railopt.track import Track
from railopt.vehicle import delays

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
COLUMNS = [c for c in indices.INDEX_COLUMNS if c != "stable"]
TOL = 1e-10
#: the mean powers J4 and P_s are cross covariances E[F z'], sums of terms of both signs: relative to
#: their own size they keep about one digit less than the variances
CROSS = {"J4_W": 1e-9, "Ps_W": 1e-9}


def max_rel(a: pd.DataFrame, b: pd.DataFrame) -> float:
    """Largest relative difference over the index columns, in units of each column's tolerance times TOL."""
    assert (a["stable"].to_numpy() == b["stable"].to_numpy()).all()
    ok = a["stable"].to_numpy()
    x, y = a[COLUMNS].to_numpy()[ok], b[COLUMNS].to_numpy()[ok]
    assert np.isfinite(x).all() and np.isfinite(y).all()
    den = np.maximum(np.maximum(np.abs(x), np.abs(y)), 1e-300)
    rel = np.where((x == 0) & (y == 0), 0.0, np.abs(x - y) / den)
    weight = np.array([TOL / CROSS.get(c, TOL) for c in COLUMNS])
    return float((rel * weight).max())


def reference_stats(sys, track, tau):
    Y, _, ok = stochastic.covariance(sys, track, tau, STOCHASTIC_OUTPUTS)
    pk = np.full((sys.size, len(GRADIENT_OUTPUTS)), np.nan)
    pk[ok] = gradient.peaks(sys.take(np.flatnonzero(ok)), track, tau, GRADIENT_OUTPUTS)
    return Y, pk, ok


def rel_cov(Y, Yr):
    """Covariance difference relative to the product of the standard deviations."""
    s = np.sqrt(np.abs(np.einsum("pii->pi", Yr)))
    return float((np.abs(Y - Yr) / np.maximum(s[:, :, None] * s[:, None, :], 1e-300)).max())


# -- building blocks ------------------------------------------------------------------------------

def test_expm_and_solve_match_scipy():
    rng = np.random.default_rng(0)
    for norm in (1e-4, 0.2, 0.9, 2.0, 5.0, 40.0, 3e3):
        A = rng.standard_normal((9, 9))
        A *= norm / np.abs(A).sum(axis=0).max()
        ref = sla.expm(A)
        assert np.abs(expm(A) - ref).max() <= 1e-12 * np.abs(ref).max()
    M = rng.standard_normal((7, 7)) + 7 * np.eye(7)
    R = rng.standard_normal((7, 3))
    assert np.allclose(solve(M, R), np.linalg.solve(M, R), rtol=1e-12, atol=1e-14)


def test_lapack_schur_and_sylvester():
    """dgees and dtrsyl through the compiled bindings solve A X + X B^T = C."""
    rng = np.random.default_rng(1)
    A = rng.standard_normal((6, 6)) - 4 * np.eye(6)
    B = rng.standard_normal((4, 4)) - 3 * np.eye(4)
    C = rng.standard_normal((6, 4))
    out = []
    for M in (A, B):
        n = M.shape[0]
        af, vsf, wr, wi = to_f(M), np.empty((n, n)), np.empty(n), np.empty(n)
        assert schur_f(af, vsf, wr, wi, np.empty(12 * n)) == 0
        T, U = from_f(af), from_f(vsf)
        assert np.allclose(U @ T @ U.T, M, atol=1e-12)
        assert np.allclose(np.sort_complex(wr + 1j * wi), np.sort_complex(np.linalg.eigvals(M)))
        out.append((T, U))
    (Ta, Ua), (Tb, Ub) = out
    cf = to_f(Ua.T @ C @ Ub)
    scale, info = trsyl_f(False, True, to_f(Ta), to_f(Tb), cf)
    assert info == 0
    X = Ua @ (from_f(cf) / scale) @ Ub.T
    assert np.abs(A @ X + X @ B.T - C).max() < 1e-12 * np.abs(C).max()


def test_compiled_sylvester_matches_scipy():
    """The compiled Bartels–Stewart solve on real Schur factors (1 x 1 and 2 x 2 blocks) against SciPy."""
    rng = np.random.default_rng(7)
    for n1, n2 in ((1, 1), (2, 3), (7, 5), (14, 14), (13, 1)):
        A = rng.standard_normal((n1, n1)) * 3
        B = rng.standard_normal((n2, n2)) * 3
        A -= (np.linalg.eigvals(A).real.max() + 0.2) * np.eye(n1)
        B -= (np.linalg.eigvals(B).real.max() + 0.2) * np.eye(n2)
        T1, _ = sla.schur(A)
        T2, _ = sla.schur(B)
        Q = rng.standard_normal((n1, n2))
        X, info = kernels._sylvester(T1, T2, Q)
        assert info == 0
        ref = sla.solve_sylvester(T1, T2.T, -Q)
        assert np.abs(X - ref).max() <= 1e-12 * np.abs(ref).max()


def test_probe_residual_equals_the_dense_residual():
    """The guard's probe residual of the even/odd blocks equals ||R v|| / (...) formed densely."""
    rng = np.random.default_rng(0)
    ne, no = 6, 5
    sym = lambda M: M + M.T
    Afe, Afo = rng.standard_normal((ne, ne)), rng.standard_normal((no, no))
    Ufe, Ufo = np.linalg.qr(rng.standard_normal((ne, ne)))[0], np.linalg.qr(rng.standard_normal((no, no)))[0]
    Xee, Xoo, Xeo = sym(rng.standard_normal((ne, ne))), sym(rng.standard_normal((no, no))), rng.standard_normal((ne, no))
    Qee, Qoo, Qeo = sym(rng.standard_normal((ne, ne))), sym(rng.standard_normal((no, no))), rng.standard_normal((ne, no))
    probe = rng.standard_normal((2, ne + no))
    r = kernels._relative_residual(Afe, Ufe, Xee, Afo, Ufo, Xoo, Xeo, Qee, Qoo, Qeo, probe)
    Uf, Af = sla.block_diag(Ufe, Ufo), sla.block_diag(Afe, Afo)
    Xp, Qp = np.block([[Xee, Xeo], [Xeo.T, Xoo]]), np.block([[Qee, Qeo], [Qeo.T, Qoo]])
    X, Q = Uf @ Xp @ Uf.T, Uf @ Qp @ Uf.T
    R = Af @ X + X @ Af.T + Q
    den = 2 * np.linalg.norm(Af) * np.linalg.norm(Xp) + np.linalg.norm(Qp)
    assert r == pytest.approx(max(np.linalg.norm(R @ v) / np.linalg.norm(v) for v in probe) / den, rel=1e-13)


def test_lapack_eigenvectors_of_the_schur_factor():
    """dtrevc's eigenvectors of a quasi-triangular T against numpy's eigenvalues: T v = lambda v."""
    rng = np.random.default_rng(4)
    T, _ = sla.schur(rng.standard_normal((9, 9)))
    vf = np.zeros((9, 9))
    assert trevc_f(to_f(T), vf) == 0
    V = from_f(vf)
    found, j = [], 0
    while j < 9:
        if j < 8 and T[j + 1, j] != 0.0:
            v = V[:, j] + 1j * V[:, j + 1]
            lam = (v.conj() @ T @ v) / (v.conj() @ v)
            assert lam.imag > 0
            found += [lam, lam.conj()]
            j += 2
        else:
            v, lam = V[:, j], T[j, j]
            found.append(lam)
            j += 1
        assert np.abs(T @ v - lam * v).max() < 1e-13 * np.abs(T).max()
    assert np.allclose(np.sort_complex(np.array(found)), np.sort_complex(np.linalg.eigvals(T)), atol=1e-12)


def test_exponential_in_schur_coordinates():
    """The augmented exponential of a half in its Schur coordinates equals U^T e^{M dt} U of the dense half."""
    rng = np.random.default_rng(6)
    n, m, a, dt = 8, 2, -125.0, 1 / 110
    A = rng.standard_normal((n, n)) - 3 * np.eye(n)
    B = rng.standard_normal((n, m))
    T, U = sla.schur(A)
    Fs, Phs, Gas = kernels._split_exp(expm(kernels._augmented_m(T, U.T @ B, a, dt)), n, m)
    F, Ph, Ga = kernels._split_exp(sla.expm(kernels._augmented_m(A, B, a, dt)), n, m)
    W = sla.block_diag(U, np.eye(m))
    for x, ref in ((Fs, W.T @ F @ W), (Phs, W.T @ Ph @ W), (Gas, W.T @ Ga)):
        assert np.abs(x - ref).max() <= 1e-12 * np.abs(ref).max()
    assert np.all(np.tril(Fs[:n, :n], -2) == 0.0)          # quasi-triangular, as the delay products assume


@pytest.mark.parametrize("seed", range(4))
def test_modal_bound_holds_for_every_later_time(seed):
    """The modal stopping bound of a half is at least |c^T e(t)| at every later time (dense exponentials)."""
    rng = np.random.default_rng(seed)
    n, m, p = 10, 2, 3
    A = rng.standard_normal((n, n)) * 2.0
    A -= (np.linalg.eigvals(A).real.max() + 0.3) * np.eye(n)          # stable, slowest rate 0.3 1/s
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n + m))
    T, U = sla.schur(A)
    Cg = np.hstack([C[:, :n] @ U, C[:, n:]])
    P, Wm, pair = np.zeros((n, n)), np.zeros((p, n)), np.zeros(n, dtype=np.int64)
    Vm, D, G, dt = np.zeros((p, n)), np.zeros((n, 2)), np.zeros((n, m)), 0.01
    S, M, g, modal = kernels._decay_data(T, U.T @ B, Cg, True, P, Wm, pair, Vm, D, G, dt)
    assert modal > 0
    x, v = rng.standard_normal(n), rng.standard_normal(m)
    term = np.zeros(p)
    kernels._half_bound(P, S, g, Wm, pair, modal, np.r_[x, v], n, np.zeros(2 * n), term)
    e = x - S @ v
    assert np.allclose(M @ v, Cg[:, :n] @ S @ v + Cg[:, n:] @ v)
    worst = np.zeros(p)
    for t in np.linspace(0.0, 20.0, 2001):
        worst = np.maximum(worst, np.abs(Cg[:, :n] @ sla.expm(T * t) @ e))
    assert np.all(worst <= term)
    assert np.all(term < 100 * worst)                                  # and not a vacuous one
    assert modal == 2
    # the Lyapunov bound of the same state bounds it too (the fallback)
    Pl = np.zeros((n, n))
    S2, _, g2, modal2 = kernels._decay_data(T, U.T @ B, Cg, False, Pl, Wm, pair, Vm, np.zeros((n, 2)),
                                            np.zeros((n, m)), dt)
    assert modal2 == 0
    kernels._half_bound(Pl, S2, g2, Wm, pair, modal2, np.r_[x, v], n, np.zeros(2 * n), term)
    assert np.all(worst <= term)


@pytest.mark.parametrize("seed,slow", [(0, False), (1, False), (2, False), (2, True)])
def test_modal_record_equals_the_dense_zoh_recursion(seed, slow):
    """The gradient record stepped mode by mode (two halves, boxcar accelerations, then free) equals the
    dense zero-order-hold recursion of ``[x; v]`` by SciPy's exponential, within the record's own error
    estimate.  ``slow``: one mode at -1e-3 1/s, whose quasi-static part cancels digits (2e-11 here); its
    estimate exceeds the tolerance, so the kernel steps such a design by the dense recursion."""
    rng = np.random.default_rng(seed)
    n, m, p, dt, N = 8, 2, 3, 0.005, 400
    acc = np.zeros((N, 2 * m))
    for c, (a, b) in enumerate(((20, 60), (35, 75), (120, 160), (140, 190))):
        acc[a:b, c] = rng.uniform(-1.0, 1.0)
    k_quiet = 190
    halves, ref = [], np.zeros((N, p))
    for h in range(2):
        A = rng.standard_normal((n, n))
        A -= (np.linalg.eigvals(A).real.max() + 0.5) * np.eye(n)
        if slow and h == 0:
            w, X = np.linalg.eig(A)
            w = np.where(np.arange(n) == np.argmin(np.abs(w.imag) + (w.imag != 0)), -1e-3, w)
            A = np.real(X @ np.diag(w) @ np.linalg.inv(X))
        B = rng.standard_normal((n, m))
        T, U = sla.schur(A)
        Cg = np.hstack([rng.standard_normal((p, n)) @ U, rng.standard_normal((p, m))])
        P, Wm, pair = np.zeros((n, n)), np.zeros((p, n)), np.zeros(n, dtype=np.int64)
        Vm, D, G = np.zeros((p, n)), np.zeros((n, 2)), np.zeros((n, m))
        S, M, g, kind = kernels._decay_data(T, U.T @ B, Cg, True, P, Wm, pair, Vm, D, G, dt)
        assert kind == 2
        halves.append((Vm, D, pair, G, Wm, M, g))
        Mz = np.zeros((n + 2 * m, n + 2 * m))          # [x; v; a]: x' = T x + Bs v, v' = a
        Mz[:n, :n], Mz[:n, n:n + m], Mz[n:n + m, n + m:] = T, U.T @ B, np.eye(m)
        E = sla.expm(Mz * dt)
        z = np.zeros(n + m)
        for k in range(N):
            ref[k] += Cg @ z
            z = E[:n + m, :n + m] @ z + E[:n + m, n + m:] @ acc[k, h * m:(h + 1) * m]
    K = 2 * n
    mr, mi, re, im, ur, ui, amp, usum, umax = (np.zeros(K) for _ in range(9))
    hre, him, W2 = (np.zeros((p, K)) for _ in range(3))
    gr, gi = np.zeros((K, 2 * m)), np.zeros((K, 2 * m))
    (Vm_e, D_e, pair_e, G_e, W_e, M_e, g_e), (Vm_o, D_o, pair_o, G_o, W_o, M_o, g_o) = halves
    Ke = kernels._modal_compact(Vm_e, D_e, pair_e, G_e, W_e, n, 0, 0, mr, mi, hre, him, gr, gi, W2)
    Kd = kernels._modal_compact(Vm_o, D_o, pair_o, G_o, W_o, n, m, Ke, mr, mi, hre, him, gr, gi, W2)
    change = np.any(np.diff(np.vstack([np.zeros((1, 2 * m)), acc]), axis=0) != 0, axis=1)
    y = np.zeros((N, p))
    best = np.zeros(p)
    last, estimate = kernels._modal_record(mr, mi, hre, him, gr, gi, W2, Kd, Ke, g_e, g_o, np.hstack([M_e, M_o]),
                                           acc, change, dt, k_quiet, False, 16, y, best, np.zeros(p, dtype=np.int64),
                                           re, im, ur, ui, np.zeros(2 * m), np.zeros(p), np.zeros(p), amp, usum, umax)
    assert last == N - 1
    np.testing.assert_array_equal(best, np.abs(y).max(axis=0))
    err = (np.abs(y - ref).max(axis=0) / np.abs(ref).max(axis=0)).max()
    assert err <= estimate                                     # the error estimate holds
    if slow:                                                   # a visible loss, and flagged for the dense route
        assert err > 1e-12 and estimate > fe.RECORD_TOL
    else:
        assert err <= 1e-11 and estimate <= fe.RECORD_TOL
    assert np.abs(ref[k_quiet:]).max() > 1e-3 * np.abs(ref).max()          # the free part is not trivial


def test_refine_peak_matches_reference():
    rng = np.random.default_rng(2)
    cases = [rng.random(50), np.zeros(30), np.linspace(0, 1, 40), np.linspace(1, 0, 40),
             np.sin(np.linspace(0, 3, 80)) ** 2, np.r_[0.0, 1.0, 1.0, 0.5]]
    for y in cases:
        ref = gradient.refine_peak(y[None, :, None])[0, 0]
        assert kernels.refine_peak_1d(np.abs(y)) == pytest.approx(ref, rel=1e-15, abs=0)


# -- the evaluator against the reference route -------------------------------------------------------

@pytest.mark.parametrize("name", ["passive_s4", "modal_s4", "local_cf_s2", "passive_s1"])
def test_fast_indices_match_reference(name):
    """Every index of the default (fast) route within 1e-10 of the full-model reference route."""
    st = load_study(CONFIGS / f"{name}.yaml")
    v = st.design_values(random_designs(st, 16, 7))
    fast = evaluator.evaluate(v, st.config)                     # default route
    assert fe.last_run["designs"] == 16 and fe.last_run["decoupled"] == 16
    ref = evaluator.evaluate(v, st.config, method="reference")
    assert fast["stable"].all()
    assert max_rel(fast, ref) < TOL


def test_electromechanical_actuator_and_lqg():
    """Actuator states decouple like the rest; the LQG loop (no exact mirror) takes the full model."""
    em = parse_study({"name": "x", "layout": {"type": "S2"}, "strategy": {"type": "modal_skyhook"},
                      "actuator": {"type": "electromechanical"},
                      "free": {"strategy.K_b": {"min": 1e3, "max": 2e5}, "strategy.K_rho": {"min": 1e3, "max": 2e5}}},
                     "em.yaml")
    lqg = load_study(CONFIGS / "lqg_s0.yaml")
    for st, decoupled in ((em, True), (lqg, False)):
        v = st.design_values(random_designs(st, 8, 1))
        fast = evaluator.evaluate(v, st.config, "fast")
        assert (fe.last_run["decoupled"] == 8) == decoupled
        ref = evaluator.evaluate(v, st.config, "reference")
        assert max_rel(fast, ref) < TOL


def test_decoupled_equals_full_model():
    """Bounce/pitch halves (thesis 5.1.1) give the full model's covariances and peaks."""
    st = load_study(CONFIGS / "modal_s4.yaml")
    cl = build(st.design_values(random_designs(st, 12, 3)), st.config)
    tau = evaluator._tau(cl)
    m = find_mirror(cl.sys)
    assert m is not None and np.all(mirror_residual(cl.sys, m) < 1e-13)
    # the compiled check the evaluator runs equals the numpy one, also on broken and non-finite designs
    A, B = cl.sys.A.copy(), cl.sys.B.copy()
    A[1][np.unravel_index(np.abs(A[1]).argmax(), A[1].shape)] *= 1.001
    B[2, 5, 1] += 1.0
    A[3, 2, 2] = np.nan
    broken = SSBatch(A, B, cl.sys.C, cl.sys.D, cl.sys.states, cl.sys.inputs, cl.sys.outputs)
    ref = mirror_residual(broken, m)
    assert np.all(ref[[1, 2]] > 1e-6) and ref[3] == np.inf
    np.testing.assert_allclose(mirror_residual_compiled(broken, m), ref, rtol=1e-14, atol=1e-300)
    Yd, pd_, infod = fe.fast_stats(cl.sys, st.config.track, tau, STOCHASTIC_OUTPUTS, GRADIENT_OUTPUTS)
    assert fe.last_run["halves"] == (cl.sys.nstates // 2, cl.sys.nstates // 2)
    Yf, pf, infof = fe.fast_stats(cl.sys, st.config.track, tau, STOCHASTIC_OUTPUTS, GRADIENT_OUTPUTS,
                                  decouple=False)
    assert fe.last_run["decoupled"] == 0
    assert (infod == 0).all() and (infof == 0).all()
    assert rel_cov(Yd, Yf) < 1e-9
    assert np.abs(pd_ - pf).max() <= 1e-9 * np.abs(pf).max()
    # and the ends really differ (the test would not notice a wrong mirror otherwise)
    i, j = STOCHASTIC_OUTPUTS.index("acc_L"), STOCHASTIC_OUTPUTS.index("acc_T")
    assert np.all(np.abs(Yd[:, i, i] - Yd[:, j, j]) > 1e-3 * Yd[:, i, i])


def test_asymmetric_design_falls_back_to_full_model():
    """A vehicle whose two ends differ is not decoupled, and is still exact."""
    st = load_study(CONFIGS / "passive_s2.yaml")
    cl = build(st.design_values(random_designs(st, 9, 4)), st.config)
    A = cl.sys.A.copy()
    k = cl.sys.states.index("b2_sec_x0")
    A[3:, :, k] *= 1.01                     # network at bogie 2 slightly different (designs 3..8)
    sys = SSBatch(A, cl.sys.B, cl.sys.C, cl.sys.D, cl.sys.states, cl.sys.inputs, cl.sys.outputs)
    tau = evaluator._tau(cl)
    Y, pk, info = fe.fast_stats(sys, st.config.track, tau, STOCHASTIC_OUTPUTS, GRADIENT_OUTPUTS)
    assert fe.last_run["decoupled"] == 3 and fe.last_run["full"] == 6
    Yr, pr, okr = reference_stats(sys, st.config.track, tau)
    assert (info == 0).all() and okr.all()
    assert rel_cov(Y, Yr) < 1e-9
    assert np.abs(pk - pr).max() <= 1e-9 * np.abs(pr).max()


def test_defective_matrix_and_unknown_states():
    """A Jordan block (repeated pole, one eigenvector) in cascade: the Schur route stays exact.

    The states are not the vehicle's, so no mirror is found and the full model is used.
    """
    P = 3
    w = np.array([2.0, 5.0, 9.0])
    A = np.zeros((P, 4, 4))
    for p in range(P):
        A[p, :2, :2] = [[-w[p], 1.0], [0.0, -w[p]]]        # defective
        A[p, 2:, 2:] = [[-w[p], 1.0], [0.0, -w[p]]]
        A[p, 1, 2] = 0.3
    B = np.zeros((P, 4, 4))
    B[:, 1, 0], B[:, 1, 3], B[:, 3, 1], B[:, 3, 2] = 1.0, -0.5, 2.0, 0.7
    C = np.zeros((P, 6, 4))
    C[:, 0, 0] = C[:, 1, 2] = 1.0
    names = tuple(STOCHASTIC_OUTPUTS[:6])
    sys = SSBatch(A, B, C[:, :6], np.zeros((P, 6, 4)), ("a", "b", "c", "d"), ("vw1", "vw2", "vw3", "vw4"),
                  names)
    track = Track()
    tau = delays(9.5, 1.25, track.V)
    Y, pk, info = fe.fast_stats(sys, track, tau, list(names), list(names[:2]))
    assert fe.last_run["decoupled"] == 0 and (info == 0).all()
    Yr, _, ok = stochastic.covariance(sys, track, tau, list(names))
    pr = gradient.peaks(sys, track, tau, list(names[:2]))
    assert rel_cov(Y[:, :2, :2], Yr[:, :2, :2]) < 1e-10
    assert np.allclose(pk, pr, rtol=1e-10, atol=0)


def test_badly_scaled_realisation_is_exact():
    """A diagonal state scaling (1e-5 .. 1e5) changes nothing physical: both routes keep every digit needed."""
    st = load_study(CONFIGS / "passive_s0.yaml")
    cl = build(st.design_values(None), st.config)
    n = cl.sys.nstates
    s = 10.0 ** np.linspace(-5, 5, n)[np.random.default_rng(0).permutation(n)]
    sys = cl.sys
    scaled = SSBatch(sys.A * s[None, None, :] / s[None, :, None], sys.B / s[None, :, None],
                     sys.C * s[None, None, :], sys.D, sys.states, sys.inputs, sys.outputs)
    tau = evaluator._tau(cl)
    Y0, p0, _ = reference_stats(sys, st.config.track, tau)
    for route in ("reference", "fast"):
        if route == "reference":
            Y, pk, _ = reference_stats(scaled, st.config.track, tau)
        else:
            Y, pk, _ = fe.fast_stats(scaled, st.config.track, tau, STOCHASTIC_OUTPUTS, GRADIENT_OUTPUTS)
        assert rel_cov(Y, Y0) < 1e-8, route
        assert np.abs(pk - p0).max() <= 1e-8 * np.abs(p0).max(), route


def test_delays_off_the_grid():
    """Delays that are no multiple of the gradient step: one expm per delay instead of propagation."""
    st = load_study(CONFIGS / "passive_s4.yaml")
    v = st.design_values(random_designs(st, 8, 5))
    v["l_b"] = np.full(8, 1.2345671)
    cl = build(v, st.config)
    tau = evaluator._tau(cl)
    from railopt.track import gradient_grid
    dt = gradient_grid(st.config.track, tau)[0]
    assert np.abs(tau / dt - np.round(tau / dt)).max() > 1e-3
    fast = evaluator.evaluate_closed_loop(cl, "fast")
    ref = evaluator.evaluate_closed_loop(cl, "reference")
    assert max_rel(fast, ref) < TOL


def test_unstable_designs_are_infeasible_not_errors():
    """Negative damping makes some designs unstable: NaN indices and stable False in both routes."""
    st = load_study(CONFIGS / "passive_s2.yaml")
    v = st.design_values(random_designs(st, 10, 6))
    v["c_r"] = np.where(np.arange(10) % 3 == 0, -3e5, 9.6e4)
    fast = evaluator.evaluate(v, st.config, "fast")
    ref = evaluator.evaluate(v, st.config, "reference")
    assert (~fast["stable"]).sum() >= 3
    assert (fast["stable"] == ref["stable"]).all()
    assert fast.loc[~fast["stable"], COLUMNS].isna().all().all()
    assert max_rel(fast, ref) < TOL


def test_designs_not_computed_hold_inf_and_nan_and_zero_rows_a_zero_peak(monkeypatch):
    """fast_stats' contract on a mixed batch (unstable designs, and an asymmetric one on the full model):
    where ``info`` is not OK every covariance is inf and every peak NaN (also for solutions the guard
    rejects after computing them); elsewhere a gradient output whose row is zero in every design (the
    actuator forces of a passive layout) has peak 0, a repeated output the same peak, and the others
    the reference route's."""
    st = load_study(CONFIGS / "passive_s2.yaml")
    v = st.design_values(random_designs(st, 10, 6))
    v["c_r"] = np.where(np.arange(10) % 3 == 0, -3e5, 9.6e4)
    cl = build(v, st.config)
    A = cl.sys.A.copy()
    A[4, :, cl.sys.states.index("b2_sec_x0")] *= 1.01        # design 4: the two ends differ
    sys = SSBatch(A, cl.sys.B, cl.sys.C, cl.sys.D, cl.sys.states, cl.sys.inputs, cl.sys.outputs)
    tau = evaluator._tau(cl)
    outs = GRADIENT_OUTPUTS + ["zD1"]
    Y, pk, info = fe.fast_stats(sys, st.config.track, tau, STOCHASTIC_OUTPUTS, outs)
    assert fe.last_run["full"] >= 1 and fe.last_run["decoupled"] >= 1
    bad = info != kernels.OK
    assert bad.sum() >= 3 and (info[bad] == kernels.UNSTABLE).all()
    assert np.isposinf(Y[bad]).all() and np.isnan(pk[bad]).all()
    assert np.isfinite(Y[~bad]).all() and np.isfinite(pk[~bad]).all()
    zero = [o for o in ("Fc1", "Fc2", "Fa1", "Fa2")]
    assert (pk[~bad][:, [outs.index(o) for o in zero]] == 0).all()
    assert (pk[:, -1][~bad] == pk[:, outs.index("zD1")][~bad]).all()
    Yr, pr, okr = reference_stats(sys, st.config.track, tau)
    assert (okr == ~bad).all()
    assert np.abs(pk[~bad][:, :2] - pr[okr][:, :2]).max() <= 1e-9 * np.abs(pr[okr][:, :2]).max()
    monkeypatch.setattr(fe, "RESIDUAL_TOL", -1.0)                # every solution computed, then rejected
    Y, pk, info = fe.fast_stats(sys, st.config.track, tau, STOCHASTIC_OUTPUTS, outs)
    assert (info[~bad] == kernels.RESIDUAL).all() and np.isposinf(Y).all() and np.isnan(pk).all()


def test_chunked_threads_equal_single_call(monkeypatch):
    """Building and evaluating in chunks on the worker threads gives the same table as one batch."""
    st = load_study(CONFIGS / "modal_s2.yaml")
    v = st.design_values(random_designs(st, 40, 8))
    one = evaluator.evaluate_closed_loop(build(v, st.config), "fast", threads=1)
    monkeypatch.setattr(evaluator, "CHUNK", 8)
    monkeypatch.setattr(evaluator, "SPLIT", 16)
    monkeypatch.setattr(fe, "THREADS", 2)
    many = evaluator.evaluate(v, st.config)
    assert fe.last_run["designs"] < 40                  # the last chunk's kernel call: the population was cut
    pd.testing.assert_frame_equal(one, many, rtol=1e-13, atol=0)


def test_population_size_and_env_switch_choose_the_route(monkeypatch):
    st = load_study(CONFIGS / "passive_s2.yaml")
    fe.last_run.clear()
    monkeypatch.setattr(evaluator, "FAST_MIN_POP", 2)
    evaluator.evaluate(st.design_values(None), st.config)            # below FAST_MIN_POP: the plain route
    assert fe.last_run == {}
    monkeypatch.setattr(evaluator, "FAST_MIN_POP", 1)
    one = evaluator.evaluate(st.design_values(None), st.config)      # one design, compiled: the same indices
    assert fe.last_run["designs"] == 1
    ref = evaluator.evaluate(st.design_values(None), st.config, method="reference")
    np.testing.assert_allclose(one.drop(columns="stable").to_numpy(float), ref.drop(columns="stable").to_numpy(float),
                               rtol=1e-10)
    fe.last_run.clear()
    v = st.design_values(random_designs(st, 10, 0))
    monkeypatch.setenv("RAILOPT_FAST", "0")
    evaluator.evaluate(v, st.config)
    assert fe.last_run == {}
    monkeypatch.setenv("RAILOPT_FAST", "1")
    evaluator.evaluate(v, st.config)
    assert fe.last_run["designs"] == 10
    with pytest.raises(ValueError, match="allowed"):
        evaluator.evaluate(v, st.config, method="lyapunov")


def test_early_stop_gives_the_full_record_peaks(monkeypatch):
    """The gradient recursion stops early (Lyapunov bound) without changing a single peak."""
    st = load_study(CONFIGS / "local_cf_s2.yaml")
    cl = build(st.design_values(random_designs(st, 16, 9)), st.config)
    tau = evaluator._tau(cl)
    _, short, _ = fe.fast_stats(cl.sys, st.config.track, tau, STOCHASTIC_OUTPUTS, GRADIENT_OUTPUTS)
    taken, full_steps = fe.last_run["gradient_steps"], fe.last_run["gradient_steps_full"]
    monkeypatch.setattr(fe, "STOP_EARLY", False)
    _, full, _ = fe.fast_stats(cl.sys, st.config.track, tau, STOCHASTIC_OUTPUTS, GRADIENT_OUTPUTS)
    assert fe.last_run["gradient_steps"] == full_steps
    assert taken < 0.8 * full_steps
    np.testing.assert_array_equal(short, full)


def test_modal_and_lyapunov_stopping_give_the_same_peaks(monkeypatch):
    """Both stopping bounds are exact: the same peaks as the full record; the modal one stops earlier.

    With modal data the gradient record is stepped mode by mode; without, by the dense ZOH matrix:
    one result two ways, equal to rounding.
    """
    st = load_study(CONFIGS / "modal_s4.yaml")
    cl = build(st.design_values(random_designs(st, 24, 3)), st.config)
    tau = evaluator._tau(cl)
    run = lambda: (fe.fast_stats(cl.sys, st.config.track, tau, STOCHASTIC_OUTPUTS, GRADIENT_OUTPUTS)[1],
                   fe.last_run["gradient_steps"])
    out = {}
    for modal in (True, False):
        monkeypatch.setattr(fe, "MODAL_BOUND", modal)
        for stop in (True, False):
            monkeypatch.setattr(fe, "STOP_EARLY", stop)
            out[modal, stop] = run()
    assert fe.last_run["modal_steps"] == 0
    for modal in (True, False):
        np.testing.assert_array_equal(out[modal, True][0], out[modal, False][0])
    np.testing.assert_allclose(out[True, True][0], out[False, True][0], rtol=1e-11, atol=0)
    assert out[True, True][1] < out[False, True][1]


def test_modal_record_and_its_dense_fallback_give_the_same_peaks(monkeypatch):
    """A tolerance of 0 sends every record back to the dense recursion, infinity keeps every modal one:
    the same peaks to rounding, and the shipped tolerance keeps most records modal."""
    st = load_study(CONFIGS / "local_cf_s2.yaml")
    cl = build(st.design_values(random_designs(st, 40, 5)), st.config)
    tau = evaluator._tau(cl)
    out = {}
    for tol in (0.0, np.inf, fe.RECORD_TOL):
        monkeypatch.setattr(fe, "RECORD_TOL", tol)
        out[tol] = fe.fast_stats(cl.sys, st.config.track, tau, STOCHASTIC_OUTPUTS, GRADIENT_OUTPUTS)[1]
        out[tol, "n"] = fe.last_run["modal_records"], fe.last_run["modal_steps"]
    assert out[0.0, "n"][0] == 0
    assert out[np.inf, "n"][0] == out[np.inf, "n"][1] >= 30
    assert out[np.inf, "n"][0] >= out[fe.RECORD_TOL, "n"][0] >= 0.8 * out[np.inf, "n"][0]
    np.testing.assert_allclose(out[np.inf], out[0.0], rtol=1e-11, atol=0)
    np.testing.assert_allclose(out[fe.RECORD_TOL], out[0.0], rtol=1e-11, atol=0)


# -- the numerical guard: every covariance solution is checked by its relative Lyapunov residual ------

def test_lyapunov_residual_flags_a_spoiled_solution():
    """The exact solution of A X + X A^T + Q = 0 has a round-off residual; a relative error of 1e-6 does not."""
    rng = np.random.default_rng(11)
    A = rng.standard_normal((3, 7, 7)) - 4 * np.eye(7)
    G = rng.standard_normal((3, 7, 2))
    Q = G @ np.swapaxes(G, 1, 2)
    X = np.stack([sla.solve_continuous_lyapunov(A[k], -Q[k]) for k in range(3)])
    assert np.all(stochastic.lyapunov_residual(A, X, Q) < 1e-14)
    bad = X.copy()
    bad[1] *= 1 + 1e-6
    bad[2, 0, 0] = np.nan
    res = stochastic.lyapunov_residual(A, bad, Q)
    assert res[0] < 1e-14 and res[1] > 1e-7 and res[2] == np.inf
    assert np.all(res[1:] > stochastic.RESIDUAL_TOL)


def test_ill_scaled_design_is_caught_by_the_guard(monkeypatch):
    """A roughness of 1e300 m (the noise intensity next to overflow): failed, never a number.

    The Lyapunov solver rescales such a right-hand side to avoid overflow and
    returns a solution ~1e300 times too small (J1 of 1e-154 %g instead of
    1e154); only its residual tells.  The compiled route trips the same guard
    (its covariance would overflow), re-solves by the reference route, which
    fails again: the designs are reported infeasible in both routes.
    """
    st = load_study(CONFIGS / "passive_s0.yaml")
    track = dataclasses.replace(st.config.track, Omega=1e300)
    config = dataclasses.replace(st.config, track=track)
    v = st.design_values(random_designs(st, 8, 12))
    cl = build(v, config)
    tau = evaluator._tau(cl)
    _, _, info = fe.fast_stats(cl.sys, track, tau, STOCHASTIC_OUTPUTS, GRADIENT_OUTPUTS)
    assert np.all(np.isin(info, (kernels.RESIDUAL, kernels.NONFINITE)))
    Y, X, ok = stochastic.covariance(cl.sys, track, tau, STOCHASTIC_OUTPUTS)
    assert not ok.any() and np.all(np.isinf(Y))
    for method in ("fast", "reference", "covariance"):
        t = evaluator.evaluate(v, config, method)
        assert not t["stable"].any() and t[COLUMNS].isna().all().all(), method
    # without the guard the reference route returns a number, and a wrong one: J1 scales as sqrt(Omega)
    monkeypatch.setattr(stochastic, "RESIDUAL_TOL", np.inf)
    t = evaluator.evaluate(v, config, "reference")
    nominal = evaluator.evaluate(v, st.config, "reference")
    ratio = t["J1sup_pct_g"].to_numpy() / nominal["J1sup_pct_g"].to_numpy()
    assert t["stable"].all() and np.all(ratio < 1e-100)          # sqrt(1e300 / 1.1e-7) ~ 1e153 expected


def test_guard_failure_in_the_kernels_is_resolved_by_the_reference_route(monkeypatch):
    """A design the compiled guard rejects is re-solved by the reference route (same numbers as that route)."""
    st = load_study(CONFIGS / "modal_s2.yaml")
    v = st.design_values(random_designs(st, 10, 13))
    ref = evaluator.evaluate(v, st.config, "reference")
    monkeypatch.setattr(fe, "RESIDUAL_TOL", -1.0)                # every compiled solution fails the check
    cl = build(v, st.config)
    _, _, info = fe.fast_stats(cl.sys, st.config.track, evaluator._tau(cl), STOCHASTIC_OUTPUTS, GRADIENT_OUTPUTS)
    assert np.all(info == kernels.RESIDUAL)
    fast = evaluator.evaluate(v, st.config, "fast")
    assert fast["stable"].all()
    pd.testing.assert_frame_equal(fast, ref, rtol=1e-13, atol=0)


def test_delays_per_design_equal_one_call_per_speed():
    """Delays given per design (P, 4), two speeds in one batch: the same as one call per speed."""
    st = load_study(CONFIGS / "modal_s2.yaml")
    cl = build(st.design_values(random_designs(st, 12, 14)), st.config)
    l_v, l_b = float(cl.values["l_v"][0]), float(cl.values["l_b"][0])
    taus = np.array([delays(l_v, l_b, V) for V in (55.0, 40.0)])
    which = np.arange(12) % 2
    Y, pk, info = fe.fast_stats(cl.sys, st.config.track, taus[which], STOCHASTIC_OUTPUTS, GRADIENT_OUTPUTS)
    assert (info == 0).all()
    for g in (0, 1):
        idx = np.flatnonzero(which == g)
        Yg, pg, _ = fe.fast_stats(cl.sys.take(idx), st.config.track, taus[g], STOCHASTIC_OUTPUTS, GRADIENT_OUTPUTS)
        np.testing.assert_array_equal(Y[idx], Yg)
        np.testing.assert_array_equal(pk[idx], pg)
    with pytest.raises(ValueError, match="shape"):
        fe.fast_stats(cl.sys, st.config.track, taus, STOCHASTIC_OUTPUTS, GRADIENT_OUTPUTS)


def test_warm_up_runs_both_bases(monkeypatch):
    """``make install`` compiles through railopt.fast.warmup: both the mirror and the identity basis run."""
    from railopt.fast import warmup
    seen = []
    real = fe._run

    def spy(A, B, Cs, Cg, basis, *args):
        seen.append(basis.oidx.shape[0] > 0)
        return real(A, B, Cs, Cg, basis, *args)

    monkeypatch.setattr(fe, "_run", spy)
    assert warmup.warm_up() > 0
    assert seen == [True, False]


@pytest.mark.parametrize("threads", [1, 2, 3])
@pytest.mark.parametrize("count", [0, 1, 2, 3, 7, 100, 101])
def test_parallel_spans_cover_every_design_once(count, threads):
    """The guided spans of :func:`railopt.fast.evaluator._parallel` tile ``range(count)``: each design in
    exactly one span, every span but the last of at least ``chunk`` designs, and none longer than a
    thread's share of what was left when it was taken."""
    import threading
    spans, lock = [], threading.Lock()

    def kernel(tag, lo, hi):
        assert tag == "x"
        with lock:
            spans.append((lo, hi))
    fe._parallel(kernel, ("x",), count, threads, chunk=2)
    spans.sort()
    covered = np.zeros(count, dtype=int)
    for lo, hi in spans:
        covered[lo:hi] += 1
    assert (covered == 1).all()
    if threads > 1 and count > 2:
        assert all(hi - lo >= 2 for lo, hi in spans[:-1])
        assert all(hi - lo <= max(2, -(-(count - lo) // threads)) for lo, hi in spans)
        assert len(spans) > 1
