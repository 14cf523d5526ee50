"""Real Schur form of a small dense matrix, compiled (the Schur step of :mod:`railopt.fast.kernels`).

``A = U T U^T`` with ``U`` orthogonal and ``T`` quasi-upper-triangular in
Schur canonical form: 1 x 1 blocks for the real eigenvalues and, for each
complex pair ``alpha +- i beta``, a 2 x 2 block ``[[alpha, b], [c, alpha]]``
with ``b c < 0`` (what LAPACK ``dgees`` returns, and what ``dtrevc`` and
``dtrsyl`` expect).  Everything below the first subdiagonal, and the
subdiagonal outside the 2 x 2 blocks, is exactly zero.

The classical algorithm, written for the 10-30 states of one half of a
closed loop, where LAPACK's ``dgees`` spends most of its time in the
overhead of its many small calls:

* reduction to upper Hessenberg form by Householder reflections, accumulated
  into ``U`` (Golub & Van Loan, *Matrix Computations*, 4th ed., Algorithm
  7.4.2);
* Francis double-shift QR steps on the unreduced bottom block, over the whole
  of ``T`` and ``U`` (Algorithm 7.5.2), with the exceptional shifts of
  LAPACK ``dlahqr`` every tenth step without a deflation;
* a subdiagonal entry is set to zero once it is below the unit roundoff times
  its two diagonal neighbours (Section 7.5.1), which is a backward error of
  that size;
* each 2 x 2 block that deflates is put in canonical form by one rotation:
  the standardisation of Bai & Demmel as LAPACK ``dlanv2`` documents it
  (Anderson et al., *LAPACK Users' Guide*, 3rd ed.; the real-eigenvalue
  case splits the block into two 1 x 1 blocks).

:func:`real_schur` reports a failure (``info`` 1) after ``30 max(10, n)``
QR steps without convergence; the caller then uses LAPACK.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["real_schur", "standard_block"]

_EPS = 2.220446049250313e-16        # unit roundoff of binary64 (LAPACK dlamch('P'))
_TINY = 2.2250738585072014e-308      # smallest normal number (dlamch('S'))


@njit(cache=True, nogil=True)
def _hessenberg(H, Z):
    """``H <- Q^T H Q`` upper Hessenberg, ``Z <- Z Q`` (Householder reflections, GVL Algorithm 7.4.2)."""
    n = H.shape[0]
    v = np.zeros(n)
    w = np.zeros(n)
    for k in range(n - 2):
        ss = 0.0
        for i in range(k + 2, n):
            ss += H[i, k] * H[i, k]
        if ss == 0.0:
            continue
        x0 = H[k + 1, k]
        alpha = -math.copysign(math.sqrt(x0 * x0 + ss), x0)      # the new H[k + 1, k]
        v[k + 1] = x0 - alpha
        for i in range(k + 2, n):
            v[i] = H[i, k]
        beta = 2.0 / (v[k + 1] * v[k + 1] + ss)
        H[k + 1, k] = alpha
        for i in range(k + 2, n):
            H[i, k] = 0.0
        for j in range(k + 1, n):             # from the left, rows k+1.., by rows
            w[j] = 0.0
        for i in range(k + 1, n):
            vi = v[i]
            for j in range(k + 1, n):
                w[j] += vi * H[i, j]
        for i in range(k + 1, n):
            f = beta * v[i]
            for j in range(k + 1, n):
                H[i, j] -= f * w[j]
        for M in (H, Z):                      # from the right, columns k+1..
            for i in range(n):
                s = 0.0
                for j in range(k + 1, n):
                    s += M[i, j] * v[j]
                s *= beta
                for j in range(k + 1, n):
                    M[i, j] -= s * v[j]


@njit(cache=True, nogil=True)
def standard_block(a, b, c, d):
    """Schur canonical form of ``[[a, b], [c, d]]`` by one rotation: ``(a, b, c, d, cs, sn)``.

    ``[[a, b], [c, d]]_in = R [[a, b], [c, d]]_out R^T`` with ``R = [[cs, -sn], [sn, cs]]``.  Real
    eigenvalues: ``c`` becomes 0 (upper triangular); a complex pair: ``a = d`` and ``b c < 0``
    (the standardisation documented for LAPACK ``dlanv2``).
    """
    cs = 1.0
    sn = 0.0
    if c == 0.0:
        return a, b, c, d, cs, sn
    if b == 0.0:                                      # swap the two rows and columns
        return d, -c, 0.0, a, 0.0, 1.0
    if a - d == 0.0 and math.copysign(1.0, b) != math.copysign(1.0, c):
        return a, b, c, d, cs, sn
    temp = a - d
    p = 0.5 * temp
    bcmax = max(abs(b), abs(c))
    bcmis = min(abs(b), abs(c)) * math.copysign(1.0, b) * math.copysign(1.0, c)
    scale = max(abs(p), bcmax)
    z = p / scale * p + bcmax / scale * bcmis
    if z >= 4.0 * _EPS:                               # real eigenvalues: triangular
        z = p + math.copysign(math.sqrt(scale) * math.sqrt(z), p)
        a = d + z
        d = d - bcmax / z * bcmis
        tau = math.hypot(c, z)
        return a, b - c, 0.0, d, z / tau, c / tau
    # complex or nearly equal real eigenvalues: make the diagonal equal
    sigma = b + c
    tau = math.hypot(sigma, temp)
    cs = math.sqrt(0.5 * (1.0 + abs(sigma) / tau))
    sn = -(p / (tau * cs)) * math.copysign(1.0, sigma)
    aa = a * cs + b * sn
    bb = -a * sn + b * cs
    cc = c * cs + d * sn
    dd = -c * sn + d * cs
    a = aa * cs + cc * sn
    b = bb * cs + dd * sn
    c = -aa * sn + cc * cs
    d = -bb * sn + dd * cs
    temp = 0.5 * (a + d)
    a = temp
    d = temp
    if c != 0.0:
        if b != 0.0:
            if math.copysign(1.0, b) == math.copysign(1.0, c):      # real after all: triangular
                sab = math.sqrt(abs(b))
                sac = math.sqrt(abs(c))
                p = math.copysign(sab * sac, c)
                tau = 1.0 / math.sqrt(abs(b + c))
                a = temp + p
                d = temp - p
                b = b - c
                c = 0.0
                cs1 = sab * tau
                sn1 = sac * tau
                temp = cs * cs1 - sn * sn1
                sn = cs * sn1 + sn * cs1
                cs = temp
        else:
            b = -c
            c = 0.0
            temp = cs
            cs = -sn
            sn = temp
    return a, b, c, d, cs, sn


@njit(cache=True, nogil=True)
def _reflect3(H, Zt, k, v0, v1, v2, beta, col0, row1):
    """``P = I - beta v v^T`` on rows/columns ``k..k+2``: ``H <- P H P`` (rows from column ``col0``, columns
    down to row ``row1``), ``Z <- Z P`` held as its transpose ``Zt`` (``Zt <- P Zt``)."""
    n = H.shape[0]
    for j in range(col0, n):
        s = (v0 * H[k, j] + v1 * H[k + 1, j] + v2 * H[k + 2, j]) * beta
        H[k, j] -= s * v0
        H[k + 1, j] -= s * v1
        H[k + 2, j] -= s * v2
    for i in range(row1 + 1):
        s = (H[i, k] * v0 + H[i, k + 1] * v1 + H[i, k + 2] * v2) * beta
        H[i, k] -= s * v0
        H[i, k + 1] -= s * v1
        H[i, k + 2] -= s * v2
    for i in range(n):
        s = (Zt[k, i] * v0 + Zt[k + 1, i] * v1 + Zt[k + 2, i] * v2) * beta
        Zt[k, i] -= s * v0
        Zt[k + 1, i] -= s * v1
        Zt[k + 2, i] -= s * v2


@njit(cache=True, nogil=True)
def _reflect2(H, Zt, k, v0, v1, beta, col0, row1):
    """:func:`_reflect3` for a reflection of rows/columns ``k, k+1``."""
    n = H.shape[0]
    for j in range(col0, n):
        s = (v0 * H[k, j] + v1 * H[k + 1, j]) * beta
        H[k, j] -= s * v0
        H[k + 1, j] -= s * v1
    for i in range(row1 + 1):
        s = (H[i, k] * v0 + H[i, k + 1] * v1) * beta
        H[i, k] -= s * v0
        H[i, k + 1] -= s * v1
    for i in range(n):
        s = (Zt[k, i] * v0 + Zt[k + 1, i] * v1) * beta
        Zt[k, i] -= s * v0
        Zt[k + 1, i] -= s * v1


@njit(cache=True, nogil=True)
def _francis_step(H, Zt, l, hi, tr, det):
    """One implicit double-shift QR step on the unreduced block ``l..hi`` (GVL Algorithm 7.5.2): shifts
    the roots of ``s^2 - tr s + det``; the bulge chased down by 3 x 3 reflections, the last one 2 x 2."""
    x = H[l, l] * H[l, l] + H[l, l + 1] * H[l + 1, l] - tr * H[l, l] + det
    y = H[l + 1, l] * (H[l, l] + H[l + 1, l + 1] - tr)
    z = H[l + 1, l] * H[l + 2, l + 1]
    for k in range(l, hi - 1):
        alpha = math.sqrt(x * x + y * y + z * z)
        if alpha != 0.0:
            alpha = -math.copysign(alpha, x)
            v0 = x - alpha
            beta = 2.0 / (v0 * v0 + y * y + z * z)
            _reflect3(H, Zt, k, v0, y, z, beta, max(l, k - 1), min(k + 3, hi))
            if k > l:
                H[k + 1, k - 1] = 0.0
                H[k + 2, k - 1] = 0.0
        x = H[k + 1, k]
        y = H[k + 2, k]
        if k < hi - 2:
            z = H[k + 3, k]
    k = hi - 1
    alpha = math.sqrt(x * x + y * y)
    if alpha != 0.0:
        alpha = -math.copysign(alpha, x)
        v0 = x - alpha
        _reflect2(H, Zt, k, v0, y, 2.0 / (v0 * v0 + y * y), k - 1, hi)
        H[hi, hi - 2] = 0.0


@njit(cache=True, nogil=True)
def real_schur(A):
    """Real Schur form ``A = U T U^T`` (module docstring): returns ``(T, U, info)``, ``info`` 0 on success,
    1 when the QR iteration did not converge within ``30 max(10, n)`` steps (``T``, ``U`` then unusable)."""
    n = A.shape[0]
    H = np.ascontiguousarray(A).copy()
    Z = np.eye(n)
    _hessenberg(H, Z)
    Zt = np.ascontiguousarray(Z.T)          # the QR steps combine columns of U: rows of U^T, contiguous
    info = _qr(H, Zt, 30 * max(10, n))
    return H, np.ascontiguousarray(Zt.T), info


@njit(cache=True, nogil=True)
def _qr(H, Zt, limit):
    """Upper Hessenberg ``H`` to Schur canonical form in place, the transformations accumulated into
    ``Zt`` (the transpose of ``Z``: ``Zt <- Q^T Zt``); returns 0, or 1 after ``limit`` Francis steps
    without convergence."""
    n = H.shape[0]
    hi = n - 1
    its = 0
    steps = 0
    while hi >= 0:
        l = hi                                     # top of the unreduced block that ends at hi
        while l > 0:
            if abs(H[l, l - 1]) <= max(_TINY, _EPS * (abs(H[l - 1, l - 1]) + abs(H[l, l]))):
                H[l, l - 1] = 0.0
                break
            l -= 1
        if l == hi:                                # a real eigenvalue
            hi -= 1
            its = 0
            continue
        if l == hi - 1:                            # a 2 x 2 block: canonical form
            i = hi - 1
            a, b, c, d, cs, sn = standard_block(H[i, i], H[i, hi], H[hi, i], H[hi, hi])
            H[i, i], H[i, hi], H[hi, i], H[hi, hi] = a, b, c, d
            for j in range(hi + 1, n):
                p, q = H[i, j], H[hi, j]
                H[i, j] = cs * p + sn * q
                H[hi, j] = cs * q - sn * p
            for r in range(i):
                p, q = H[r, i], H[r, hi]
                H[r, i] = cs * p + sn * q
                H[r, hi] = cs * q - sn * p
            for r in range(n):
                p, q = Zt[i, r], Zt[hi, r]
                Zt[i, r] = cs * p + sn * q
                Zt[hi, r] = cs * q - sn * p
            hi -= 2
            its = 0
            continue
        steps += 1
        if steps > limit:
            return 1
        its += 1
        if its % 10 == 0:                          # exceptional shift (dlahqr)
            s = abs(H[hi, hi - 1]) + abs(H[hi - 1, hi - 2])
            h = 0.75 * s + H[hi, hi]
            tr = 2.0 * h
            det = h * h - 0.4375 * s * s
        else:                                      # the eigenvalues of the trailing 2 x 2 block
            tr = H[hi - 1, hi - 1] + H[hi, hi]
            det = H[hi - 1, hi - 1] * H[hi, hi] - H[hi - 1, hi] * H[hi, hi - 1]
        _francis_step(H, Zt, l, hi, tr, det)
    return 0
