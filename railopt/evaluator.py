"""The one evaluation pipeline: design values -> closed loop -> route statistics -> index table.

``evaluate_study(study, X)`` is what the optimiser calls: ``X`` is the
population (P x k, physical units, columns in ``study.free`` order) and the
result a pandas table with one row per design (the columns of
:mod:`railopt.vocabulary`) and a boolean ``stable`` column; unstable rows hold
NaN in the indices and are treated as infeasible by the optimiser, never
written as NaN to a CSV.

For a vertical study every population takes the same four steps, each in one
module::

    values --system.build--> closed loop --route--> (Y, peak, ok) --indices--> table

* :func:`railopt.system.build` wires vehicle, passive network, controller and
  actuator (inputs ``vw1..vw4``; a nonlinear strategy's force inputs left open).
* A *route* computes the stationary output covariance ``Y`` on the stochastic
  track and the peaks on the gradient.  Every route has one signature,
  ``stats(sys, track, tau, outputs, gradient_outputs, run=None, pairs=())``,
  and returns ``(Y, peak, ok, batches)`` (``batches`` only from the simulated
  route, else None).  The routes (:data:`ROUTES`):

  - ``reference``: Lyapunov equation with delayed inputs
    (:func:`railopt.analysis.stochastic.covariance`, Eq. 3.99) and exact
    zero-order hold on the gradient (:func:`railopt.analysis.gradient.peaks`);
  - ``frequency``: integration of the spectra instead of the Lyapunov solve
    (:func:`railopt.analysis.stochastic.spectral`), the independent check;
  - ``fast``: the compiled, population-batched twin of ``reference``
    (:func:`railopt.fast.evaluator.fast_stats`); a design a LAPACK step fails
    on is redone by ``reference``;
  - ``timedomain``: seeded simulation with the nonlinear force
    (:func:`railopt.analysis.timesim.stats`), the only route of a nonlinear
    strategy (sampling errors added to the table).

  ``method="covariance"`` (default) takes ``fast`` for populations of at least
  :data:`FAST_MIN_POP` designs and ``reference`` below (environment
  ``RAILOPT_FAST=0``: always ``reference``).  The linear routes agree to ~1e-10.
* :func:`railopt.analysis.indices.indices_from_stats` turns the statistics into
  the indices.

A lateral study (thesis Ch. 8) has its own model and formulas,
:func:`railopt.lateral.evaluate.lateral_indices`, on the same stochastic
reference (:func:`railopt.analysis.stochastic.lyapunov`).
"""
from __future__ import annotations

import time
from functools import partial
from typing import Mapping

import numpy as np
import pandas as pd

from . import env_off, population_size
from .analysis import gradient, ride, stochastic
from .analysis.indices import (COVARIANCE_PAIRS, GRADIENT_OUTPUTS, STOCHASTIC_OUTPUTS, indices_from_stats,
                               sampling_errors)
from .controllers import STRATEGIES
from .linear import SSBatch, is_shared
from .system import ClosedLoop, Config, build
from .track import Track
from .vehicle import delays

__all__ = ["evaluate_study", "evaluate", "evaluate_closed_loop", "ROUTES", "METHODS", "FAST_MIN_POP", "CHUNK", "SPLIT",
           "EVAL_STATS", "reference_stats", "frequency_stats", "fast_route", "timedomain_route"]

#: ``method`` values of :func:`evaluate`
METHODS = ("covariance", "reference", "fast", "frequency")
#: smallest population for which ``covariance`` uses the compiled route (it is as exact as the reference
#: route, to ~1e-10, and faster from one design on)
FAST_MIN_POP = 1
#: most designs per thread task in :func:`evaluate` (a memory bound of one build)
CHUNK = 2048
#: smallest population :func:`evaluate` builds in parallel chunks (below, one build and the kernels' own
#: threads are faster: 5500 against 3900 designs/s at 303 designs, even at 600-800; at 1000 the chunks
#: gave 7500 -> 8000 designs/s for modal_s4, 7700 -> 8600 for local_cf_s2, alternating runs)
SPLIT = 1000
#: cumulative wall time and designs spent in :func:`evaluate` (read by ``make bench``)
EVAL_STATS = {"calls": 0, "designs": 0, "seconds": 0.0}


def _fast_enabled() -> bool:
    return not env_off("RAILOPT_FAST")


# -- the routes: one signature -----------------------------------------------------------------

def reference_stats(sys: SSBatch, track: Track, tau: np.ndarray, outputs: list[str], gradient_outputs: list[str],
                    run: np.ndarray | None = None, pairs=(), spectral: bool = False):
    """Reference route: Lyapunov (or, ``spectral``, frequency-domain) covariances and ZOH gradient peaks.

    Parameters
    ----------
    sys : SSBatch
        Closed loop with inputs ``vw1..vw4``.
    track : Track
    tau : ndarray, shape (4,)
        Wheelset delays (s).
    outputs, gradient_outputs : list of str
        Outputs for the covariance ``Y`` and for the gradient peaks.
    run : ndarray of bool, optional
        Designs to evaluate (default: all); the others come back not ok.
    pairs
        Unused (the covariance is complete); part of the route signature.
    spectral : bool
        Integrate the spectra (Eq. 3.94-3.95) instead of solving Eq. 3.99.

    Returns
    -------
    Y : ndarray, shape (P, p, p)
    peak : ndarray, shape (P, g)
    ok : ndarray of bool, shape (P,)
    batches : None
    """
    if spectral:
        Y, ok = stochastic.spectral(sys, track, tau, outputs)
    else:
        Y, _, ok = stochastic.covariance(sys, track, tau, outputs)
    if run is not None:
        ok = ok & run
    peak = np.full((sys.size, len(gradient_outputs)), np.nan)
    if ok.any():
        peak[ok] = gradient.peaks(sys.take(np.flatnonzero(ok)), track, tau, gradient_outputs)
    return Y, peak, ok, None


frequency_stats = partial(reference_stats, spectral=True)
frequency_stats.__doc__ = "Frequency route: :func:`reference_stats` with ``spectral=True``."


def fast_route(sys: SSBatch, track: Track, tau: np.ndarray, outputs: list[str], gradient_outputs: list[str],
               run: np.ndarray | None = None, pairs=(), threads: int | None = None):
    """Compiled route (:func:`railopt.fast.evaluator.fast_stats`); a LAPACK failure falls back to the reference.

    Same parameters and returns as :func:`reference_stats`; ``threads`` caps
    the worker threads of the kernels.  The kernels take the track filter to be
    one first-order low-pass per wheelset; for a spectrum with a remainder R
    (:func:`railopt.analysis.stochastic.with_spectrum`) the covariances are
    computed on the loop with R prepended and the gradient peaks on the loop
    itself (two kernel calls, the same mathematics as the reference route).
    """
    from .fast import kernels
    from .fast.evaluator import fast_stats
    run = np.ones(sys.size, bool) if run is None else np.asarray(run, bool)
    if getattr(track, "spectrum", None) is None:
        Y, peak, info = fast_stats(sys, track, tau, outputs, gradient_outputs, run=run, threads=threads)
    else:
        Y, _, info = fast_stats(stochastic.with_spectrum(sys, track), track, tau, outputs, [], run=run,
                                threads=threads)
        _, peak, info_g = fast_stats(sys, track, tau, [], gradient_outputs, run=run, threads=threads)
        info = np.where(info == kernels.OK, info_g, info)
    redo = np.flatnonzero(run & (info != kernels.OK) & (info != kernels.UNSTABLE) & (info != kernels.SKIPPED))
    if redo.size:
        Y[redo], peak[redo], ok_r, _ = reference_stats(sys.take(redo), track, tau, outputs, gradient_outputs)
        info[redo] = np.where(ok_r, kernels.OK, kernels.UNSTABLE)
    return Y, peak, run & (info == kernels.OK), None


def timedomain_route(sys: SSBatch, track: Track, tau: np.ndarray, outputs: list[str], gradient_outputs: list[str],
                     run: np.ndarray | None = None, pairs=(), **law):
    """Time-domain route, :func:`railopt.analysis.timesim.stats` (imported on first use: it compiles a kernel)."""
    from .analysis import timesim
    return timesim.stats(sys, track, tau, outputs, gradient_outputs, run, pairs, **law)


#: route name -> ``stats(sys, track, tau, outputs, gradient_outputs, run=None, pairs=())``
ROUTES = {"reference": reference_stats, "frequency": frequency_stats, "fast": fast_route,
          "timedomain": timedomain_route}


def _single(values: Mapping[str, np.ndarray], key: str) -> float:
    v = np.atleast_1d(values[key])
    if not np.allclose(v, v[0]):
        raise ValueError(f"{key} must be the same for a whole population")
    return float(v[0])


def _same(a: np.ndarray) -> bool:
    """Every entry equal to the first, to ``np.allclose``'s tolerance (an equal one first, compiled)."""
    if is_shared(a):
        return True
    a = np.asarray(a, dtype=float).ravel()
    return bool(np.abs(a - a[0]).max() <= 1e-8 + 1e-5 * abs(a[0]))


def _tau(cl: ClosedLoop) -> np.ndarray:
    v = cl.values
    if not (_same(v["l_v"]) and _same(v["l_b"])):
        raise ValueError("the wheelbase and bogie spacing must be the same for a whole population")
    return delays(float(v["l_v"][0]), float(v["l_b"][0]), cl.config.track.V)


def _route(cl: ClosedLoop, method: str, threads: int | None, control_variate: bool):
    """The route of ``method`` for this closed loop (a nonlinear strategy: always the time-domain one)."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; allowed: {', '.join(METHODS)}")
    if not STRATEGIES[cl.config.strategy].linear:
        v = cl.values
        return partial(timedomain_route, kappa=v["kappa"], T=_single(v, "T_sim"), seed=int(_single(v, "sim_seed")),
                       control_variate=control_variate)
    if method == "fast" or (method == "covariance" and cl.sys.size >= FAST_MIN_POP and _fast_enabled()):
        return partial(fast_route, threads=threads)
    return ROUTES["frequency" if method == "frequency" else "reference"]


def evaluate_closed_loop(cl: ClosedLoop, method: str = "covariance", threads: int | None = None,
                         control_variate: bool = True) -> pd.DataFrame:
    """Index table of a closed-loop population.

    Parameters
    ----------
    cl : ClosedLoop
        From :func:`railopt.system.build`.
    method : str
        One of :data:`METHODS` (ignored by a nonlinear strategy: time domain).
    threads : int, optional
        Worker threads of the compiled route.
    control_variate : bool
        Time-domain route only: the control-variate estimate (default) or the plain one.

    Returns
    -------
    DataFrame
        :data:`railopt.vocabulary.INDEX_COLUMNS` (with the sampling errors
        :data:`railopt.vocabulary.SE_COLUMNS` for the time-domain route).
    """
    route = _route(cl, method, threads, control_variate)
    groups = getattr(cl.config, "comfort", ())
    sys, outputs = cl.sys, STOCHASTIC_OUTPUTS
    if groups:      # weighting filters as output filters: their variances come from the same solve
        sys = stochastic.with_weightings(cl.sys, ride.weighting_specs(groups))
        outputs = STOCHASTIC_OUTPUTS + ride.weighted_outputs(groups)
    tau = _tau(cl)
    Y, peak, ok, batches = route(sys, cl.config.track, tau, outputs, GRADIENT_OUTPUTS,
                                 run=cl.ok, pairs=COVARIANCE_PAIRS)
    ok = ok & cl.ok
    n0 = len(STOCHASTIC_OUTPUTS)
    df = indices_from_stats(Y[:, :n0, :n0], peak, cl.values["c_p"], ok)
    df = df if batches is None else sampling_errors(df, Y[:, :n0, :n0], batches, ok)
    if not groups:
        return df
    extra = ride.comfort_indices(groups, sys, cl.config.track, tau, Y, outputs, ok)
    out = pd.concat([df.drop(columns="stable"), extra], axis=1)
    out["stable"] = df["stable"]
    return out


def _chunk_values(values: Mapping[str, np.ndarray], P: int, idx: np.ndarray) -> dict:
    return {k: (np.asarray(v)[idx] if np.ndim(v) >= 1 and np.shape(v)[0] == P else v) for k, v in values.items()}


def evaluate(values: Mapping[str, np.ndarray], config: Config, method: str = "covariance",
             control_variate: bool = True) -> pd.DataFrame:
    """Indices for a population of designs given by ``values`` (name -> array ``(P,)`` or scalar).

    Parameters
    ----------
    values : mapping
        Every vehicle, layout, strategy and actuator value (SI).
    config : Config
        The study's structural choices.
    method : str
        One of :data:`METHODS`.
    control_variate : bool
        See :func:`evaluate_closed_loop`.

    Returns
    -------
    DataFrame
        One row per design.

    Notes
    -----
    With the compiled route a population of at least :data:`SPLIT` designs
    is cut into chunks of at most :data:`CHUNK` designs (a whole round per
    thread) that are built and evaluated on the worker threads (numpy and the
    kernels release the GIL), which also bounds the memory of one build; a
    smaller population is built once and its kernels run on the worker
    threads.
    """
    t0 = time.perf_counter()
    P = population_size(values) if values else 1
    from .fast.evaluator import THREADS, pool
    if (STRATEGIES[config.strategy].linear and method in ("covariance", "fast") and _fast_enabled()
            and THREADS > 1 and P >= max(SPLIT, 2)):
        parts = np.array_split(np.arange(P), THREADS * -(-P // (CHUNK * THREADS)))    # a whole round per thread
        run = lambda idx: evaluate_closed_loop(build(_chunk_values(values, P, idx), config), "fast", threads=1)
        out = pd.concat(list(pool().map(run, parts)), ignore_index=True)
    else:
        out = evaluate_closed_loop(build(values, config), method, control_variate=control_variate)
    EVAL_STATS["calls"] += 1
    EVAL_STATS["designs"] += len(out)
    EVAL_STATS["seconds"] += time.perf_counter() - t0
    return out


def evaluate_study(study, X: np.ndarray | None = None, method: str = "covariance") -> pd.DataFrame:
    """Index table for the population ``X`` of ``study`` (``X`` None: the study's own design).

    Parameters
    ----------
    study : Study
        A validated vertical or lateral study (:func:`railopt.study.load_study`).
    X : ndarray, shape (P, k), optional
        Free-parameter values in ``study.free`` order, physical units.
    method : str
        One of :data:`METHODS` (vertical studies).

    Returns
    -------
    DataFrame
    """
    if study.kind == "lateral":
        from .lateral.evaluate import lateral_indices
        return lateral_indices(study.design_values(X), study.config)
    if getattr(study, "envelope", None) is not None:
        from .envelope import evaluate_envelope
        return evaluate_envelope(study.design_values(X), study.config, study.envelope, evaluate, method)
    return evaluate(study.design_values(X), study.config, method)
