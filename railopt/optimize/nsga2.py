"""pymoo's NSGA-II generation on arrays: the same operators, draws and survivors, no per-individual glue.

pymoo 0.6's :class:`~pymoo.algorithms.moo.nsga2.NSGA2` passes a
:class:`~pymoo.core.population.Population` of ``Individual`` objects between
its operators, and every operator reads the values it needs back out of
those objects one individual at a time (selection: ``CV``, ``F``, rank and
crowding per tournament; crossover: ``X`` per parent; mutation and
duplicate elimination: ``X``; survival: ``F``, ``CV``, ``FEAS``).  At
population 100 that glue costs 8-12 ms a generation, a third of a
``railopt run``.

:class:`ColumnNSGA2` is that algorithm with its two generation steps,
``_infill`` (tournament, SBX, polynomial mutation, duplicate elimination,
repeated until the offspring are unique) and ``_advance`` (merge, split by
feasibility, non-dominated rank and crowding), written on the columns ``X``,
``F``, ``CV``, ``FEAS`` and crowding of the population, kept from one
generation to the next.  The arithmetic is still pymoo's own: it calls the
same operator objects' array kernels (``SBX._do``, ``PM._do``,
``NonDominatedSorting.do``, the crowding function,
``randomized_argsort``, ``random_permutations``, ``cdist``) with the same
random generator in the same order, so a seeded run gives the same
designs, bit for bit, as pymoo's class (``tests/test_nsga2.py`` compares
them on constrained problems, with ties, duplicates and infeasible
generations).  The population handed to the evaluator, the callback and
the checkpoint is still a pymoo ``Population`` with rank and crowding set
on its individuals as pymoo sets them.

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
from pymoo.core.individual import Individual
from pymoo.core.mating import Mating
from pymoo.core.population import Population
from pymoo.core.repair import NoRepair
from pymoo.core.variable import get
from pymoo.operators.crossover.sbx import SBX
from pymoo.operators.mutation.pm import PM
from pymoo.operators.selection.tournament import TournamentSelection
from pymoo.operators.survival.rank_and_crowding import RankAndCrowding
from pymoo.util.misc import cdist, random_permutations
from pymoo.util.randomized_argsort import randomized_argsort

from .. import env_off

__all__ = ["ColumnState", "ColumnNSGA2", "make_nsga2", "VERIFIED_PYMOO", "tournament_winners", "fresh_violation",
           "population_columns", "duplicate_rows", "column_or_plain"]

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


def fresh_violation(pop: Population) -> tuple[np.ndarray, np.ndarray]:
    """``CV`` and ``FEAS`` of just-evaluated individuals made by ``Population.new`` (pymoo's default
    configuration), for all at once, and cached on them as their ``CV`` property caches it.

    ``Individual.CV`` is ``calc_cv(G, H)``: the sum of ``max(0, g - eps)`` over the inequality constraints
    plus the sum of ``max(0, |h| - eps)`` over the equality constraints, with pymoo's default ``eps``;
    here the same sums run row by row along the contiguous axis, so the values are pymoo's to the bit
    (the lockstep tests compare them).
    """
    n = len(pop)
    G, H = pop.get("G", "H")
    G, H = np.asarray(G, float).reshape(n, -1), np.asarray(H, float).reshape(n, -1)
    ieq = np.sum(np.maximum(0.0, G - _CV["cv_ieq"]["eps"]), axis=1) if G.shape[1] else np.zeros(n)
    eq = np.sum(np.maximum(0.0, np.abs(H) - _CV["cv_eq"]["eps"]), axis=1) if H.shape[1] else 0.0
    CV = (ieq + eq)[:, None]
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
    (``other`` None) or of a row of ``other``."""
    if other is None:
        D = cdist(X, X)
        D[np.triu_indices(len(X))] = np.inf
    else:
        D = cdist(X, other)
    D[np.isnan(D)] = np.inf
    return np.any(D <= epsilon, axis=1)


def tournament_winners(P: np.ndarray, F: np.ndarray, CV: np.ndarray, crowding: np.ndarray,
                       random_state) -> np.ndarray:
    """pymoo's ``binary_tournament`` (type ``comp_by_dom_and_crowding``) on columns.

    Deb's rules (Deb 2000; thesis section 6.2): the smaller constraint violation wins when either
    design is infeasible; between feasible designs the dominating one wins, and otherwise the
    larger crowding distance.  Ties are broken by ``random_state.choice([a, b])``, drawn in
    tournament order exactly where pymoo draws them.
    """
    a, b = P[:, 0], P[:, 1]
    cva, cvb = CV[a, 0], CV[b, 0]
    S = np.full(len(P), np.nan)
    infeas = (cva > 0.0) | (cvb > 0.0)
    S[infeas & (cva < cvb)] = a[infeas & (cva < cvb)]
    S[infeas & (cva > cvb)] = b[infeas & (cva > cvb)]
    tie = infeas & ~(cva < cvb) & ~(cva > cvb)
    Fa, Fb = F[a], F[b]
    a_better, b_better = (Fa < Fb).any(axis=1), (Fb < Fa).any(axis=1)
    feas = ~infeas
    a_dom, b_dom = feas & a_better & ~b_better, feas & b_better & ~a_better
    S[a_dom], S[b_dom] = a[a_dom], b[b_dom]
    open_ = feas & ~a_dom & ~b_dom
    cda, cdb = crowding[a], crowding[b]
    S[open_ & (cda > cdb)] = a[open_ & (cda > cdb)]
    S[open_ & (cda < cdb)] = b[open_ & (cda < cdb)]
    tie |= open_ & ~(cda > cdb) & ~(cda < cdb)
    for i in np.flatnonzero(tie):
        S[i] = random_state.choice([a[i], b[i]])
    return S[:, None].astype(int, copy=False)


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


class ColumnNSGA2(ColumnState, NSGA2):
    """NSGA-II whose generation runs on arrays (pymoo 0.6.2's operators, draws and survivors)."""

    #: the columns kept per individual
    _KEYS = ("X", "F", "CV", "FEAS", "crowding")

    @staticmethod
    def _read(pop: Population, fresh: bool = False) -> dict:
        """:func:`population_columns` and the crowding distances (NaN where unset)."""
        c = population_columns(pop, fresh)
        c["crowding"] = np.full(len(pop), np.nan) if fresh else _float_or_nan(pop.get("crowding"))
        return c

    # -- infill: pymoo's InfillCriterion.do + Mating._do + TournamentSelection + Crossover.do + Mutation.do
    def _mate(self, c: dict, n_offsprings: int) -> np.ndarray:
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
            Q = cx._do(problem, X, random_state=rs)
            Xp[:, cross] = Q[:, cross]
        for k in np.flatnonzero(~cross):
            if cx.n_offsprings < cx.n_parents:
                s = rs.choice(np.arange(cx.n_parents), size=cx.n_offsprings, replace=False)
            elif cx.n_offsprings == cx.n_parents:
                s = np.arange(cx.n_parents)
            else:
                s = []
                while len(s) < cx.n_offsprings:
                    s.extend(rs.permutation(cx.n_parents))
                s = s[:cx.n_offsprings]
            Xp[:, k] = np.copy(X[s, k])
        Xp = Xp.reshape(-1, X.shape[-1])
        Xm = mut._do(problem, Xp, random_state=rs)
        m = rs.random(size=len(Xp)) <= get(mut.prob, size=len(Xp))
        Xp[m] = Xm[m]
        return Xp

    def _unique(self, X: np.ndarray, *others: np.ndarray) -> np.ndarray:
        """``DuplicateElimination.do(pop, *others)`` on arrays."""
        if len(X) == 0:
            return X
        X = X[~duplicate_rows(X, None, self.eliminate_duplicates.epsilon)]
        for other in others:
            if len(other) > 0:
                if len(X) == 0:
                    break
                X = X[~duplicate_rows(X, other, self.eliminate_duplicates.epsilon)]
        return X

    def _infill(self):
        c = self._columns()
        n_off, n_var = self.n_offsprings, self.problem.n_var
        off = np.empty((0, n_var))
        n_infills = 0
        while len(off) < n_off:
            new = self._unique(self._mate(c, n_off - len(off)), c["X"], off)
            if len(off) + len(new) > n_off:
                new = new[:n_off - len(off)]
            off = np.concatenate([off, new]) if len(off) else new
            n_infills += 1
            if n_infills >= self.mating.n_max_iterations:
                break
        if len(off) == 0:
            self.termination.force_termination = True
            return None
        self._fresh = Population.new("X", off)
        return self._fresh

    # -- survival: pymoo's Survival.do + RankAndCrowding._do ------------------------------------------
    def _rank_and_crowding(self, pop: Population, idx: np.ndarray, F: np.ndarray, n_survive: int,
                           crowding: np.ndarray) -> np.ndarray:
        """Survivors among ``pop[idx]`` (positions in ``pop``); sets rank and crowding as pymoo does."""
        surv = self.survival
        F = F[idx]
        survivors: list[int] = []
        for k, front in enumerate(surv.nds.do(F, n_stop_if_ranked=n_survive)):
            I = np.arange(len(front))  # noqa: E741
            if len(survivors) + len(I) > n_survive:
                n_remove = len(survivors) + len(front) - n_survive
                cd = surv.crowding_func.do(F[front, :], n_remove=n_remove)
                I = randomized_argsort(cd, order="descending", method="numpy",  # noqa: E741
                                       random_state=self.random_state)[:-n_remove]
            else:
                cd = surv.crowding_func.do(F[front, :], n_remove=0)
            for j, i in enumerate(front):
                pop[idx[i]].set("rank", k)
                pop[idx[i]].set("crowding", cd[j])
            crowding[idx[front]] = cd
            survivors.extend(front[I])
        return idx[np.asarray(survivors, dtype=int)]

    def _survive(self, pop: Population, c: dict, n_survive: int) -> None:
        """``self.pop`` and its columns after survival of ``pop`` (columns ``c``) to ``n_survive``."""
        if len(pop) == 0:
            self.pop, self._cols = pop, {**c, "pop": pop}
            return
        n_survive = min(n_survive, len(pop))
        crowding = c["crowding"].copy()
        if self.survival.filter_infeasible and self.problem.has_constraints():
            feas, infeas = np.where(c["FEAS"])[0], np.where(~c["FEAS"])[0]
            infeas = infeas[np.argsort(c["CV"][infeas, 0])]
            keep = np.zeros(0, dtype=int) if len(feas) == 0 else \
                self._rank_and_crowding(pop, feas, c["F"], min(len(feas), n_survive), crowding)
            n_remaining = n_survive - len(keep)
            if n_remaining > 0:
                keep = np.concatenate([keep, infeas[:n_remaining]])
        else:
            keep = self._rank_and_crowding(pop, np.arange(len(pop)), c["F"], n_survive, crowding)
        c = {**c, "crowding": crowding}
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
        both = {k: np.concatenate([c[k], o[k]]) for k in self._KEYS}
        self._survive(pop, both, self.pop_size)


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
