"""Matrix exponential for compiled kernels: scaling and squaring with Padé approximants.

Higham (2005), "The scaling and squaring method for the matrix exponential
revisited", SIAM J. Matrix Anal. Appl. 26(4): the degree m in {3, 5, 7, 9, 13}
is the smallest whose bound theta_m covers ||A||_1, otherwise m = 13 with
A scaled by 2^-s so that ||A / 2^s||_1 <= theta_13; the result is squared s
times.  Backward error below the unit roundoff for every ||A||, the same
method (without the later norm-estimate refinements) as ``scipy.linalg.expm``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["expm", "solve"]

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
def _mm(A, B):
    return np.ascontiguousarray(A) @ np.ascontiguousarray(B)


@njit(cache=True, nogil=True)
def _norm1(A):
    n = A.shape[0]
    best = 0.0
    for j in range(n):
        s = 0.0
        for i in range(n):
            s += abs(A[i, j])
        if s > best:
            best = s
    return best


@njit(cache=True, nogil=True)
def _pade_low(A, b):
    """Padé approximant of degree m = len(b) - 1 (m <= 9): returns (U, V)."""
    n = A.shape[0]
    A2 = _mm(A, A)
    m = b.size - 1
    # even powers up to A^(m-1)
    U0 = np.zeros((n, n))
    V = np.zeros((n, n))
    P = np.eye(n)
    for k in range(0, m + 1, 2):
        U0 += b[k + 1] * P
        V += b[k] * P
        if k + 2 <= m:
            P = _mm(P, A2)
    U = _mm(A, U0)
    return U, V


@njit(cache=True, nogil=True)
def _pade13(A):
    n = A.shape[0]
    b = _B13
    A2 = _mm(A, A)
    A4 = _mm(A2, A2)
    A6 = _mm(A2, A4)
    W1 = np.empty((n, n))
    W2 = np.empty((n, n))
    Z1 = np.empty((n, n))
    Z2 = np.empty((n, n))
    for i in range(n):                      # the linear combinations in one pass, no temporaries
        for j in range(n):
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
    """``e^A`` of a real square matrix (Higham 2005, Algorithm 2.3)."""
    n = A.shape[0]
    if n == 0:
        return np.zeros((0, 0))
    nrm = _norm1(A)
    s = 0
    if nrm <= _THETA[0]:
        U, V = _pade_low(A, _B3)
    elif nrm <= _THETA[1]:
        U, V = _pade_low(A, _B5)
    elif nrm <= _THETA[2]:
        U, V = _pade_low(A, _B7)
    elif nrm <= _THETA[3]:
        U, V = _pade_low(A, _B9)
    else:
        if nrm > _THETA[4]:
            s = max(0, int(math.ceil(math.log2(nrm / _THETA[4]))))
        U, V = _pade13(A * (0.5 ** s))
    R = solve(V - U, V + U)
    for _ in range(s):
        R = _mm(R, R)
    return R

