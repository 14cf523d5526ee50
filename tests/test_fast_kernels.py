"""Structured building blocks of the compiled kernels, each against a dense reference.

The quasi-triangular exponential and solves (railopt.fast.expm), the Sylvester
and Lyapunov solves and the delay vectors by repeated squaring (railopt.fast.kernels) are
checked against SciPy's dense routines on random real Schur forms with 1 x 1
and 2 x 2 diagonal blocks; no timing is asserted.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from railopt.fast import expm as fexpm
from railopt.fast import kernels


def quasi_triangular(rng, n, pairs, scale=1.0):
    """Upper triangular with ``pairs`` standardised 2 x 2 blocks (complex eigenvalue pairs)."""
    T = np.triu(rng.standard_normal((n, n)))
    T[np.diag_indices(n)] = -np.abs(np.diag(T)) - 0.1
    i = 0
    k = 0
    while i < n - 1 and k < pairs:
        a = -abs(rng.standard_normal()) - 0.1
        T[i:i + 2, i:i + 2] = [[a, rng.uniform(0.1, 3.0)], [-rng.uniform(0.1, 3.0), a]]
        i += 2 + int(rng.integers(0, 2))
        k += 1
    return T * scale


def test_block_starts_and_dense_fallback():
    rng = np.random.default_rng(0)
    T = quasi_triangular(rng, 7, 2)
    lo = fexpm._starts(T)
    ref = [next(j for j in range(7) if T[i, j] != 0.0 or j == i) for i in range(7)]
    assert list(lo) == [min(r, i) for i, r in enumerate(ref)]
    bad = T.copy()
    bad[5, 2] = 1.0                            # below the subdiagonal: not quasi-triangular
    assert not fexpm._starts(bad).any()
    chain = np.triu(np.ones((4, 4)))
    chain[1, 0] = chain[2, 1] = 1.0            # two consecutive subdiagonal entries
    assert not fexpm._starts(chain).any()


@pytest.mark.parametrize("seed", range(3))
def test_quasi_triangular_expm_matches_scipy(seed):
    """Every Padé degree and up to ten squarings, real Schur forms and block triangular matrices on them."""
    rng = np.random.default_rng(seed)
    for norm in (1e-5, 0.01, 0.2, 0.9, 2.0, 5.0, 40.0, 300.0, 2e3):
        for n, pairs in ((1, 0), (2, 1), (6, 2), (12, 5), (18, 6)):
            T = quasi_triangular(rng, n, pairs)        # decaying modes, as the kernels see them
            T *= norm / np.abs(T).sum(axis=0).max()
            E = fexpm.expm(T)
            dense = fexpm._expm(T, np.zeros(n, dtype=np.int64))    # the same Padé on the dense matrix
            top = max(np.abs(dense).max(), 1e-300)
            assert np.abs(E - dense).max() <= 1e-13 * top
            assert np.all(np.tril(E, -2) == 0.0)
            # SciPy (norm estimates, exact diagonal): the same to the conditioning of e^A at this norm
            ref = sla.expm(T)
            assert np.abs(E - ref).max() <= (1e-12 if norm <= 40.0 else 1e-10) * max(np.abs(ref).max(), 1e-300)


def test_expm_of_a_dense_matrix_is_unchanged():
    rng = np.random.default_rng(4)
    for norm in (1e-3, 1.0, 30.0):
        A = rng.standard_normal((9, 9))
        A *= norm / np.abs(A).sum(axis=0).max()
        ref = sla.expm(A)
        assert np.abs(fexpm.expm(A) - ref).max() <= 1e-12 * np.abs(ref).max()


def test_quasi_triangular_solves_match_dense_elimination():
    rng = np.random.default_rng(5)
    for n, pairs in ((1, 0), (2, 1), (5, 2), (12, 6), (14, 5)):
        T = quasi_triangular(rng, n, pairs) + 3.0 * np.eye(n)
        B = rng.standard_normal((n, 3))
        assert np.allclose(fexpm.qsolve(T, B, False), np.linalg.solve(T, B), rtol=1e-12, atol=1e-13)
        Tinv = fexpm.qsolve(T, np.eye(n), True)
        assert np.abs(Tinv - np.linalg.inv(T)).max() <= 1e-12 * np.abs(Tinv).max()
    D = rng.standard_normal((6, 6)) + 6 * np.eye(6)      # dense: Gaussian elimination
    B = rng.standard_normal((6, 2))
    assert np.allclose(fexpm.qsolve(D, B, False), np.linalg.solve(D, B), rtol=1e-12, atol=1e-13)


def test_sylvester_blocks_of_every_shape():
    """1 x 1, 2 x 1, 1 x 2 and 2 x 2 block pairs, lightly damped pairs included, against SciPy."""
    rng = np.random.default_rng(6)
    for n1, n2, p1, p2 in ((1, 2, 0, 1), (2, 1, 1, 0), (2, 2, 1, 1), (9, 6, 3, 2), (14, 14, 6, 6), (14, 3, 6, 0)):
        for damping in (1.0, 1e-3):
            T1 = quasi_triangular(rng, n1, p1)
            T2 = quasi_triangular(rng, n2, p2)
            for T in (T1, T2):
                T -= np.diag(np.diag(T)) + damping * np.eye(T.shape[0])    # real parts -damping
            Q = rng.standard_normal((n1, n2))
            X, info = kernels._sylvester(T1, T2, Q)
            assert info == 0
            ref = sla.solve_sylvester(T1, T2.T, -Q)
            assert np.abs(X - ref).max() <= 1e-12 * np.abs(ref).max()
    T = np.array([[1.0, 2.0], [-0.5, 1.0]])
    _, info = kernels._sylvester(T, -T, np.ones((2, 2)))    # eigenvalues of T1 and -T2 meet
    assert info == 1


def test_lyapunov_solve_of_symmetric_right_hand_sides():
    """The symmetric substitution (half the blocks, the rest by transposition) against the general
    Sylvester one and SciPy's Lyapunov solver: filtered halves (a repeated real pole after the Schur
    factor), lightly damped pairs and a lone 1 x 1 block; a singular case is reported."""
    rng = np.random.default_rng(16)
    for n, pairs, damping in ((1, 0, 1.0), (2, 1, 1.0), (3, 1, 1e-3), (9, 3, 1.0), (14, 6, 1e-3), (13, 4, 1.0)):
        T = quasi_triangular(rng, n, pairs)
        T -= np.diag(np.diag(T)) + damping * np.eye(n)
        Tf = np.zeros((n + 2, n + 2))                    # the track filter's states: a I after T
        Tf[:n, :n] = T
        Tf[:n, n:] = rng.standard_normal((n, 2))
        Tf[n:, n:] = -125.0 * np.eye(2)
        for M in (T, Tf):
            G = rng.standard_normal((M.shape[0], 3))
            Q = G @ G.T
            X, info = kernels._lyapunov(M, Q)
            assert info == 0
            assert np.abs(X - X.T).max() <= 1e-15 * np.abs(X).max()       # transposes (2 x 2 diagonal blocks: rounding)
            ref = sla.solve_continuous_lyapunov(M, -Q)
            assert np.abs(X - ref).max() <= 1e-12 * np.abs(ref).max()
            Xs, _ = kernels._sylvester(M, M, Q)
            assert np.abs(X - Xs).max() <= 1e-13 * np.abs(Xs).max()
    _, info = kernels._lyapunov(np.array([[0.0, 1.0], [0.0, -1.0]]), np.eye(2))    # eigenvalue 0: 0 + 0 = 0
    assert info == 1


def test_delay_vectors_by_squaring_for_any_step_pattern():
    """Steps in any order, repeated and zero gaps: each term, by powers of the kernel's e^{T_f dt} (whole
    steps) and by one exponential per delay (any delays), against SciPy's exponential per delay."""
    rng = np.random.default_rng(9)
    n, m, a, dt = 10, 2, -125.0, 1 / 110
    A = rng.standard_normal((n, n)) * 4
    A -= (np.linalg.eigvals(A).real.max() + 0.5) * np.eye(n)
    T, U = sla.schur(A)
    Tf, _ = kernels._augmented_schur(T, U, rng.standard_normal((n, m)), a)
    F, _, _ = kernels._split_exp(fexpm.expm(kernels._augmented_m(T, Tf[:n, n:], a, dt)), n, m)
    b = np.zeros((n + m, 4))
    b[n:, :] = rng.standard_normal((m, 4))
    for ks in ([0, 5, 38, 43], [0, 0, 64, 129], [0, 7, 3, 10], [2, 1, 1, 0]):
        ks = np.array(ks)
        phi = kernels._delay_vectors(F, Tf, b, ks, ks * dt, True)
        direct = kernels._delay_vectors(F, Tf, b, ks, ks * dt, False)
        for i in range(4):
            for j in range(4):
                s = ks[j] - ks[i]
                ref = sla.expm(Tf * s * dt) @ b[:, i] if i < j and s >= 0 else np.zeros(n + m)
                scale = max(np.abs(ref).max(), 1e-300)
                assert np.abs(phi[i, j] - ref).max() <= 1e-11 * scale
                if i < j and s >= 0:
                    assert np.abs(direct[i, j] - ref).max() <= 1e-12 * scale


def test_covariance_rows_equal_the_dense_product():
    rng = np.random.default_rng(10)
    ne, no, p = 6, 4, 5
    L = rng.standard_normal((ne + no, ne + no))
    X = L @ L.T
    Ce, Co = rng.standard_normal((p, ne)), rng.standard_normal((p, no))
    Y = kernels._covariance_rows(Ce, Co, X[:ne, :ne].copy(), X[:ne, ne:].copy(), X[ne:, ne:].copy())
    C = np.hstack([Ce, Co])
    assert np.abs(Y - C @ X @ C.T).max() <= 1e-13 * np.abs(Y).max()
    Y0 = kernels._covariance_rows(Ce, np.zeros((p, 0)), X[:ne, :ne].copy(), np.zeros((ne, 0)), np.zeros((0, 0)))
    assert np.abs(Y0 - Ce @ X[:ne, :ne] @ Ce.T).max() <= 1e-13 * np.abs(Y0).max()


def test_freed_memory_stays_in_the_heap():
    """After the fast evaluator's import, a freed 40 MB block is kept for the next call (glibc only)."""
    import ctypes

    import railopt.fast.evaluator  # noqa: F401  (sets the thresholds)
    from railopt.fast import heap
    if not heap.keep_freed_memory():
        pytest.skip("not glibc, or turned off by RAILOPT_KEEP_FREED_MEMORY")

    class MallInfo2(ctypes.Structure):
        _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                                     "fsmblks", "uordblks", "fordblks", "keepcost")]
    libc = ctypes.CDLL("libc.so.6")
    libc.mallinfo2.restype = MallInfo2
    before = libc.mallinfo2()
    a = np.ones(40 << 17)                       # 40 MB: above glibc's default mmap threshold
    during = libc.mallinfo2()
    del a
    after = libc.mallinfo2()
    assert during.hblkhd - before.hblkhd < (40 << 20)      # not a separate mmap
    assert after.fordblks >= (40 << 20)                     # freed, and still in the heap


def test_output_rows_gathered_and_deduplicated():
    """The compiled row gather equals numpy's fancy indexing; equal rows (in every design) are kept once,
    rows that are zero in every design not at all, rows equal in only some designs twice."""
    rng = np.random.default_rng(3)
    C, D = rng.standard_normal((5, 7, 6)), rng.standard_normal((5, 7, 4))
    idx = np.array([4, 0, 4, 6], dtype=np.int64)
    np.testing.assert_array_equal(kernels.gather_rows(C, D, idx), np.concatenate([C[:, idx], D[:, idx]], axis=2))
    Cg = rng.standard_normal((5, 6, 3))
    Cg[:, 2] = Cg[:, 0]                         # the same row as output 0
    Cg[:, 3] = 0.0                              # zero everywhere
    Cg[:, 4] = Cg[:, 1]
    Cg[2, 4, 1] += 1.0                          # equal to output 1 except in one design
    Cg[:, 5] = 0.0
    Cg[1, 5, 0] = np.nan                        # NaN counts as non-zero
    keep, where = kernels.unique_rows(Cg)
    assert list(keep) == [0, 1, 4, 5]
    assert list(where) == [0, 1, 0, -1, 2, 3]
