"""The constraint violations of the optimiser's problem, compiled (thesis Section 6.1;
:mod:`railopt.optimize.problem` states the formulas and calls this kernel)."""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["bound_violations", "index_outputs"]


@njit(cache=True, nogil=True, error_model="numpy")
def _excess(v, value, scale, sign):
    """One bound's squashed excess: ``g = (v - value) / scale`` (``sign`` +1, a ``max`` bound) or
    ``(value - v) / scale`` (``sign`` -1, a ``min`` bound), ``g / (1 + g)`` where positive."""
    g = (v - value) / scale if sign > 0 else (value - v) / scale
    return g / (1.0 + np.abs(g)) if g > 0 else g


@njit(cache=True, nogil=True, error_model="numpy")
def bound_violations(B, value, scale, sign, ok):
    """``G`` (P x (1 + k)) of the bounded columns ``B`` (P x k): ``k + 1`` in the first column where not
    ``ok``; else per bound :func:`_excess` (:func:`railopt.optimize.problem.violations`; some ten NumPy
    calls a generation otherwise)."""
    P, k = B.shape
    G = np.zeros((P, 1 + k))
    for i in range(P):
        if not ok[i]:
            G[i, 0] = k + 1.0
            continue
        for j in range(k):
            G[i, 1 + j] = _excess(B[i, j], value[j], scale[j], sign[j])
    return G


@njit(cache=True, nogil=True, error_model="numpy")
def index_outputs(R, objectives, bounded, value, scale, sign, infeasible):
    """``F`` (P x m) and ``G`` (P x (1 + k)) of an index table read as rows ``R`` (one a column, P designs;
    ``stable`` first, 1.0 or 0.0): a design is ok where stable and every value read finite; ``F`` its
    rows ``objectives`` (``infeasible`` where not ok) and ``G`` :func:`bound_violations` of its rows
    ``bounded`` (:meth:`railopt.optimize.problem.StudyProblem.outputs`, in one call instead of some ten)."""
    n, P = R.shape
    m, k = objectives.size, bounded.size
    F = np.empty((P, m))
    G = np.zeros((P, 1 + k))
    for i in range(P):
        ok = R[0, i] != 0.0
        for r in range(1, n):
            if not np.isfinite(R[r, i]):
                ok = False
        for j in range(m):
            F[i, j] = R[objectives[j], i] if ok else infeasible
        if not ok:
            G[i, 0] = k + 1.0
            continue
        for j in range(k):
            G[i, 1 + j] = _excess(R[bounded[j], i], value[j], scale[j], sign[j])
    return F, G
