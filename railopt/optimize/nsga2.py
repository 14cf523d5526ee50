"""pymoo's NSGA-II generation on arrays: the same operators, draws and survivors, no per-individual glue.

pymoo 0.6's :class:`~pymoo.algorithms.moo.nsga2.NSGA2` passes a
:class:`~pymoo.core.population.Population` of ``Individual`` objects between
its operators, and every operator reads the values it needs back out of
those objects one individual at a time (selection: ``CV``, ``F``, rank and
crowding per tournament; crossover: ``X`` per parent; mutation and
duplicate elimination: ``X``; survival: ``F``, ``CV``, ``FEAS``).  At
population 100 that glue cost 8-12 ms a generation, a third of a
``railopt run``.

:class:`ColumnNSGA2` is that algorithm with its generation written on the
columns ``X``, ``F``, ``G``, ``H``, ``CV``, ``FEAS``, rank, crowding and
``n_gen``/``n_iter`` of the population, kept from one generation to the
next: the offspring (tournament, SBX, polynomial mutation, duplicate
elimination, repeated until they are unique), their evaluation, and the
survival (merge, split by feasibility, non-dominated rank and crowding).
The arithmetic is pymoo's: a whole mating round (tournament, SBX, polynomial
mutation, and every random draw among them, in pymoo's order) is one compiled
loop doing the same IEEE operations in the same order, drawing from the
algorithm's generator as NumPy's ``Generator`` draws, and taking every power
from NumPy (:func:`railopt.fast.genetic.offspring`, which also drops the
duplicates and repeats the round until there are enough); the duplicate test and
the crowding distance are compiled too; ``NonDominatedSorting.do``,
``randomized_argsort`` and the duplicate pairs too close to call are pymoo's
and SciPy's, called as pymoo calls them.  Where the compiled draws would not
match NumPy's (:func:`railopt.fast.genetic.draws_match`) or a parameter is not
a scalar, the round is pymoo's operators with NumPy's draws.  A seeded run gives the same designs, bit for
bit, as pymoo's class (``tests/test_nsga2.py`` steps both in lockstep on
constrained problems, with ties, duplicates and infeasible generations).
From the first generation on (its designs drawn as pymoo's float sampling draws them, their duplicates
dropped as its initialisation drops them), :meth:`ColumnNSGA2.next` builds no ``Individual`` at all;
``pop`` and ``opt`` become pymoo ``Population`` objects, with what pymoo
would have set on each individual, only when they are read, and the
history row reads :meth:`ColumnNSGA2.population_arrays`.

The glue it replaces is pymoo 0.6.2's; :func:`make_nsga2` uses it only for
the versions in :data:`VERIFIED_PYMOO` and for the default operators, and
pymoo's own class otherwise (or with ``RAILOPT_COLUMN_NSGA2=0``).
"""
from __future__ import annotations

import math

import numpy as np
import pymoo
from pymoo.algorithms.moo.nsga2 import NSGA2, binary_tournament
from pymoo.core.duplicate import DefaultDuplicateElimination, default_attr
from pymoo.core.evaluator import Evaluator
from pymoo.core.individual import Individual
from pymoo.core.mating import Mating
from pymoo.core.population import Population
from pymoo.core.problem import Problem
from pymoo.core.repair import NoRepair
from pymoo.core.variable import Variable, get
from pymoo.operators.crossover.sbx import SBX
from pymoo.operators.mutation.pm import PM
from pymoo.operators.sampling.rnd import FloatRandomSampling
from pymoo.operators.selection.tournament import TournamentSelection
from pymoo.operators.survival.rank_and_crowding import RankAndCrowding
from pymoo.operators.survival.rank_and_crowding.metrics import FunctionalDiversity, calc_crowding_distance
from pymoo.util.misc import random_permutations
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting
from pymoo.util.randomized_argsort import randomized_argsort

from .. import env_off
from ..fast import genetic
from .population import SURVIVAL_DATA, individuals

__all__ = ["ColumnState", "LazyColumns", "ColumnNSGA2", "make_nsga2", "VERIFIED_PYMOO", "tournament_winners", "fresh_violation",
           "violation", "population_columns", "duplicate_rows", "column_or_plain", "sbx", "pm"]

#: pymoo versions whose NSGA-II glue this module reproduces (checked by tests/test_nsga2.py)
VERIFIED_PYMOO = ("0.6.2",)
SWITCH_ENV = "RAILOPT_COLUMN_NSGA2"


def _float_or_nan(values) -> np.ndarray:
    """Survival data as floats, NaN where pymoo left it unset (``None``)."""
    return np.array([np.nan if v is None else v for v in values], dtype=float)


#: pymoo's constraint-violation configuration of an ``Individual()`` (what ``Population.new`` makes)
_CV = Individual.default_config()
#: the configuration :func:`fresh_violation` reproduces: plain sums of the clipped violations
_CV_SUMS = all(_CV[k]["scale"] is None and _CV[k]["pow"] is None and _CV[k]["func"] is np.sum
               for k in ("cv_ieq", "cv_eq"))


def violation(G: np.ndarray, H: np.ndarray) -> np.ndarray:
    """``calc_cv(G, H)`` of pymoo's default configuration for every row at once, (n x 1).

    ``Individual.CV`` is the sum of ``max(0, g - eps)`` over the inequality constraints plus the sum of
    ``max(0, |h| - eps)`` over the equality constraints, with pymoo's default ``eps``; here the same
    sums run row by row along the contiguous axis, so the values are pymoo's to the bit (the lockstep
    tests compare them).
    """
    n = len(G)
    ieq = np.sum(np.maximum(0.0, G - _CV["cv_ieq"]["eps"]), axis=1) if G.shape[1] else np.zeros(n)
    eq = np.sum(np.maximum(0.0, np.abs(H) - _CV["cv_eq"]["eps"]), axis=1) if H.shape[1] else 0.0
    return (ieq + eq)[:, None]


def fresh_violation(pop: Population) -> tuple[np.ndarray, np.ndarray]:
    """``CV`` and ``FEAS`` of just-evaluated individuals made by ``Population.new`` (pymoo's default
    configuration, :func:`violation`), for all at once, and cached on them as their ``CV`` property
    caches it."""
    n = len(pop)
    G, H = pop.get("G", "H")
    CV = violation(np.asarray(G, float).reshape(n, -1), np.asarray(H, float).reshape(n, -1))
    for ind, v in zip(pop, CV):        # the property's setter (``Population.set`` would first evaluate the
        ind.CV = v.copy()              # getter through ``hasattr``, which computes what is being set)
    return CV, CV[:, 0] <= _CV["cv_eps"]


def population_columns(pop: Population, fresh: bool = False) -> dict:
    """``X``, ``F``, ``CV`` (n x 1) and ``FEAS`` (n,) of a population, read once from its individuals
    (``fresh``: offspring made by ``Population.new`` and just evaluated: :func:`fresh_violation`)."""
    n = len(pop)
    if fresh:
        X, F = pop.get("X", "F")
        CV, FEAS = fresh_violation(pop)
    else:
        X, F, CV, FEAS = pop.get("X", "F", "CV", "FEAS")
    return {"pop": pop, "X": np.asarray(X, float).reshape(n, -1), "F": np.asarray(F, float).reshape(n, -1),
            "CV": np.asarray(CV, float).reshape(n, -1), "FEAS": np.asarray(FEAS, bool).reshape(n, -1)[:, 0]}


def duplicate_rows(X: np.ndarray, other: np.ndarray | None, epsilon: float) -> np.ndarray:
    """``DefaultDuplicateElimination._do`` on arrays: rows of ``X`` within ``epsilon`` of an earlier row
    (``other`` None) or of a row of ``other`` (:func:`railopt.fast.genetic.duplicates`: compiled sums of
    squares, and SciPy's ``cdist`` for a pair too close to ``epsilon`` to call from them, as pymoo decides
    every pair)."""
    X = np.ascontiguousarray(X, dtype=float)
    Y = X if other is None else np.ascontiguousarray(other, dtype=float)
    return genetic.duplicates(X, Y, other is None, float(epsilon))


def problem_values(problem: Problem, X: np.ndarray, keys, algorithm) -> dict:
    """``problem.evaluate(X, return_values_of=keys, return_as_dictionary=True, algorithm=algorithm)``: pymoo's
    ``Problem.evaluate`` and ``do`` written out for a vectorised problem of 2-d ``X`` without callback or NaN
    replacement (the same ``_evaluate``, ``_format_dict`` and float64 values, one copy of each instead of
    two), pymoo's own call otherwise."""
    cls = type(problem)
    if (cls.evaluate is not Problem.evaluate or cls.do is not Problem.do or problem.elementwise
            or cls._evaluate_vectorized is not Problem._evaluate_vectorized or problem.callback is not None
            or problem.replace_nan_values_by is not None or X.ndim != 2 or X.dtype == object
            or X.shape[1] != problem.n_var):
        return problem.evaluate(X, return_values_of=keys, return_as_dictionary=True, algorithm=algorithm)
    out = {k: None for k in keys}
    problem._evaluate(X, out, **({"algorithm": algorithm} if problem.requires_kwargs else {}))
    values = {}
    for k, v in problem._format_dict(out, len(X), keys).items():
        v = np.asarray(v)
        try:
            values[k] = v.astype(np.float64)
        except (TypeError, ValueError):
            values[k] = v.copy()
    return values


def tournament_winners(P: np.ndarray, F: np.ndarray, CV: np.ndarray, crowding: np.ndarray,
                       random_state) -> np.ndarray:
    """pymoo's ``binary_tournament`` (type ``comp_by_dom_and_crowding``) on columns.

    Deb's rules (Deb 2000; thesis section 6.2): the smaller constraint violation wins when either
    design is infeasible; between feasible designs the dominating one wins, and otherwise the
    larger crowding distance.  Ties are broken by ``random_state.choice([a, b])``, drawn in
    tournament order exactly where pymoo draws them (as the one ``integers(0, 2)`` draw that
    ``Generator.choice`` makes for two items without weights); the comparisons are compiled
    (:func:`railopt.fast.genetic.tournament`).
    """
    P = np.ascontiguousarray(P, dtype=np.int64)
    S = genetic.tournament(P, np.ascontiguousarray(F, dtype=float), np.ascontiguousarray(CV, dtype=float),
                           np.ascontiguousarray(crowding, dtype=float))
    for i in np.flatnonzero(S < 0):
        S[i] = P[i, random_state.integers(0, 2)]   # Generator.choice([a, b]): one integers(0, 2) draw
    return S[:, None]


def compiled_crowding(func, F: np.ndarray) -> bool:
    """Whether the compiled crowding distance is ``func`` on ``F``: pymoo's ``"cd"`` crowding (no duplicate
    filter) on finite values of fewer than 8 objectives."""
    return (type(func) is FunctionalDiversity and func.function is calc_crowding_distance
            and not func.filter_out_duplicates and F.ndim == 2 and F.shape[1] < 8 and bool(np.isfinite(F).all()))


def crowding_of(func, F: np.ndarray, n_remove: int) -> np.ndarray:
    """``func.do(F, n_remove=n_remove)``: compiled (:func:`railopt.fast.genetic.crowding_distance`) where
    :func:`compiled_crowding`, pymoo's own otherwise."""
    F = np.asarray(F, dtype=float)
    if compiled_crowding(func, F):
        return genetic.crowding_distance(np.ascontiguousarray(F))
    return func.do(F, n_remove=n_remove)


#: the parameter types the kernels take as float64 without changing pymoo's arithmetic
_PLAIN = (int, float, np.float64, np.int64)


def scalars(*args) -> tuple[float, ...] | None:
    """The values of pymoo operator parameters (``Variable`` or plain) as floats, or ``None`` where one
    is not a plain scalar (an array, or a dtype pymoo would compute in, such as float32: then the
    operator is pymoo's own)."""
    out = []
    for arg in args:
        v = arg.get() if isinstance(arg, Variable) else arg
        if type(v) not in _PLAIN:
            return None
        out.append(float(v))
    return tuple(out)


def compiled_draws(random_state) -> bool:
    """Whether the kernels draw from ``random_state`` as NumPy does (:func:`genetic.draws_match`)."""
    return type(random_state) is np.random.Generator and genetic.draws_match(type(random_state.bit_generator))


def _sbx_parameters(cx: SBX) -> tuple[float, ...] | None:
    """``eta``, ``prob_var``, ``prob_exch``, ``prob_bin`` of an SBX with two offspring, or ``None``."""
    return scalars(cx.eta, cx.prob_var, cx.prob_exch, cx.prob_bin) if cx.n_offsprings == 2 else None


def _pm_parameters(mut: PM, problem) -> tuple[float, ...] | None:
    """``prob``, ``eta`` and the per-variable probability of a PM the kernels take, or ``None`` (with
    ``at_least_once``, a NaN or -inf probability is pymoo's)."""
    p = scalars(mut.prob, mut.eta, mut.get_prob_var(problem))
    return None if p is None or (mut.at_least_once and not p[2] > -np.inf) else p


def sbx(cx: SBX, problem, X: np.ndarray, random_state) -> np.ndarray:
    """``SBX._do``: :func:`railopt.fast.genetic.sbx_offspring` where its draws and parameters allow,
    pymoo's own otherwise."""
    p = _sbx_parameters(cx)
    if p is None or not compiled_draws(random_state):
        return cx._do(problem, X, random_state=random_state)
    with np.errstate(all="ignore"), random_state.bit_generator.lock:
        return genetic.sbx_offspring(genetic.bit_generator(random_state), np.ascontiguousarray(X, dtype=float),
                                     *_bounds(problem), *p, 1.0e-14)


def pm(mut: PM, problem, X: np.ndarray, random_state) -> np.ndarray:
    """``PM._do``: :func:`railopt.fast.genetic.pm_offspring` where its draws and parameters allow,
    pymoo's own otherwise."""
    p = _pm_parameters(mut, problem)
    if p is None or not compiled_draws(random_state):
        return mut._do(problem, X, random_state=random_state)
    with np.errstate(all="ignore"), random_state.bit_generator.lock:
        return genetic.pm_offspring(genetic.bit_generator(random_state), np.ascontiguousarray(X, dtype=float),
                                    *_bounds(problem), p[1], p[2], bool(mut.at_least_once))


def _state_address(rs) -> int:
    """The address of the state of ``rs``'s bit generator (what :func:`railopt.fast.genetic.bit_generator`
    hands the kernels)."""
    return rs.bit_generator.ctypes.state_address


def _bounds(problem) -> tuple[np.ndarray, np.ndarray]:
    return np.ascontiguousarray(problem.xl, dtype=float), np.ascontiguousarray(problem.xu, dtype=float)


class ColumnState:
    """Mixin: the columns of ``self.pop`` kept from one generation to the next (re-read from the
    individuals when the population was replaced, e.g. by a checkpoint restore), and the offspring
    population the algorithm made last (``_fresh``)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._cols: dict | None = None
        self._fresh: Population | None = None

    def _columns(self) -> dict:
        c = self._cols
        if c is None or c["pop"] is not self.pop or len(c["X"]) != len(self.pop):
            self._cols = c = self._read(self.pop)
        return c


class LazyColumns(ColumnState):
    """Mixin: after a generation run on the columns alone, ``pop`` and ``opt`` are kept as columns
    (``_lazy``, with ``_opt_at`` the positions of the optimum) and become pymoo ``Population`` objects,
    with what pymoo would have set on each individual, only when they are read.

    ``_KEYS``: the columns kept per individual; ``_DATA``: those pymoo keeps in ``Individual.data``
    (NaN in the columns where unset).
    """

    _KEYS: tuple = ()
    _DATA: tuple = ()

    def __init__(self, **kwargs):
        self._pop = self._opt = self._lazy = self._opt_at = None
        super().__init__(**kwargs)

    @property
    def pop(self) -> Population:
        if self._lazy is not None:
            c = self._lazy
            self._pop = individuals(c["X"], c["F"], c["G"], c["H"], c["CV"], {k: c[k] for k in self._DATA})
            self._cols, self._lazy = {**self._lazy, "pop": self._pop}, None
        return self._pop

    @pop.setter
    def pop(self, value: Population) -> None:
        self._pop, self._lazy = value, None

    @property
    def opt(self) -> Population:
        if self._opt_at is not None:
            self._opt, self._opt_at = self.pop[self._opt_at], None
        return self._opt

    @opt.setter
    def opt(self, value: Population) -> None:
        self._opt, self._opt_at = value, None

    def _columns(self) -> dict:
        return self._lazy if self._lazy is not None else super()._columns()

    @classmethod
    def _read(cls, pop: Population, fresh: bool = False) -> dict:
        """:func:`population_columns`, ``G`` and ``H``, and the ``_DATA`` of the individuals (NaN where
        unset)."""
        c = population_columns(pop, fresh)
        n = len(pop)
        G, H = pop.get("G", "H")
        c["G"], c["H"] = _rows(G, n), _rows(H, n)
        for k in cls._DATA:
            c[k] = _float_or_nan([ind.data.get(k) for ind in pop])
        return c

    def _on_columns(self) -> bool:
        """Whether :meth:`next` may run on the columns: initialised, and nothing that reads the
        individuals of every generation (:meth:`_plain_generation`)."""
        return self.is_initialized and self._plain_generation()

    def _plain_generation(self) -> bool:
        """Nothing reads the individuals of every generation: no history, archive, evaluator callback or
        values other than ``F``, ``G``, ``H``."""
        ev = self.evaluator
        return (not self.save_history and self.archive is None and type(ev) is Evaluator and ev.callback is None
                and list(ev.evaluate_values_of) == ["F", "G", "H"])

    def _evaluated(self, X: np.ndarray) -> dict:
        """The columns of new individuals ``X`` as pymoo's ``infill`` and ``Evaluator.eval`` leave them
        (and counted): ``X``, ``F``, ``G``, ``H``, ``CV`` (n x 1), ``FEAS`` (n,), and the ``_DATA``
        unset (NaN) but ``n_gen`` and ``n_iter``, this generation."""
        n = len(X)
        out = problem_values(self.problem, X.copy(), self.evaluator.evaluate_values_of, self)
        self.evaluator.n_eval += n
        G, H = _rows(out["G"], n), _rows(out["H"], n)
        CV = violation(G, H)
        o = {"X": X, "F": _rows(out["F"], n), "G": G, "H": H, "CV": CV, "FEAS": CV[:, 0] <= _CV["cv_eps"]}
        for k in self._DATA:
            o[k] = np.full(n, float(self.n_iter) if k in ("n_gen", "n_iter") else np.nan)
        return o

    def _keep(self, cols: dict) -> None:
        """The end of a generation run on the columns alone (pymoo's ``advance`` after ``_advance``):
        ``cols`` the population from now on, then ``_post_advance`` and, once terminated, ``finalize``."""
        self.off = None
        self._pop, self._cols, self._lazy = None, None, {**cols, "pop": None}
        self._post_advance()
        if self.termination.has_terminated():
            self.finalize()


def _rows(a, n: int) -> np.ndarray:
    """Per-individual vectors as an (n x k) float array."""
    return np.asarray(a, float).reshape(n, -1) if n else np.zeros((0, 0))


def _stack(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.concatenate([a, b]) if len(a) and len(b) else (b if len(b) else a)


class ColumnNSGA2(LazyColumns, NSGA2):
    """NSGA-II whose generation runs on arrays (pymoo 0.6.2's operators, draws and survivors).

    Once initialised, :meth:`next` keeps the whole generation on the columns (offspring, their
    evaluation, survival, the optimum) and builds the ``Population`` of ``Individual`` objects only when
    something asks for ``pop`` or ``opt``; a callback that can read :meth:`population_arrays` needs none.
    """

    #: the columns kept per individual (``rank``, ``crowding``, ``n_gen``, ``n_iter``: NaN where unset)
    _KEYS = ("X", "F", "G", "H", "CV", "FEAS", "crowding", "rank", "n_gen", "n_iter")
    #: the survival data pymoo keeps in ``Individual.data``
    _DATA = SURVIVAL_DATA
    #: every feasible survivor carries the rank of the survival that kept it (``runner.front_size``), and
    #: pymoo's feasibility is ``CV <= 0`` (its ``cv_eps`` 0), the runner's
    ranks_survivors = _CV["cv_eps"] == 0
    #: the mating rounds made so far (more than one a generation where duplicates were refilled)
    mating_rounds = 0

    def population_arrays(self, copy: bool = True) -> dict | None:
        """What ``railopt.optimize.runner.population_arrays`` reads from ``pop``, from the columns
        (``None`` where the individuals are the current state); ``copy`` False: the columns themselves,
        for a reader that keeps none of them."""
        c = self._lazy
        if c is None:
            return None
        take = (lambda a: a.copy()) if copy else (lambda a: a)
        return {"X": take(c["X"]), "F": take(c["F"]), "G": take(c["G"]), "CV": take(c["CV"]),
                **{f"data_{k}": take(c[k]) for k in self._DATA}}

    # -- infill: pymoo's InfillCriterion.do + Mating._do + TournamentSelection + Crossover.do + Mutation.do
    def _round_parameters(self) -> tuple | None:
        """The scalar parameters of :func:`railopt.fast.genetic.offspring` (crossover probability, SBX,
        its ``eps``, mutation probability, PM, ``at_least_once``), or ``None`` where the round is not the
        one it makes."""
        cx, mut = self.mating.crossover, self.mating.mutation
        pc, sb, pmp = scalars(cx.prob), _sbx_parameters(cx), _pm_parameters(mut, self.problem)
        if cx.n_parents != 2 or pc is None or sb is None or pmp is None:
            return None
        return (*pc, *sb, 1.0e-14, *pmp, bool(mut.at_least_once))

    def _handle(self) -> np.ndarray | None:
        """The handle the kernels draw from (:func:`railopt.fast.genetic.bit_generator`), ``None`` where
        :func:`compiled_draws` does not hold; kept while it points at ``random_state``'s bit generator (a
        copied or unpickled algorithm gets its own)."""
        rs, kept = self.random_state, getattr(self, "_kept_handle", None)
        if kept is None or kept[0] is not rs or (kept[1] is not None and int(kept[1][0]) != _state_address(rs)):
            kept = self._kept_handle = (rs, genetic.bit_generator(rs) if compiled_draws(rs) else None)
        return kept[1]

    def _kernels(self) -> tuple[np.ndarray | None, tuple | None]:
        """:meth:`_handle` and :meth:`_round_parameters` (``None`` also without the handle), the parameters
        read at every generation, as pymoo reads them."""
        bg = self._handle()
        return bg, None if bg is None else self._round_parameters()

    def _mate(self, c: dict, n_offsprings: int) -> np.ndarray:
        """One mating round with pymoo's draws and the operators :func:`sbx` and :func:`pm` (where
        :func:`railopt.fast.genetic.offspring` does not make the generation's offspring)."""
        problem, rs, cx, mut = self.problem, self.random_state, self.mating.crossover, self.mating.mutation
        n_matings = math.ceil(n_offsprings / cx.n_offsprings)
        sel = self.mating.selection
        n_random = n_matings * cx.n_parents * sel.pressure
        n_perms = math.ceil(n_random / len(c["X"]))
        P = random_permutations(n_perms, len(c["X"]), random_state=rs)[:n_random]
        P = np.reshape(P, (n_matings * cx.n_parents, sel.pressure))
        parents = tournament_winners(P, c["F"], c["CV"], c["crowding"], rs).reshape(n_matings, cx.n_parents)
        X = np.swapaxes(c["X"][parents], 0, 1)
        Xp = np.empty(shape=(cx.n_offsprings, n_matings, problem.n_var), dtype=X.dtype)
        cross = rs.random(n_matings) < get(cx.prob, size=n_matings)
        if np.any(cross):
            Q = sbx(cx, problem, X, rs)
            Xp[:, cross] = Q[:, cross]
        if cx.n_offsprings == cx.n_parents:          # the parents themselves, no draw
            Xp[:, ~cross] = X[:, ~cross]
        else:
            for k in np.flatnonzero(~cross):
                if cx.n_offsprings < cx.n_parents:
                    s = rs.choice(np.arange(cx.n_parents), size=cx.n_offsprings, replace=False)
                else:
                    s = []
                    while len(s) < cx.n_offsprings:
                        s.extend(rs.permutation(cx.n_parents))
                    s = s[:cx.n_offsprings]
                Xp[:, k] = np.copy(X[s, k])
        Xp = Xp.reshape(-1, X.shape[-1])
        Xm = pm(mut, problem, Xp, rs)
        m = rs.random(size=len(Xp)) <= get(mut.prob, size=len(Xp))
        Xp[m] = Xm[m]
        return Xp

    def _unique(self, X: np.ndarray, *others: np.ndarray) -> np.ndarray:
        """``DuplicateElimination.do(pop, *others)`` on arrays.  pymoo drops the rows near an earlier row,
        then, of the rest, those near a row of each of ``others`` in turn; each test is row by row, so
        the same rows go when all are tested on ``X`` at once, against the ``others`` stacked."""
        if len(X) == 0:
            return X
        eps = self.eliminate_duplicates.epsilon
        near = duplicate_rows(X, None, eps)
        rest = [o for o in others if len(o) > 0]
        if rest:
            near |= duplicate_rows(X, rest[0] if len(rest) == 1 else np.concatenate(rest), eps)
        return X[~near]

    def _offspring(self, c: dict) -> np.ndarray:
        """The unique offspring of a generation (mating repeated until there are enough, or pymoo's
        limit of rounds): :func:`railopt.fast.genetic.offspring` where its draws and the parameters allow,
        pymoo's operators and :meth:`_unique` round by round otherwise.  ``mating_rounds`` counts the rounds."""
        bg, p = self._kernels()
        if p is not None:
            X, F, CV, crowding = (np.ascontiguousarray(c[k], dtype=float) for k in ("X", "F", "CV", "crowding"))
            with np.errstate(all="ignore"), self.random_state.bit_generator.lock:
                off, rounds = genetic.offspring(bg, X, F, CV, crowding, *_bounds(self.problem), int(self.n_offsprings),
                                                int(self.mating.n_max_iterations),
                                                float(self.eliminate_duplicates.epsilon), *p)
            self.mating_rounds += rounds
            return off
        n_off, n_var = self.n_offsprings, self.problem.n_var
        off = np.empty((0, n_var))
        n_infills = 0
        while len(off) < n_off:
            new = self._unique(self._mate(c, n_off - len(off)), c["X"], off)
            self.mating_rounds += 1
            if len(off) + len(new) > n_off:
                new = new[:n_off - len(off)]
            off = np.concatenate([off, new]) if len(off) else new
            n_infills += 1
            if n_infills >= self.mating.n_max_iterations:
                break
        return off

    def _infill(self):
        off = self._offspring(self._columns())
        if len(off) == 0:
            self.termination.force_termination = True
            return None
        self._fresh = Population.new("X", off)
        return self._fresh

    # -- survival: pymoo's Survival.do + RankAndCrowding._do ------------------------------------------
    def _rank_and_crowding(self, idx: np.ndarray, F: np.ndarray, n_survive: int, rank: np.ndarray,
                           crowding: np.ndarray, ranked: list) -> np.ndarray:
        """Survivors among the rows ``idx``; the rank and crowding of every row of the fronts sorted are
        written into the columns (and those rows appended to ``ranked``, an array a front), as pymoo sets them on the
        individuals."""
        surv = self.survival
        F = F[idx]
        if self._compiled_survival(F):
            with self.random_state.bit_generator.lock:
                keep, r, cd, rows = genetic.rank_and_crowding(self._handle(), np.ascontiguousarray(F), n_survive)
            sorted_ = idx[rows]
            rank[sorted_], crowding[sorted_] = r[rows], cd[rows]
            ranked.append(sorted_)
            return idx[keep]
        survivors: list[int] = []
        for k, front in enumerate(surv.nds.do(F, n_stop_if_ranked=n_survive)):
            I = np.arange(len(front))  # noqa: E741
            if len(survivors) + len(I) > n_survive:
                n_remove = len(survivors) + len(front) - n_survive
                cd = crowding_of(surv.crowding_func, F[front, :], n_remove)
                I = randomized_argsort(cd, order="descending", method="numpy",  # noqa: E741
                                       random_state=self.random_state)[:-n_remove]
            else:
                cd = crowding_of(surv.crowding_func, F[front, :], 0)
            rank[idx[front]] = k
            crowding[idx[front]] = cd
            ranked.append(idx[front])
            survivors.extend(front[I])
        return idx[np.asarray(survivors, dtype=int)]

    def _compiled_survival(self, F: np.ndarray) -> bool:
        """Whether :func:`railopt.fast.genetic.rank_and_crowding` is this survival: pymoo's sorting by
        ``pareto_rank`` (no dominator, no epsilon), :func:`compiled_crowding`, and the compiled draws."""
        nds = self.survival.nds
        return (self._handle() is not None and type(nds) is NonDominatedSorting and nds.dominator is None
                and nds.epsilon is None and compiled_crowding(self.survival.crowding_func, F))

    def _survivors(self, c: dict, n_survive: int) -> tuple[np.ndarray, dict, list]:
        """The rows of ``c`` that survive to ``n_survive``, ``c`` with the new rank and crowding, and the
        rows ranked."""
        n_survive = min(n_survive, len(c["X"]))
        c, ranked = {**c, "rank": c["rank"].copy(), "crowding": c["crowding"].copy()}, []
        if self.survival.filter_infeasible and self.problem.has_constraints():
            feas, infeas = np.where(c["FEAS"])[0], np.where(~c["FEAS"])[0]
            infeas = infeas[np.argsort(c["CV"][infeas, 0])]
            keep = np.zeros(0, dtype=int) if len(feas) == 0 else \
                self._rank_and_crowding(feas, c["F"], min(len(feas), n_survive), c["rank"], c["crowding"], ranked)
            n_remaining = n_survive - len(keep)
            if n_remaining > 0:
                keep = np.concatenate([keep, infeas[:n_remaining]])
        else:
            keep = self._rank_and_crowding(np.arange(len(c["X"])), c["F"], n_survive, c["rank"], c["crowding"],
                                           ranked)
        return keep, c, ranked

    def _survive(self, pop: Population, c: dict, n_survive: int) -> None:
        """``self.pop`` and its columns after survival of ``pop`` (columns ``c``) to ``n_survive``, with
        rank and crowding set on the individuals ranked (pymoo's generation)."""
        if len(pop) == 0:
            self.pop, self._cols = pop, {**c, "pop": pop}
            return
        keep, c, ranked = self._survivors(c, n_survive)
        for i in (np.concatenate(ranked) if ranked else ()):
            pop[i].set("rank", int(c["rank"][i]))
            pop[i].set("crowding", c["crowding"][i])
        self.pop = pop[keep]
        self._cols = {"pop": self.pop, **{k: c[k][keep] for k in self._KEYS}}

    def _initialize_advance(self, infills=None, **kwargs):
        self._survive(infills, self._read(infills), len(infills))

    def _advance(self, infills=None, **kwargs):
        c = self._columns()
        if infills is None:
            self._survive(self.pop, c, self.pop_size)
            return
        o = self._read(infills, fresh=infills is self._fresh)
        self._fresh = None
        pop = Population.merge(self.pop, infills)
        self._survive(pop, {k: _stack(c[k], o[k]) for k in self._KEYS}, self.pop_size)

    def _set_optimum(self, **kwargs):
        """``NSGA2._set_optimum`` (the first front, or the least infeasible design), kept as positions
        until ``opt`` is read."""
        c = self._lazy
        if c is None:
            return super()._set_optimum(**kwargs)
        self._opt = None
        self._opt_at = np.flatnonzero(c["rank"] == 0) if c["FEAS"].any() else [int(np.argmin(c["CV"]))]

    # -- the generation on the columns alone ---------------------------------------------------------
    def _column_sampling(self) -> bool:
        """Whether pymoo's ``Initialization.do`` is :meth:`_sampled`: ``FloatRandomSampling`` without a
        repair, the algorithm's duplicate elimination (:func:`_defaults`), nothing reading the individuals."""
        ini = self.initialization
        s = ini.sampling
        return (self.problem is not None and self._plain_generation() and type(s) is FloatRandomSampling
                and s.vtype is None and s.repair is None
                and type(ini.repair) is NoRepair and ini.eliminate_duplicates is self.eliminate_duplicates)

    def _sampled(self) -> np.ndarray:
        """The initial designs of ``Initialization.do`` on arrays: the sampling's own draw, then the rows
        near an earlier row dropped (:func:`duplicate_rows`, ``DuplicateElimination.do`` of a population
        against itself); the first row always stays."""
        X = self.initialization.sampling._do(self.problem, self.pop_size, random_state=self.random_state,
                                             algorithm=self)
        return X[~duplicate_rows(X, None, self.eliminate_duplicates.epsilon)]

    def _first(self) -> None:
        """pymoo's first ``Algorithm.next`` on the columns where :meth:`_column_sampling`, as a later
        generation: ``infill`` (its ``_initialize`` hook, the initial designs), their evaluation and
        ``advance`` (``_initialize_advance``: the survival of all of them, which ranks them)."""
        if not self._column_sampling():
            return super().next()
        self._initialize()
        X = self._sampled()
        o = self._evaluated(X)
        self.n_iter = 1                                   # set by ``_initialize`` already; pymoo's ``advance`` sets it
        keep, c, _ = self._survivors(o, len(X))
        self.is_initialized = True
        self._keep({k: c[k][keep] for k in self._KEYS})

    def next(self):
        """pymoo's ``Algorithm.next`` (infill, evaluation, advance) on the columns (:meth:`_first`, then
        :meth:`_on_columns`)."""
        if not self.is_initialized:
            return self._first()
        if not self._on_columns():
            return super().next()
        c = self._columns()
        off = self._offspring(c)
        if len(off) == 0:
            self.termination.force_termination = True
            return self.advance()
        o = self._evaluated(off)
        keep, c, _ = self._survivors({k: _stack(c[k], o[k]) for k in self._KEYS}, self.pop_size)
        self._keep({k: c[k][keep] for k in self._KEYS})


def _defaults(alg: NSGA2) -> bool:
    """True when ``alg`` has the operators whose glue :class:`ColumnNSGA2` reproduces."""
    m = alg.mating
    return (type(m.selection) is TournamentSelection and m.selection.func_comp is binary_tournament
            and m.selection.pressure == 2 and alg.tournament_type == "comp_by_dom_and_crowding"
            and type(m.crossover) is SBX and type(m.mutation) is PM
            and all(op.vtype is None and op.repair is None for op in (m.crossover, m.mutation, m.selection))
            and type(m.repair) is NoRepair and type(alg.repair) is NoRepair
            and type(m.eliminate_duplicates) is DefaultDuplicateElimination
            and m.eliminate_duplicates.func is default_attr and m.eliminate_duplicates is alg.eliminate_duplicates
            and type(alg.survival) is RankAndCrowding and type(m) is Mating)


def column_or_plain(column: type, plain: type, defaults, **kwargs):
    """``column(**kwargs)`` where this pymoo version is verified, the switch is on, the violation
    configuration is the one reproduced and ``defaults(alg)`` holds; ``plain(**kwargs)`` otherwise."""
    if pymoo.__version__ in VERIFIED_PYMOO and not env_off(SWITCH_ENV) and _CV_SUMS:
        alg = column(**kwargs)
        if defaults(alg):
            return alg
    return plain(**kwargs)


def make_nsga2(pop_size: int, **kwargs) -> NSGA2:
    """NSGA-II with duplicates eliminated: :class:`ColumnNSGA2` where verified, pymoo's class otherwise."""
    kwargs.setdefault("eliminate_duplicates", True)
    return column_or_plain(ColumnNSGA2, NSGA2, _defaults, pop_size=pop_size, **kwargs)
