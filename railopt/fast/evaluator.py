"""Fast population evaluator: stochastic covariances and gradient peaks of a closed-loop batch.

Same mathematics as the reference route (:func:`railopt.analysis.stochastic.covariance`
for Eq. 3.99 and :func:`railopt.analysis.gradient.peaks` for Eq. 3.89 on the
same time grid), organised for speed:

* the bounce/pitch decoupling of a symmetric vehicle (:mod:`.symmetry`),
  verified design by design, otherwise the full model;
* the track low-pass treated as a cascade (no Schur step for its states);
* one matrix exponential per half and design for the delayed-input terms, and
  one more for the zero-order hold of the gradient only where the record is
  not stepped mode by mode;
* each design balanced by an exact diagonal similarity (powers of 2);
* the gradient recursion stepped mode by mode (O(n) per step, the exact
  zero-order hold in the eigenvector coordinates of the Schur factor) where
  those are well conditioned and the record's own rounding estimate is small,
  otherwise by the dense transition matrix;
* the gradient recursion stopped as soon as a bound proves that no later
  sample can reach the peak (same peak, same parabola): mode by mode from the
  eigenvectors of the Schur factor where they are well conditioned, otherwise
  from a Lyapunov function;
* every half in the coordinates of its real Schur form (one factorisation for
  the Lyapunov solve, the exponential, the delay terms and the gradient);
* compiled loops over the population (:mod:`.kernels`), in parallel threads,
  with a compiled Francis QR for the Schur step (:mod:`.schur`; LAPACK ``dgees`` where
  it does not converge), ``dtrevc`` for the eigenvectors of the
  stopping bound and compiled Bartels–Stewart substitution for the Sylvester steps;
* gradient outputs that are identical for the whole population (F_a = F_c
  for an ideal actuator) or identically zero (passive) computed once or not at
  all;
* every covariance solution checked by its relative Lyapunov residual (probe
  vectors, in the balanced coordinates of the design) and a finite output
  covariance: a design that fails is handed back to the caller for the
  reference route, never returned as a number;
* freed memory kept in the process heap (:mod:`.heap`), so the per-call
  arrays are not page-faulted in again on every call;
* the mirror and its bases found once per set of state names (and verified
  design by design every time); delays may differ per design (one kernel call
  per distinct set).
"""
from __future__ import annotations

import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .. import threads_from_env
from ..analysis.stochastic import RESIDUAL_TOL
from ..linear import SSBatch
from ..track import Track, gradient_accel, noise_intensity
from . import kernels
from .heap import keep_freed_memory
from .symmetry import Basis, Mirror, find_mirror, identity_basis, mirror_basis, mirror_residual_compiled

__all__ = ["fast_stats", "SYMMETRY_TOL", "THREADS", "pool", "last_run"]

#: largest relative asymmetry ``|R A R^T - A| / max|A|`` accepted for the decoupled route
SYMMETRY_TOL = 1e-12
MARGIN = 1e-9           # stability margin, as railopt.analysis.stochastic.is_stable
#: stop the gradient recursion once no later sample can reach the peak (exact; False: always to t_end)
STOP_EARLY = True
#: bound the later samples mode by mode where the eigenvectors are well conditioned (False: Lyapunov bound only)
MODAL_BOUND = True
#: largest estimated rounding error of a gradient peak stepped mode by mode, relative to the peak; above it the
#: design's record is stepped again by the dense recursion (kernels._modal_record).  The estimate is pessimistic:
#: on 600 random modal_s4 / local_cf_s2 designs the actual error was at most 0.25 times it, and 5e-12 at most
RECORD_TOL = 1e-10

#: fixed probe vectors of the residual check (standard normal entries, longer than any half)
_PROBES = np.random.default_rng(20130).standard_normal((2, 512))

#: worker threads (environment RAILOPT_THREADS, default: the CPUs this process may use)
THREADS = threads_from_env(len(os.sched_getaffinity(0)))
_POOL: ThreadPoolExecutor | None = None
_POOL_PID = 0
keep_freed_memory()     # the per-call arrays reused from the heap, not faulted in again (.heap)

#: diagnostics of the last call (designs per route), for tests and the benchmark
last_run: dict = {}


_OUTPUT_ROWS: dict = {}


def _rows(sys: SSBatch, outputs: list[str]) -> np.ndarray:
    """Output rows on ``[x; v]``: ``[C, D]`` of the named outputs, ``(P, p, n + 4)`` (inputs ``vw1..vw4``).

    The row numbers are found once per set of output names (the same every generation)."""
    key = (sys.outputs, tuple(outputs))
    idx = _OUTPUT_ROWS.get(key)
    if idx is None:
        if len(_OUTPUT_ROWS) > 256:
            _OUTPUT_ROWS.clear()
        idx = _OUTPUT_ROWS[key] = np.asarray(sys.output_index(outputs), dtype=np.int64)
    return kernels.gather_rows(np.ascontiguousarray(sys.C, dtype=float), np.ascontiguousarray(sys.D, dtype=float),
                               idx)


def _unique_rows(Cg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct non-zero output rows (over the whole population) and, per output, its row or -1."""
    return kernels.unique_rows(np.ascontiguousarray(Cg))


def pool() -> ThreadPoolExecutor:
    """The shared worker threads (created on first use, and again in a forked child process)."""
    global _POOL, _POOL_PID
    if _POOL is None or _POOL_PID != os.getpid():
        _POOL = ThreadPoolExecutor(max_workers=THREADS, thread_name_prefix="railopt-fast")
        _POOL_PID = os.getpid()
    return _POOL


def _parallel(kernel, args, count: int, threads: int, chunk: int = 1):
    """Run ``kernel(*args, lo, hi)`` over ``range(count)`` on ``threads`` threads (the caller's and
    ``threads - 1`` workers), each taking the next span as it finishes one.

    Guided spans: a thread's share of what is left, at least ``chunk`` designs, so that the threads
    finish within about ``chunk`` designs of each other with few spans (each span's calls cost the
    threads a hand-over of the GIL; half of a share, twelve spans a population of 100 instead of
    seven, was 1.5-1.7 % slower a call, alternating in one process).
    """
    if threads <= 1 or count <= chunk:
        kernel(*args, 0, count)
        return
    lock = threading.Lock()
    state = [0]

    def work():
        while True:
            with lock:
                lo = state[0]
                hi = min(count, lo + max(chunk, -(-(count - lo) // threads)))
                state[0] = hi
            if lo >= count:
                return
            kernel(*args, lo, hi)
    helpers = [pool().submit(work) for _ in range(threads - 1)]
    work()
    for f in helpers:                 # a helper that never started has nothing left to do
        if not f.cancel():
            f.result()


def _probes(n: int) -> np.ndarray:
    if n <= _PROBES.shape[1]:
        return _PROBES[:, :n].copy()
    return np.random.default_rng(20130).standard_normal((2, n))


_MIRRORS: dict = {}
_BASES: dict = {}


def _basis(mirror: Mirror | int) -> Basis:
    """Bases of a mirror (or the identity basis of ``n`` states), built once."""
    key = mirror if isinstance(mirror, int) else (mirror.perm.tobytes(), mirror.sign.tobytes())
    basis = _BASES.get(key)
    if basis is None:
        if len(_BASES) > 256:
            _BASES.clear()
        basis = _BASES[key] = identity_basis(mirror) if isinstance(mirror, int) else mirror_basis(mirror)
    return basis


def _per_design_delays(sys, track, tau, stochastic_outputs, gradient_outputs, run, decouple, threads):
    """:func:`fast_stats` with delays ``(P, 4)``: one call per distinct row of delays."""
    if tau.shape != (sys.size, 4):
        raise ValueError(f"fast_stats: tau must have shape (4,) or ({sys.size}, 4), got {tau.shape}")
    Y = np.full((sys.size, len(stochastic_outputs), len(stochastic_outputs)), np.inf)
    peaks = np.full((sys.size, len(gradient_outputs)), np.nan)
    info = np.full(sys.size, kernels.SKIPPED, dtype=np.int64)
    rows, group = np.unique(tau, axis=0, return_inverse=True)
    for g in range(rows.shape[0]):
        idx = np.flatnonzero(group.ravel() == g)
        Y[idx], peaks[idx], info[idx] = fast_stats(sys.take(idx), track, rows[g], stochastic_outputs,
                                                   gradient_outputs, run[idx], decouple, threads)
    return Y, peaks, info


def _mirror(sys: SSBatch):
    """Mirror of the batch's states and the designs it holds for (found once per set of state names).

    The mirror found earlier for the same states is tried first; where it does
    not hold for every design it is searched again on this batch.
    """
    key = (sys.states, sys.inputs)
    mirror = _MIRRORS.get(key)
    if mirror is not None:
        sym = mirror_residual_compiled(sys, mirror) <= SYMMETRY_TOL
        if sym.all():
            return mirror, sym
    found = find_mirror(sys)
    if found is None:
        return (mirror, sym) if mirror is not None else (None, None)
    if len(_MIRRORS) > 256:
        _MIRRORS.clear()
    _MIRRORS[key] = found
    return found, mirror_residual_compiled(sys, found) <= SYMMETRY_TOL


_GRIDS: dict = {}


def _grid(track: Track, tau: np.ndarray) -> tuple[float, np.ndarray, bool, np.ndarray]:
    """The gradient's time step and track accelerations (:func:`railopt.track.gradient_accel`), whether
    every delay is a whole number of steps, and those numbers of steps; kept per acceleration array and
    delays (the same for every generation of a study)."""
    dt, acc = gradient_accel(track, tau)
    key = (id(acc), tau.tobytes())
    hit = _GRIDS.get(key)
    if hit is not None and hit[0] is acc:
        return dt, acc, hit[1], hit[2]
    ratio = tau / dt
    integral = bool(np.all(np.abs(ratio - np.round(ratio)) < 1e-9 * np.maximum(1.0, ratio)))
    ksteps = np.round(ratio).astype(np.int64)
    ksteps.flags.writeable = False
    if len(_GRIDS) > 64:
        _GRIDS.clear()
    _GRIDS[key] = (acc, integral, ksteps)
    return dt, acc, integral, ksteps


_INPUTS: dict = {}


def _half_inputs(basis: Basis, acc: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Track accelerations in the basis's input coordinates (even then odd columns), whether each sample
    differs from the one before (a new input segment) and the first sample from which all are zero.

    Kept per basis and acceleration array (:func:`railopt.track.gradient_accel` keeps those per track).
    """
    key = (id(basis), id(acc))
    hit = _INPUTS.get(key)
    if hit is not None and hit[0] is basis and hit[1] is acc:
        return hit[2]
    acc_t = np.ascontiguousarray(acc @ basis.input_matrix())
    change = np.any(np.diff(acc_t, axis=0, prepend=0.0) != 0, axis=1)
    moving = np.flatnonzero(np.any(acc != 0, axis=1))
    out = acc_t, change, int(moving[-1]) + 1 if moving.size else 0
    if len(_INPUTS) > 64:
        _INPUTS.clear()
    _INPUTS[key] = (basis, acc, out)
    return out


_WORK = threading.local()


def _workspace(shapes):
    """Arrays of the given shapes (float; a shape ending in ``int``: int64), design-major views of one
    buffer that each thread keeps per set of shapes: ``(buffer, offsets, numbers per design, views)``.

    The views are not zeroed here: :func:`kernels.zero_designs` zeroes a span's designs on the thread
    that runs the span, before its kernels (every design is in one span).  They are the kernels' scratch
    of :func:`_run`, never returned, so a population of the same size every generation finds them made."""
    key = tuple(shapes)
    kept = getattr(_WORK, "kept", None)
    if kept is None:
        kept = _WORK.kept = {}
    hit = kept.get(key)
    if hit is None:
        kinds = [s[-1] is int for s in shapes]
        dims = [s[:-1] if k else s for s, k in zip(shapes, kinds)]
        sizes = [math.prod(s) for s in dims]
        flat = np.empty(sum(sizes))
        ints = flat.view(np.int64)
        views, offsets, at = [], [], 0
        for shape, size, k in zip(dims, sizes, kinds):
            views.append((ints if k else flat)[at:at + size].reshape(shape))
            offsets.append(at)
            at += size
        per_design = np.array([math.prod(s[1:]) for s in dims], dtype=np.int64)
        if len(kept) >= 4:
            kept.clear()
        hit = kept[key] = (flat, np.array(offsets, dtype=np.int64), per_design, views)
    return hit


def _run(A, B, Cs, Cg, basis: Basis, track: Track, tau, dt, acc, ksteps, integral, threads):
    """Kernels on a compact sub-population with one basis: ``(Y, info, peaks)``.

    Each span of designs runs :func:`kernels.phase_stochastic` and then :func:`kernels.phase_gradient`
    on the same thread (one pass over the population: the threads wait for each other once)."""
    P = A.shape[0]
    ne, no = basis.eidx.shape[0], basis.oidx.shape[0]
    me, mo = basis.ieidx.shape[0], basis.ioidx.shape[0]
    pg, ps = Cg.shape[1], Cs.shape[1]
    width = lambda nz: -(-(nz + pg) // 4) * 4 if nz else 0   # [z_next; y] rows, padded for the vector loop
    half = lambda nh, mh: [(P, nh, nh), (P, nh, mh), (P, pg, mh), (P, pg), (P, pg, nh), (P, nh, int), (P, int),
                           (P, pg, nh), (P, nh, 2), (P, nh, mh), (P, nh, nh), (P, nh, mh), (P, pg, nh + mh)]
    shapes = half(ne, me) + half(no, mo)    # stopping data (kernels._decay_data), then the Schur data
    nd, kind = len(shapes), 6               # arrays of both halves; each half's kind of stopping data
    if pg:
        shapes += [(P, ne + me, width(ne + me)), (P, me, width(ne + me)),
                   (P, no + mo, width(no + mo)), (P, mo, width(no + mo))]
    shapes += [(P, int), (P, int)]
    flat, offsets, per_design, scratch = _workspace(shapes)
    *decay, steps, modal = scratch
    decay, zoh = decay[:nd], decay[nd:]
    info = np.zeros(P, dtype=np.int64)
    Y = np.full((P, ps, ps), np.inf)
    peaks = np.full((P, pg), np.nan)
    run = np.ones(P, dtype=np.bool_)
    ok = np.zeros(P, dtype=np.bool_)
    a = -1.0 / track.eps
    stochastic = (A, B, Cs, Cg, run, basis.eidx, basis.ew, basis.oidx, basis.ow,
                  basis.ieidx, basis.iew, basis.ioidx, basis.iow,
                  a, noise_intensity(track), dt, ksteps, tau, integral, MARGIN,
                  _probes(ne + me + no + mo), RESIDUAL_TOL, MODAL_BOUND, Y, info, *decay)
    if pg:
        acc_h, change, k_quiet = _half_inputs(basis, acc)
        gradient = (*zoh, acc_h, change, me, *decay, a, RECORD_TOL, dt, k_quiet, STOP_EARLY, ok, peaks, steps, modal)

    def span(lo, hi):
        kernels.zero_designs(flat, offsets, per_design, lo, hi)
        kernels.phase_stochastic(*stochastic, lo, hi)
        if pg:
            np.equal(info[lo:hi], kernels.OK, out=ok[lo:hi])
            kernels.phase_gradient(*gradient, lo, hi)
    _parallel(span, (), P, threads, chunk=2)
    counts = kernels.route_counts(info, decay[kind], decay[nd // 2 + kind], no > 0, modal, steps)
    for name, c in zip(("modal_bound", "modal_steps", "modal_records", "gradient_steps"), counts):
        last_run[name] = last_run.get(name, 0) + int(c)
    last_run["gradient_steps_full"] = last_run.get("gradient_steps_full", 0) + int(counts[4]) * acc.shape[0]
    return Y, info, peaks


def fast_stats(sys: SSBatch, track: Track, tau: np.ndarray, stochastic_outputs: list[str],
               gradient_outputs: list[str], run: np.ndarray | None = None, decouple: bool = True,
               threads: int | None = None):
    """Output covariance ``Y`` (P, ps, ps), gradient peaks (P, pg) and ``info`` per design.

    ``info`` is 0 for a computed design, :data:`kernels.UNSTABLE` for an unstable
    one, :data:`kernels.SKIPPED` where ``run`` is False and another code where
    a LAPACK step failed or the solution failed the numerical guard (relative
    Lyapunov residual above :data:`railopt.analysis.stochastic.RESIDUAL_TOL`,
    or a non-finite covariance); the caller recomputes those by the reference
    route, whose own guard reports them as failed if they fail again.
    ``Y`` holds ``inf`` and the peaks NaN wherever ``info`` is not 0.
    ``threads``: worker threads (default :data:`THREADS`; 1 inside a worker).
    ``tau``: the four wheelset delays, one set ``(4,)`` for the batch or one per
    design ``(P, 4)`` (designs with equal delays are evaluated together).
    """
    threads = THREADS if threads is None else threads
    if tuple(sys.inputs) != ("vw1", "vw2", "vw3", "vw4"):
        raise ValueError(f"fast_stats: inputs must be vw1..vw4, got {sys.inputs}")
    P, n = sys.size, sys.nstates
    run = np.ones(P, dtype=bool) if run is None else np.asarray(run, dtype=bool)
    tau = np.asarray(tau, dtype=float)
    if tau.ndim == 2:
        return _per_design_delays(sys, track, tau, stochastic_outputs, gradient_outputs, run, decouple, threads)
    dt, acc, integral, ksteps = _grid(track, tau)
    Cs = _rows(sys, stochastic_outputs)
    Cg_all = _rows(sys, gradient_outputs)
    keep, where = _unique_rows(Cg_all)
    Cg = np.ascontiguousarray(Cg_all[:, keep])
    A = np.ascontiguousarray(sys.A, dtype=float)
    B = np.ascontiguousarray(sys.B, dtype=float)
    routes = []
    mirror, sym = _mirror(sys) if decouple else (None, None)
    if mirror is not None:
        sym = run & sym
        routes.append((sym, _basis(mirror)))
        rest = run & ~sym
    else:
        rest = run
    routes.append((rest, _basis(n)))
    last_run.clear()
    last_run.update(designs=P, decoupled=int(routes[0][0].sum()) if mirror is not None else 0,
                    full=int(rest.sum()), n=n,
                    halves=(routes[0][1].eidx.shape[0], routes[0][1].oidx.shape[0]) if mirror is not None else (n, 0),
                    gradient_rows=int(keep.size))
    if not (P and any(mask.all() for mask, _ in routes)):     # else one route's arrays are the answer
        Y = np.full((P, len(stochastic_outputs), len(stochastic_outputs)), np.inf)
        peaks_u = np.full((P, keep.size), np.nan)
        info = np.full(P, kernels.SKIPPED, dtype=np.int64)
    for mask, basis in routes:
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            continue
        whole = idx.size == P
        sub = (lambda M: M) if whole else (lambda M: np.ascontiguousarray(M[idx]))   # no copy of all
        Ys, infos, pk = _run(sub(A), sub(B), sub(Cs), sub(Cg), basis, track, tau, dt, acc, ksteps, integral,
                             threads)
        if whole:
            Y, info, peaks_u = Ys, infos, pk
            continue
        Y[idx] = Ys
        info[idx] = infos
        peaks_u[idx] = pk
    peaks = kernels.spread_peaks(peaks_u, where, info)    # every output's peak (Y is inf where not OK: the kernels')
    return Y, peaks, info
