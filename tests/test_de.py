"""ColumnDE against pymoo's own DE (DE/rand/1/bin): the same trials, replacements, ranks and random stream."""
import numpy as np
import pymoo
import pytest
from pymoo.algorithms.soo.nonconvex.de import DE
from pymoo.core.problem import Problem

from railopt.optimize import nsga2
from railopt.optimize.de import ColumnDE, make_de
from railopt.optimize.population import fast_population_access

pytestmark = pytest.mark.skipif(pymoo.__version__ not in nsga2.VERIFIED_PYMOO,
                                reason=f"ColumnDE reproduces pymoo {nsga2.VERIFIED_PYMOO}, not {pymoo.__version__}")
SETTINGS = dict(variant="DE/rand/1/bin", CR=0.9, F=0.6, jitter=False)     # as in railopt.optimize.refine


class Steps(Problem):
    """One rounded objective (ties in the rank), a step constraint (equal violations), a feasible region the
    start mostly misses, and two fixed variables (trials equal to their target: duplicates)."""

    def __init__(self, constrained=True):
        xl, xu = np.zeros(6), np.ones(6)
        xu[-2:] = 0.0
        super().__init__(n_var=6, n_obj=1, n_ieq_constr=3 if constrained else 0, xl=xl, xu=xu)
        self.constrained = constrained

    def _evaluate(self, X, out, *args, **kwargs):
        out["F"] = np.round((X ** 2).sum(axis=1), 2)[:, None]
        if self.constrained:
            out["G"] = np.column_stack([np.where(X[:, 0] > 0.5, 1.0, -1.0), X[:, 1] - 0.05, X[:, 2] - 0.1])


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("constrained", [True, False])
@pytest.mark.parametrize("history", [False, True])
def test_every_generation_equals_pymoo_de(seed, constrained, history, monkeypatch):
    """``history``: both keep pymoo's history, so ColumnDE's generation runs on its individuals (its
    ``_infill`` and ``_advance``) instead of on the columns alone."""
    found = []
    real = nsga2.duplicate_rows

    def counting(X, other, epsilon):
        out = real(X, other, epsilon)
        found.append(int(out.sum()))
        return out
    monkeypatch.setattr(nsga2, "duplicate_rows", counting)
    init = np.random.default_rng(seed).random((20, 6)) * np.array([1, 1, 1, 1, 0, 0])
    algs = [cls(pop_size=20, sampling=init, **SETTINGS) for cls in (DE, ColumnDE)]
    for a in algs:
        a.setup(Steps(constrained), termination=("n_gen", 30), seed=seed, verbose=False, save_history=history)
    n_gen = infeasible_only = 0
    with fast_population_access():
        while algs[0].has_next():
            for a in algs:
                a.next()
            ref, new = algs
            n_gen += 1
            assert (new._lazy is not None) == (not history and n_gen > 1), "not the generation this case runs"
            for key in ("X", "F", "CV", "rank", "index"):
                assert np.array_equal(ref.pop.get(key), new.pop.get(key)), (n_gen, key)
            assert ref.random_state.bit_generator.state == new.random_state.bit_generator.state, n_gen
            assert np.array_equal(ref.opt.get("X"), new.opt.get("X"))
            infeasible_only += not new.pop.get("FEAS").any()
    assert n_gen == 30 and not algs[1].has_next()
    assert sum(found) > 0, "no trial ever equalled a design: the duplicate branch is not reached"
    if constrained:
        assert infeasible_only > 0 and algs[1].pop.get("FEAS").any()


def test_make_de_uses_pymoo_class_outside_what_was_verified(monkeypatch):
    assert type(make_de(pop_size=10, **SETTINGS)) is ColumnDE
    assert type(make_de(pop_size=10, variant="DE/best/1/bin", CR=0.9, F=0.6)) is DE      # another selection
    assert type(make_de(pop_size=10, variant="DE/rand/1/exp", CR=0.9, F=0.6)) is DE      # another crossover
    monkeypatch.setenv(nsga2.SWITCH_ENV, "0")
    assert type(make_de(pop_size=10, **SETTINGS)) is DE
    monkeypatch.delenv(nsga2.SWITCH_ENV)
    monkeypatch.setattr(nsga2, "VERIFIED_PYMOO", ())
    assert type(make_de(pop_size=10, **SETTINGS)) is DE


def test_refinement_gives_the_same_criteria_with_either_class(monkeypatch):
    """Criterion refinement (DE from the front, then the polish) on a synthetic table: identical results."""
    import pandas as pd

    from railopt.optimize.problem import Bound
    from railopt.optimize.refine import RefineBudget, refine

    def ev(Z):
        return pd.DataFrame({"f": (Z[:, 0] - 2) ** 2 + (Z[:, 1] - 1) ** 2 + 0.1 * Z[:, 2] ** 2,
                             "h": Z[:, 0] + Z[:, 1], "stable": np.ones(len(Z), bool)})
    out = {}
    for flag in ("1", "0"):
        monkeypatch.setenv(nsga2.SWITCH_ENV, flag)
        r = refine(ev, np.full(3, -3.0), np.full(3, 3.0), "f", Bound("h", "max", 2.0),
                   budget=RefineBudget(pop=16, gens=12), seed=4)
        out[flag] = (r.z.tobytes(), r.value, r.evaluations, r.stages.get("de_value"))
    assert out["1"] == out["0"]


@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("constrained", [True, False])
def test_generations_on_the_columns_alone_end_where_pymoo_de_ends(seed, constrained, monkeypatch):
    """Not read between generations, ColumnDE builds no individual after the first generation and ends with
    pymoo's population (values and data), optimum and random stream."""
    from pymoo.core.individual import Individual
    init = np.random.default_rng(seed).random((20, 6)) * np.array([1, 1, 1, 1, 0, 0])
    ref, new = (cls(pop_size=20, sampling=init, **SETTINGS) for cls in (DE, ColumnDE))
    for a in (ref, new):
        a.setup(Steps(constrained), termination=("n_gen", 25), seed=seed, verbose=False)
    built = [0]
    real_init = Individual.__init__

    def counting(self, *args, **kwargs):
        built[0] += 1
        real_init(self, *args, **kwargs)
    with fast_population_access():
        while ref.has_next():
            ref.next()
        new.next()                                     # the initial generation: pymoo's own
        monkeypatch.setattr(Individual, "__init__", counting)
        while new.has_next():
            new.next()
            assert new._lazy is not None
        monkeypatch.setattr(Individual, "__init__", real_init)
        assert built[0] == 0, "a generation on the columns built individuals"
        assert ref.n_iter == new.n_iter and ref.evaluator.n_eval == new.evaluator.n_eval
        for key in ("X", "F", "G", "CV", "FEAS", "rank", "index", "n_gen", "n_iter"):
            assert np.array_equal(ref.pop.get(key), new.pop.get(key)), key
        assert ref.random_state.bit_generator.state == new.random_state.bit_generator.state
        assert np.array_equal(ref.opt.get("X"), new.opt.get("X")) and len(new.opt) >= 1


def test_groups_are_pymoos_where_is_what():
    """The positions of each value in order of first appearance, with or without the single-value shortcut."""
    from pymoo.util.misc import where_is_what

    from railopt.optimize.de import _groups
    same, mixed = np.array(["rand"] * 5), np.array(["rand", "best", "rand", "best", "best"])
    ones, twos = np.ones(5, dtype=int), np.array([1, 1, 2, 1, 2])
    for a, b in ((same, ones), (same, twos), (mixed, ones), (mixed, twos)):
        got = _groups(zip(a, b), a, b)
        assert got == where_is_what(zip(a, b)) and list(got) == list(where_is_what(zip(a, b)))
    assert _groups(same, same) == {"rand": [0, 1, 2, 3, 4]} == where_is_what(same)
    assert _groups(mixed, mixed) == where_is_what(mixed) and len(_groups(mixed, mixed)) == 2
    assert _groups(iter(()), np.array([])) == {}
