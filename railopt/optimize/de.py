"""pymoo's differential evolution generation on arrays (the refinement's global stage; same draws and designs).

The criterion refinement (:mod:`.refine`) runs pymoo 0.6's
:class:`~pymoo.algorithms.soo.nonconvex.de.DE` (``DE/rand/1/bin``) from the
whole front, one run per criterion side by side.  As in NSGA-II
(:mod:`.nsga2`), pymoo moves the population between its operators as
``Individual`` objects: the variant reads ``X`` back, the polynomial mutation
and the repair write it again, the improvement replacement and the fitness
survival read ``F``, ``CV`` and feasibility and write the rank, one
individual at a time, about 5 ms a generation at population 100.

:class:`ColumnDE` runs the same generation on the columns ``X``, ``F``,
``G``, ``H``, ``CV``, ``FEAS`` of the population and the data pymoo keeps on
each individual (``rank``, ``index``, ``n_gen``, ``n_iter``), with pymoo's own
array kernels (``fast_fill_random``, ``de_differential``,
``repair_random_init``, ``mut_binomial``) and the compiled twins of its
polynomial mutation and duplicate test (:func:`railopt.optimize.nsga2.pm`,
:func:`railopt.optimize.nsga2.duplicate_rows`) on the same random generator
in the same order, so a seeded run gives pymoo's designs bit for bit
(``tests/test_de.py``).  Once initialised it builds no ``Individual``: the
``Population`` with what pymoo would have set on each individual is built
only when ``pop`` or ``opt`` is read (:class:`railopt.optimize.nsga2.LazyColumns`);
a generation runs on the individuals instead where something reads them every
generation (history, archive, an evaluator callback).  At population 101
the glue outside the evaluator went from 3.4-4.6 ms to about 1.4 ms a generation.
:func:`make_de` uses it for the
pymoo versions in :data:`railopt.optimize.nsga2.VERIFIED_PYMOO` and the
default operators of the variant, pymoo's class otherwise (or with
``RAILOPT_COLUMN_NSGA2=0``, which switches both).
"""
from __future__ import annotations

import numpy as np
from pymoo.algorithms.soo.nonconvex.de import DE, Variant, de_differential
from pymoo.core.duplicate import NoDuplicateElimination
from pymoo.core.population import Population
from pymoo.core.repair import NoRepair
from pymoo.core.variable import get
from pymoo.operators.control import NoParameterControl
from pymoo.operators.crossover.binx import mut_binomial
from pymoo.operators.mutation.pm import PM
from pymoo.operators.repair.bounds_repair import repair_random_init
from pymoo.operators.selection.rnd import fast_fill_random
from pymoo.util.misc import where_is_what

from . import nsga2

__all__ = ["ColumnDE", "make_de"]


def _groups(values, *arrays: np.ndarray) -> dict:
    """pymoo's ``where_is_what(values)`` (the positions of each distinct value, in order of first
    appearance); where every one of ``arrays`` (the values' components) holds a single value, without its
    loop over the elements."""
    if all(isinstance(a, np.ndarray) and a.ndim == 1 and len(a) and (a == a[0]).all() for a in arrays):
        n = len(arrays[0])
        if all(len(a) == n for a in arrays):
            return {next(iter(values)): list(range(n))}
    return where_is_what(values)


class ColumnDE(nsga2.LazyColumns, DE):
    """Differential evolution whose generation runs on arrays (pymoo 0.6.2's draws, trials and replacements).

    Once initialised, :meth:`next` runs the whole generation on the columns (trials, their evaluation,
    the improvement replacement, the fitness ranks, the optimum) and builds the ``Population`` of
    ``Individual`` objects only when ``pop`` or ``opt`` is read (:class:`railopt.optimize.nsga2.LazyColumns`).
    """

    #: the columns kept per individual (``FEAS`` n x 1; ``rank``, ``index``, ``n_gen``, ``n_iter``: NaN where unset)
    _KEYS = ("X", "F", "G", "H", "CV", "FEAS", "rank", "index", "n_gen", "n_iter")
    #: what pymoo's DE keeps in ``Individual.data``
    _DATA = ("rank", "index", "n_gen", "n_iter")

    @classmethod
    def _read(cls, pop: Population, fresh: bool = False) -> dict:
        """The columns of ``pop``, feasibility as a column (n x 1)."""
        c = super()._read(pop, fresh)
        c["FEAS"] = c["FEAS"][:, None]
        return c

    def _trials(self, X: np.ndarray, n_offsprings: int) -> np.ndarray:
        """``Variant.do``: donors (rand/1 with bounds repair), binomial crossover, polynomial mutation
        (compiled, :func:`railopt.optimize.nsga2.pm`)."""
        v, problem, rs = self.mating, self.problem, self.random_state
        sel, n_diffs = get(v.selection, v.n_diffs, size=n_offsprings)
        H = _groups(zip(sel, n_diffs), sel, n_diffs)
        F, CR, jitter = get(v.F, v.CR, v.jitter, size=n_offsprings)
        N = len(X)
        donor = np.full((n_offsprings, problem.n_var), np.nan)
        for (sel_type, nd), targets in H.items():
            n_matings, n_parents = len(targets), 1 + 2 * nd
            P = np.full([n_matings, n_parents], -1)
            itself = np.array(targets)[:, None]
            if sel_type == "rand":
                fast_fill_random(P, N, columns=range(n_parents), Xp=itself, random_state=rs)
            else:                                   # "best" needs the rank column: not on this path
                raise NotImplementedError(sel_type)
            XX = np.swapaxes(X[P], 0, 1)
            Xp = de_differential(XX, F[targets], jitter[targets], random_state=rs)
            if problem.has_bounds():
                Xp = repair_random_init(Xp, XX[0], *problem.bounds(), random_state=rs)
            donor[targets] = Xp
        trial = np.full((n_offsprings, problem.n_var), np.nan)
        crossover = get(v.crossover, size=n_offsprings)
        for name, K in _groups(crossover, crossover).items():
            if name != "bin":
                raise NotImplementedError(name)
            M = mut_binomial(len(K), problem.n_var, CR[K], at_least_once=True, random_state=rs)
            t = np.copy(X[K])
            t[M] = donor[K][M]
            trial[K] = t
        Xm = nsga2.pm(v.mutation, problem, trial, rs)
        m = rs.random(size=len(trial)) <= get(v.mutation.prob, size=len(trial))
        trial[m] = Xm[m]
        return trial

    def _trial_rows(self, c: dict) -> tuple[np.ndarray, np.ndarray]:
        """``DE._infill``: the trials and the row of the population each one challenges."""
        trial = self._trials(c["X"], self.n_offsprings)
        index = np.arange(len(trial))
        if self.n_offsprings < self.pop_size:
            index = self.random_state.permutation(len(trial))[: self.n_offsprings]
            trial = trial[index]
        return trial, index

    def _infill(self):
        trial, index = self._trial_rows(self._columns())
        infills = Population.new("X", trial)
        infills.set("index", index)
        self._fresh = infills
        return infills

    def _replaced(self, c: dict, o: dict, I: np.ndarray) -> tuple[np.ndarray, dict]:
        """``ImprovementReplacement`` of the rows ``I`` of ``c`` by the trials ``o`` (a trial equal to
        another trial or to its target never replaces), then ``FitnessSurvival``'s ranks (by CV, then F):
        which trials replaced and the new columns."""
        pF, pCV, pfe = c["F"][I], c["CV"][I], c["FEAS"][I]
        oF, oCV, ofe = o["F"], o["CV"], o["FEAS"]
        ret = np.full((len(I), 1), False)             # ImprovementReplacement._do
        if self.problem.has_constraints() > 0:
            ret[(~pfe & ~ofe) & (oCV < pCV)] = True
            ret[~pfe & ofe] = True
            ret[(pfe & ofe) & (oF < pF)] = True
        else:
            ret[oF < pF] = True
        dup = nsga2.duplicate_rows(o["X"], None, 0.0)          # DefaultDuplicateElimination(epsilon=0)
        keep = np.flatnonzero(~dup)
        if len(keep) and len(I):
            dup[keep[nsga2.duplicate_rows(o["X"][keep], c["X"][I], 0.0)]] = True
        ret[dup] = False
        better = ret[:, 0]
        new = {"pop": c["pop"]}
        for k in self._KEYS:
            col = c[k].copy()
            col[I[better]] = o[k][better]
            new[k] = col
        S = np.lexsort([new["F"][:, 0], new["CV"][:, 0]])    # FitnessSurvival: rank by (cv, F)
        new["rank"] = np.argsort(S).astype(float)
        return better, new

    def _advance(self, infills=None, **kwargs):
        assert infills is not None, "DE uses the ask-and-tell interface: infills must be provided"
        c, o = self._columns(), self._read(infills, fresh=infills is self._fresh)
        self._fresh = None
        I = np.asarray(infills.get("index"), dtype=int)  # noqa: E741
        better, new = self._replaced(c, o, I)
        rows = self.pop[I].copy()
        rows[better] = infills[better]
        self.pop[I] = rows
        self.pop.set("rank", new["rank"].astype(int))
        self._cols = {**new, "pop": self.pop}

    def _set_optimum(self, **kwargs):
        """``DE._set_optimum`` (the designs of rank 0), kept as positions until ``opt`` is read."""
        c = self._lazy
        if c is None:
            return super()._set_optimum(**kwargs)
        self._opt = None
        self._opt_at = np.flatnonzero(c["rank"] == 0)

    def next(self):
        """pymoo's ``Algorithm.next`` (infill, evaluation, advance) on the columns once initialised."""
        if not self._on_columns():
            return super().next()
        c = self._columns()
        trial, index = self._trial_rows(c)
        o = self._evaluated(trial)
        o["FEAS"], o["index"] = o["FEAS"][:, None], index.astype(float)
        self._keep(self._replaced(c, o, index)[1])


def _defaults(alg: DE) -> bool:
    """True when ``alg`` has the variant whose glue :class:`ColumnDE` reproduces."""
    v = alg.mating
    sel = set(np.atleast_1d(get(v.selection, size=1)).tolist())
    cx = set(np.atleast_1d(get(v.crossover, size=1)).tolist())
    return (type(v) is Variant and type(v.control) is NoParameterControl and not v.control.params
            and sel == {"rand"} and cx == {"bin"} and type(v.mutation) is PM
            and v.mutation.vtype is None and v.mutation.repair is None
            and type(v.repair) is NoRepair and type(alg.repair) is NoRepair
            and isinstance(alg.eliminate_duplicates, NoDuplicateElimination))


def make_de(**kwargs) -> DE:
    """pymoo DE: :class:`ColumnDE` where verified, pymoo's class otherwise."""
    return nsga2.column_or_plain(ColumnDE, DE, _defaults, **kwargs)
