"""The constraint violations of the optimiser's problem, compiled (thesis Section 6.1;
:mod:`railopt.optimize.problem` states the formulas and calls this kernel)."""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["bound_violations"]


@njit(cache=True, nogil=True, error_model="numpy")
def bound_violations(B, value, scale, sign, ok):
    """``G`` (P x (1 + k)) of the bounded columns ``B`` (P x k): ``k + 1`` in the first column where not
    ``ok``; else per bound the excess ``g = (v - value) / scale`` (``sign`` +1, a ``max`` bound) or
    ``(value - v) / scale`` (``sign`` -1, a ``min`` bound), squashed to ``g / (1 + g)`` where positive
    (:func:`railopt.optimize.problem.violations`; some ten NumPy calls a generation otherwise)."""
    P, k = B.shape
    G = np.zeros((P, 1 + k))
    for i in range(P):
        if not ok[i]:
            G[i, 0] = k + 1.0
            continue
        for j in range(k):
            g = (B[i, j] - value[j]) / scale[j] if sign[j] > 0 else (value[j] - B[i, j]) / scale[j]
            G[i, 1 + j] = g / (1.0 + np.abs(g)) if g > 0 else g
    return G
