"""Compiled kernels of the fast evaluator (numba; the caller runs them on threads over the population).

The closed loop of one design, ``x' = A x + B v`` with ``v`` the track
velocities at the four wheelsets, is handled in an orthogonal basis that the
caller chooses (:mod:`railopt.fast.symmetry`): either the bounce/pitch basis,
in which ``A`` is block diagonal with an even and an odd half (thesis 5.1.1,
Table 5.1), or the identity (one half holding everything, the other empty).
Each basis vector has at most two non-zero entries, given as index pairs and
weights, so the change of basis is done here entry by entry.

For each half ``h`` with ``n`` states and ``m`` track inputs, everything is
computed in the coordinates of the real Schur form ``A_h = U T U^T`` (compiled
Francis QR, :mod:`railopt.fast.schur`, LAPACK ``dgees`` where it does not
converge; one factorisation per half and design):

* stochastic track (Eq. 3.99): the half filtered by the 20 Hz low-pass,
  ``A_f = [[A_h, B_h], [0, a I]]``, is block upper triangular (cascade), so its
  real Schur form follows from that of ``A_h`` alone:
  ``A_f = U_f T_f U_f^T`` with ``U_f = diag(U, I)``, ``T_f = [[T, U^T B_h], [0, a I]]``.
  The white-input columns ``b_j`` live on the filter states, which ``U_f``
  leaves alone, so the right-hand side ``Q' = U_f^T Q U_f`` is formed directly
  from the delayed-input cross terms ``e^{T_f d} b_i`` (by powers of
  ``e^{T_f dt}``, one exponential of the quasi-triangular ``T_f dt``, formed
  by repeated squaring, when the delays are whole multiples of the gradient
  step ``dt``, otherwise one ``expm`` per delay),
  and the covariance blocks solve
  ``T_f,h X'_hk + X'_hk T_f,k^T + Q'_hk = 0`` by compiled Bartels–Stewart back
  substitution (:func:`_sylvester`; the symmetric one, :func:`_lyapunov`, for
  the two diagonal blocks); ``Y = (C U_f) X' (C U_f)^T``;
* gradient (Eq. 3.89): exact zero-order hold of ``[U^T x; v]`` driven by the
  piecewise-constant track acceleration.  One exponential of

      M = [[T, U^T B_h, U^T B_h, 0], [0, a I, 0, 0], [0, 0, 0, I], [0, 0, 0, 0]] dt

  gives the ZOH pair ``Phi, Gamma`` (rows x, v; columns x, v and a), because
  that sub-system is closed under M (block-triangular structure); its
  leading block (rows/columns x, f) is ``T_f dt``.  It is formed only for a
  design whose record is stepped by ``Phi`` (see below).

Where the eigenvectors of ``T`` (LAPACK ``dtrevc``) are well conditioned the
gradient record is stepped mode by mode, ``xi <- D xi + G a`` in the
coordinates ``xi = V^-1 (x - S v)`` (:func:`_modal_record`, O(n) per step
instead of O(n^2)); a design whose rounding estimate is too large is stepped
by ``Phi, Gamma``.  The recursion stops as soon as a bound shows that no later
sample can reach the peak found so far (exact, see :func:`phase_gradient`):
mode by mode where the eigenvectors are well conditioned, otherwise from a
Lyapunov function (:func:`_decay_data`).  Each
design is first balanced by an exact diagonal similarity (:func:`_balance`).
The kernels release the GIL and work on a range of designs, so that the
caller spreads a population over threads.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .expm import _norm1, expm, qsolve, solve
from .lapack import from_f, schur_f, to_f, trevc_f, trsyl_f
from .schur import real_schur

__all__ = ["phase_stochastic", "phase_gradient", "refine_peak_1d"]

#: info codes (RESIDUAL: the covariance solution failed the relative Lyapunov residual check)
OK, SCHUR_FAILED, SYLVESTER_FAILED, UNSTABLE, SKIPPED, NONFINITE, RESIDUAL = 0, 1, 2, 3, 4, 5, 6


@njit(cache=True, nogil=True)
def spread_peaks(peaks_u, where, info):
    """The gradient peak of every output from those of the distinct rows (``where[o]``: its row among
    them, -1 for a zero row: peak 0), NaN for a design not computed (``info`` not OK)."""
    P, p = info.shape[0], where.shape[0]
    peaks = np.zeros((P, p))
    for d in range(P):
        if info[d] != OK:
            peaks[d, :] = np.nan
            continue
        for o in range(p):
            if where[o] >= 0:
                peaks[d, o] = peaks_u[d, where[o]]
    return peaks


@njit(cache=True, nogil=True)
def zero_designs(flat, offsets, sizes, lo, hi):
    """Zero designs ``lo:hi`` of the design-major arrays laid out in ``flat`` (array ``k`` from
    ``offsets[k]``, ``sizes[k]`` numbers per design): the scratch of a span, zeroed by its own thread."""
    for k in range(offsets.shape[0]):
        for i in range(offsets[k] + lo * sizes[k], offsets[k] + hi * sizes[k]):
            flat[i] = 0.0


@njit(cache=True, nogil=True)
def route_counts(info, kind_e, kind_o, odd, modal, steps):
    """Diagnostics of one kernel call: among the designs computed (``info`` OK), those bounded mode by
    mode in both halves (stopping-data kind > 0), those stepped mode by mode in both (kind 2), their
    records kept (``modal``); the gradient steps of all; and the number computed.  ``odd`` False: no
    odd half (``kind_o`` not read, taken as 2)."""
    bound = stepped = records = total = computed = 0
    for d in range(info.shape[0]):
        total += steps[d]
        if info[d] != OK:
            continue
        ko = kind_o[d] if odd else 2
        computed += 1
        bound += kind_e[d] > 0 and ko > 0
        stepped += kind_e[d] == 2 and ko == 2
        records += modal[d]
    return bound, stepped, records, total, computed


@njit(cache=True, nogil=True)
def gather_rows(C, D, idx):
    """``[C, D]`` rows ``idx`` of every design, ``(P, len(idx), n + m)``."""
    P, _, n = C.shape
    m = D.shape[2]
    out = np.empty((P, idx.shape[0], n + m))
    for d in range(P):
        for o in range(idx.shape[0]):
            r = idx[o]
            for j in range(n):
                out[d, o, j] = C[d, r, j]
            for j in range(m):
                out[d, o, n + j] = D[d, r, j]
    return out


@njit(cache=True, nogil=True)
def _same_row(Cg, o, q):
    for d in range(Cg.shape[0]):
        for j in range(Cg.shape[2]):
            if Cg[d, o, j] != Cg[d, q, j]:
                return False
    return True


@njit(cache=True, nogil=True)
def unique_rows(Cg):
    """Distinct rows ``Cg[:, o]`` that are non-zero in some design (equal in every design: one row), in
    order of first appearance, and for each ``o`` the position of its row among them (-1: zero row)."""
    p = Cg.shape[1]
    where = np.full(p, -1, dtype=np.int64)
    keep = np.empty(p, dtype=np.int64)
    nk = 0
    for o in range(p):
        nonzero = False
        for d in range(Cg.shape[0]):
            for j in range(Cg.shape[2]):
                if Cg[d, o, j] != 0.0:
                    nonzero = True
                    break
            if nonzero:
                break
        if not nonzero:
            continue
        for u in range(nk):
            if _same_row(Cg, o, keep[u]):
                where[o] = u
                break
        if where[o] < 0:
            where[o] = nk
            keep[nk] = o
            nk += 1
    return keep[:nk].copy(), where


@njit(cache=True, nogil=True)
def _mm(A, B):
    """Matrix product of C-contiguous operands (one BLAS specialisation for every call site)."""
    return np.ascontiguousarray(A) @ np.ascontiguousarray(B)


@njit(cache=True, nogil=True)
def _t(A):
    """Contiguous transpose."""
    return np.ascontiguousarray(A.T)


@njit(cache=True, nogil=True)
def _balance(A, pidx, pw):
    """Diagonal scaling ``d`` (powers of 2) that balances the rows and columns of ``A``.

    Parlett–Reinsch (as LAPACK ``dgebal``, job 'S'): ``D^-1 A D`` has rows and
    columns of comparable norm, so the exponential and Schur steps see a well
    scaled matrix; powers of 2 make the similarity exact in floating point.
    Basis pairs ``pidx`` (two indices, both weights non-zero) get equal scales,
    so that a mirror symmetry of ``A`` survives the scaling.
    """
    n = A.shape[0]
    M = np.abs(A)
    d = np.ones(n)
    for sweep in range(40):
        done = True
        for i in range(n):
            c = 0.0
            r = 0.0
            for j in range(n):
                if j != i:
                    c += M[j, i]
                    r += M[i, j]
            if c == 0.0 or r == 0.0:
                continue
            g = r / 2.0
            f = 1.0
            tot = c + r
            while c < g and f < 1e150:
                f *= 2.0
                c *= 4.0
            g = r * 2.0
            while c > g and f > 1e-150:
                f /= 2.0
                c /= 4.0
            if (c + r) / f < 0.95 * tot:
                done = False
                d[i] *= f
                for j in range(n):
                    M[i, j] /= f
                    M[j, i] *= f
        if done:
            break
    for r in range(pidx.shape[0]):
        if pw[r, 0] != 0.0 and pw[r, 1] != 0.0 and pidx[r, 0] != pidx[r, 1]:
            d[pidx[r, 1]] = d[pidx[r, 0]]
    return d


@njit(cache=True, nogil=True)
def _scaled(Ad, Bd, Csd, Cgd, d):
    """``D^-1 A D``, ``D^-1 B`` and output rows ``[C D, C_v]`` for the scaling ``d``."""
    n = Ad.shape[0]
    As = np.empty_like(Ad)
    Bs = np.empty_like(Bd)
    Cs = Csd.copy()
    Cg = Cgd.copy()
    for i in range(n):
        for j in range(n):
            As[i, j] = Ad[i, j] * (d[j] / d[i])
        for j in range(Bd.shape[1]):
            Bs[i, j] = Bd[i, j] / d[i]
        for o in range(Cs.shape[0]):
            Cs[o, i] *= d[i]
        for o in range(Cg.shape[0]):
            Cg[o, i] *= d[i]
    return As, Bs, Cs, Cg


@njit(cache=True, nogil=True)
def _transform(M, ridx, rw, cidx, cw):
    """``T_r^T M T_c`` for sparse bases (each column: two indices and weights)."""
    nr = ridx.shape[0]
    nc = cidx.shape[0]
    out = np.zeros((nr, nc))
    for r in range(nr):
        for a in range(2):
            wa = rw[r, a]
            if wa == 0.0:
                continue
            ia = ridx[r, a]
            for c in range(nc):
                acc = 0.0
                for b in range(2):
                    wb = cw[c, b]
                    if wb != 0.0:
                        acc += wb * M[ia, cidx[c, b]]
                out[r, c] += wa * acc
    return out


@njit(cache=True, nogil=True)
def _rows_transform(C, off, sidx, sw, iidx, iw):
    """``[C_x T_s, C_v T_i]`` for output rows ``C = [C_x, C_v]`` (``C_v`` starts at column ``off``)."""
    p = C.shape[0]
    ns = sidx.shape[0]
    ni = iidx.shape[0]
    out = np.zeros((p, ns + ni))
    for o in range(p):
        for r in range(ns):
            acc = 0.0
            for a in range(2):
                if sw[r, a] != 0.0:
                    acc += sw[r, a] * C[o, sidx[r, a]]
            out[o, r] = acc
        for c in range(ni):
            acc = 0.0
            for b in range(2):
                if iw[c, b] != 0.0:
                    acc += iw[c, b] * C[o, off + iidx[c, b]]
            out[o, ns + c] = acc
    return out


@njit(cache=True, nogil=True)
def _input_weights(iidx, iw, a):
    """Filter-state coefficients of the four white inputs in one half: ``G[c, j]``."""
    m = iidx.shape[0]
    G = np.zeros((m, 4))
    for c in range(m):
        for b in range(2):
            if iw[c, b] != 0.0:
                G[c, iidx[c, b]] += -a * iw[c, b]
    return G


@njit(cache=True, nogil=True)
def _schur(Ah):
    """Real Schur form ``A = U T U^T`` in canonical form; returns ``T, U, max Re(eig), info``.

    Compiled Francis QR (:func:`railopt.fast.schur.real_schur`); LAPACK ``dgees`` where that
    does not converge.
    """
    n = Ah.shape[0]
    if n == 0:
        return np.zeros((0, 0)), np.zeros((0, 0)), -np.inf, 0
    T, U, info = real_schur(Ah)
    if info == 0:
        top = -np.inf
        for i in range(n):                 # canonical form: Re of a pair on both diagonal entries
            top = max(top, T[i, i])
        return T, U, top, 0
    af = to_f(Ah)
    vsf = np.empty((n, n))
    wr = np.empty(n)
    wi = np.empty(n)
    work = np.empty(12 * n + 64)
    info = schur_f(af, vsf, wr, wi, work)
    return from_f(af), from_f(vsf), wr.max(), info


@njit(cache=True, nogil=True)
def _augmented_schur(T, U, Bh, a):
    """Schur pair of the filtered half ``[[A_h, B_h], [0, a I]]`` from that of ``A_h``."""
    n = T.shape[0]
    m = Bh.shape[1]
    Tf = np.zeros((n + m, n + m))
    Uf = np.zeros((n + m, n + m))
    Tf[:n, :n] = T
    Tf[:n, n:] = _mm(_t(U), Bh)
    Uf[:n, :n] = U
    for c in range(m):
        Tf[n + c, n + c] = a
        Uf[n + c, n + c] = 1.0
    return Tf, Uf


@njit(cache=True, nogil=True)
def _blocks(T):
    """Start of the diagonal block (1 x 1 or 2 x 2) of a quasi-triangular ``T`` holding each row."""
    n = T.shape[0]
    start = np.empty(n, dtype=np.int64)
    i = 0
    while i < n:
        start[i] = i
        if i + 1 < n and T[i + 1, i] != 0.0:
            start[i + 1] = i
            i += 2
        else:
            i += 1
    return start


@njit(cache=True, nogil=True, inline="always")
def _solve2(a00, a01, a10, a11, r0, r1):
    """``[[a00, a01], [a10, a11]]^-1 [r0, r1]`` by elimination with partial pivoting; ``ok`` False if singular."""
    if abs(a10) > abs(a00):
        a00, a01, a10, a11 = a10, a11, a00, a01
        r0, r1 = r1, r0
    if a00 == 0.0:
        return 0.0, 0.0, False
    f = a10 / a00
    d = a11 - f * a01
    if d == 0.0:
        return 0.0, 0.0, False
    x1 = (r1 - f * r0) / d
    x0 = (r0 - a01 * x1) / a00
    return x0, x1, np.isfinite(x0) and np.isfinite(x1)


@njit(cache=True, nogil=True)
def _solve4(K, r):
    """Solve the 4 x 4 system ``K x = r`` in place by elimination with partial pivoting (fixed trip counts,
    which the compiler unrolls); False if a pivot vanishes."""
    for c in range(4):
        p = c
        big = abs(K[c, c])
        for i in range(c + 1, 4):
            if abs(K[i, c]) > big:
                big = abs(K[i, c])
                p = i
        if big == 0.0 or not np.isfinite(big):
            return False
        if p != c:
            for j in range(4):
                K[c, j], K[p, j] = K[p, j], K[c, j]
            r[c], r[p] = r[p], r[c]
        inv = K[c, c]
        for i in range(c + 1, 4):
            f = K[i, c] / inv
            for j in range(c, 4):
                K[i, j] -= f * K[c, j]
            r[i] -= f * r[c]
    for c in range(3, -1, -1):
        acc = r[c]
        for j in range(c + 1, 4):
            acc -= K[c, j] * r[j]
        r[c] = acc / K[c, c]
    return True


@njit(cache=True, nogil=True)
def _substitution(T1, T2, Qp, symmetric):
    """``X'`` with ``T1 X' + X' T2^T + Q' = 0`` for quasi-triangular ``T1``, ``T2`` (Schur coordinates).

    Bartels–Stewart back substitution by block rows of ``T1`` (from the last):
    the row panel's right-hand side ``R`` is updated by one product with the
    rows already solved, then the blocks of the row are solved from the last
    column block on, each a 1, 2 or 4 unknown system (2 x 2 diagonal blocks
    of the real Schur forms), and each solved block is removed from the
    columns of ``R`` still to come (``R[:, :j0] -= X[I, J] T2[:j0, J]^T``,
    along rows of ``T2^T``).  The 2-unknown systems are eliminated in closed
    form with partial pivoting, the 4-unknown ones (Kronecker form of
    ``T1_II X + X T2_JJ^T``) by :func:`_solve4`.  Returns ``(X', info)``,
    info 1 where a small system is singular (eigenvalues of ``T1`` and
    ``-T2`` meet).

    ``symmetric``: ``T1 = T2`` and ``Q'`` symmetric (a Lyapunov equation, :func:`_lyapunov`), so ``X'``
    is symmetric: each block row is solved only up to its diagonal block, the blocks after it being the
    transposes of blocks solved before (their terms enter the panel's right-hand side), about half the
    work.
    """
    n1 = T1.shape[0]
    n2 = T2.shape[0]
    X = np.zeros((n1, n2))
    if n1 == 0 or n2 == 0:
        return X, 0
    b1 = _blocks(T1)
    b2 = _blocks(T2)
    T2T = np.ascontiguousarray(T2.T)
    K = np.empty((4, 4))
    r = np.empty(4)
    R = np.empty((2, n2))
    i_end = n1
    while i_end > 0:
        i0 = b1[i_end - 1]
        si = i_end - i0
        R0 = R[0]                                 # R = -Q[I, :] - T1[I, I_end:] X[I_end:, :]
        R1 = R[1]
        Q0 = Qp[i0]
        Q1 = Qp[i_end - 1]
        w = i_end if symmetric else n2            # symmetric: columns up to block I, and - X[I, I_end:] T2[:, I_end:]^T
        for j in range(w):
            R0[j] = -Q0[j]
            R1[j] = -Q1[j]
        for k in range(i_end, n1):
            for term in range(2 if symmetric else 1):      # T1[I, k] X[k, :], then X[I, k] T2[:, k]^T
                a0 = T1[i0, k] if term == 0 else X[i0, k]
                a1 = (T1[i_end - 1, k] if term == 0 else X[i_end - 1, k]) if si == 2 else 0.0
                u = X[k] if term == 0 else T2T[k]
                for j in range(w):
                    R0[j] -= a0 * u[j]
                    R1[j] -= a1 * u[j]
        j_end = w
        while j_end > 0:
            j0 = b2[j_end - 1]
            sj = j_end - j0
            if si == 1 and sj == 1:
                den = T1[i0, i0] + T2[j0, j0]
                if den == 0.0:
                    return X, 1
                X[i0, j0] = R[0, j0] / den
            elif sj == 1:                         # (T1_II + t I) x = r
                t = T2[j0, j0]
                x0, x1, ok = _solve2(T1[i0, i0] + t, T1[i0, i0 + 1], T1[i0 + 1, i0], T1[i0 + 1, i0 + 1] + t,
                                     R[0, j0], R[1, j0])
                if not ok:
                    return X, 1
                X[i0, j0] = x0
                X[i0 + 1, j0] = x1
            elif si == 1:                         # x (T2_JJ^T + t I) = r, i.e. (T2_JJ + t I) x^T = r^T
                t = T1[i0, i0]
                x0, x1, ok = _solve2(T2[j0, j0] + t, T2[j0, j0 + 1], T2[j0 + 1, j0], T2[j0 + 1, j0 + 1] + t,
                                     R[0, j0], R[0, j0 + 1])
                if not ok:
                    return X, 1
                X[i0, j0] = x0
                X[i0, j0 + 1] = x1
            else:                                 # unknowns x[a, b] -> index 2 a + b
                a00, a01, a10, a11 = T1[i0, i0], T1[i0, i0 + 1], T1[i0 + 1, i0], T1[i0 + 1, i0 + 1]
                c00, c01, c10, c11 = T2[j0, j0], T2[j0, j0 + 1], T2[j0 + 1, j0], T2[j0 + 1, j0 + 1]
                K[0, 0] = a00 + c00
                K[0, 1] = c01
                K[0, 2] = a01
                K[0, 3] = 0.0
                K[1, 0] = c10
                K[1, 1] = a00 + c11
                K[1, 2] = 0.0
                K[1, 3] = a01
                K[2, 0] = a10
                K[2, 1] = 0.0
                K[2, 2] = a11 + c00
                K[2, 3] = c01
                K[3, 0] = 0.0
                K[3, 1] = a10
                K[3, 2] = c10
                K[3, 3] = a11 + c11
                r[0] = R[0, j0]
                r[1] = R[0, j0 + 1]
                r[2] = R[1, j0]
                r[3] = R[1, j0 + 1]
                if not _solve4(K, r):
                    return X, 1
                X[i0, j0] = r[0]
                X[i0, j0 + 1] = r[1]
                X[i0 + 1, j0] = r[2]
                X[i0 + 1, j0 + 1] = r[3]
            for bb in range(sj):                  # R[:, :j0] -= X[I, J] T2[:j0, J]^T
                x0 = X[i0, j0 + bb]
                x1 = X[i_end - 1, j0 + bb] if si == 2 else 0.0
                Tb = T2T[j0 + bb]
                for j in range(j0):
                    R0[j] -= x0 * Tb[j]
                    R1[j] -= x1 * Tb[j]
            j_end = j0
        if symmetric:                             # this row's blocks, transposed into the rows before
            for rr in range(i0, i_end):
                for j in range(i0):
                    X[j, rr] = X[rr, j]
        i_end = i0
    return X, 0


@njit(cache=True, nogil=True)
def _sylvester(T1, T2, Qp):
    """``X'`` with ``T1 X' + X' T2^T + Q' = 0`` (:func:`_substitution`); returns ``(X', info)``."""
    return _substitution(T1, T2, Qp, False)


@njit(cache=True, nogil=True)
def _lyapunov(T, Qp):
    """``X'`` with ``T X' + X' T^T + Q' = 0`` for a symmetric ``Q'`` (:func:`_substitution`, symmetric)."""
    return _substitution(T, T, Qp, True)


#: largest condition estimate ``||V||_1 ||V^-1||_1`` of a half's eigenvector matrix for the modal stopping bound
MODAL_COND = 1e6


#: largest condition estimate for running the gradient record mode by mode
MODAL_STEP_COND = 1e3


@njit(cache=True, nogil=True, inline="always")
def _pair_rates(T, j):
    """``(alpha, beta)`` of the eigenvalues ``alpha +- i beta`` of the 2 x 2 block of ``T`` at ``j``."""
    alpha = 0.5 * (T[j, j] + T[j + 1, j + 1])
    det = T[j, j] * T[j + 1, j + 1] - T[j, j + 1] * T[j + 1, j]
    return alpha, np.sqrt(max(det - alpha * alpha, 0.0))


@njit(cache=True, nogil=True)
def _modal_data(T, Cx, Vi, Wm, pair, Vm, D, dt):
    """Modal form of the stopping bound for one half (Schur coordinates); returns ``(ok, err)``.

    With the eigenvectors ``V`` of ``T`` (LAPACK ``dtrevc``; a complex pair
    ``j, j + 1`` as real and imaginary parts), ``eta = V^-1 e`` and the mode
    amplitudes ``a_j = |eta_j|`` (real mode) or ``sqrt(eta_j^2 + eta_j+1^2)``
    (pair) never grow along ``e' = T e`` (each decays as ``e^{Re(lambda_j) t}``),
    so ``|c_o^T e(t)| <= sum_j w_oj a_j(t_k)`` for every ``t >= t_k``, with
    ``w_oj = |c_o^T v_j|`` or ``|c_o^T (v_j + i v_j+1)|``.  Fills ``Vi = V^-1``,
    ``Wm = w`` and ``pair`` (1: first of a pair, -1: second, 0: real);
    ``err[o]`` bounds the rounding of ``eta`` (times ``max_j a_j``).  ``ok`` is
    0 where ``V`` is too ill-conditioned (:data:`MODAL_COND`), 2 where it is
    conditioned well enough to step the record mode by mode
    (:data:`MODAL_STEP_COND`), else 1.  For that, ``Vm = C_x V`` and ``D``
    holds the one-step map of each mode: ``e^{lambda dt}`` (real) or, for a
    pair ``alpha +- i beta``, ``e^{alpha dt} (cos, sin)(beta dt)`` with
    ``[eta_j; eta_j+1] <- [[c, s], [-s, c]] [eta_j; eta_j+1]``.
    """
    n = T.shape[0]
    p = Cx.shape[0]
    err = np.zeros(p)
    vf = np.zeros((n, n))
    info = trevc_f(to_f(T), vf)
    if info != 0:
        return 0, err
    V = from_f(vf)
    Vi[:, :] = qsolve(V, np.eye(n), True)             # V is quasi-triangular like T
    cond = _norm1(V) * _norm1(Vi)
    if not (cond <= MODAL_COND):
        return 0, err
    for j in range(n):
        pair[j] = 0
    j = 0
    while j < n:
        if j + 1 < n and T[j + 1, j] != 0.0:
            pair[j] = 1
            pair[j + 1] = -1
            j += 2
        else:
            j += 1
    for o in range(p):
        for j in range(n):
            acc = 0.0
            for i in range(n):
                acc += Cx[o, i] * V[i, j]
            Vm[o, j] = acc
    for o in range(p):
        tot = 0.0
        for j in range(n):
            if pair[j] == -1:
                Wm[o, j] = 0.0
                continue
            re = Vm[o, j]
            im = Vm[o, j + 1] if pair[j] == 1 else 0.0
            Wm[o, j] = np.sqrt(re * re + im * im)
            tot += Wm[o, j]
        err[o] = 8.0 * n * cond * 2.3e-16 * tot
    for j in range(n):
        if pair[j] == 1:
            alpha, beta = _pair_rates(T, j)
            r = np.exp(alpha * dt)
            D[j, 0] = r * np.cos(beta * dt)
            D[j, 1] = r * np.sin(beta * dt)
        elif pair[j] == 0:
            D[j, 0] = np.exp(T[j, j] * dt)
            D[j, 1] = 0.0
    if not np.all(np.isfinite(Vm)):
        return 1, err
    return (2 if cond <= MODAL_STEP_COND else 1), err


@njit(cache=True, nogil=True)
def _decay_data(T, Bs, Cg, modal, P, Wm, pair, Vm, D, G, dt):
    """Data of the gradient stopping test for one half, in its Schur coordinates (outputs ``Cg`` on ``[x; v]``).

    ``T = U^T A U`` (quasi-triangular), ``Bs = U^T B``, ``Cg = [C_x U, C_v]``.
    With constant track velocity ``v`` the deviation ``e = x - S v`` from the
    steady state (``S = -T^-1 Bs``) obeys ``e' = T e`` and every later output
    is ``y_ss + c^T e`` with ``y_ss = M v``.  Its bound, ``|c^T e| <= ...``:

    * modal (``modal`` and the eigenvectors well conditioned,
      :func:`_modal_data`): ``P`` receives ``V^-1``, ``g`` the rounding terms;
      where they are conditioned for stepping (kind 2), ``G`` receives the
      input map of the modal recursion (:func:`_modal_input`);
    * otherwise Lyapunov: ``P`` solves ``T^T P + P T = -I`` (the Lyapunov
      matrix of ``A`` in these coordinates), so ``V(e) = e^T P e`` never grows
      and ``|c^T e| <= sqrt(c^T P^-1 c) sqrt(V(e))`` (Cauchy–Schwarz in the P
      norm); ``g_o = c_o^T P^-1 c_o``, ``inf`` where ``P`` is not usable.

    Fills ``P``, ``Wm``, ``pair``, ``Vm``, ``D``, ``G``; returns ``(S, M, g, kind)`` with
    ``kind`` 0 (Lyapunov) or that of :func:`_modal_data`.
    """
    n = T.shape[0]
    m = Bs.shape[1]
    p = Cg.shape[0]
    S = np.zeros((n, m))
    M = np.zeros((p, m))
    g = np.zeros(p)
    if n == 0:
        for o in range(p):
            for c in range(m):
                M[o, c] = Cg[o, c]
        return S, M, g, 0
    S = -qsolve(T, Bs, False)
    Cx = np.ascontiguousarray(Cg[:, :n])
    M = _mm(Cx, S) + Cg[:, n:]
    if modal:
        kind, err = _modal_data(T, Cx, P, Wm, pair, Vm, D, dt)
        if kind == 2:
            _modal_input(T, P, S, pair, D, dt, G)
        if kind > 0:
            return S, M, err, kind
    Tf = to_f(T)
    cf = to_f(-np.eye(n))
    scale, info = trsyl_f(True, False, Tf, Tf, cf)          # T^T X + X T = -I
    Xp = from_f(cf) / scale
    P[:, :] = 0.5 * (Xp + _t(Xp))
    W = solve(P, _t(Cx))                                     # P^-1 c_o in the columns
    ok = info == 0
    for o in range(p):
        acc = 0.0
        for i in range(n):
            acc += Cx[o, i] * W[i, o]
            if not (P[i, i] > 0.0):
                ok = False
        g[o] = acc
        if not (acc >= 0.0) or not np.isfinite(acc):
            ok = False
    if not ok:
        g[:] = np.inf
    return S, M, g, 0


@njit(cache=True, nogil=True)
def _modal_input(T, Vi, S, pair, D, dt, G):
    """``G = (I - D) V^-1 T^-1 S``: the input map of the modal ZOH recursion of one half.

    With constant track acceleration ``a`` over a step, ``e = x - S v`` obeys
    ``e' = T e - S a`` (``T S = -Bs``, ``v' = a``), so exactly
    ``e_{k+1} = e^{T dt} e_k + (I - e^{T dt}) T^-1 S a_k``; in the modal
    coordinates ``xi = V^-1 e`` of :func:`_modal_data` this is
    ``xi_{k+1} = D xi_k + G a_k`` (``D`` the one-step map of each mode).
    ``1 - e^{lambda dt}`` is formed with ``expm1`` (exact for slow modes).
    """
    n = T.shape[0]
    Q = _mm(Vi, qsolve(T, S, False))
    j = 0
    while j < n:
        if pair[j] == 1:
            alpha, beta = _pair_rates(T, j)
            th = beta * dt
            h = np.sin(0.5 * th)
            omc = -np.expm1(alpha * dt) * np.cos(th) + 2.0 * h * h      # 1 - e^{alpha dt} cos(beta dt)
            s = D[j, 1]                                                 # e^{alpha dt} sin(beta dt)
            for c in range(S.shape[1]):
                G[j, c] = omc * Q[j, c] - s * Q[j + 1, c]
                G[j + 1, c] = s * Q[j, c] + omc * Q[j + 1, c]
            j += 2
        else:
            f = -np.expm1(T[j, j] * dt)
            for c in range(S.shape[1]):
                G[j, c] = f * Q[j, c]
            j += 1


@njit(cache=True, nogil=True)
def _augmented_m(Ah, Bh, a, dt):
    """``M dt`` of the module docstring (order x, f, v, a)."""
    n = Ah.shape[0]
    m = Bh.shape[1]
    N = n + 3 * m
    M = np.zeros((N, N))
    M[:n, :n] = Ah * dt
    M[:n, n:n + m] = Bh * dt
    M[:n, n + m:n + 2 * m] = Bh * dt
    for c in range(m):
        M[n + c, n + c] = a * dt
        M[n + m + c, n + 2 * m + c] = dt
    return M


@njit(cache=True, nogil=True)
def _split_exp(E, n, m):
    """``(F, Phi, Gamma)`` from the exponential of :func:`_augmented_m`."""
    F = np.empty((n + m, n + m))
    Phi = np.empty((n + m, n + m))
    Gam = np.empty((n + m, m))
    xf = np.empty(n + m, dtype=np.int64)
    xv = np.empty(n + m, dtype=np.int64)
    for i in range(n):
        xf[i] = i
        xv[i] = i
    for c in range(m):
        xf[n + c] = n + c
        xv[n + c] = n + m + c
    for i in range(n + m):
        for j in range(n + m):
            F[i, j] = E[xf[i], xf[j]]
            Phi[i, j] = E[xv[i], xv[j]]
        for c in range(m):
            Gam[i, c] = E[xv[i], n + 2 * m + c]
    return F, Phi, Gam


@njit(cache=True, nogil=True)
def _power_apply(FpT, steps, v, w):
    """``v <- F^steps v`` in place, with ``FpT[p] = (F^(2^p))^T`` (one product per set bit; ``w`` scratch).

    The powers of the quasi-triangular ``F`` keep its structure: column ``c``
    has no entries below row ``c + 1``, which the axpy over the rows of
    ``FpT`` skips.
    """
    nf = v.shape[0]
    p = 0
    x, y = v, w
    swaps = 0
    while steps > 0:
        if steps & 1:
            MT = FpT[p]
            for r in range(nf):
                y[r] = 0.0
            for c in range(nf):
                xc = x[c]
                Mc = MT[c]
                for r in range(min(c + 2, nf)):
                    y[r] += Mc[r] * xc
            x, y = y, x
            swaps += 1
        steps >>= 1
        p += 1
    if swaps % 2 == 1:
        for r in range(nf):
            v[r] = w[r]


@njit(cache=True, nogil=True)
def _delay_vectors(F, Af, bvec, ksteps, tau, integral):
    """``phi[i, j] = e^{A_f (tau_j - tau_i)} b_i`` for ``i < j`` (zeros elsewhere), in Schur coordinates.

    ``Af`` is the quasi-triangular Schur factor of the filtered half and ``F =
    e^{Af dt}`` (zero below the first subdiagonal).  ``bvec[:, i]`` is input
    ``i``'s column ``b_i``; with ``integral`` the delays are ``ksteps * dt``
    and ``e^{A_f s dt} = F^s``: the powers ``F^(2^p)`` by repeated squaring,
    and each chain ``b_i -> phi[i, i+1] -> phi[i, i+2] ...`` advanced by the
    step differences (:func:`_power_apply`, a few matrix-vector products per
    delay instead of one per step); otherwise one exponential per delay.
    """
    nf = F.shape[0]
    phi = np.zeros((4, 4, nf))
    if nf == 0:
        return phi
    if integral:
        top = 0
        for i in range(4):
            for j in range(i + 1, 4):
                top = max(top, ksteps[j] - ksteps[i])
        nb = 1
        while (1 << nb) <= top:
            nb += 1
        FpT = np.empty((nb, nf, nf))          # transposed powers: (F^2k)^T = (F^k)^T (F^k)^T
        FpT[0] = F.T
        for p in range(1, nb):
            FpT[p] = FpT[p - 1] @ FpT[p - 1]
        v = np.empty(nf)
        w = np.empty(nf)
        for i in range(3):
            for r in range(nf):
                v[r] = bvec[r, i]
            done = 0
            for j in range(i + 1, 4):
                s = ksteps[j] - ksteps[i]
                if s < 0:                         # no earlier wheelset: the term is absent
                    continue
                if s < done:                      # steps not in order: start the chain again
                    for r in range(nf):
                        v[r] = bvec[r, i]
                    done = 0
                _power_apply(FpT, s - done, v, w)
                done = s
                for r in range(nf):
                    phi[i, j, r] = v[r]
        return phi
    for i in range(3):
        for j in range(i + 1, 4):
            E = expm(Af * (tau[j] - tau[i]))
            for r in range(nf):
                acc = 0.0
                for c in range(nf):
                    acc += E[r, c] * bvec[c, i]
                phi[i, j, r] = acc
    return phi


@njit(cache=True, nogil=True)
def _q_block(b1, phi1, b2, phi2, q):
    """Block ``(h, k)`` of the Eq. 3.99 right-hand side in the chosen basis.

    ``q [sum_j b_j b_j^T + sum_{i<j} (phi_ij b_j^T + b_j phi_ij^T)]`` restricted
    to rows of half ``h`` and columns of half ``k``, formed as
    ``q sum_j [(b_j + t_j) b_j^T + b_j t_j^T]`` with ``t_j = sum_{i<j} phi_ij``
    (two rank-4 products).
    """
    n1 = b1.shape[0]
    n2 = b2.shape[0]
    u1 = np.empty((4, n1))
    t2 = np.empty((4, n2))
    for j in range(4):
        for r in range(n1):
            acc = b1[r, j]
            for i in range(j):
                acc += phi1[i, j, r]
            u1[j, r] = q * acc
        for c in range(n2):
            acc = 0.0
            for i in range(j):
                acc += phi2[i, j, c]
            t2[j, c] = acc
    Q = np.zeros((n1, n2))
    for j in range(4):
        for r in range(n1):
            x1 = u1[j, r]
            y1 = q * b1[r, j]
            if x1 == 0.0 and y1 == 0.0:
                continue
            for c in range(n2):
                Q[r, c] += x1 * b2[c, j] + y1 * t2[j, c]
    return Q


@njit(cache=True, nogil=True)
def _schur_rows(C, U):
    """Output rows ``[C_x, C_v]`` on ``[x; v]`` as rows on ``[U^T x; v]``: ``[C_x U, C_v]``."""
    n = U.shape[0]
    out = C.copy()
    if n > 0:
        out[:, :n] = _mm(np.ascontiguousarray(C[:, :n]), U)
    return out


@njit(cache=True, nogil=True)
def _filtered_a(Ah, Bh, a):
    n = Ah.shape[0]
    m = Bh.shape[1]
    Af = np.zeros((n + m, n + m))
    Af[:n, :n] = Ah
    Af[:n, n:] = Bh
    for c in range(m):
        Af[n + c, n + c] = a
    return Af


@njit(cache=True, nogil=True)
def _mv_into(M, x, trans, out, add):
    """``out = M x`` (``trans``: ``M^T x``); ``add``: ``out += ...`` instead."""
    r = M.shape[1] if trans else M.shape[0]
    c = M.shape[0] if trans else M.shape[1]
    if not add:
        for i in range(r):
            out[i] = 0.0
    if trans:                               # axpy along the rows of M
        for j in range(c):
            xj = x[j]
            Mj = M[j]
            for i in range(r):
                out[i] += Mj[i] * xj
        return
    for i in range(r):
        acc = 0.0
        Mi = M[i]
        for j in range(c):
            acc += Mi[j] * x[j]
        out[i] += acc


@njit(cache=True, nogil=True)
def _sq(M):
    acc = 0.0
    for x in M.ravel():
        acc += x * x
    return acc


@njit(cache=True, nogil=True, inline="always")
def _probe_coords(Uf, Af, v, u, t, w):
    """One half's probe in Schur coordinates: ``u = U_f^T v`` and ``w = U_f^T A_f^T v`` (``t`` scratch)."""
    _mv_into(Uf, v, True, u, False)
    _mv_into(Af, v, True, t, False)
    _mv_into(Uf, t, True, w, False)


@njit(cache=True, nogil=True, inline="always")
def _probe_back(Uf, Af, s1, s2, ra, rb):
    """One half's ``R v`` back in the design's coordinates: ``rb = A_f U_f s1 + U_f s2`` (``ra`` scratch)."""
    _mv_into(Uf, s1, False, ra, False)
    _mv_into(Af, ra, False, rb, False)
    _mv_into(Uf, s2, False, rb, True)


@njit(cache=True, nogil=True)
def _relative_residual(Afe, Ufe, Xee, Afo, Ufo, Xoo, Xeo, Qee, Qoo, Qeo, probe):
    """Relative Lyapunov residual of the filtered covariance in the even/odd basis, by probe vectors.

    With ``X = [[X_ee, X_eo], [X_eo^T, X_oo]]`` and ``A_f = diag(A_fe, A_fo)``:
    ``max_k ||R v_k|| / ((2 ||A_f||_F ||X||_F + ||Q||_F) ||v_k||)``, ``R = A_f X + X A_f^T + Q``
    (``||X||_F`` and ``||Q||_F`` from the Schur-coordinate blocks ``X'``, ``Q'``,
    orthogonal invariance), with ``X = U_f X' U_f^T`` and ``Q = U_f Q' U_f^T``.
    Only products with vectors, in the balanced coordinates of the design (not
    in its Schur coordinates, so that the Schur factorisation is checked too):
    a lower estimate of the relative residual that a gross error cannot escape.
    """
    ne = Afe.shape[0]
    no = Afo.shape[0]
    den = 2.0 * np.sqrt(_sq(Afe) + _sq(Afo)) * np.sqrt(_sq(Xee) + _sq(Xoo) + 2.0 * _sq(Xeo)) \
        + np.sqrt(_sq(Qee) + _sq(Qoo) + 2.0 * _sq(Qeo))
    worst = 0.0
    buf = np.empty((7, max(ne, no, 1)))
    ue, we, s1, s2, te = buf[0, :ne], buf[1, :ne], buf[2, :ne], buf[3, :ne], buf[4, :ne]
    buf_o = np.empty((7, max(no, 1)))
    uo, wo, t1, t2, to = buf_o[0, :no], buf_o[1, :no], buf_o[2, :no], buf_o[3, :no], buf_o[4, :no]
    ra, rb = buf[5, :ne], buf[6, :ne]
    qa, qb = buf_o[5, :no], buf_o[6, :no]
    for k in range(probe.shape[0]):
        ve = probe[k, :ne]
        vo = probe[k, ne:ne + no]
        # R v = A_f U_f (X' u) + U_f (X' w + Q' u), u = U_f^T v, w = U_f^T A_f^T v (both halves at once)
        _probe_coords(Ufe, Afe, ve, ue, te, we)
        _mv_into(Xee, ue, False, s1, False)
        _mv_into(Xee, we, False, s2, False)
        _mv_into(Qee, ue, False, s2, True)
        if no > 0:
            _probe_coords(Ufo, Afo, vo, uo, to, wo)
            _mv_into(Xeo, uo, False, s1, True)
            _mv_into(Xeo, wo, False, s2, True)
            _mv_into(Qeo, uo, False, s2, True)
        _probe_back(Ufe, Afe, s1, s2, ra, rb)
        num = _sq(rb)
        if no > 0:
            _mv_into(Xeo, ue, True, t1, False)
            _mv_into(Xoo, uo, False, t1, True)
            _mv_into(Xeo, we, True, t2, False)
            _mv_into(Xoo, wo, False, t2, True)
            _mv_into(Qeo, ue, True, t2, True)
            _mv_into(Qoo, uo, False, t2, True)
            _probe_back(Ufo, Afo, t1, t2, qa, qb)
            num += _sq(qb)
        rel = np.sqrt(num / (_sq(ve) + _sq(vo))) / den
        if not (rel <= worst):
            worst = rel
    return worst


@njit(cache=True, nogil=True)
def phase_stochastic(A, B, Cs, Cg, run, eidx, ew, oidx, ow, ieidx, iew, ioidx, iow,
                     a, q, dt, ksteps, tau, integral, margin, probe, tol,
                     modal, Y, info,
                     P_e, S_e, M_e, g_e, W_e, pair_e, mod_e, Vm_e, D_e, G_e, T_e, Bs_e, Cq_e,
                     P_o, S_o, M_o, g_o, W_o, pair_o, mod_o, Vm_o, D_o, G_o, T_o, Bs_o, Cq_o, lo, hi):
    """Covariances ``Y`` of the stochastic outputs and the data of the gradient, designs ``lo:hi``.

    ``Cs``, ``Cg``: output rows on ``[x; v]`` (``n + 4`` columns).  Fills ``Y``
    (P, ps, ps), ``info`` (0 ok), the stopping data of :func:`_decay_data`
    (``modal``: the modal bound where it is well conditioned) and each half's
    Schur factor ``T_h``, ``Bs_h = U^T B_h`` and gradient rows ``Cq_h`` in
    those coordinates, from which :func:`phase_gradient` forms the dense step
    matrices of a design it does not step mode by mode (:func:`_dense_steps`).
    The filtered transition ``e^{T_f dt}`` of the delay terms is the
    exponential of ``T_f dt`` alone, the leading block of the module
    docstring's ``M`` (closed under it).
    """
    P = A.shape[0]
    n = A.shape[1]
    ne, no = eidx.shape[0], oidx.shape[0]
    me, mo = ieidx.shape[0], ioidx.shape[0]
    Ge = _input_weights(ieidx, iew, a)
    Go = _input_weights(ioidx, iow, a)
    for d in range(lo, min(hi, P)):
        if not run[d]:
            info[d] = SKIPPED
            continue
        Ad = A[d]
        Bd = B[d]
        finite = True
        for i in range(n):
            for j in range(n):
                if not np.isfinite(Ad[i, j]):
                    finite = False
            for j in range(4):
                if not np.isfinite(Bd[i, j]):
                    finite = False
        if not finite:
            info[d] = NONFINITE
            continue
        Ad, Bd, Csd, Cgd = _scaled(Ad, Bd, Cs[d], Cg[d], _balance(Ad, eidx, ew))
        Ae = _transform(Ad, eidx, ew, eidx, ew)
        Ao = _transform(Ad, oidx, ow, oidx, ow)
        Be = _transform(Bd, eidx, ew, ieidx, iew)
        Bo = _transform(Bd, oidx, ow, ioidx, iow)
        Te, Ue, re, i1 = _schur(Ae)
        To, Uo, ro, i2 = _schur(Ao)
        if i1 != 0 or i2 != 0:
            info[d] = SCHUR_FAILED
            continue
        if max(re, ro) >= -margin:
            info[d] = UNSTABLE
            continue
        Tfe, Ufe = _augmented_schur(Te, Ue, Be, a)
        Tfo, Ufo = _augmented_schur(To, Uo, Bo, a)
        Bse = np.ascontiguousarray(Tfe[:ne, ne:])          # U^T B of each half
        Bso = np.ascontiguousarray(Tfo[:no, no:])
        # one exponential per half, in its Schur coordinates: the filtered transition e^{T_f dt}
        Fe = expm(Tfe * dt)
        Fo = np.zeros((no + mo, no + mo))
        if no + mo > 0:
            Fo = expm(Tfo * dt)
        # white-input columns b_j in each half (filter coordinates, unchanged by diag(U, I))
        be = np.zeros((ne + me, 4))
        be[ne:, :] = Ge
        bo = np.zeros((no + mo, 4))
        bo[no:, :] = Go
        phe = _delay_vectors(Fe, Tfe, be, ksteps, tau, integral)
        pho = _delay_vectors(Fo, Tfo, bo, ksteps, tau, integral)
        Qee = _q_block(be, phe, be, phe, q)               # Q' = Uf^T Q Uf, blocks
        Qoo = _q_block(bo, pho, bo, pho, q)
        Qeo = _q_block(be, phe, bo, pho, q)
        Xee, s1 = _lyapunov(Tfe, Qee)
        Xoo, s2 = _lyapunov(Tfo, Qoo)
        Xeo, s3 = _sylvester(Tfe, Tfo, Qeo)
        if s1 != 0 or s2 != 0 or s3 != 0:
            info[d] = SYLVESTER_FAILED
            continue
        Afe = _filtered_a(Ae, Be, a)
        Afo = _filtered_a(Ao, Bo, a)
        if not (_relative_residual(Afe, Ufe, Xee, Afo, Ufo, Xoo, Xeo, Qee, Qoo, Qeo, probe) <= tol):
            info[d] = RESIDUAL
            continue
        # Y = C X C^T with X = Uf X' Uf^T: (C Uf) X' (C Uf)^T
        Cso = _rows_transform(Csd, n, oidx, ow, ioidx, iow)
        if no + mo > 0:
            Cso = _mm(Cso, Ufo)
        Z = _covariance_rows(_mm(_rows_transform(Csd, n, eidx, ew, ieidx, iew), Ufe), Cso, Xee, Xeo, Xoo)
        finite = True
        for v in Z.ravel():
            if not np.isfinite(v):
                finite = False
        if not finite:
            info[d] = NONFINITE
            continue
        Y[d] = 0.5 * (Z + Z.T)
        # gradient data in the Schur coordinates [U^T x; v] of each half
        Cge = _schur_rows(_rows_transform(Cgd, n, eidx, ew, ieidx, iew), Ue)
        Cgo = _schur_rows(_rows_transform(Cgd, n, oidx, ow, ioidx, iow), Uo)
        T_e[d], Bs_e[d], Cq_e[d] = Te, Bse, Cge
        if no + mo > 0:
            T_o[d], Bs_o[d], Cq_o[d] = To, Bso, Cgo
        S_e[d], M_e[d], g_e[d], mod_e[d] = _decay_data(Te, Bse, Cge, modal, P_e[d], W_e[d], pair_e[d], Vm_e[d],
                                                       D_e[d], G_e[d], dt)
        S_o[d], M_o[d], g_o[d], mod_o[d] = _decay_data(To, Bso, Cgo, modal, P_o[d], W_o[d], pair_o[d], Vm_o[d],
                                                       D_o[d], G_o[d], dt)
        info[d] = OK


@njit(cache=True, nogil=True)
def _covariance_rows(Ce, Co, Xee, Xeo, Xoo):
    """``C X C^T`` for ``C = [C_e, C_o]`` and the symmetric ``X = [[X_ee, X_eo], [X_eo^T, X_oo]]``.

    Two products with the stacked rows: ``G = C X``, then ``G C^T``.
    """
    p = Ce.shape[0]
    ne = Ce.shape[1]
    no = Co.shape[1]
    N = ne + no
    C = np.empty((p, N))
    X = np.empty((N, N))
    for o in range(p):
        for i in range(ne):
            C[o, i] = Ce[o, i]
        for i in range(no):
            C[o, ne + i] = Co[o, i]
    for i in range(ne):
        for j in range(ne):
            X[i, j] = Xee[i, j]
        for j in range(no):
            X[i, ne + j] = Xeo[i, j]
            X[ne + j, i] = Xeo[i, j]
    for i in range(no):
        for j in range(no):
            X[ne + i, ne + j] = Xoo[i, j]
    return _mm(_mm(C, X), _t(C))


@njit(cache=True, nogil=True)
def _fuse(Phi, Gam, Cg, PhT, GaT):
    """Transposed step matrices with the output rows appended: ``[z_next; y] = [Phi; Cg] z + [Gam; 0] a``.

    ``PhT`` (nz, W) receives ``[Phi; Cg]^T`` and ``GaT`` (m, W) ``[Gam; 0]^T``;
    ``W >= nz + p`` (padded, the extra columns stay zero).
    """
    nz = Phi.shape[0]
    for j in range(nz):
        for r in range(nz):
            PhT[j, r] = Phi[r, j]
        for o in range(Cg.shape[0]):
            PhT[j, nz + o] = Cg[o, j]
    for c in range(Gam.shape[1]):
        for r in range(nz):
            GaT[c, r] = Gam[r, c]


@njit(cache=True, nogil=True)
def _dense_steps(T, Bs, Cq, a, dt, PhT, GaT):
    """The fused step matrices of :func:`_fuse` for one half from its Schur data: the exponential of
    ``M dt`` (module docstring) split into ``Phi, Gamma`` (:func:`_split_exp`)."""
    n = T.shape[0]
    m = Bs.shape[1]
    _, Phi, Gam = _split_exp(expm(_augmented_m(T, Bs, a, dt)), n, m)
    _fuse(Phi, Gam, Cq, PhT, GaT)


@njit(cache=True, nogil=True, fastmath=True)
def _step(PhT, GaT, z, acc, out, quiet):
    """``out = [Phi; Cg] z + [Gam; 0] acc`` (one design, one half), column by column.

    Axpy form over the (padded) rows, so that the inner loop runs in vector
    registers without horizontal sums; four columns per pass over ``out``
    (fewer loads and stores of it per column).
    """
    W = PhT.shape[1]
    nz = PhT.shape[0]
    j = 0
    if nz >= 2:
        z0 = z[0]
        z1 = z[1]
        for r in range(W):
            out[r] = PhT[0, r] * z0 + PhT[1, r] * z1
        j = 2
    else:
        for r in range(W):
            out[r] = 0.0
    while j + 4 <= nz:
        z0 = z[j]
        z1 = z[j + 1]
        z2 = z[j + 2]
        z3 = z[j + 3]
        for r in range(W):
            out[r] += (PhT[j, r] * z0 + PhT[j + 1, r] * z1) + (PhT[j + 2, r] * z2 + PhT[j + 3, r] * z3)
        j += 4
    while j < nz:
        zj = z[j]
        for r in range(W):
            out[r] += PhT[j, r] * zj
        j += 1
    if not quiet:
        for c in range(GaT.shape[0]):
            ac = acc[c]
            for r in range(W):
                out[r] += GaT[c, r] * ac


@njit(cache=True, nogil=True)
def refine_peak_1d(ay):
    """Peak of ``ay >= 0`` refined by a parabola (same rule as :func:`railopt.analysis.gradient.refine_peak`)."""
    N = ay.shape[0]
    k = 0
    top = ay[0]
    for i in range(1, N):
        if ay[i] > top:
            top = ay[i]
            k = i
    k = min(max(k, 1), N - 2)
    ym, y0, yp = ay[k - 1], ay[k], ay[k + 1]
    den = ym - 2 * y0 + yp
    corr = 0.0
    if den < 0:
        corr = -(yp - ym) ** 2 / (8 * den)
    peak = y0 + max(corr, 0.0)
    return max(peak, top)


@njit(cache=True, nogil=True, inline="always")
def _deviation_map(T, S, z, n, e, out):
    """``e = x - S v`` (``z = [x; v]``) and ``out = T e``."""
    m = S.shape[1]
    for i in range(n):
        acc = z[i]
        for c in range(m):
            acc -= S[i, c] * z[n + c]
        e[i] = acc
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += T[i, j] * e[j]
        out[i] = acc


@njit(cache=True, nogil=True)
def _half_bound(P, S, g, Wm, pair, modal, z, n, work, term):
    """``term[o]``: bound of ``|c_o^T e|`` now and at every later sample, ``e = x - S v`` (``z = [x; v]``).

    Modal (:func:`_modal_data`): ``sum_j w_oj a_j + err_o max_j a_j`` with
    ``eta = V^-1 e`` (``P`` holds ``V^-1``); Lyapunov: ``sqrt(g_o e^T P e)``.
    """
    e = work[:n]
    u = work[n:2 * n]
    _deviation_map(P, S, z, n, e, u)
    if modal > 0:
        for o in range(term.shape[0]):
            term[o] = _modal_bound(Wm, pair, g, u, n, o)
        return
    V = 0.0
    for i in range(n):
        V += e[i] * u[i]
    V = max(V, 0.0)
    for o in range(term.shape[0]):
        term[o] = np.sqrt(g[o] * V)


@njit(cache=True, nogil=True)
def _steady(M, z, n, o):
    acc = 0.0
    for c in range(M.shape[1]):
        acc += M[o, c] * z[n + c]
    return acc


@njit(cache=True, nogil=True, inline="always")
def _peak_is_final(k, kbest, best, bound):
    """No later sample can reach the peak ``best`` (``bound`` on every later ``|y|``) and its next sample is known."""
    return k >= kbest + 1 and (bound * (1.0 + 1e-6) < best or bound == 0.0)


@njit(cache=True, nogil=True, inline="always")
def _sample(y, k, yk, best, kbest):
    """Sample ``k`` of the record, ``y[k] = yk``, and the largest ``|y|`` so far (``best``, at ``kbest``)."""
    for o in range(y.shape[1]):
        y[k, o] = yk[o]
        v = abs(yk[o])
        if v > best[o]:
            best[o] = v
            kbest[o] = k


@njit(cache=True, nogil=True)
def _modal_compact(Vm, D, pair, G, Wm, n, c0, q0, mr, mi, hre, him, gr, gi, W2):
    """The modes of one half (:func:`_modal_data`) in slots ``q0..`` as complex amplitudes; returns the next slot.

    Mode ``q`` holds ``w = xi_j + i xi_j+1`` (a pair) or ``w = xi_j`` (real):
    one step is ``w <- mu w + g a`` with ``mu = c - i s`` (``D`` of the pair)
    or ``e^{lambda dt}``, and its share of output ``o`` is
    ``Re(w) Vm[o, j] + Im(w) Vm[o, j + 1]``.  ``hre``, ``him`` (outputs x slots),
    ``W2`` the stopping weights ``Wm`` by slot; ``gr``, ``gi`` the rows of
    ``G`` in input columns ``c0..``.
    """
    p = Vm.shape[0]
    m = G.shape[1]
    q = q0
    j = 0
    while j < n:
        two = pair[j] == 1
        mr[q] = D[j, 0]
        mi[q] = -D[j, 1] if two else 0.0
        for o in range(p):
            hre[o, q] = Vm[o, j]
            him[o, q] = Vm[o, j + 1] if two else 0.0
            W2[o, q] = Wm[o, j]
        for c in range(gr.shape[1]):
            gr[q, c] = 0.0
            gi[q, c] = 0.0
        for c in range(m):
            gr[q, c0 + c] = G[j, c]
            gi[q, c0 + c] = G[j + 1, c] if two else 0.0
        q += 1
        j += 2 if two else 1
    return q


@njit(cache=True, nogil=True)
def _modal_bound(Wm, pair, err, eta, n, o):
    """``sum_j w_oj a_j + err_o max_j a_j`` for the amplitudes of ``eta`` (see :func:`_half_bound`)."""
    acc = 0.0
    top = 0.0
    for j in range(n):
        if pair[j] == 1:
            a = np.sqrt(eta[j] * eta[j] + eta[j + 1] * eta[j + 1])
        elif pair[j] == 0:
            a = abs(eta[j])
        else:
            continue
        acc += Wm[o, j] * a
        top = max(top, a)
    return acc + err[o] * top


@njit(cache=True, nogil=True, inline="always")
def _half_maxima(amp, K, Ke):
    """Largest of ``amp`` over the slots of the even half (``< Ke``) and of the odd half (``Ke..K``)."""
    top_e = 0.0
    top_o = 0.0
    for q in range(K):
        if q < Ke:
            top_e = max(top_e, amp[q])
        else:
            top_o = max(top_o, amp[q])
    return top_e, top_o


@njit(cache=True, nogil=True, inline="always")
def _weighted(W2, amp, o, K):
    """``sum_q W2[o, q] amp[q]``."""
    acc = 0.0
    for q in range(K):
        acc += W2[o, q] * amp[q]
    return acc


@njit(cache=True, nogil=True, fastmath={"reassoc", "contract", "nsz", "arcp"})
def _modal_record(mr, mi, hre, him, gr, gi, W2, K, Ke, err_e, err_o, Mv, acc, change, dt,
                  k_quiet, stop, CHECK, y, best, kbest, re, im, ur, ui, v, yss, out, amp, usum, umax):
    """The gradient record of one design mode by mode, both halves (:func:`_modal_compact`).

    ``y_k = M v_k + Vm xi_k`` with ``xi = V^-1 (x - S v)``, ``xi_{k+1} = D xi_k
    + G a_k`` (:func:`_modal_input`) and ``v_{k+1} = v_k + a_k dt``: the exact
    ZOH recursion of the dense route in modal coordinates, O(n) per step.
    ``acc`` holds the inputs of both halves side by side and ``change[k]``
    whether ``acc[k]`` differs from ``acc[k - 1]``.  From ``k_quiet`` on, the
    stopping test of :func:`phase_gradient` with the modal bound.

    Returns ``(last sample, estimated relative error)``.  A slow mode strongly driven has a
    large quasi-static part ``S v`` that cancels in ``x = V xi + S v``; so
    each mode's amplitude is bounded a priori, ``|w_q| <= min(sum_k |u_q,k|,
    max_k |u_q,k| / (1 - |mu_q|))``, and the rounding error of output ``o``
    estimated as ``err_h max |w| + N eps sum_q W2 |w|``, relative to its peak
    (the largest over the outputs is returned).
    """
    N = y.shape[0]
    p = y.shape[1]
    m = acc.shape[1]
    for q in range(K):
        re[q] = 0.0
        im[q] = 0.0
        ur[q] = 0.0
        ui[q] = 0.0
        usum[q] = 0.0
        umax[q] = 0.0
    v[:] = 0.0
    yss[:] = 0.0
    k_seg = 0
    last = N - 1
    for k in range(N):
        for o in range(p):                       # y = M v + sum_q Re(w_q) hre[o, q] + Im(w_q) him[o, q]
            sacc = yss[o]
            for q in range(K):
                sacc += hre[o, q] * re[q] + him[o, q] * im[q]
            out[o] = sacc
        _sample(y, k, out, best, kbest)
        if stop and k >= k_quiet and (k - k_quiet) % CHECK == 0 and k < N - 1:
            for q in range(K):
                amp[q] = np.sqrt(re[q] * re[q] + im[q] * im[q])
            top_e, top_o = _half_maxima(amp, K, Ke)
            done = True
            for o in range(p):
                bound = abs(yss[o]) + err_e[o] * top_e + err_o[o] * top_o + _weighted(W2, amp, o, K)
                done = _peak_is_final(k, kbest[o], best[o], bound)
                if not done:
                    break
            if done:
                last = k
                break
        if change[k]:
            for q in range(K):
                u = np.sqrt(ur[q] * ur[q] + ui[q] * ui[q])
                usum[q] += u * (k - k_seg)
                sr = 0.0
                si = 0.0
                for c in range(m):
                    sr += gr[q, c] * acc[k, c]
                    si += gi[q, c] * acc[k, c]
                ur[q] = sr
                ui[q] = si
                umax[q] = max(umax[q], np.sqrt(sr * sr + si * si))
            k_seg = k
        for q in range(K):                       # w <- mu w + g a_k
            a = re[q]
            b = im[q]
            re[q] = mr[q] * a - mi[q] * b + ur[q]
            im[q] = mr[q] * b + mi[q] * a + ui[q]
        if k < k_quiet:
            for c in range(m):
                v[c] += acc[k, c] * dt
            for o in range(p):
                sacc = 0.0
                for c in range(m):
                    sacc += Mv[o, c] * v[c]
                yss[o] = sacc
    for q in range(K):                           # a priori amplitude bounds
        u = np.sqrt(ur[q] * ur[q] + ui[q] * ui[q])
        mu = np.sqrt(mr[q] * mr[q] + mi[q] * mi[q])
        amp[q] = usum[q] + u * (last + 1 - k_seg)
        if mu < 1.0:
            amp[q] = min(amp[q], umax[q] / (1.0 - mu))
    top_e, top_o = _half_maxima(amp, K, Ke)
    worst = 0.0
    for o in range(p):
        est = err_e[o] * top_e + err_o[o] * top_o + N * 2.3e-16 * _weighted(W2, amp, o, K)
        if est > 0.0:
            worst = max(worst, est / best[o]) if best[o] > 0.0 else np.inf
    return last, worst


@njit(cache=True, nogil=True)
def phase_gradient(Phi_e, Gam_e, Phi_o, Gam_o, acc, change, me,
                   P_e, S_e, M_e, g_e, W_e, pair_e, mod_e, Vm_e, D_e, G_e, T_e, Bs_e, Cq_e,
                   P_o, S_o, M_o, g_o, W_o, pair_o, mod_o, Vm_o, D_o, G_o, T_o, Bs_o, Cq_o,
                   a, record_tol, dt, k_quiet, stop, run, peaks, steps, modal, lo, hi):
    """Gradient peaks of every output row, ``peaks`` (P, p), designs ``lo:hi``, exact ZOH recursion.

    ``acc`` (N, me + mo): the track accelerations of the even half (first ``me``
    columns) and the odd half; ``change[k]``: ``acc[k]`` differs from
    ``acc[k - 1]`` (zero before the first sample).
    From step ``k_quiet`` on the track acceleration is zero; every ``CHECK``
    steps the recursion stops once, for every output, the bound
    ``|y_ss| + sum_h b_h`` on all later samples (:func:`_half_bound`)
    is below the largest sample so far and the sample after it is known, so
    the peak and its parabola are those of the full record (``stop`` False:
    no stopping, the whole record).  Where both halves are well conditioned
    (:func:`_modal_data` kind 2) the whole record is stepped mode by mode
    (:func:`_modal_record`, O(n) per step) instead of by ``Phi``, and kept
    where its rounding estimate is at most ``record_tol`` times every peak
    (``modal[d]`` 1), otherwise stepped again by ``Phi``.  ``Phi`` and
    ``Gamma`` are formed here, only for a design stepped by them
    (:func:`_dense_steps` of the Schur data ``T_h, Bs_h, Cq_h`` that
    :func:`phase_stochastic` keeps; ``a`` the track filter's pole).
    ``steps[d]`` receives the number of steps taken.
    """
    p = peaks.shape[1]
    N = acc.shape[0]
    mo = acc.shape[1] - me
    acc_e = acc[:, :me]           # the inputs of each half (``change[k]``: acc[k] differs from acc[k - 1])
    acc_o = acc[:, me:]
    nze = Phi_e.shape[1]         # [x; v] of each half
    nzo = Phi_o.shape[1]
    ne = Phi_e.shape[2]          # padded widths of [z_next; y]
    no = Phi_o.shape[2] if nzo > 0 else 0
    nxe = P_e.shape[1]
    nxo = P_o.shape[1]
    CHECK = 16
    y = np.zeros((N, p))
    yk = np.zeros(p)
    best = np.zeros(p)
    kbest = np.zeros(p, dtype=np.int64)
    ze = np.zeros(ne)
    zo = np.zeros(no)
    we = np.zeros(ne)
    wo = np.zeros(no)
    ay = np.empty(N)
    work = np.zeros(2 * max(nxe, nxo, 1))
    term_e = np.zeros(p)
    term_o = np.zeros(p)
    # modal record (both halves): slots, input columns [a_e, a_o]
    K = nxe + nxo
    mr, mi = np.zeros(K), np.zeros(K)
    hre, him, W2 = np.zeros((p, K)), np.zeros((p, K)), np.zeros((p, K))
    gr, gi = np.zeros((K, me + mo)), np.zeros((K, me + mo))
    re, im, ur, ui, amp = np.zeros(K), np.zeros(K), np.zeros(K), np.zeros(K), np.zeros(K)
    usum, umax = np.zeros(K), np.zeros(K)
    Mv = np.zeros((p, me + mo))
    vv = np.zeros(me + mo)
    yss = np.zeros(p)
    out = np.zeros(p)
    err_z = np.zeros(p)
    for d in range(lo, min(hi, Phi_e.shape[0])):
        if not run[d]:
            continue
        ze[:] = 0.0
        zo[:] = 0.0
        we[:] = 0.0
        wo[:] = 0.0
        best[:] = 0.0
        kbest[:] = 0
        Phe, Gae = Phi_e[d], Gam_e[d]
        Pho, Gao = Phi_o[d], Gam_o[d]
        last = N - 1
        free = nxe > 0 and mod_e[d] == 2 and (nxo == 0 or no == 0 or mod_o[d] == 2)
        nfo = nxo if no > 0 else 0
        if free:
            Ke = _modal_compact(Vm_e[d], D_e[d], pair_e[d], G_e[d], W_e[d], nxe, 0, 0, mr, mi, hre, him, gr, gi, W2)
            Kd = Ke
            if nfo > 0:
                Kd = _modal_compact(Vm_o[d], D_o[d], pair_o[d], G_o[d], W_o[d], nxo, me, Ke,
                                    mr, mi, hre, him, gr, gi, W2)
            for o in range(p):
                for c in range(me):
                    Mv[o, c] = M_e[d, o, c]
                for c in range(mo):
                    Mv[o, me + c] = M_o[d, o, c] if nfo > 0 else 0.0
            err_od = g_o[d] if nfo > 0 else err_z
            last, rel = _modal_record(mr, mi, hre, him, gr, gi, W2, Kd, Ke, g_e[d], err_od,
                                       Mv, acc, change, dt, k_quiet, stop, CHECK, y, best, kbest,
                                       re, im, ur, ui, vv, yss, out, amp, usum, umax)
            free = rel <= record_tol
            modal[d] = 1 if free else 0
            if not free:                                   # not accurate enough: the dense recursion
                best[:] = 0.0
                kbest[:] = 0
                last = N - 1
        if not free:
            _dense_steps(T_e[d], Bs_e[d], Cq_e[d], a, dt, Phe, Gae)
            if nzo > 0:
                _dense_steps(T_o[d], Bs_o[d], Cq_o[d], a, dt, Pho, Gao)
        for k in range(N if not free else 0):
            quiet = k >= k_quiet
            _step(Phe, Gae, ze, acc_e[k], we, quiet)          # we = [z_e(k+1); y_e(k)]
            for o in range(p):
                yk[o] = we[nze + o]
            if no > 0:
                _step(Pho, Gao, zo, acc_o[k], wo, quiet)
                for o in range(p):
                    yk[o] += wo[nzo + o]
            _sample(y, k, yk, best, kbest)
            if stop and k >= k_quiet and (k - k_quiet) % CHECK == 0 and k < N - 1:
                if nxe > 0:
                    _half_bound(P_e[d], S_e[d], g_e[d], W_e[d], pair_e[d], mod_e[d], ze, nxe, work, term_e)
                if no > 0 and nxo > 0:
                    _half_bound(P_o[d], S_o[d], g_o[d], W_o[d], pair_o[d], mod_o[d], zo, nxo, work, term_o)
                done = True
                for o in range(p):
                    bound = _steady(M_e[d], ze, nxe, o)
                    if no > 0:
                        bound += _steady(M_o[d], zo, nxo, o)
                    bound = abs(bound) + (term_e[o] if nxe > 0 else 0.0)
                    if no > 0 and nxo > 0:
                        bound += term_o[o]
                    if not _peak_is_final(k, kbest[o], best[o], bound):
                        done = False
                        break
                if done:
                    last = k
                    break
            ze, we = we, ze
            zo, wo = wo, zo
        steps[d] = last + 1
        for o in range(p):
            for k in range(last + 1):
                ay[k] = abs(y[k, o])
            peaks[d, o] = refine_peak_1d(ay[:last + 1])
