"""ColumnNSGA2 against pymoo's own NSGA2: the same designs, survivors, survival data and random stream."""
import numpy as np
import pymoo
import pytest
from numba import njit
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.core.problem import Problem
from pymoo.operators.mutation.pm import PM

from railopt.fast import genetic
from railopt.optimize import nsga2 as col
from railopt.optimize.nsga2 import ColumnNSGA2, make_nsga2, tournament_winners
from railopt.optimize.population import fast_population_access

pytestmark = pytest.mark.skipif(pymoo.__version__ not in col.VERIFIED_PYMOO,
                                reason=f"ColumnNSGA2 reproduces pymoo {col.VERIFIED_PYMOO}, not {pymoo.__version__}")


class Plateau(Problem):
    """3 objectives with a rounded one (ties in rank and crowding), a constraint that is a step (many equal
    violations) and a feasible region that the random start mostly misses; the last variable is fixed."""

    def __init__(self, constrained=True, n_var=5):
        xl, xu = np.zeros(n_var), np.ones(n_var)
        xu[-1] = 0.0
        super().__init__(n_var=n_var, n_obj=3, n_ieq_constr=3 if constrained else 0, xl=xl, xu=xu)
        self.constrained = constrained

    def _evaluate(self, X, out, *args, **kwargs):
        out["F"] = np.column_stack([X[:, 0], (1 - X[:, 0]) * (1 + X[:, 1:].sum(1)), np.round(X[:, 2] + X[:, 3], 1)])
        if self.constrained:
            out["G"] = np.column_stack([np.where(X[:, 3] > 0.5, 1.0, -1.0), X[:, 1] - 0.05, X[:, 2] - 0.1])


class Counting(ColumnNSGA2):
    """Counts the generations whose offspring and survival are compiled (``offspring``, ``rank_and_crowding``)."""
    compiled = survivals = 0

    def _offspring(self, c):
        Counting.compiled += self._kernels()[1] is not None
        return super()._offspring(c)

    def _compiled_survival(self, F):
        on = super()._compiled_survival(F)
        Counting.survivals += on
        return on


def _lockstep(cls_a, cls_b, problem, seed, pop, gens):
    """Step two algorithms side by side and yield both after every generation."""
    algs = [cls(pop_size=pop, eliminate_duplicates=True) for cls in (cls_a, cls_b)]
    for a in algs:
        a.setup(problem, termination=("n_gen", gens), seed=seed, verbose=False)
    with fast_population_access():
        while algs[0].has_next():
            assert algs[1].has_next()
            for a in algs:
                a.next()
            yield algs
    assert not algs[1].has_next()


def _data(pop, key):
    return np.array([np.nan if v is None else v for v in pop.get(key)], dtype=float)


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("constrained", [True, False])
def test_every_generation_equals_pymoo_nsga2(seed, constrained):
    Counting.compiled = Counting.survivals = 0
    infeasible_only = mixed = 0
    n_gen = 0
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    from railopt.optimize.runner import algorithm_arrays, front_size, population_arrays
    on_columns = 0
    sizes = set()
    for ref, new in _lockstep(NSGA2, Counting, Plateau(constrained), seed, pop=24, gens=25):
        n_gen += 1
        arrays = new.population_arrays()            # read before ``pop`` builds the individuals
        on_columns += arrays is not None
        if arrays is not None:                      # the history row of the column generation
            want = population_arrays(ref.pop)
            assert sorted(arrays) == sorted(want)
            for key in want:
                assert np.array_equal(arrays[key], want[key], equal_nan=True), (n_gen, key)
        for key in ("X", "F", "CV", "G", "H"):
            assert np.array_equal(ref.pop.get(key), new.pop.get(key)), (n_gen, key)
        for key in ("rank", "crowding", "n_gen", "n_iter"):
            assert np.array_equal(_data(ref.pop, key), _data(new.pop, key), equal_nan=True), (n_gen, key)
        assert ref.evaluator.n_eval == new.evaluator.n_eval
        assert ref.random_state.bit_generator.state == new.random_state.bit_generator.state, n_gen
        assert np.array_equal(ref.opt.get("X"), new.opt.get("X"))
        feas = new.pop.get("FEAS")[:, 0]
        # the history row's front size from the survival ranks, against a sorting of the feasible objectives
        F = ref.pop.get("F")[feas]
        nds = len(NonDominatedSorting().do(F, only_non_dominated_front=True)) if len(F) else 0
        for alg in (ref, new):
            a = algorithm_arrays(alg)
            assert front_size(alg, a, a["CV"][:, 0] <= 0) == nds, n_gen
        sizes.add(nds)
        infeasible_only += not feas.any()
        mixed += feas.any() and not feas.all()
    assert n_gen == 25 and len(sizes) > 2
    assert on_columns == n_gen, "not every generation, the first included, ran on the columns"
    assert new.mating_rounds > n_gen - 1, "no duplicate was ever refilled: the test does not reach that branch"
    assert Counting.compiled == n_gen - 1
    assert Counting.survivals >= n_gen - infeasible_only
    if constrained:
        assert infeasible_only > 0 and mixed > 0, "the run never had an all-infeasible and a mixed population"


@pytest.mark.parametrize("seed", [1, 2])
def test_every_generation_equals_pymoo_nsga2_with_numpy_draws(seed, monkeypatch):
    """Where the compiled draws are not NumPy's (:func:`railopt.fast.genetic.draws_match` false), the
    round is pymoo's operators with NumPy's draws: the same generations."""
    monkeypatch.setattr(col, "compiled_draws", lambda random_state: False)
    called = []
    monkeypatch.setattr(ColumnNSGA2, "_mate",
                        lambda self, c, n, f=ColumnNSGA2._mate: called.append(n) or f(self, c, n))
    for ref, new in _lockstep(NSGA2, ColumnNSGA2, Plateau(True), seed, pop=24, gens=12):
        for key in ("X", "F", "CV"):
            assert np.array_equal(ref.pop.get(key), new.pop.get(key)), key
        assert ref.random_state.bit_generator.state == new.random_state.bit_generator.state
    assert len(called) >= 11


class Narrow(Problem):
    """Two variables in boxes about as wide as pymoo's duplicate ``epsilon`` (1e-16) or narrower: many
    initial designs are duplicates of an earlier one, not all."""

    def __init__(self):
        super().__init__(n_var=2, n_obj=2, n_ieq_constr=1, xl=np.zeros(2), xu=np.array([1e-20, 2e-15]))

    def _evaluate(self, X, out, *args, **kwargs):
        y = X[:, 1] * 1e15
        out["F"] = np.column_stack([y, 2.0 - y])
        out["G"] = (y - 1.5)[:, None]


@pytest.mark.parametrize("sampling", ["default", "array"])
def test_first_generation_on_the_columns_equals_pymoo(sampling, monkeypatch):
    """The first generation made on the columns (pymoo's float sampling drawn as pymoo draws it, the
    duplicates dropped as ``Initialization.do`` drops them, then evaluated and ranked) equals pymoo's,
    here where the sample is mostly duplicates; a sampling of another kind (an array of designs) goes
    through pymoo's initialisation and gives the same too."""
    rng = np.random.default_rng(4)
    kw = {} if sampling == "default" else {"sampling": np.column_stack([np.zeros(30), np.round(rng.random(30), 1) * 2e-15])}
    drawn = []
    monkeypatch.setattr(ColumnNSGA2, "_sampled", lambda self, f=ColumnNSGA2._sampled: drawn.append(f(self)) or drawn[-1])
    algs = [cls(pop_size=30, eliminate_duplicates=True, **kw) for cls in (NSGA2, ColumnNSGA2)]
    for a in algs:
        a.setup(Narrow(), termination=("n_gen", 3), seed=11, verbose=False)
    ref, new = algs
    with fast_population_access():
        ref.next()
        new.next()
        arrays = new.population_arrays()
        assert (arrays is not None) == (sampling == "default") == (len(drawn) == 1)
        assert 2 < len(ref.pop) < 20, "the sample was not mostly duplicates"
        for key in ("X", "F", "CV", "G"):
            assert np.array_equal(ref.pop.get(key), new.pop.get(key)), key
        for key in ("rank", "crowding", "n_gen", "n_iter"):
            assert np.array_equal(_data(ref.pop, key), _data(new.pop, key), equal_nan=True), key
        assert ref.evaluator.n_eval == new.evaluator.n_eval == len(ref.pop)
        assert ref.random_state.bit_generator.state == new.random_state.bit_generator.state
        assert ref.n_iter == new.n_iter == 2 and new.is_initialized
        assert np.array_equal(ref.opt.get("X"), new.opt.get("X"))


def _state(rng) -> str:
    """The whole state of a bit generator, its arrays (Philox) included."""
    import json
    return json.dumps(rng.bit_generator.state, sort_keys=True, default=lambda a: np.asarray(a).tolist())


def _setup(cls, problem, seed, **kwargs):
    """An algorithm with its own operators (pymoo's defaults are objects shared by every NSGA2 made)."""
    from pymoo.operators.crossover.sbx import SBX
    kwargs = {"crossover": SBX(eta=15, prob=0.9), "mutation": PM(eta=20), **kwargs}
    alg = cls(pop_size=20, eliminate_duplicates=True, **kwargs)
    alg.setup(problem, termination=("n_gen", 12), seed=seed, verbose=False)
    return alg


def test_copied_algorithm_draws_from_its_own_generator():
    """A deep copy and an unpickled copy of a running ColumnNSGA2 draw from their own bit generators (the
    kept handle is an address): running the copy leaves the original on pymoo's path."""
    import copy
    import pickle
    problem = Plateau(True)
    with fast_population_access():
        for clone in (copy.deepcopy, lambda a: pickle.loads(pickle.dumps(a))):
            ref, new = _setup(NSGA2, problem, 4), _setup(ColumnNSGA2, problem, 4)
            for _ in range(3):
                ref.next()
                new.next()
            twin = clone(new)
            for _ in range(3):
                twin.next()
            assert twin._handle()[0] != new._handle()[0]
            for _ in range(3):
                ref.next()
                new.next()
            assert np.array_equal(ref.pop.get("X"), new.pop.get("X"))
            assert ref.random_state.bit_generator.state == new.random_state.bit_generator.state


def test_operator_parameters_are_read_every_generation():
    """Parameters changed during a run (a callback adapting them) are used from then on, as pymoo reads
    them; a parameter of another dtype (float32) makes the operators pymoo's."""
    from pymoo.operators.crossover.sbx import SBX
    problem = Plateau(False)
    with fast_population_access():
        ref, new = _setup(NSGA2, problem, 6), _setup(ColumnNSGA2, problem, 6)
        for g in range(8):
            if g == 3:
                for a in (ref, new):
                    a.mating.crossover.prob.value = 0.2
                    a.mating.mutation.eta.value = 3.0
            ref.next()
            new.next()
            assert np.array_equal(ref.pop.get("X"), new.pop.get("X")), g
        ref = _setup(NSGA2, problem, 6, crossover=SBX(eta=np.float32(15.3), prob=0.9))
        new = _setup(ColumnNSGA2, problem, 6, crossover=SBX(eta=np.float32(15.3), prob=0.9))
        for g in range(4):
            ref.next()
            new.next()
            assert np.array_equal(ref.pop.get("X"), new.pop.get("X")), g
        assert new._kernels()[1] is None
    assert (NSGA2().mating.crossover.prob.value, NSGA2().mating.mutation.eta.value) == (0.9, 20), \
        "the test changed pymoo's shared default operators"


def test_compiled_draws_equal_numpy_generator():
    """``permutation(n)``, ``integers(0, n)`` and ``random()`` drawn in the kernels from the bit generator
    against ``Generator``'s own, interleaved (the half of a 64-bit draw that ``next_uint32`` keeps), for
    sizes with rejections in both bounded draws, from PCG64 and from other bit generators."""
    sizes = np.array([1, 2, 3, 4, 5, 6, 7, 8, 9, 17, 31, 32, 33, 100, 101, 129, 255, 256, 257, 3000,
                      2 ** 16 + 1, 2 ** 20 + 3, 5, 2, 1], dtype=np.int64)
    for kind in (np.random.PCG64, np.random.Philox, np.random.SFC64):
        for seed in range(6):
            a, b = np.random.Generator(kind(seed)), np.random.Generator(kind(seed))
            for g in (a, b):                                # from a state with a kept uint32 half
                g.integers(0, 3)
            ints, floats = genetic.draws_probe(genetic.bit_generator(a), sizes)
            q, ref_f = 0, []
            for n in sizes:
                assert np.array_equal(ints[q:q + n], b.permutation(int(n))), (kind, seed, n)
                assert ints[q + n] == b.integers(0, int(n)), (kind, seed, n)
                ref_f.append(b.random())
                q += n + 1
            assert floats.tobytes() == np.array(ref_f).tobytes()
            assert _state(a) == _state(b)
        assert genetic.draws_match(kind)
    rng = np.random.default_rng(0)
    genetic.draws_probe(genetic.bit_generator(rng), np.array([2 ** 16 + 1]))
    assert rng.bit_generator.state != np.random.default_rng(0).bit_generator.state, "drew nothing"


def test_tournament_ties_draw_where_pymoo_draws():
    """Equal violations, equal crowding (inf at the extremes) and mutual non-dominance all draw at random."""
    from pymoo.algorithms.moo.nsga2 import binary_tournament
    from pymoo.core.population import Population
    rng = np.random.default_rng(3)
    n = 12
    F = rng.integers(0, 3, size=(n, 2)).astype(float)
    CV = np.where(rng.random(n) < 0.5, 0.0, rng.integers(1, 3, size=n).astype(float))[:, None]
    crowding = np.where(rng.random(n) < 0.3, np.inf, rng.integers(0, 2, size=n).astype(float))
    pop = Population.new("X", np.zeros((n, 1)), "F", F, "CV", CV)
    for ind, cd in zip(pop, crowding):
        ind.set("rank", 0)
        ind.set("crowding", cd)
    P = rng.integers(0, n, size=(200, 2))

    class Alg:
        tournament_type = "comp_by_dom_and_crowding"
        random_state = np.random.default_rng(11)
    ref = binary_tournament(pop, P, Alg)
    got = tournament_winners(P, F, CV, crowding, np.random.default_rng(11))
    assert np.array_equal(ref, got)
    assert Alg.random_state.bit_generator.state != np.random.default_rng(11).bit_generator.state, "no tie drawn"
    rs = np.random.default_rng(11)
    tournament_winners(P, F, CV, crowding, rs)
    assert rs.bit_generator.state == Alg.random_state.bit_generator.state     # as many draws as pymoo


def test_make_nsga2_uses_pymoo_class_outside_what_was_verified(monkeypatch):
    assert type(make_nsga2(10)) is ColumnNSGA2
    assert type(make_nsga2(10, mutation=PM(eta=5))) is ColumnNSGA2     # the same operators, other settings

    class MyMutation(PM):
        pass
    assert type(make_nsga2(10, mutation=MyMutation())) is NSGA2        # an operator it was not checked with
    assert type(make_nsga2(10, eliminate_duplicates=False)) is NSGA2
    monkeypatch.setenv(col.SWITCH_ENV, "0")
    assert type(make_nsga2(10)) is NSGA2
    monkeypatch.delenv(col.SWITCH_ENV)
    monkeypatch.setattr(col, "VERIFIED_PYMOO", ())
    assert type(make_nsga2(10)) is NSGA2


def test_study_run_gives_the_same_result_files_with_either_class(tmp_path, monkeypatch):
    """A constrained modal_s4 run (the rundir test's settings) writes the same front and picks either way."""
    from tests.test_rundir import study
    from railopt.optimize.runner import run_study
    out = {}
    for flag in ("1", "0"):
        monkeypatch.setenv(col.SWITCH_ENV, flag)
        res = run_study(study(tmp_path, f"col{flag}", gens=5), progress=False)
        out[flag] = {n: (res.out / n).read_bytes() for n in ("front.csv", "criteria.csv")}
    assert out["1"] == out["0"]


def _operator_problem(n_var=6):
    """Bounds of different widths and one fixed variable (``xl == xu``: never crossed or mutated)."""
    xl = np.array([0.0, -2.0, 1.0, 0.0, 5.0, -1.0][:n_var])
    xu = np.array([1.0, 3.0, 1.0, 1e-3, 50.0, 1.0][:n_var])
    return Problem(n_var=n_var, n_obj=2, xl=xl, xu=xu)


def _parents(problem, rng, n):
    """Random parents with exact copies, parents closer than SBX's 1e-14 and values on the bounds."""
    xl, xu = problem.xl, problem.xu
    X = xl + (xu - xl) * rng.random((2, n, problem.n_var))
    X[1, : n // 4] = X[0, : n // 4]
    X[1, n // 4: n // 3, 0] = X[0, n // 4: n // 3, 0] + 1e-15
    X[0, n // 3: n // 2] = xl
    X[1, n // 2: 2 * n // 3] = xu
    return X


def test_compiled_survival_equals_pymoo_rank_and_crowding():
    """``rank_and_crowding`` against pymoo's ``RankAndCrowding`` on populations with ties, copies, one to
    three objectives' worth of fronts, and every number of survivors: the same survivors, rank and crowding
    of the rows sorted, and random stream; its ranks of every row are moocore's ``pareto_rank``."""
    import moocore
    from pymoo.core.population import Population
    from pymoo.operators.survival.rank_and_crowding import RankAndCrowding
    rng = np.random.default_rng(21)
    problem = Problem(n_var=1, n_obj=3, xl=np.zeros(1), xu=np.ones(1))
    split = 0
    for t in range(300):
        n, m = int(rng.integers(1, 60)), int(rng.integers(1, 5))
        F = rng.random((n, m))
        if t % 2:
            F = np.round(F * int(rng.integers(1, 5)))
        if t % 3 == 0 and n > 4:
            F[3] = F[1]
        n_survive = int(rng.integers(1, n + 1))
        pop = Population.new("X", np.arange(n, dtype=float)[:, None], "F", F)
        ra, rb = np.random.default_rng(t), np.random.default_rng(t)
        ref = RankAndCrowding().do(problem, pop, n_survive=n_survive, random_state=ra)
        with np.errstate(all="ignore"):
            keep, rank, cd, rows = genetic.rank_and_crowding(genetic.bit_generator(rb), F, n_survive)
        assert np.array_equal(ref.get("X")[:, 0].astype(int), keep), t
        assert np.array_equal(ref.get("rank"), rank[keep]), t
        assert ref.get("crowding").tobytes() == cd[keep].tobytes(), t
        assert ra.bit_generator.state == rb.bit_generator.state, t
        assert sorted(rows) == sorted(np.flatnonzero(rank >= 0))
        split += ra.bit_generator.state != np.random.default_rng(t).bit_generator.state
        all_ranks = genetic.rank_and_crowding(genetic.bit_generator(rb), F, n)[1]
        assert np.array_equal(all_ranks, moocore.pareto_rank(F)), t
    assert split > 50, "the last front was seldom split: the tie draws are not reached"


def test_compiled_crowding_equals_pymoo_bit_for_bit():
    """The survival's crowding distance against pymoo's ``"cd"`` function on fronts with tied values,
    copies, an objective of zero range, one to three points and large values; a NaN falls back to pymoo."""
    from pymoo.operators.survival.rank_and_crowding.metrics import get_crowding_function
    func = get_crowding_function("cd")
    rng = np.random.default_rng(11)
    for t in range(600):
        n, m = int(rng.integers(1, 30)), int(rng.integers(1, 5))
        F = rng.random((n, m)) * 10.0 ** rng.integers(-3, 6)
        if t % 3 == 0:
            F = np.round(F * 4) / 4
        if t % 5 == 0:
            F[:, 0] = 0.5
        if t % 7 == 0 and n > 3:
            F[2] = F[0]
        with np.errstate(all="ignore"):
            ours, theirs = col.crowding_of(func, F, 0), func.do(F, n_remove=0)
        assert ours.tobytes() == theirs.tobytes(), (t, F)
    F = rng.random((6, 2))
    F[1, 1] = np.nan
    with np.errstate(all="ignore"):
        assert np.array_equal(col.crowding_of(func, F, 0), func.do(F, n_remove=0), equal_nan=True)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_compiled_sbx_and_pm_equal_pymoo_bit_for_bit(seed):
    """The compiled SBX and PM against pymoo's own operators from one seed: the same children and the same
    random stream after them (as many draws, in the same order)."""
    from pymoo.operators.crossover.sbx import SBX
    problem, rng = _operator_problem(), np.random.default_rng(100 + seed)
    X = _parents(problem, rng, 60)
    for cx in (SBX(), SBX(eta=3, prob_var=0.9, prob_exch=0.5)):
        ra, rb = np.random.default_rng(seed), np.random.default_rng(seed)
        ref, got = cx._do(problem, X, random_state=ra), col.sbx(cx, problem, X, rb)
        assert np.array_equal(ref, got, equal_nan=True)
        assert not np.array_equal(got, X), "nothing crossed"
        assert ra.bit_generator.state == rb.bit_generator.state
    Y = X.reshape(-1, problem.n_var)
    forced = PM(at_least_once=True, prob_var=0.05)                     # most rows draw no variable: one is drawn
    for mut in (PM(), PM(eta=3, prob=1.0, prob_var=0.7), forced, PM(at_least_once=True, eta=5)):
        ra, rb = np.random.default_rng(seed), np.random.default_rng(seed)
        ref, got = mut._do(problem, Y, random_state=ra), col.pm(mut, problem, Y, rb)
        assert np.array_equal(ref, got, equal_nan=True)
        assert not np.array_equal(got, Y), "nothing mutated"
        assert np.array_equal(got[:, 2], Y[:, 2])                      # the fixed variable
        assert ra.bit_generator.state == rb.bit_generator.state
    changed = np.mean(np.any(col.pm(forced, problem, Y, np.random.default_rng(seed)) != Y, axis=1))
    assert changed > 0.6, "the forced variable is not mutated"         # 5 % a variable alone: about 25 % of rows


@pytest.mark.parametrize("eps", [0.0, 1e-16, 1e-3])
def test_duplicate_rows_equal_pymoo_also_at_the_threshold(eps):
    """Rows at exactly ``eps`` (decided by cdist, as pymoo decides them), just inside and outside, exact
    copies and NaN rows: the same rows as pymoo's ``DefaultDuplicateElimination``."""
    from pymoo.core.duplicate import DefaultDuplicateElimination
    from pymoo.core.population import Population
    rng = np.random.default_rng(5)
    X = rng.random((40, 3))
    X[5] = X[1]
    X[7] = X[2] + np.array([eps, 0.0, 0.0])
    X[9] = X[3] + np.array([eps * (1 + 1e-9), 0.0, 0.0])
    X[11] = X[4] + np.array([eps * (1 - 1e-9), 0.0, 0.0])
    X[13, 1] = np.nan
    X[14] = X[13]
    other = np.vstack([X[20:25] + eps * 0.5, rng.random((5, 3))])
    elim = DefaultDuplicateElimination(epsilon=eps)
    for o in (None, other):
        ref = elim._do(Population.new("X", X), None if o is None else Population.new("X", o),
                       np.zeros(len(X), dtype=bool))
        got = col.duplicate_rows(X, o, eps)
        assert np.array_equal(ref, got)
        assert got.any()
    if eps > 0:                                  # a grid of spacing eps: more pairs in doubt than rows
        g = np.arange(8) * eps
        G = np.column_stack([np.repeat(g, 8), np.tile(g, 8), np.zeros(64)])
        near, doubt, complete = _near_rows(G, G, True, eps)
        assert not complete
        ref = elim._do(Population.new("X", G), None, np.zeros(len(G), dtype=bool))
        assert np.array_equal(ref, col.duplicate_rows(G, None, eps))


def test_warm_up_compiles_the_signatures_the_generation_uses():
    """``make install`` compiles :mod:`railopt.fast.genetic` through the warm-up with stand-in arrays: the
    NSGA-II generation must call every kernel with those same types (one signature each), or the first
    run would compile again."""
    from numba.core.registry import CPUDispatcher

    from railopt.fast import warmup
    warmup._genetic_kernels()
    for _ in _lockstep(ColumnNSGA2, ColumnNSGA2, Plateau(True), 4, pop=16, gens=4):
        pass
    kernels = {n: k for n, k in vars(genetic).items() if isinstance(k, CPUDispatcher)}
    assert {"offspring", "rank_and_crowding", "sbx_offspring", "pm_offspring", "draws_probe", "duplicates"} <= set(kernels)
    assert {n: len(k.signatures) for n, k in kernels.items()} == {n: 1 for n in kernels}


@njit
def _near_rows(X, Y, lower, eps):
    """:func:`railopt.fast.genetic._near_rows` (the sums-of-squares pass of ``duplicates``), with its doubtful pairs."""
    return genetic._near_rows(X, Y, lower, eps)


def _near_rows_every_pair(X, Y, lower, eps):
    """The duplicate test of every pair (what ``near_rows`` prunes), on the whole distance table at once:
    the sums of squares in coordinate order, then per row the pairs in row order up to its first clear
    duplicate (the doubtful ones before it kept, at most ``len(X)`` in all)."""
    n = len(X)
    Z = X if lower else Y
    D = X[:, None, :] - Z[None, :, :]
    S = np.zeros(D.shape[:2])
    for v in range(X.shape[1]):
        S = S + D[:, :, v] * D[:, :, v]
    hi, lo = (eps * (1.0 + 1e-6)) ** 2, (eps * (1.0 - 1e-6)) ** 2
    with np.errstate(invalid="ignore"):
        clear = (S <= 0.0) | (S < lo)
        doubtful = (S <= hi) & ~clear
    if lower:
        below = np.tri(n, len(Z), -1, dtype=bool)
        clear, doubtful = clear & below, doubtful & below
    near, doubt = np.zeros(n, dtype=bool), []
    for i in range(n):
        first = np.flatnonzero(clear[i])
        stop = first[0] if len(first) else len(Z)
        near[i] = len(first) > 0
        for j in np.flatnonzero(doubtful[i, :stop]):
            if len(doubt) == n:
                return None, None, False
            doubt.append((i, j))
    return near, np.array(doubt, dtype=np.int64).reshape(-1, 2), True


@pytest.mark.parametrize("eps", [0.0, 1e-16, 1e-3, 0.3])
def test_near_rows_equals_the_test_of_every_pair(eps):
    """The pruned duplicate test against every pair: copies, pairs at and around ``eps`` in the first or a
    later coordinate, differences that underflow, signed zeros, NaN in the first or a later coordinate,
    equal first coordinates, and more doubtful pairs than rows (the ``complete`` flag)."""
    rng = np.random.default_rng(11)
    cases = 0
    for trial in range(60):
        n, m, nv = rng.integers(1, 30), rng.integers(1, 30), rng.integers(1, 5)
        X = np.round(rng.standard_normal((n, nv)), int(rng.integers(0, 3)))      # many equal coordinates
        Y = np.round(rng.standard_normal((m, nv)), int(rng.integers(0, 3)))
        for A in (X, Y):
            for _ in range(rng.integers(0, 4)):
                i, j = rng.integers(0, len(A)), rng.integers(0, len(A))
                v = rng.integers(0, nv)
                A[i] = A[j]
                A[i, v] += rng.choice([eps, -eps, eps * (1 + 1e-9), eps * (1 - 1e-9), 5e-324, 1e-170, 0.0])
            if trial % 7 == 0:
                A[rng.integers(0, len(A)), rng.integers(0, nv)] = np.nan
            if trial % 5 == 0:
                A[rng.integers(0, len(A))] = -0.0
        if trial % 9 == 0:                          # a crowd at about eps: doubtful pairs beyond len(X)
            X[:, 0] = 0.0
            X[:, 1:] = 0.0
            X[:, 0] = eps * np.arange(n)
        for lower in (True, False):
            got = _near_rows(np.ascontiguousarray(X), np.ascontiguousarray(Y), lower, eps)
            want = _near_rows_every_pair(X, Y, lower, eps)
            assert got[2] == want[2], (trial, lower)
            if want[2]:                             # complete: the rows and the doubtful pairs
                assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1]), (trial, lower)
            cases += got[0].any() + (len(got[1]) > 0) + (not got[2])
    assert cases > 40


def test_problem_values_are_pymoo_evaluate():
    """``problem_values`` (pymoo's ``Problem.evaluate`` written out) against ``Problem.evaluate`` itself: the
    same keys, shapes, dtypes and bits, the missing H filled as pymoo fills it; a problem with a callback,
    NaN replacement or elementwise evaluation is pymoo's own call."""
    rng = np.random.default_rng(2)
    X = rng.random((15, 5))
    for problem in (Plateau(True), Plateau(False)):
        want = problem.evaluate(X.copy(), return_values_of=["F", "G", "H"], return_as_dictionary=True, algorithm=None)
        got = col.problem_values(problem, X.copy(), ["F", "G", "H"], None)
        assert list(got) == list(want)
        for k in want:
            assert got[k].dtype == want[k].dtype and got[k].shape == want[k].shape
            assert got[k].tobytes() == want[k].tobytes(), k
    seen = []
    problem = Plateau(True)
    problem.callback = lambda X, out: seen.append(len(X))
    col.problem_values(problem, X.copy(), ["F", "G", "H"], None)
    assert seen == [15]
