"""Matrix exponential for compiled kernels: scaling and squaring with Padé approximants.

Higham (2005), "The scaling and squaring method for the matrix exponential
revisited", SIAM J. Matrix Anal. Appl. 26(4): the degree m in {3, 5, 7, 9, 13}
is the smallest whose bound theta_m covers ||A||_1, otherwise m = 13 with
A scaled by 2^-s so that ||A / 2^s||_1 <= theta_13; the result is squared s
times.  Backward error below the unit roundoff for every ||A||, the same
method (without the later norm-estimate refinements) as ``scipy.linalg.expm``.
Quasi-upper-triangular matrices (real Schur forms) are solved by block back
substitution (:func:`_qsolve`, also :func:`qsolve`).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["expm", "solve", "qsolve"]

_THETA = np.array([1.495585217958292e-2, 2.539398330063230e-1, 9.504178996162932e-1,
                   2.097847961257068e0, 5.371920351148152e0])
_B3 = np.array([120., 60., 12., 1.])
_B5 = np.array([30240., 15120., 3360., 420., 30., 1.])
_B7 = np.array([17297280., 8648640., 1995840., 277200., 25200., 1512., 56., 1.])
_B9 = np.array([17643225600., 8821612800., 2075673600., 302702400., 30270240., 2162160., 110880., 3960.,
                90., 1.])
_B13 = np.array([64764752532480000., 32382376266240000., 7771770303897600., 1187353796428800.,
                 129060195264000., 10559470521600., 670442572800., 33522128640., 1323241920., 40840800.,
                 960960., 16380., 182., 1.])


@njit(cache=True, nogil=True)
def _norm1(A):
    """``||A||_1``: the largest column sum of absolute values."""
    best = 0.0
    for j in range(A.shape[1]):
        s = 0.0
        for i in range(A.shape[0]):
            s += abs(A[i, j])
        if s > best:
            best = s
    return best


@njit(cache=True, nogil=True)
def _starts(A):
    """First non-zero column ``lo[i]`` of each row of a quasi-upper-triangular ``A`` (zeros if not such).

    ``A`` is quasi-upper-triangular when every entry below the first
    subdiagonal is zero and no two consecutive subdiagonal entries are
    non-zero (1 x 1 and 2 x 2 diagonal blocks, as a real Schur form); then
    ``lo[i]`` is the first row of the diagonal block holding row ``i``.  For
    any other matrix ``lo`` is all zeros, which makes :func:`_qsolve` the
    dense elimination.
    """
    n = A.shape[0]
    lo = np.empty(n, dtype=np.int64)
    for i in range(n):
        lo[i] = i
        if i > 0 and A[i, i - 1] != 0.0:
            if lo[i - 1] != i - 1:
                return np.zeros(n, dtype=np.int64)
            lo[i] = i - 1
        for j in range(i - 1):
            if A[i, j] != 0.0:
                return np.zeros(n, dtype=np.int64)
    return lo


@njit(cache=True, nogil=True)
def _mm(A, B):
    return np.ascontiguousarray(A) @ np.ascontiguousarray(B)


@njit(cache=True, nogil=True)
def _pade_low(A, b, lo):
    """Padé approximant of degree m = len(b) - 1 (m <= 9): returns (U, V)."""
    n = A.shape[0]
    A2 = _mm(A, A)
    m = b.size - 1
    # even powers up to A^(m-1)
    U0 = np.zeros((n, n))
    V = np.zeros((n, n))
    for i in range(n):
        U0[i, i] = b[1]
        V[i, i] = b[0]
    P = A2
    for k in range(2, m + 1, 2):
        bu = b[k + 1]
        bv = b[k]
        for i in range(n):
            for j in range(lo[i], n):
                U0[i, j] += bu * P[i, j]
                V[i, j] += bv * P[i, j]
        if k + 2 <= m:
            P = _mm(P, A2)
    U = _mm(A, U0)
    return U, V


@njit(cache=True, nogil=True)
def _pade13(A, lo):
    n = A.shape[0]
    b = _B13
    A2 = _mm(A, A)
    A4 = _mm(A2, A2)
    A6 = _mm(A2, A4)
    W1 = np.zeros((n, n))
    W2 = np.zeros((n, n))
    Z1 = np.zeros((n, n))
    Z2 = np.zeros((n, n))
    for i in range(n):                      # the linear combinations in one pass, no temporaries
        for j in range(lo[i], n):
            a2, a4, a6 = A2[i, j], A4[i, j], A6[i, j]
            W1[i, j] = b[13] * a6 + b[11] * a4 + b[9] * a2
            W2[i, j] = b[7] * a6 + b[5] * a4 + b[3] * a2
            Z1[i, j] = b[12] * a6 + b[10] * a4 + b[8] * a2
            Z2[i, j] = b[6] * a6 + b[4] * a4 + b[2] * a2
        W2[i, i] += b[1]
        Z2[i, i] += b[0]
    U = _mm(A, _mm(A6, W1) + W2)
    V = _mm(A6, Z1) + Z2
    return U, V


@njit(cache=True, nogil=True)
def _qsolve(A, B, lo, structured):
    """``A^-1 B`` for ``A`` with the block structure ``lo`` of :func:`_starts`.

    ``structured``: ``B`` has that structure too (so has the result), and the
    zero blocks of its rows are skipped; otherwise ``B`` is dense.

    Block back substitution from the last row: a 1 x 1 block is a division,
    a 2 x 2 block is eliminated with partial pivoting.  This is what Gaussian
    elimination with partial pivoting does on such an ``A`` (each column has
    at most one entry below the diagonal), without the dense sweeps.  Dense
    ``A`` (``lo`` all zeros): :func:`solve`.
    """
    n = A.shape[0]
    if n > 0 and lo[n - 1] == 0 and n > 2:
        return solve(A, B)
    m = B.shape[1]
    X = B.copy()
    i = n - 1
    while i >= 0:
        i0 = lo[i]
        for r in range(i0, i + 1):
            for k in range(i + 1, n):
                f = A[r, k]
                if f != 0.0:
                    for j in range(lo[k] if structured else 0, m):
                        X[r, j] -= f * X[k, j]
        if i0 == i:
            inv = 1.0 / A[i, i]
            for j in range(i0 if structured else 0, m):
                X[i, j] *= inv
        else:
            a00, a01, a10, a11 = A[i0, i0], A[i0, i], A[i, i0], A[i, i]
            r0, r1 = i0, i
            if abs(a10) > abs(a00):
                a00, a01, a10, a11 = a10, a11, a00, a01
                r0, r1 = i, i0
            f = a10 / a00
            d = a11 - f * a01
            for j in range(i0 if structured else 0, m):
                x0 = X[r0, j]
                x1 = (X[r1, j] - f * x0) / d
                X[i0, j] = (x0 - a01 * x1) / a00
                X[i, j] = x1
        i = i0 - 1
    return X


@njit(cache=True, nogil=True)
def solve(A, B):
    """``A^-1 B`` by Gaussian elimination with partial pivoting (small dense ``A``)."""
    n = A.shape[0]
    M = A.copy()
    X = B.copy()
    m = X.shape[1]
    for k in range(n):
        p = k
        big = abs(M[k, k])
        for i in range(k + 1, n):
            if abs(M[i, k]) > big:
                big = abs(M[i, k])
                p = i
        if p != k:
            for j in range(n):
                M[k, j], M[p, j] = M[p, j], M[k, j]
            for j in range(m):
                X[k, j], X[p, j] = X[p, j], X[k, j]
        piv = M[k, k]
        for i in range(k + 1, n):
            f = M[i, k] / piv
            if f != 0.0:
                for j in range(k + 1, n):
                    M[i, j] -= f * M[k, j]
                for j in range(m):
                    X[i, j] -= f * X[k, j]
    for k in range(n - 1, -1, -1):          # row by row, the inner loops along the rows of X
        for i in range(k + 1, n):
            f = M[k, i]
            if f != 0.0:
                for j in range(m):
                    X[k, j] -= f * X[i, j]
        inv = 1.0 / M[k, k]
        for j in range(m):
            X[k, j] *= inv
    return X


@njit(cache=True, nogil=True)
def expm(A):
    """``e^A`` of a real square matrix (Higham 2005, Algorithm 2.3).

    A quasi-upper-triangular ``A`` (a real Schur form, or a block triangular
    matrix built on one) keeps its structure in every power, in the Padé
    pair and in ``e^A``; the Padé solve ``(V - U)^-1 (V + U)`` is then a
    block back substitution (:func:`_starts`, :func:`_qsolve`) instead of a
    dense elimination, the same arithmetic on the non-zero entries.  The
    products stay dense (BLAS): at these sizes a loop over the non-zero
    blocks, a sixth of the flops, was measured slower.
    """
    return _expm(A, _starts(A))


@njit(cache=True, nogil=True)
def _expm(A, lo):
    """:func:`expm` for the block structure ``lo`` (:func:`_starts`; all zeros: dense)."""
    n = A.shape[0]
    if n == 0:
        return np.zeros((0, 0))
    nrm = _norm1(A)
    s = 0
    if nrm <= _THETA[0]:
        U, V = _pade_low(A, _B3, lo)
    elif nrm <= _THETA[1]:
        U, V = _pade_low(A, _B5, lo)
    elif nrm <= _THETA[2]:
        U, V = _pade_low(A, _B7, lo)
    elif nrm <= _THETA[3]:
        U, V = _pade_low(A, _B9, lo)
    else:
        if nrm > _THETA[4]:
            s = max(0, int(math.ceil(math.log2(nrm / _THETA[4]))))
        U, V = _pade13(A * (0.5 ** s), lo)
    R = _qsolve(V - U, V + U, lo, True)
    for _ in range(s):
        R = _mm(R, R)
    return R


@njit(cache=True, nogil=True)
def qsolve(A, B, structured):
    """``A^-1 B`` exploiting a quasi-upper-triangular ``A`` (:func:`_qsolve`; dense ``A``: :func:`solve`).

    ``structured``: ``B`` is quasi-upper-triangular with the same diagonal
    blocks as ``A`` (for instance the identity).
    """
    return _qsolve(A, B, _starts(A), structured)
