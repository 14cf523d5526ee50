"""Compile the kernels of :mod:`railopt.fast` into numba's on-disk cache (``make install`` runs it).

``python -m railopt.fast.warmup`` evaluates a few designs of two small
synthetic batches (one with the bounce/pitch mirror, one without) through
:func:`railopt.fast.evaluator.fast_stats`, and steps NSGA-II a few generations
(:mod:`railopt.fast.genetic`), so that every compiled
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
    _nsga2_generations()
    return time.perf_counter() - t0


def _nsga2_generations() -> None:
    """A few NSGA-II generations on a toy problem: compiles :mod:`railopt.fast.genetic`."""
    import numpy as np
    from pymoo.core.problem import Problem

    from ..optimize.nsga2 import make_nsga2

    class Toy(Problem):
        def __init__(self):
            super().__init__(n_var=3, n_obj=2, n_ieq_constr=1, xl=np.zeros(3), xu=np.ones(3))

        def _evaluate(self, X, out, *args, **kwargs):
            out["F"] = np.column_stack([X[:, 0], 1.0 - X[:, 0] + X[:, 1]])
            out["G"] = X[:, 2:] - 0.5

    alg = make_nsga2(8)
    alg.setup(Toy(), termination=("n_gen", 3), seed=0, verbose=False)
    while alg.has_next():
        alg.next()


def main() -> int:
    seconds = warm_up()
    print(f"railopt.fast: kernels compiled into the cache in {seconds:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
