"""railopt.optimize.population: the one-lookup ``Population.get`` returns what pymoo's returns."""
import contextlib

import numpy as np
import pytest
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.core.population import Population
from pymoo.core.problem import Problem

from railopt.optimize import population as fp


class _Constrained(Problem):
    """Two objectives, two inequality constraints (part of the box infeasible)."""

    def __init__(self):
        super().__init__(n_var=4, n_obj=2, n_ieq_constr=2, xl=np.zeros(4), xu=np.ones(4))

    def _evaluate(self, X, out, *args, **kwargs):
        out["F"] = np.column_stack([X[:, 0], (1 - X[:, 0]) * (1 + X[:, 1:].sum(1))])
        out["G"] = np.column_stack([X[:, 2] - 0.8, 0.1 - X[:, 3]])


def _run(gens: int, fast: bool):
    algo = NSGA2(pop_size=40, eliminate_duplicates=True)
    algo.setup(_Constrained(), termination=("n_gen", gens), seed=7, verbose=False)
    ctx = fp.fast_population_access() if fast else contextlib.nullcontext()
    with ctx:
        while algo.has_next():
            algo.next()
    return algo


def _same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype == object or b.dtype == object:
        return a.shape == b.shape and all(x is y or x == y for x, y in zip(a.ravel(), b.ravel()))
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


def test_fast_get_returns_what_pymoo_returns():
    pop = _run(1, False).pop                       # the random start: feasible and infeasible designs
    feas = np.asarray(fp._ORIGINAL_GET(pop, "FEAS"))[:, 0]
    assert feas.any() and not feas.all()
    pop[0].data.pop("crowding", None)              # one individual without a data key
    keys = ("X", "F", "G", "CV", "FEAS", "feas", "rank", "crowding", "no_such_key")
    for key in keys:
        assert _same(fp.fast_get(pop, key), fp._ORIGINAL_GET(pop, key)), key
        assert _same(fp.fast_get(pop, key, to_numpy=False), fp._ORIGINAL_GET(pop, key, to_numpy=False)), key
    for a, b in zip(fp.fast_get(pop, "X", "F", "rank"), fp._ORIGINAL_GET(pop, "X", "F", "rank")):
        assert _same(a, b)
    empty = Population.empty(0)
    assert _same(fp.fast_get(empty, "X"), fp._ORIGINAL_GET(empty, "X"))


def test_nsga2_run_identical_with_fast_access():
    slow, fast = _run(15, False), _run(15, True)
    for key in ("X", "F", "G", "CV"):
        assert np.array_equal(slow.pop.get(key), fast.pop.get(key)), key
    feasible = np.asarray(slow.pop.get("CV"))[:, 0] <= 0
    assert 0 < feasible.sum()                       # the run had feasibility to sort by


def test_access_restored_after_block_nested_and_on_error():
    original = Population.get
    with fp.fast_population_access():
        assert Population.get is fp.fast_get
        with fp.fast_population_access():
            assert Population.get is fp.fast_get
        assert Population.get is fp.fast_get        # the outer block still holds it
    assert Population.get is original
    with pytest.raises(RuntimeError):
        with fp.fast_population_access():
            raise RuntimeError("boom")
    assert Population.get is original
