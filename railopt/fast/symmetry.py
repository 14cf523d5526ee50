"""Bounce/pitch decoupling of a symmetric vehicle (thesis 5.1.1, Table 5.1).

A vehicle whose two ends are alike (same bogies, same secondary network at
both, a controller that treats both ends alike) is unchanged by the fore–aft
mirror ``R``: ``z_v -> z_v``, ``beta_v -> -beta_v``, bogie 1 <-> bogie 2 with
``beta_b1 -> -beta_b2``, wheelset 1 <-> 4 and 2 <-> 3.  ``R`` is a signed
permutation of the states; when ``R A = A R`` and ``R B = B R_in`` the even
(bounce) and odd (pitch) subspaces of ``R`` are invariant and the closed loop
splits exactly into two halves of about half the size, which cuts the cubic
cost of the Schur step by about four.

The mirror of the vehicle states is known from :mod:`railopt.vehicle`; the
partner and sign of every other state (passive networks, controller,
actuator) is found numerically from ``R A R^T = A`` by propagation from the
known states, and the result is always verified design by design: a design
for which the mirror does not hold to ``tol`` (relative) is handled by the
full model instead.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..linear import SSBatch

__all__ = ["Mirror", "find_mirror", "Basis", "mirror_basis", "identity_basis", "VEHICLE_MIRROR", "INPUT_MIRROR",
           "mirror_residual", "mirror_residual_compiled"]

#: state -> (partner, sign) of the fore–aft mirror for the side-view vehicle (Eq. 3.24, 3.102)
VEHICLE_MIRROR: dict[str, tuple[str, int]] = {
    "ep1": ("ep4", 1), "ep2": ("ep3", 1), "ep3": ("ep2", 1), "ep4": ("ep1", 1),
    "zD1": ("zD2", 1), "zD2": ("zD1", 1),
    "z_v_dot": ("z_v_dot", 1), "beta_v_dot": ("beta_v_dot", -1),
    "z_b1_dot": ("z_b2_dot", 1), "z_b2_dot": ("z_b1_dot", 1),
    "beta_b1_dot": ("beta_b2_dot", -1), "beta_b2_dot": ("beta_b1_dot", -1),
}
#: track velocities at the wheelsets: 1 <-> 4, 2 <-> 3
INPUT_MIRROR = (3, 2, 1, 0)


@dataclass(frozen=True)
class Mirror:
    """Signed permutation: state ``i`` is mapped to ``sign[i] * state perm[i]``."""

    perm: np.ndarray
    sign: np.ndarray


def _close(x: np.ndarray, y: np.ndarray, scale: float, rtol: float) -> bool:
    return bool(np.all(np.abs(x - y) <= rtol * scale))


def find_mirror(sys: SSBatch, rtol: float = 1e-9, probes: int = 2) -> Mirror | None:
    """Mirror of the states of a closed loop with inputs ``vw1..vw4``, or None.

    Vehicle states are seeded from :data:`VEHICLE_MIRROR`; every other state's
    partner ``j`` and sign ``s`` must satisfy ``A[j, pi k] = s s_k A[i, k]`` and
    ``A[pi k, j] = s s_k A[k, i]`` for every state ``k`` already placed, on a
    few probe designs.  Returns None when some state cannot be placed.
    """
    names = list(sys.states)
    n = len(names)
    if tuple(sys.inputs) != ("vw1", "vw2", "vw3", "vw4"):
        return None
    perm = np.full(n, -1)
    sign = np.zeros(n)
    pos = {nm: i for i, nm in enumerate(names)}
    for nm, (partner, s) in VEHICLE_MIRROR.items():
        if nm not in pos or partner not in pos:
            return None
        perm[pos[nm]] = pos[partner]
        sign[pos[nm]] = s
    A = sys.A[:min(probes, sys.size)]
    if not np.all(np.isfinite(A)):
        return None
    scale = np.abs(A).max(axis=(1, 2))[:, None]
    progress = True
    while progress and np.any(perm < 0):
        progress = False
        known = np.flatnonzero(perm >= 0)
        pk, sk = perm[known], sign[known]
        for i in np.flatnonzero(perm < 0):
            if perm[i] >= 0:          # placed earlier in this sweep as a partner
                continue
            row, col = A[:, i, known], A[:, known, i]
            if not (np.any(row) or np.any(col)):
                continue
            hits = []
            for j in np.flatnonzero(perm < 0):
                for s in (1.0, -1.0):
                    if (_close(A[:, j, pk], s * sk * row, scale, rtol)
                            and _close(A[:, pk, j], s * sk * col, scale, rtol)
                            and abs(A[0, j, j] - A[0, i, i]) <= rtol * scale[0, 0]):
                        hits.append((j, s))
            if not hits:
                return None
            j, s = hits[0]
            perm[i], sign[i] = j, s
            perm[j], sign[j] = i, s
            progress = True
    if np.any(perm < 0):
        return None
    return Mirror(perm, sign)


def mirror_residual(sys: SSBatch, mirror: Mirror) -> np.ndarray:
    """Per design ``max |R A R^T - A|, |R B R_in^T - B|`` relative to ``max |A|, |B|``."""
    p, s = mirror.perm, mirror.sign
    P, n, m = sys.B.shape
    ia = (p[:, None] * n + p[None, :]).ravel()                   # one gather per matrix
    ib = (p[:, None] * m + np.asarray(INPUT_MIRROR)[None, :]).ravel()
    A, B = sys.A.reshape(P, -1), sys.B.reshape(P, -1)
    with np.errstate(invalid="ignore"):
        ra = np.abs(A[:, ia] * np.outer(s, s).ravel() - A).max(axis=1, initial=0.0) \
            / np.maximum(np.abs(A).max(axis=1, initial=0.0), 1e-300)
        rb = np.abs(B[:, ib] * np.repeat(s, m) - B).max(axis=1, initial=0.0) \
            / np.maximum(np.abs(B).max(axis=1, initial=0.0), 1e-300)
    out = np.maximum(ra, rb)
    return np.where(np.isfinite(out), out, np.inf)


@njit(cache=True, nogil=True, inline="always")
def _mirrored_row(Mi, Mpi, cols, si, csign):
    """``(sum_j x_j 0, max_j |x_j|, max_j |si csign_j Mpi[cols_j] - x_j|)`` of one row ``x = Mi``
    (the first is NaN where an entry is infinite or NaN, else 0)."""
    z = 0.0
    s = 0.0
    r = 0.0
    for j in range(Mi.shape[0]):
        a = Mi[j]
        z += a * 0.0
        s = max(s, abs(a))
        r = max(r, abs(Mpi[cols[j]] * (si * csign[j]) - a))
    return z, s, r


@njit(cache=True, nogil=True)
def _mirror_residual(A, B, perm, sign, inperm):
    P, n = A.shape[0], A.shape[1]
    ones = np.ones(B.shape[2])
    out = np.empty(P)
    for d in range(P):
        sa = 0.0
        ra = 0.0
        sb = 0.0
        rb = 0.0
        nonfinite = 0.0
        for i in range(n):
            za, s1, r1 = _mirrored_row(A[d, i], A[d, perm[i]], perm, sign[i], sign)
            zb, s2, r2 = _mirrored_row(B[d, i], B[d, perm[i]], inperm, sign[i], ones)
            nonfinite += za + zb
            sa, ra, sb, rb = max(sa, s1), max(ra, r1), max(sb, s2), max(rb, r2)
        r = max(ra / max(sa, 1e-300), rb / max(sb, 1e-300))
        out[d] = r if nonfinite == 0.0 and np.isfinite(r) else np.inf
    return out


def mirror_residual_compiled(sys: SSBatch, mirror: Mirror) -> np.ndarray:
    """:func:`mirror_residual` as one compiled loop over the designs (no temporaries of the batch's size)."""
    A = np.ascontiguousarray(sys.A, dtype=float)
    B = np.ascontiguousarray(sys.B, dtype=float)
    return _mirror_residual(A, B, np.asarray(mirror.perm, dtype=np.int64), np.asarray(mirror.sign, dtype=float),
                            np.asarray(INPUT_MIRROR, dtype=np.int64))


@dataclass(frozen=True)
class Basis:
    """Orthogonal bases of the even and odd halves: each vector has two indices and two weights."""

    eidx: np.ndarray     # (n_e, 2) int64 state indices
    ew: np.ndarray       # (n_e, 2) weights
    oidx: np.ndarray
    ow: np.ndarray
    ieidx: np.ndarray    # (m_e, 2) input indices
    iew: np.ndarray
    ioidx: np.ndarray
    iow: np.ndarray

    def matrix(self, n: int) -> np.ndarray:
        """Dense orthogonal state transform ``T`` (columns: even then odd), ``x = T z``."""
        return np.hstack([_dense(self.eidx, self.ew, n), _dense(self.oidx, self.ow, n)])

    def input_matrix(self) -> np.ndarray:
        """Dense transform of the four track inputs (columns: even then odd)."""
        return np.hstack([_dense(self.ieidx, self.iew, 4), _dense(self.ioidx, self.iow, 4)])


def _dense(idx, w, size):
    T = np.zeros((size, idx.shape[0]))
    for r in range(idx.shape[0]):
        for a in range(2):
            T[idx[r, a], r] += w[r, a]
    return T


def _pairs(perm: np.ndarray, sign: np.ndarray):
    c = 1.0 / np.sqrt(2.0)
    even, odd = [], []
    for i in range(perm.size):
        j = int(perm[i])
        if j == i:
            (even if sign[i] > 0 else odd).append(((i, i), (1.0, 0.0)))
        elif i < j:
            even.append(((i, j), (c, c * sign[i])))
            odd.append(((i, j), (c, -c * sign[i])))
    return even, odd


def _arrays(vecs):
    idx = np.array([v[0] for v in vecs], dtype=np.int64).reshape(-1, 2)
    w = np.array([v[1] for v in vecs], dtype=float).reshape(-1, 2)
    return idx, w


def mirror_basis(mirror: Mirror) -> Basis:
    """Even/odd bases of the states and of the four track inputs."""
    even, odd = _pairs(mirror.perm, mirror.sign)
    ie, io = _pairs(np.array(INPUT_MIRROR), np.ones(4))
    return Basis(*_arrays(even), *_arrays(odd), *_arrays(ie), *_arrays(io))


def identity_basis(n: int) -> Basis:
    """No decoupling: one half holding every state and input, the other empty."""
    e = [((i, i), (1.0, 0.0)) for i in range(n)]
    ie = [((j, j), (1.0, 0.0)) for j in range(4)]
    return Basis(*_arrays(e), *_arrays([]), *_arrays(ie), *_arrays([]))
