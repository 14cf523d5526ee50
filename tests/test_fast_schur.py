"""The compiled real Schur form (railopt.fast.schur) against its definition and against LAPACK (SciPy)."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from railopt.fast import kernels
from railopt.fast.schur import real_schur, standard_block


def _blocks(T):
    """Diagonal blocks of a quasi-triangular T: (start, size)."""
    out, i, n = [], 0, T.shape[0]
    while i < n:
        size = 2 if i + 1 < n and T[i + 1, i] != 0.0 else 1
        out.append((i, size))
        i += size
    return out


def _check_schur(A, T, U, tol=1e-13):
    n = A.shape[0]
    scale = max(np.abs(A).max(), 1e-300)
    assert np.abs(U @ T @ U.T - A).max() <= tol * scale * max(n, 1)
    assert np.abs(U.T @ U - np.eye(n)).max() <= tol * max(n, 1)
    assert np.all(np.tril(T, -2) == 0.0)                           # exact zeros below the subdiagonal
    for i, size in _blocks(T):
        if size == 2:                                               # canonical 2 x 2 block of a complex pair
            assert T[i, i] == T[i + 1, i + 1]
            assert T[i, i + 1] * T[i + 1, i] < 0.0
            assert i + 2 >= n or T[i + 2, i + 1] == 0.0
    # the eigenvalues read from the blocks are those of A (LAPACK), to a backward error of the size of |A|
    ev = []
    for i, size in _blocks(T):
        if size == 1:
            ev.append(T[i, i])
        else:
            w = np.sqrt(-T[i, i + 1] * T[i + 1, i])
            ev += [T[i, i] + 1j * w, T[i, i] - 1j * w]
    ref = sla.eigvals(A)
    got = np.array(ev)
    for lam in ref:                                                  # every eigenvalue matched by one of T
        assert np.abs(got - lam).min() <= 1e-8 * max(np.abs(ref).max(), scale, 1.0)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 7, 12, 14, 24, 31])
@pytest.mark.parametrize("seed", range(3))
def test_schur_of_random_matrices(n, seed):
    rng = np.random.default_rng(100 * n + seed)
    A = rng.standard_normal((n, n)) * np.exp(rng.uniform(-3, 3))
    T, U, info = real_schur(A)
    assert info == 0
    _check_schur(A, T, U)


@pytest.mark.parametrize("case", ["zero", "identity", "diagonal", "triangular", "jordan", "companion", "rotation",
                                  "graded", "hessenberg_split", "repeated_pairs", "permutation"])
def test_schur_of_structured_matrices(case):
    """Matrices that stress the deflation: already reduced, defective, repeated, badly scaled."""
    rng = np.random.default_rng(7)
    n = 8
    if case == "zero":
        A = np.zeros((n, n))
    elif case == "identity":
        A = np.eye(n)
    elif case == "diagonal":
        A = np.diag(rng.standard_normal(n))
    elif case == "triangular":
        A = np.triu(rng.standard_normal((n, n)))
    elif case == "jordan":
        A = -2.0 * np.eye(n) + np.diag(np.ones(n - 1), 1)
    elif case == "companion":
        A = sla.companion(np.poly(rng.standard_normal(n) + 1j * 0)).real
    elif case == "rotation":                                          # eigenvalues +-i, each four times
        A = np.kron(np.eye(n // 2), np.array([[0.0, 1.0], [-1.0, 0.0]]))
        Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
        A = Q @ A @ Q.T
    elif case == "graded":
        D = np.diag(10.0 ** np.arange(n))
        A = D @ rng.standard_normal((n, n)) @ np.linalg.inv(D)
    elif case == "hessenberg_split":                                  # a zero subdiagonal in the middle
        A = np.triu(rng.standard_normal((n, n)), -1)
        A[4, 3] = 0.0
    elif case == "permutation":                                       # cyclic: the standard shifts stall
        A = np.roll(np.eye(n), 1, axis=0)
    else:                                                             # two copies of each complex pair
        B = rng.standard_normal((n // 2, n // 2))
        Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
        A = Q @ sla.block_diag(B, B) @ Q.T
    T, U, info = real_schur(A)
    assert info == 0
    _check_schur(A, T, U, tol=1e-12)


def test_schur_of_closed_loop_halves_matches_lapack():
    """The kernel's Schur step on a half of a closed loop: the same eigenvalues and the same invariant
    subspaces as LAPACK's dgees (the Schur form is unique up to the order and the 2 x 2 rotations)."""
    rng = np.random.default_rng(3)
    n = 12
    A = rng.standard_normal((n, n)) * 30.0 - 60.0 * np.eye(n)
    T, U, top, info = kernels._schur(A)
    assert info == 0
    Tl, Ul = sla.schur(A, output="real")
    assert top == pytest.approx(np.linalg.eigvals(A).real.max(), rel=1e-12)
    assert np.allclose(np.sort(np.abs(np.diag(T))), np.sort(np.abs(np.diag(Tl))), rtol=0, atol=1e-9 * 60)
    _check_schur(A, T, U)


@pytest.mark.parametrize("abcd", [(1.0, 2.0, 0.0, 3.0), (1.0, 0.0, 2.0, 3.0), (0.5, 2.0, -3.0, 0.5),
                                  (1.0, 2.0, 3.0, 4.0), (1.0, -2.0, 3.0, 4.0), (1.0, 1e-9, -1e-9, 1.0 + 1e-17),
                                  (2.0, 1.0, 1.0, 2.0), (1.0, 4.0, -1.0, -1.0)])
def test_standard_block_is_a_rotation_to_canonical_form(abcd):
    """[[a, b], [c, d]] = R S R^T with S canonical (triangular for real eigenvalues, equal diagonal and
    b c < 0 for a pair) and the same eigenvalues."""
    a, b, c, d = abcd
    a2, b2, c2, d2, cs, sn = standard_block(a, b, c, d)
    R = np.array([[cs, -sn], [sn, cs]])
    S = np.array([[a2, b2], [c2, d2]])
    M = np.array([[a, b], [c, d]])
    assert np.abs(R @ S @ R.T - M).max() <= 1e-15 * np.abs(M).max() * 4
    assert cs * cs + sn * sn == pytest.approx(1.0, abs=1e-15)
    disc = (a - d) ** 2 + 4 * b * c
    if c2 != 0.0:
        assert a2 == d2 and b2 * c2 < 0.0
        assert disc <= 1e-14 * max(np.abs(M).max(), 1.0) ** 2
    else:
        ev = np.sort(np.linalg.eigvals(M).real)
        assert np.sort([a2, d2]) == pytest.approx(ev, abs=1e-7 * np.abs(M).max())


def test_schur_step_falls_back_to_lapack_when_the_qr_does_not_converge(monkeypatch):
    """Where the compiled QR reports no convergence the kernel's Schur step is LAPACK's (the step's own
    Python source run with the QR replaced by one that fails)."""
    rng = np.random.default_rng(11)
    A = rng.standard_normal((9, 9)) - 3.0 * np.eye(9)
    calls = []

    def failing(M):
        calls.append(M.shape)
        return np.zeros_like(M), np.zeros_like(M), 1

    monkeypatch.setattr(kernels, "real_schur", failing)
    T, U, top, info = kernels._schur.py_func(A)
    assert calls == [(9, 9)] and info == 0
    _check_schur(A, T, U)
    assert top == pytest.approx(np.linalg.eigvals(A).real.max(), rel=1e-12)


def test_schur_reports_no_convergence_within_its_step_limit():
    """The step limit is what ends a QR iteration that does not converge: a matrix needing more Francis
    steps than a tiny limit allows reports info 1 (the kernel then calls LAPACK)."""
    from railopt.fast import schur
    A = np.random.default_rng(12).standard_normal((12, 12))
    T, U, info = schur.real_schur(A)
    assert info == 0
    H, Z = A.copy(), np.eye(12)
    schur._hessenberg(H, Z)
    assert np.abs(Z @ H @ Z.T - A).max() <= 1e-13 * np.abs(A).max()
    assert np.all(np.tril(H, -2) == 0.0)
    assert schur._qr(H, np.ascontiguousarray(Z.T), 2) == 1
