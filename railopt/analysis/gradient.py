"""Deterministic response to the railway gradient (Eq. 3.89, Fig. 3.17).

The track acceleration is piecewise constant (0.4 m/s^2 for 1 s at each
wheelset, delayed), so the system augmented with the four track-velocity
integrators is simulated exactly by zero-order-hold discretisation on a grid
whose step divides the delays (:func:`railopt.track.gradient_grid`).  Peaks are
refined by a parabola through the largest sample and its neighbours.  Each
design is balanced first (exact diagonal similarity, see
:func:`railopt.analysis.stochastic.balance`), so that badly scaled controller
states do not spoil the matrix exponential.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..linear import SSBatch
from ..track import Track, gradient_accel

__all__ = ["discretise", "simulate", "peaks", "refine_peak"]


def discretise(sys: SSBatch, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH of ``[x; v]' = [[A, B], [0, 0]] [x; v] + [0; I] a`` (inputs of ``sys`` are velocities)."""
    P, n, m = sys.B.shape
    N = n + 2 * m
    M = np.zeros((P, N, N))
    M[:, :n, :n] = sys.A
    M[:, :n, n:n + m] = sys.B
    M[:, n:n + m, n + m:] = np.eye(m)
    E = sla.expm(M * dt)
    return E[:, :n + m, :n + m], E[:, :n + m, n + m:]


def simulate(sys: SSBatch, track: Track, tau: np.ndarray, outputs: list[str]):
    """Outputs along the gradient, shape ``(P, N, p)``, and the time vector."""
    from .stochastic import balance
    dt, a = gradient_accel(track, tau)
    sel = sys.select(outputs=outputs)
    d = balance(sys.A)                                  # x = D x_b, exact (powers of 2)
    bal = SSBatch(sys.A * (d[:, None, :] / d[:, :, None]), sys.B / d[:, :, None], sel.C * d[:, None, :],
                  sel.D, sys.states, sys.inputs, sel.outputs)
    Phi, Gam = discretise(bal, dt)
    Cx = np.concatenate([bal.C, bal.D], axis=2)       # outputs from [x; v]
    P, n1 = Phi.shape[0], Phi.shape[1]
    x = np.zeros((P, n1))
    y = np.empty((P, a.shape[0], len(outputs)))
    for k in range(a.shape[0]):
        y[:, k] = np.einsum("pij,pj->pi", Cx, x)
        x = np.einsum("pij,pj->pi", Phi, x) + np.einsum("pij,j->pi", Gam, a[k])
    t = np.arange(a.shape[0]) * dt
    return t, y


def refine_peak(y: np.ndarray) -> np.ndarray:
    """Peak of ``|y|`` along axis 1, refined by a parabola through the top three samples."""
    ay = np.abs(y)
    k = np.argmax(ay, axis=1)
    k = np.clip(k, 1, ay.shape[1] - 2)
    take = lambda off: np.take_along_axis(ay, (k + off)[:, None, ...], axis=1)[:, 0]
    ym, y0, yp = take(-1), take(0), take(1)
    den = ym - 2 * y0 + yp
    with np.errstate(divide="ignore", invalid="ignore"):
        corr = np.where(den < 0, -(yp - ym) ** 2 / (8 * den), 0.0)
    peak = y0 + np.clip(corr, 0.0, None)
    return np.maximum(peak, ay.max(axis=1))


def peaks(sys: SSBatch, track: Track, tau: np.ndarray, outputs: list[str]) -> np.ndarray:
    """Peak absolute value of each output over the gradient, ``(P, p)``."""
    _, y = simulate(sys, track, tau, outputs)
    return refine_peak(y)
