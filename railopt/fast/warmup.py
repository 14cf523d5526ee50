"""Compile the kernels of :mod:`railopt.fast` into numba's on-disk cache (``make install`` runs it).

``python -m railopt.fast.warmup`` evaluates a few designs of two small
synthetic batches (one with the bounce/pitch mirror, one without) through
:func:`railopt.fast.evaluator.fast_stats` and the index formulas, and runs the NSGA-II operator kernels
(:mod:`railopt.fast.genetic` with the NSGA-II glue's argument types), so that every compiled
specialisation a study uses is compiled once and cached next to the modules;
a later ``railopt run`` then only loads them.  Prints the time taken.
"""
from __future__ import annotations

import sys
import time

__all__ = ["warm_up"]


def warm_up() -> float:
    """Compile (or load) every kernel specialisation; returns the seconds it took."""
    t0 = time.perf_counter()
    import numpy as np

    from ..analysis.indices import indices_from_stats
    from ..study import parse_study
    from ..system import build
    from ..vehicle import delays
    from .evaluator import fast_stats

    study = parse_study({"name": "warmup", "layout": {"type": "S2"}, "strategy": {"type": "modal_skyhook"},
                         "free": {"strategy.K_b": {"min": 1e3, "max": 2e5}}}, "warmup.yaml")
    values = study.design_values(np.array([[2e4], [5e4]]))
    cl = build(values, study.config)
    tau = delays(float(values["l_v"][0]), float(values["l_b"][0]), study.config.track.V)
    outputs = ["acc_L", "zD1", "zD2", "zDdot1", "Fc1", "Fa1"]
    for decouple in (True, False):                  # bounce/pitch basis and identity basis
        fast_stats(cl.sys, study.config.track, tau, outputs, ["zD1", "Fc1"], decouple=decouple, threads=1)
    indices_from_stats(np.zeros((2, 17, 17)), np.zeros((2, 6)), values["c_p"], np.ones(2, dtype=bool))
    from .bounds import bound_violations, index_outputs
    bound_violations(np.zeros((2, 1)), np.ones(1), np.ones(1), np.ones(1), np.ones(2, dtype=bool))
    index_outputs(np.ones((3, 2)), np.array([1]), np.array([2]), np.ones(1), np.ones(1), np.ones(1), 1e9)
    _genetic_kernels()
    return time.perf_counter() - t0


def _genetic_kernels() -> None:
    """The kernels of :mod:`railopt.fast.genetic` once each, with the argument types the NSGA-II glue
    (:mod:`railopt.optimize.nsga2`) passes: the bit generator handle, float arrays and vectors, int64
    pairs, Python ints, floats and bools."""
    import numpy as np

    from . import genetic as g
    rng = np.random.default_rng(0)
    bg = g.bit_generator(rng)
    xl, xu = np.zeros(3), np.ones(3)
    Y, F, CV, crowding = rng.random((8, 3)), rng.random((8, 2)), np.zeros((8, 1)), rng.random(8)
    g.offspring(bg, Y, F, CV, crowding, xl, xu, 8, 100, 1e-16, 0.9, 15.0, 0.5, 0.5, 0.5, 1e-14, 0.9, 20.0, 0.5, False)
    g.sbx_offspring(bg, rng.random((2, 4, 3)), xl, xu, 15.0, 0.5, 0.5, 0.5, 1e-14)
    g.pm_offspring(bg, Y, xl, xu, 20.0, 0.5, False)
    g.draws_match(type(rng.bit_generator))
    g.tournament(rng.integers(0, len(Y), (6, 2)), F, CV, crowding)
    for lower in (True, False):
        g.duplicates(Y, Y[:3], lower, 1e-16)
    g.crowding_distance(F)
    g.rank_and_crowding(bg, F, 5)


def main() -> int:
    seconds = warm_up()
    print(f"railopt.fast: kernels compiled into the cache in {seconds:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
