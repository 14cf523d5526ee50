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
``CV``, ``FEAS`` of the population, with pymoo's own array kernels
(``fast_fill_random``, ``de_differential``, ``repair_random_init``,
``mut_binomial``, ``PM._do``, ``cdist``) on the same random generator in the
same order, so a seeded run gives pymoo's designs bit for bit
(``tests/test_de.py``).  The population stays a pymoo ``Population``, with
the ``rank`` and ``index`` data pymoo sets.  :func:`make_de` uses it for the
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


class ColumnDE(nsga2.ColumnState, DE):
    """Differential evolution whose generation runs on arrays (pymoo 0.6.2's draws, trials and replacements)."""

    @staticmethod
    def _read(pop: Population, fresh: bool = False) -> dict:
        """:func:`railopt.optimize.nsga2.population_columns`, feasibility as a column (n x 1)."""
        c = nsga2.population_columns(pop, fresh)
        c["FEAS"] = c["FEAS"][:, None]
        return c

    def _trials(self, X: np.ndarray, n_offsprings: int) -> np.ndarray:
        """``Variant.do``: donors (rand/1 with bounds repair), binomial crossover, polynomial mutation."""
        v, problem, rs = self.mating, self.problem, self.random_state
        sel, n_diffs = get(v.selection, v.n_diffs, size=n_offsprings)
        H = where_is_what(zip(sel, n_diffs))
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
        for name, K in where_is_what(get(v.crossover, size=n_offsprings)).items():
            if name != "bin":
                raise NotImplementedError(name)
            M = mut_binomial(len(K), problem.n_var, CR[K], at_least_once=True, random_state=rs)
            t = np.copy(X[K])
            t[M] = donor[K][M]
            trial[K] = t
        Xm = v.mutation._do(problem, trial, random_state=rs)
        m = rs.random(size=len(trial)) <= get(v.mutation.prob, size=len(trial))
        trial[m] = Xm[m]
        return trial

    def _infill(self):
        c = self._columns()
        trial = self._trials(c["X"], self.n_offsprings)
        index = np.arange(len(trial))
        if self.n_offsprings < self.pop_size:
            index = self.random_state.permutation(len(trial))[: self.n_offsprings]
            trial = trial[index]
        infills = Population.new("X", trial)
        infills.set("index", index)
        self._fresh = infills
        return infills

    def _advance(self, infills=None, **kwargs):
        assert infills is not None, "DE uses the ask-and-tell interface: infills must be provided"
        c, o = self._columns(), self._read(infills, fresh=infills is self._fresh)
        self._fresh = None
        I = np.asarray(infills.get("index"), dtype=int)  # noqa: E741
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
        new = self.pop[I].copy()
        new[better] = infills[better]
        self.pop[I] = new
        for k in ("X", "F", "CV", "FEAS"):
            col = c[k].copy()
            col[I[better]] = o[k][better]
            c[k] = col
        # FitnessSurvival: rank by (cv, F)
        S = np.lexsort([c["F"][:, 0], c["CV"][:, 0]])
        self.pop.set("rank", np.argsort(S))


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
