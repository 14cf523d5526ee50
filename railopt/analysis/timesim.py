"""Seeded time-domain simulation of the stochastic and gradient responses (nonlinear laws, thesis 5.3.3).

The adaptive-stiffness law (Eq. 5.18–5.25) is a linear closed loop plus a
static nonlinearity, ``F_nl,i = kappa |z'_v,i| z_D,i``, added to the commanded
force of each suspension.  Its indices cannot come from a Lyapunov solve, so
they are estimated here by simulation:

* **Stochastic track** (thesis 3.7.1): the white track velocity of intensity
  ``q = noise_intensity(track)`` (positive-frequency convention, so that a
  sample variance is directly comparable with :func:`stochastic.covariance`)
  is held constant over each step ``dt`` (samples ``N(0, q/dt)``), passes the
  20 Hz low-pass of each wheelset and reaches wheelset j ``d_j = tau_j/dt``
  steps later (the step divides every delay exactly).  The linear part is
  discretised exactly (zero-order hold); the nonlinear force is evaluated at
  each step from the state and held over the step.  The piecewise-constant
  white input has the PSD ``q sinc^2(f dt)``: with dt ~ 1.8 ms its loss at
  20 Hz is 0.4 %, and the bias on J1 is well below the sampling error (the
  primary-deflection rates, with more high-frequency content, lose ~1 %).
* **Record length and sampling error**: after a warm-up of ``WARMUP_S``
  seconds the record (``T_sim``, default 120 s) is cut into ``N_BATCH``
  batches; the second moments of each batch give the estimate (their mean) and
  its standard error (batch means, ``std / sqrt(N_BATCH)``).  For J1 = sigma
  the error propagates as ``se_J1 = se_var / (2 J1)``; it is reported in the
  columns ``J1L_se_pct_g`` … ``J1sup_se_pct_g`` and ``J4_se_W``.  Checked on
  the linear law over 60 seeds (240 s): the standardised error
  ``(J1_sim - J1_cov) / se`` has a spread of 1.0–1.1 (Student t with 19 degrees
  of freedom: 1.06) and a mean of -0.2 (J1 about 0.3 % low from the held white
  input), so the stated error is honest and the bias is below it.  Every design
  of a population sees the same track (common random numbers, seed
  ``sim_seed``), so differences between designs are much more accurate than
  the absolute error.
* **Control variate** (default of :func:`stats`): each design is
  also simulated with kappa = 0 on the same track; the linear loop's moments
  are known exactly (Lyapunov), so ``exact_lin + mean(nl - lin)`` has a
  sampling error 5–10 times smaller than the plain estimate (at kappa = 1e6,
  120 s: se(J1sup) ~ 0.01 %g instead of ~0.07 %g) and the held-input bias
  cancels to first order.  The reported error is that of this estimate.
* **Gradient** (Eq. 3.89): the same loop with the piecewise-constant track
  acceleration of :func:`railopt.track.gradient_accel` on a grid refined to
  about ``DT_TARGET``; with kappa = 0 it reproduces :mod:`.gradient` exactly.

* **Kernel**: one compiled loop over the steps simulates :data:`LANES`
  designs side by side (the design index is the innermost, contiguous axis),
  the blocks of a population on the worker threads (``RAILOPT_THREADS``);
  each design sees the operations of the one-design loop in the same order,
  so the numbers do not depend on the blocking or the threads.

An unstable linear part, or a simulation that diverges, is an infeasible
design (stable False, NaN indices), never a crash.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np
import pandas as pd
import scipy.linalg as sla

from ..linear import SSBatch
from ..track import Track, gradient_accel, gradient_grid, noise_intensity
from . import stochastic
from .gradient import refine_peak, with_velocity_integrators, zoh

__all__ = ["DT_TARGET", "WARMUP_S", "N_BATCH", "sim_step", "simulate_inputs", "stochastic_moments", "batch_stats",
           "gradient_response", "stats", "NL_SIGNALS", "NL_INPUTS"]

DT_TARGET = 2.0e-3        # s, largest simulation step
WARMUP_S = 20.0           # s, discarded start of each stochastic record
N_BATCH = 20              # batches for the batch-means standard error
NL_SIGNALS = ("vel_L", "vel_T", "zD1", "zD2")   # outputs the nonlinear force is computed from
NL_INPUTS = ("Fnl1", "Fnl2")                    # inputs the nonlinear force enters at
_DIVERGED = 1e6           # |state| beyond this: the simulation diverged
LANES = 8                 # designs simulated side by side in one compiled block (the lanes of its inner loops)


# -- grid and discretisation ----------------------------------------------------------------

def sim_step(track: Track, tau: np.ndarray, dt_target: float = DT_TARGET) -> tuple[float, int, np.ndarray]:
    """Step ``dt <= dt_target`` dividing every delay and the gradient grid: ``(dt, m, d)``.

    ``m`` is the refinement of :func:`railopt.track.gradient_grid`'s step and
    ``d`` the delays in steps (integers).
    """
    dt_g, _, _ = gradient_grid(track, tau)
    m = max(1, int(np.ceil(dt_g / dt_target - 1e-9)))
    dt = dt_g / m
    d = np.round(np.asarray(tau) / dt).astype(np.int64)
    return dt, m, d


# -- the simulation kernel ------------------------------------------------------------------

def _kernel_py(Phi, Gam, Cy, Dy, Cn, kappa, U, n_warm, n_batch, batch_len, pa, pb, store):
    """Reference implementation of :func:`_kernel` (same arguments; used when numba is missing)."""
    P, n = Phi.shape[0], Phi.shape[1]
    p = Cy.shape[1]
    nsteps = n_warm + n_batch * batch_len
    mom = np.zeros((P, max(n_batch, 1), p + len(pa)))
    ys = np.zeros((P, nsteps if store else 1, p))
    ok = np.ones(P, dtype=np.bool_)
    for k in range(P):
        x = np.zeros(n)
        for t in range(nsteps):
            z = Cn[k] @ x
            f = np.array([kappa[k] * abs(z[0]) * z[2], kappa[k] * abs(z[1]) * z[3]])
            u = np.concatenate([U[t], f])
            y = Cy[k] @ x + Dy[k] @ u
            if store:
                ys[k, t] = y
            if t >= n_warm and n_batch > 0:
                b = (t - n_warm) // batch_len
                mom[k, b, :p] += y * y
                mom[k, b, p:] += y[pa] * y[pb]
            x = Phi[k] @ x + Gam[k] @ u
            if not np.all(np.abs(x) < _DIVERGED):
                ok[k] = False
                break
    if n_batch > 0:
        mom /= batch_len
    return mom, ys, ok


try:  # pragma: no cover - exercised whenever numba is installed (a declared dependency)
    import numba

    @numba.njit(cache=True, inline="always")
    def _affine(M, N, k, x, u, out):
        """``out = M[k] x + N[k] u`` (loops: the compiled kernel's matrix-vector step)."""
        for i in range(out.shape[0]):
            s = 0.0
            for j in range(x.shape[0]):
                s += M[k, i, j] * x[j]
            for j in range(u.shape[0]):
                s += N[k, i, j] * u[j]
            out[i] = s

    @numba.njit(cache=True)
    def _kernel_one(Phi, Gam, Cy, Dy, Cn, kappa, U, n_warm, n_batch, batch_len, pa, pb, store):
        """Compiled :func:`_kernel_py`, one design after the other (the twin of :func:`_kernel_lanes`)."""
        P, n = Phi.shape[0], Phi.shape[1]
        p, mu, m = Cy.shape[1], U.shape[1], Gam.shape[2]
        npair = pa.shape[0]
        nsteps = n_warm + n_batch * batch_len
        mom = np.zeros((P, max(n_batch, 1), p + npair))
        ys = np.zeros((P, nsteps if store else 1, p))
        ok = np.ones(P, dtype=np.bool_)
        x = np.zeros(n)
        xn = np.zeros(n)
        u = np.zeros(m)
        y = np.zeros(p)
        for k in range(P):
            x[:] = 0.0
            for t in range(nsteps):
                z0 = 0.0
                z1 = 0.0
                z2 = 0.0
                z3 = 0.0
                for j in range(n):
                    z0 += Cn[k, 0, j] * x[j]
                    z1 += Cn[k, 1, j] * x[j]
                    z2 += Cn[k, 2, j] * x[j]
                    z3 += Cn[k, 3, j] * x[j]
                for j in range(mu):
                    u[j] = U[t, j]
                u[mu] = kappa[k] * abs(z0) * z2
                u[mu + 1] = kappa[k] * abs(z1) * z3
                if store or (t >= n_warm and n_batch > 0):
                    _affine(Cy, Dy, k, x, u, y)
                    if store:
                        for i in range(p):
                            ys[k, t, i] = y[i]
                    if t >= n_warm and n_batch > 0:
                        b = (t - n_warm) // batch_len
                        for i in range(p):
                            mom[k, b, i] += y[i] * y[i]
                        for q in range(npair):
                            mom[k, b, p + q] += y[pa[q]] * y[pb[q]]
                _affine(Phi, Gam, k, x, u, xn)
                big = 0.0
                for i in range(n):
                    if not abs(xn[i]) < _DIVERGED:
                        big = 1.0
                x[:] = xn
                if big > 0.0:
                    ok[k] = False
                    break
        if n_batch > 0:
            for k in range(P):
                for b in range(n_batch):
                    for i in range(p + npair):
                        mom[k, b, i] /= batch_len
        return mom, ys, ok

    @numba.njit(cache=True, nogil=True)
    def _kernel_lanes(M, Cyd, Cn, kappa, U, n_warm, n_batch, batch_len, pa, pb, store, mom, ys, ok, blo, bhi):
        """Blocks ``blo..bhi`` of :data:`LANES` designs, simulated side by side (in place into ``mom, ys, ok``).

        ``M[blk] = [Phi | Gam]`` ``(n, n + m, LANES)``, ``Cyd[blk] = [Cy | Dy]`` ``(p, n + m, LANES)``,
        ``Cn[blk]`` ``(4, n, LANES)``, ``kappa[blk]`` ``(LANES,)``: the design index is the last
        (contiguous) axis, so every inner loop runs over the lanes.  Each lane performs the
        operations of :func:`_kernel_py` in the same order (the same floating-point result); a lane
        that diverges stops accumulating and is zeroed.
        """
        n, nm, L = M.shape[1], M.shape[2], M.shape[3]
        p, mu = Cyd.shape[1], U.shape[1]
        npair = pa.shape[0]
        nsteps = n_warm + n_batch * batch_len
        P = ok.shape[0]
        v = np.zeros((nm, L))
        xn = np.zeros((n, L))
        y = np.zeros((p, L))
        z = np.zeros((4, L))
        acc = np.zeros((p + npair, L))
        alive = np.zeros(L)
        bad = np.zeros(L)
        for blk in range(blo, bhi):
            base = blk * L
            Mb, Cb, Nb, kb = M[blk], Cyd[blk], Cn[blk], kappa[blk]
            v[:, :] = 0.0
            acc[:, :] = 0.0
            for b in range(L):
                alive[b] = 1.0 if base + b < P else 0.0
            for t in range(nsteps):
                z[:, :] = 0.0
                for j in range(n):
                    for c in range(4):
                        for b in range(L):
                            z[c, b] += Nb[c, j, b] * v[j, b]
                for j in range(mu):
                    for b in range(L):
                        v[n + j, b] = U[t, j]
                for b in range(L):
                    v[n + mu, b] = kb[b] * abs(z[0, b]) * z[2, b]
                    v[n + mu + 1, b] = kb[b] * abs(z[1, b]) * z[3, b]
                rec = t >= n_warm and n_batch > 0
                if store or rec:
                    y[:, :] = 0.0
                    for i in range(p):
                        for j in range(nm):
                            for b in range(L):
                                y[i, b] += Cb[i, j, b] * v[j, b]
                    if store:
                        for b in range(L):
                            if alive[b] > 0.0:
                                for i in range(p):
                                    ys[base + b, t, i] = y[i, b]
                    if rec:
                        for i in range(p):
                            for b in range(L):
                                acc[i, b] += alive[b] * (y[i, b] * y[i, b])
                        for q in range(npair):
                            for b in range(L):
                                acc[p + q, b] += alive[b] * (y[pa[q], b] * y[pb[q], b])
                xn[:, :] = 0.0
                for i in range(n):
                    for j in range(nm):
                        for b in range(L):
                            xn[i, b] += Mb[i, j, b] * v[j, b]
                for b in range(L):
                    bad[b] = 0.0
                for i in range(n):
                    for b in range(L):
                        bad[b] = bad[b] if abs(xn[i, b]) < _DIVERGED else 1.0
                live = 0
                for b in range(L):
                    if bad[b] > 0.0 and alive[b] > 0.0:
                        alive[b] = 0.0
                        ok[base + b] = False
                        if rec:                      # the partial batch, as the one-design kernel leaves it
                            bt = (t - n_warm) // batch_len
                            for i in range(p + npair):
                                mom[base + b, bt, i] = acc[i, b] / batch_len
                    if alive[b] > 0.0:
                        live += 1
                for i in range(n):
                    for b in range(L):
                        v[i, b] = xn[i, b] if alive[b] > 0.0 else 0.0
                if rec and (t - n_warm + 1) % batch_len == 0:      # a batch is complete
                    bt = (t - n_warm) // batch_len
                    for b in range(L):
                        if alive[b] > 0.0:
                            for i in range(p + npair):
                                mom[base + b, bt, i] = acc[i, b] / batch_len
                    acc[:, :] = 0.0
                if live == 0:
                    break
except ImportError:  # pragma: no cover
    numba = None


def _lanes(A: np.ndarray, nb: int) -> np.ndarray:
    """``(P, r, c)`` -> ``(nb, r, c, LANES)``: designs on the last axis, zero-padded to whole blocks."""
    P = A.shape[0]
    out = np.zeros((nb * LANES,) + A.shape[1:])
    out[:P] = A
    return np.ascontiguousarray(out.reshape((nb, LANES) + A.shape[1:]).transpose(0, 2, 3, 1))


def _kernel(Phi, Gam, Cy, Dy, Cn, kappa, U, n_warm, n_batch, batch_len, pa, pb, store, threads=None):
    """The simulation of :func:`_kernel_py` (same arguments and results), compiled and batched.

    The designs are simulated :data:`LANES` at a time (one block: the lanes of
    every inner loop; a padded lane has zero matrices), the blocks on the
    worker threads of :func:`railopt.fast.evaluator.pool` (``threads``, default
    ``RAILOPT_THREADS``).  Every design sees the operations of the one-design
    kernel in the same order, so the results are the same to the last bit.
    """
    if numba is None:  # pragma: no cover
        return _kernel_py(Phi, Gam, Cy, Dy, Cn, kappa, U, n_warm, n_batch, batch_len, pa, pb, store)
    from ..fast.evaluator import THREADS, pool
    P, n = Phi.shape[0], Phi.shape[1]
    p, npair = Cy.shape[1], len(pa)
    nsteps = n_warm + n_batch * batch_len
    nb = -(-P // LANES)
    M = _lanes(np.concatenate([Phi, Gam], axis=2), nb)
    Cyd = _lanes(np.concatenate([Cy, Dy], axis=2), nb)
    Cnl = _lanes(Cn, nb)
    kap = np.zeros(nb * LANES)
    kap[:P] = kappa
    kap = np.ascontiguousarray(kap.reshape(nb, LANES))
    mom = np.zeros((P, max(n_batch, 1), p + npair))
    ys = np.zeros((P, nsteps if store else 1, p))
    ok = np.ones(P, dtype=np.bool_)
    U = np.ascontiguousarray(U, dtype=float)
    args = (M, Cyd, Cnl, kap, U, int(n_warm), int(n_batch), int(batch_len), pa, pb, bool(store), mom, ys, ok)
    threads = min(THREADS if threads is None else int(threads), nb)
    if threads <= 1:
        _kernel_lanes(*args, 0, nb)
    else:
        edges = np.linspace(0, nb, threads + 1).round().astype(int)
        for f in [pool().submit(_kernel_lanes, *args, int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]:
            f.result()
    return mom, ys, ok


def simulate_inputs(sys: SSBatch, U: np.ndarray, dt: float, outputs: list[str], kappa: np.ndarray | None = None,
                    n_warm: int = 0, n_batch: int = 0, pairs: list[tuple[str, str]] = (), store: bool = False):
    """Simulate ``sys`` (inputs: the columns of ``U`` then, if it has them, ``Fnl1, Fnl2``) on a step ``dt``.

    ``U`` ``(N, mu)`` is the same input sequence for every design, held over each
    step.  ``Fnl1, Fnl2`` are fed back as ``kappa |vel_i| z_D,i`` from the
    outputs ``vel_L, vel_T, zD1, zD2`` (with kappa 0 or no such inputs the
    simulation is linear).  Returns ``(moments, y, ok)``: per-batch mean
    squares of the outputs and mean products of the ``pairs`` (``(P, n_batch,
    p + len(pairs))``), the stored outputs ``(P, N, p)`` if ``store``, and the
    designs whose simulation stayed bounded.
    """
    P = sys.size
    mu = U.shape[1]
    nl = "Fnl1" in sys.inputs
    if nl:
        order = [i for i in range(len(sys.inputs)) if sys.inputs[i] not in ("Fnl1", "Fnl2")] + \
            sys.input_index(["Fnl1", "Fnl2"])
        B, D = sys.B[:, :, order], sys.D[:, :, order]
    else:
        B = np.concatenate([sys.B, np.zeros((P, sys.nstates, 2))], axis=2)
        D = np.concatenate([sys.D, np.zeros((P, len(sys.outputs), 2))], axis=2)
    if B.shape[2] != mu + 2:
        raise ValueError(f"simulate_inputs: U has {mu} columns, the system {B.shape[2] - 2} inputs")
    Phi, Gam = zoh(sys.A, B, dt)
    sel = sys.output_index(outputs)
    Cy, Dy = sys.C[:, sel], D[:, sel]
    if nl:
        ncols = sys.output_index(list(NL_SIGNALS))
        if np.abs(D[:, ncols]).max() > 1e-12 * max(np.abs(D).max(), 1.0):      # round-off of connect() is fine
            raise ValueError("simulate_inputs: the nonlinearity's signals must not depend on its inputs directly")
        Cn = sys.C[:, ncols]
    else:
        Cn = np.zeros((P, 4, sys.nstates))
    kap = np.zeros(P) if (kappa is None or not nl) else np.broadcast_to(np.asarray(kappa, float), (P,)).copy()
    pa = np.array([outputs.index(a) for a, _ in pairs], dtype=np.int64)
    pb = np.array([outputs.index(b) for _, b in pairs], dtype=np.int64)
    N = U.shape[0]
    batch_len = (N - n_warm) // n_batch if n_batch > 0 else 0
    if n_batch == 0:
        n_warm = N
    return _kernel(np.ascontiguousarray(Phi), np.ascontiguousarray(Gam), np.ascontiguousarray(Cy),
                   np.ascontiguousarray(Dy), np.ascontiguousarray(Cn), kap, np.ascontiguousarray(U, dtype=float),
                   int(n_warm), int(n_batch), int(batch_len), pa, pb, bool(store))


def stochastic_moments(sys: SSBatch, track: Track, tau: np.ndarray, outputs: list[str], T: float, seed: int,
                       kappa: np.ndarray | None = None, pairs: list[tuple[str, str]] = (),
                       n_batch: int = N_BATCH, warmup: float = WARMUP_S, dt_target: float = DT_TARGET):
    """Batch second moments of ``outputs`` (and mean products of ``pairs``) on the stochastic track.

    ``sys`` has inputs ``vw1..vw4`` (and optionally ``Fnl1, Fnl2``).  The record
    of ``T`` seconds (after ``warmup``) is cut into ``n_batch`` batches.
    Returns ``(batches, ok)``: ``(P, n_batch, p + len(pairs))`` batch means of
    the squares and products, and the designs whose simulation stayed bounded.
    :func:`batch_stats` turns them into estimates and standard errors.
    """
    full = stochastic.with_track_filter(sys, track, keep=tuple(nm for nm in sys.inputs if nm in NL_INPUTS))
    dt, _, d = sim_step(track, tau, dt_target)
    iw = full.input_index([f"w{j}" for j in range(1, 5)])
    sel = full.output_index(outputs)
    if np.any(full.D[:, sel][:, :, iw]):
        raise ValueError("stochastic_moments: outputs with direct feedthrough from white noise")
    n_warm = int(round(warmup / dt))
    batch_len = int(np.ceil(T / dt / n_batch))
    N = n_warm + n_batch * batch_len
    rng = np.random.default_rng(int(seed))
    e = rng.standard_normal(N + int(d.max())) * np.sqrt(noise_intensity(track) / dt)
    U = np.stack([e[d.max() - dj: d.max() - dj + N] for dj in d], axis=1)      # U[t, j] = e(t - d_j)
    mom, _, ok = simulate_inputs(full, U, dt, list(outputs), kappa, n_warm, n_batch, list(pairs))
    return mom, ok


def batch_stats(batches: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Estimate (mean over batches) and its standard error ``std / sqrt(n_batch)`` (batch means)."""
    nb = batches.shape[1]
    return batches.mean(axis=1), batches.std(axis=1, ddof=1) / np.sqrt(nb)


def gradient_response(sys: SSBatch, track: Track, tau: np.ndarray, outputs: list[str],
                      kappa: np.ndarray | None = None, dt_target: float = DT_TARGET):
    """Outputs along the railway gradient (Eq. 3.89) with the nonlinear feedback.

    Parameters
    ----------
    sys : SSBatch
        Closed loop with inputs ``vw1..vw4`` and optionally ``Fnl1, Fnl2``.
    track : Track
    tau : ndarray, shape (4,)
    outputs : list of str
    kappa : ndarray, shape (P,), optional
        Adaptive-stiffness gain (None: linear).
    dt_target : float
        Largest step (s).

    Returns
    -------
    t : ndarray, shape (N,)
    y : ndarray, shape (P, N, p)
    ok : ndarray of bool, shape (P,)
        Simulation stayed bounded.

    Notes
    -----
    The track acceleration of :func:`railopt.track.gradient_accel` is piecewise
    constant on its grid; held on the ``m`` times finer grid of :func:`sim_step`
    it is the same signal, so the loop augmented with the four track-velocity
    integrators (:func:`railopt.analysis.gradient.with_velocity_integrators`) is
    simulated exactly apart from the hold of the nonlinear force over each step.
    """
    dt, m, _ = sim_step(track, tau, dt_target)
    N = int(np.ceil(track.t_end / dt)) + 1
    a = np.repeat(gradient_accel(track, tau)[1], m, axis=0)[:N]
    aug = with_velocity_integrators(sys, keep=tuple(nm for nm in sys.inputs if nm in NL_INPUTS))
    _, y, ok = simulate_inputs(aug, a, dt, list(outputs), kappa, store=True)
    return np.arange(N) * dt, y, ok


# -- the time-domain route -------------------------------------------------------------------

def stats(sys: SSBatch, track: Track, tau: np.ndarray, outputs: list[str], gradient_outputs: list[str],
          run: np.ndarray | None = None, pairs: list[tuple[str, str]] = (), *, kappa: np.ndarray, T: float,
          seed: int, control_variate: bool = True):
    """Time-domain route: simulated covariances and gradient peaks of a loop with the nonlinear force.

    The same signature as the other routes of :mod:`railopt.evaluator`
    (:func:`railopt.fast.evaluator.fast_stats`, the Lyapunov and frequency
    routes), plus the law's gain and the record.

    Parameters
    ----------
    sys : SSBatch
        Closed loop with inputs ``vw1..vw4, Fnl1, Fnl2`` (the adaptive-stiffness
        force enters at ``Fnl1, Fnl2``), built by :func:`railopt.system.build`.
    track : Track
    tau : ndarray, shape (4,)
        Wheelset delays (s).
    outputs : list of str
        Outputs whose covariance is estimated (variances, and the ``pairs``).
    gradient_outputs : list of str
        Outputs whose peak on the gradient is wanted.
    run : ndarray of bool, optional
        Designs to simulate (default: all).
    pairs : list of (str, str)
        Off-diagonal covariances to estimate (the others stay 0).
    kappa : ndarray, shape (P,)
        Adaptive-stiffness gain (N s/m^2), ``F_nl,i = kappa |z'_v,i| z_D,i``.
    T : float
        Record length after the warm-up (s).
    seed : int
        Seed of the simulated track (common random numbers across the population).
    control_variate : bool
        Estimate ``exact_linear + mean(batch_nl - batch_lin)`` (default) or the
        plain sample moments.

    Returns
    -------
    Y : ndarray, shape (P, p, p)
        Estimated covariance (diagonal and ``pairs``).
    peak : ndarray, shape (P, g)
    ok : ndarray of bool, shape (P,)
        Stable linear part, bounded simulations, finite results.
    batches : ndarray, shape (P, N_BATCH, p + len(pairs))
        Batch estimates of the variances and the pairs, for the sampling
        errors (:func:`railopt.analysis.indices.sampling_errors`).

    Notes
    -----
    Thesis Eq. 5.18-5.25; the simulation is described in the module docstring.
    """
    P = sys.size
    kappa = np.broadcast_to(np.asarray(kappa, float), (P,))
    lin = sys.select(inputs=[f"vw{j}" for j in range(1, 5)])
    ok = np.ones(P, bool) if run is None else np.asarray(run, bool).copy()
    ok &= stochastic.is_stable(stochastic.with_track_filter(lin, track).A)
    outs = list(outputs)
    p, pairs = len(outs), list(pairs)
    Y = np.zeros((P, p, p))
    batches = np.full((P, N_BATCH, p + len(pairs)), np.nan)
    peak = np.zeros((P, len(gradient_outputs)))
    idx = np.flatnonzero(ok)
    if idx.size:
        sub = sys.take(idx)
        n = idx.size
        if control_variate:
            both = sys.take(np.concatenate([idx, idx]))
            kap = np.concatenate([kappa[idx], np.zeros(n)])
            b, ok_s = stochastic_moments(both, track, tau, outs, T, seed, kap, pairs)
            ok_s = ok_s[:n] & ok_s[n:]
            Yl, _, _ = stochastic.covariance(lin.take(idx), track, tau, outs)
            exact = np.concatenate([np.diagonal(Yl, axis1=1, axis2=2)] +
                                   [Yl[:, outs.index(a), outs.index(c)][:, None] for a, c in pairs], axis=1)
            b = b[:n] - b[n:] + exact[:, None, :]
        else:
            b, ok_s = stochastic_moments(sub, track, tau, outs, T, seed, kappa[idx], pairs)
        mean = b.mean(axis=1)
        _, yg, ok_g = gradient_response(sub, track, tau, list(gradient_outputs), kappa[idx])
        Ysub = np.zeros((n, p, p))
        Ysub[:, np.arange(p), np.arange(p)] = mean[:, :p]
        for q, (a, c) in enumerate(pairs):
            ia, ic = outs.index(a), outs.index(c)
            Ysub[:, ia, ic] = Ysub[:, ic, ia] = mean[:, p + q]
        pk = refine_peak(yg)
        good = ok_s & ok_g & np.isfinite(pk).all(axis=1) & np.isfinite(mean).all(axis=1)
        Y[idx] = np.where(good[:, None, None], Ysub, 0.0)
        batches[idx] = b
        peak[idx] = np.where(good[:, None], pk, 0.0)
        ok[idx] = good
    return Y, peak, ok, batches
