"""Criterion refinement: each criterion solved as its own constrained problem (thesis Section 6.3).

A criterion of :mod:`.criteria` reads "minimise ``m`` among the designs whose
``h`` equals the target".  On a finite NSGA-II front only a handful of
points lie near that target, and those lie above the true trade-off curve,
so the front pick is refined by solving

.. math::

    \\min_z\\; m(z) \\quad \\text{s.t.}\\quad h(z) \\le h^*,\\;
    g_j(z) \\le 0 \\;(\\text{study constraints, Section 6.1 penalty}),\\;
    z_l \\le z \\le z_u

in the optimiser coordinates ``z`` (:func:`.problem.encode`: log10 of a
log-scaled parameter).  The held index enters as an inequality: on a
trade-off curve the minimised index falls as the held one rises, so at the
optimum the inequality is active and ``h = h*`` (the criterion's equality)
whenever the target lies inside the reachable range.

Two stages, both batched (one evaluator call per population or stencil):

1. **global**: pymoo's differential evolution (``DE/rand/1/bin``) started
   from the whole front (padded with uniform random designs when the front
   is smaller than the DE population), constraint-domination replacement
   (feasible beats infeasible, infeasible ranked by total violation);
2. **local polish**: SLSQP in the normalised coordinates ``u = (z - z_l) /
   (z_u - z_l)`` with central finite-difference gradients, the whole
   stencil (``2k + 1`` designs) evaluated in one call.  Max-type indices
   are split into their smooth components where the index table holds them
   (J1sup = max(J1L, J1M, J1T), J2 = max over the two suspensions of the
   deflection peak + 3 sigma); a max-type minimised index uses the epigraph
   form ``min t s.t. component_i <= t``.  Each SLSQP run may move only in a
   box of half-width :attr:`RefineBudget.box` around its start (a trust
   region: a first quasi-Newton step may jump across basins), except the
   first run, which is free (its jump is kept only if it improves); it
   restarts from the best iterate while that improves, and stops when the best iterate (objective + 100 x worst
   violation) stalls for six iterations; the polish starts from the best
   DE designs of distinct basins (:attr:`RefineBudget.starts`).  With
   :attr:`RefineBudget.trust` the first run is boxed too, the boxed runs
   restart from the end of the last one while it improves (box after box),
   and there is no free polish: for objectives whose free first step lands
   among diverging designs (the simulated nonlinear laws);
3. **landing**: if the polished design violates the held bound, a batched
   bisection on the segment to the best feasible design of stage 1 returns
   the feasible design closest to the bound (held index within
   :data:`LAND_RTOL` of the target).

The result is evaluated exactly at its parameters and is labelled ``refined``.

The polish starts of one criterion, and the criteria of one study
(:func:`refine_many`), run side by side: each in its own thread, their
evaluator calls joined into one batched call (:class:`Batcher`), their Python
run one thread at a time (:class:`_Turn`).  Each gets
the designs it would get alone; the evaluator pays its fixed cost per call
once and runs larger, more efficient populations.

References
----------
Storn, R. and Price, K. (1997), Differential evolution, J. Global Optim. 11.
Kraft, D. (1988), A software package for sequential quadratic programming, DFVLR-FB 88-28.
Matamoros-Sanchez, A. Z. (2013), PhD thesis, Loughborough University, Section 6.1 (penalty) and 6.3 (criteria).
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field
from functools import partial
from typing import Callable, Mapping, Sequence

import numpy as np
import pandas as pd
from pymoo.core.problem import Problem

from .population import fast_population_access
from .problem import Bound, constraint_matrix, feasible_rows, objective_matrix, table_columns

__all__ = ["RefineBudget", "RefineResult", "refine", "refine_many", "side_by_side", "Batcher", "components",
           "LAND_RTOL", "near_bounds"]

#: relative tolerance to which the held bound is landed when active
LAND_RTOL = 1e-3
#: the landing stops once the design lies this close (relative) below the bound
LAND_STOP = 1e-9

Evaluate = Callable[[np.ndarray], pd.DataFrame]


@dataclass(frozen=True)
class RefineBudget:
    """Budget of one refinement: DE population and generations, SLSQP iterations, polish starts."""

    pop: int = 40
    gens: int = 30
    polish_iter: int = 100
    fd_step: float = 1e-5
    ftol: float = 1e-10
    #: polish starts: the best DE designs in distinct basins
    starts: int = 2
    #: half-width of the box (normalised coordinates) each SLSQP restart may move in (a trust region)
    box: float = 0.1
    #: every SLSQP run in the trust box, the first too, and no free polish (False: a free first run and a
    #: free polish from each start besides the boxed one)
    trust: bool = False


@dataclass
class RefineResult:
    """Outcome of :func:`refine` (``z``: optimiser coordinates; ``row``: the exact index row)."""

    met: bool
    z: np.ndarray
    row: pd.Series | None
    value: float
    evaluations: int
    calls: int
    stages: dict = field(default_factory=dict)
    note: str = ""


def components(table: pd.DataFrame | Mapping[str, np.ndarray], column: str) -> np.ndarray:
    """The smooth components whose maximum is ``column`` (P x m; m = 1 when not a max-type index), from an
    index table or its columns by name (:func:`.problem.table_columns`).

    Notes
    -----
    J1sup = max(J1L, J1M, J1T) (thesis Eq. 3.99); J2 = max_i (peak |z_Di| + 3 sigma_Di)
    (Eq. 3.101-3.104), from the ``peakD{i}_mm`` and ``sigmaD{i}_mm`` columns (mm -> cm);
    J3 = max_i (peak |F_ci| + 3 sigma_Fci) (Eq. 3.105-3.107), from ``J3c{i}_kN`` (``J3ac{i}_kN`` applied).
    """
    if column == "J1sup_pct_g" and all(c in table for c in ("J1L_pct_g", "J1M_pct_g", "J1T_pct_g")):
        return _columns(table, ["J1L_pct_g", "J1M_pct_g", "J1T_pct_g"])
    if column == "J2_cm" and all(c in table for c in ("peakD1_mm", "sigmaD1_mm", "peakD2_mm", "sigmaD2_mm")):
        d = [(np.asarray(table[f"peakD{i}_mm"], float) + 3 * np.asarray(table[f"sigmaD{i}_mm"], float)) / 10.0
             for i in (1, 2)]
        return np.column_stack(d)
    for name in ("J3c", "J3ac"):
        if column == f"{name}_kN" or (name == "J3c" and column == "J3_kN"):
            parts = [f"{name}1_kN", f"{name}2_kN"]
            if all(c in table for c in parts):
                return _columns(table, parts)
    return _columns(table, [column])


def _columns(table: pd.DataFrame | Mapping[str, np.ndarray], names: Sequence[str]) -> np.ndarray:
    """``table[names].to_numpy(float)``, column by column (pandas 3 selects a list of columns 5x slower)."""
    return np.column_stack([np.asarray(table[c], float) for c in names])


class _DEProblem(Problem):
    """pymoo view of a criterion problem: one objective, the bounds as ``G <= 0``."""

    def __init__(self, evaluate: Evaluate, xl, xu, objective: str, bounds: Sequence[Bound], penalty_last: bool,
                 counter: dict):
        self.fn, self.objective, self.limits = evaluate, objective, list(bounds)
        self.penalty_last, self.counter = penalty_last, counter
        super().__init__(n_var=len(xl), n_obj=1, n_ieq_constr=1 + len(self.limits), xl=np.asarray(xl, float),
                         xu=np.asarray(xu, float))

    def _evaluate(self, Z, out, *args, **kwargs):
        cols = list(dict.fromkeys([self.objective] + [b.column for b in self.limits]))
        table = table_columns(self.fn(np.asarray(Z, float)), ["stable"] + cols)     # read in one conversion
        self.counter["evaluations"] += len(Z)
        self.counter["calls"] += 1
        ok = feasible_rows(table, cols)
        out["F"] = objective_matrix(table, [self.objective], ok)
        out["G"] = constraint_matrix(table, self.limits, ok, penalty_last=self.penalty_last)


def _violation(table: pd.DataFrame, bounds: Sequence[Bound]) -> np.ndarray:
    """Largest relative violation of ``bounds`` per row (<= 0: all met; inf: unstable)."""
    ok = feasible_rows(table, [b.column for b in bounds])
    v = np.full(len(table), -np.inf)
    for b in bounds:
        x = table[b.column].to_numpy(float)
        s = abs(b.value) if b.value != 0 else 1.0
        with np.errstate(invalid="ignore"):
            g = (x - b.value) / s if b.kind == "max" else (b.value - x) / s
        v = np.maximum(v, np.where(np.isfinite(g), g, np.inf))
    v[~ok] = np.inf
    return v


def _best(table: pd.DataFrame, objective: str, bounds: Sequence[Bound], slack: float = 0.0) -> int | None:
    """Row with the smallest objective among those violating no bound by more than ``slack``."""
    viol = _violation(table, bounds)
    f = table[objective].to_numpy(float)
    good = (viol <= slack) & np.isfinite(f)
    if not good.any():
        return None
    idx = np.flatnonzero(good)
    return int(idx[np.argmin(f[idx])])


def _de_stage(evaluate: Evaluate, xl, xu, objective, bounds, penalty_last, Z0, budget: RefineBudget, seed: int,
              counter: dict) -> tuple[np.ndarray, np.ndarray]:
    """Differential evolution from ``Z0``; returns the final population's (Z, and its row order is unused)."""
    from .de import make_de
    rng = np.random.default_rng(seed)
    Z0 = np.clip(np.atleast_2d(np.asarray(Z0, float)), xl, xu) if Z0 is not None and len(Z0) else np.zeros((0, len(xl)))
    n = max(budget.pop, 8)
    if len(Z0) > n:
        n = len(Z0)
    pad = xl + rng.random((n - len(Z0), len(xl))) * (xu - xl)
    init = np.vstack([Z0, pad])
    problem = _DEProblem(evaluate, xl, xu, objective, bounds, penalty_last, counter)
    algo = make_de(pop_size=n, sampling=init, variant="DE/rand/1/bin", CR=0.9, F=0.6, jitter=False)
    algo.setup(problem, termination=("n_gen", max(1, budget.gens)), seed=seed, verbose=False)
    with fast_population_access():
        while algo.has_next():
            algo.next()
    Z = np.asarray(algo.pop.get("X"), float)
    return Z, np.asarray(algo.pop.get("F"), float)[:, 0]


class _Stencil:
    """Batched central finite differences in ``u``; one evaluator call per new centre."""

    def __init__(self, evaluate: Evaluate, xl, xu, h: float, counter: dict):
        self.evaluate, self.xl, self.xu, self.h, self.counter = evaluate, xl, xu, h, counter
        self.cache: dict[bytes, tuple] = {}

    def z(self, u: np.ndarray) -> np.ndarray:
        return self.xl + np.clip(u, 0.0, 1.0) * (self.xu - self.xl)

    def at(self, u: np.ndarray):
        """(centre table row, stencil table, steps) for ``u`` (cached)."""
        u = np.clip(np.asarray(u, float), 0.0, 1.0)
        key = u.tobytes()
        if key in self.cache:
            return self.cache[key]
        k = len(u)
        U = np.repeat(u[None, :], 2 * k + 1, axis=0)
        steps = np.empty(k)
        for i in range(k):
            hp = min(self.h, 1.0 - u[i])
            hm = min(self.h, u[i])
            U[1 + 2 * i, i] += hp
            U[2 + 2 * i, i] -= hm
            steps[i] = hp + hm
        table = self.evaluate(self.z(U)).reset_index(drop=True)
        self.counter["evaluations"] += len(U)
        self.counter["calls"] += 1
        if len(self.cache) > 256:
            self.cache.clear()
        self.cache[key] = (table, steps)
        return table, steps


def _free_runs(fun, jac, cons, cons_jac, merit, x0, k: int, epi: bool, budget: RefineBudget) -> np.ndarray:
    """SLSQP over the whole box, restarted from the best iterate (the start not counted) while it improves;
    each run stops when its best iterate stalls for six iterations.  Returns the better of that and ``x0``."""
    from scipy.optimize import minimize
    t = {"best": None, "merit": np.inf, "stall": 0}

    def consider(xk) -> bool:
        m = merit(xk)
        if t["best"] is None or m < t["merit"] - budget.ftol * max(abs(t["merit"]), 1e-12):
            t.update(best=np.array(xk, float), merit=m)
            return True
        return False

    def watch(xk):
        t["stall"] = 0 if consider(xk) else t["stall"] + 1
        if t["stall"] >= 6:
            raise StopIteration

    bnds = [(0.0, 1.0)] * k + ([(None, None)] if epi else [])
    x, left = x0, budget.polish_iter
    for _ in range(4):
        before = t["merit"]
        t["stall"] = 0
        res = minimize(fun, x, jac=jac, method="SLSQP", bounds=bnds,
                       constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
                       options={"maxiter": max(left, 1), "ftol": budget.ftol}, callback=watch)
        consider(res.x)
        left -= int(res.nit)
        x = t["best"] if t["best"] is not None else x
        if left <= 0 or not before - t["merit"] > budget.ftol * max(abs(t["merit"]), 1e-12):
            break
    return x if t["best"] is not None and t["merit"] <= merit(x0) else x0


def _polish(evaluate: Evaluate, xl, xu, objective: str, bounds: Sequence[Bound], z0: np.ndarray,
            budget: RefineBudget, counter: dict, boxed: bool = True) -> np.ndarray:
    """SLSQP from ``z0`` with batched finite-difference gradients (see the module docstring)."""
    from scipy.optimize import minimize
    span = xu - xl
    st = _Stencil(evaluate, xl, xu, budget.fd_step, counter)
    u0 = np.clip((z0 - xl) / span, 0.0, 1.0)
    t0, _ = st.at(u0)
    f0 = components(t0, objective)[0]
    if not np.all(np.isfinite(f0)):
        return z0
    fscale = max(float(np.max(np.abs(f0))), 1e-12)
    epi = f0.size > 1
    k = len(u0)

    last_parts: list = [None, None]

    def parts(x):
        """:func:`_parts` of ``x``, once per iterate (SLSQP asks fun, jac, cons and cons_jac at each)."""
        key = np.asarray(x, float).tobytes()
        if last_parts[0] != key:
            last_parts[:] = [key, _parts(x)]
        return last_parts[1]

    def _parts(x):
        """Values at the centre and gradients: objective comps (m), constraint rows (each >= 0)."""
        u = x[:k]
        table, steps = st.at(u)
        table = table_columns(table, table.columns)              # one conversion, then arrays by name
        ok = feasible_rows(table, [objective] + [b.column for b in bounds])
        F = components(table, objective) / fscale
        C = []
        for b in bounds:
            s = abs(b.value) if b.value != 0 else 1.0
            comp = components(table, b.column)
            C.append((b.value - comp) / s if b.kind == "max" else (comp - b.value) / s)
        C = np.hstack(C) if C else np.zeros((len(ok), 0))
        bad = ~ok
        if bad[0]:
            return None
        # one-sided where a stencil point is unstable
        def grad(A):
            G = np.zeros((A.shape[1], k))
            for i in range(k):
                p, m = 1 + 2 * i, 2 + 2 * i
                if not bad[p] and not bad[m]:
                    G[:, i] = (A[p] - A[m]) / steps[i]
                elif not bad[p]:
                    G[:, i] = (A[p] - A[0]) / (steps[i] / 2)
                elif not bad[m]:
                    G[:, i] = (A[0] - A[m]) / (steps[i] / 2)
            return G
        return F[0], grad(F), C[0], grad(C)

    BIG = 1e6

    def fun(x):
        p = parts(x)
        if p is None:
            return BIG
        return float(x[k]) if epi else float(p[0][0])

    def jac(x):
        p = parts(x)
        g = np.zeros(len(x))
        if epi:
            g[k] = 1.0
        elif p is not None:
            g[:k] = p[1][0]
        return g

    n_cons = (f0.size if epi else 0) + sum(components(t0, b.column).shape[1] for b in bounds)

    def cons(x):
        p = parts(x)
        if p is None:
            return -np.ones(n_cons)
        out = [p[2]]
        if epi:
            out.insert(0, x[k] - p[0])
        return np.concatenate(out)

    def cons_jac(x):
        p = parts(x)
        if p is None:
            return np.zeros((n_cons, len(x)))
        rows = [np.hstack([p[3], np.zeros((p[3].shape[0], len(x) - k))])]
        if epi:
            J = np.zeros((f0.size, len(x)))
            J[:, :k] = -p[1]
            J[:, k] = 1.0
            rows.insert(0, J)
        return np.vstack(rows)

    x0 = np.concatenate([u0, [float(np.max(f0)) / fscale]]) if epi else u0
    track = {"best": None, "merit": np.inf, "stall": 0, "run": np.inf, "imerit": np.inf, "ibest": None}

    def merit(x):
        c = cons(x)
        return fun(x) + 100.0 * float(np.max(np.maximum(-c, 0.0), initial=0.0))

    def consider(xk) -> float:
        """Keep ``xk`` if it is the best design so far (objective + 100 x worst violation); its merit."""
        m = merit(xk)
        if track["best"] is None or m < track["merit"] - budget.ftol * max(abs(track["merit"]), 1e-12):
            track.update(best=np.array(xk, float), merit=m)
        return m

    def watch(xk):
        """Stop SLSQP once its own best iterate has not improved (by ``budget.ftol``) for 12 iterations."""
        m = consider(xk)
        if m < track["imerit"] - budget.ftol * max(abs(track["imerit"]), 1e-12):
            track["imerit"], track["ibest"] = m, np.array(xk, float)
        if m < track["run"] - budget.ftol * max(abs(track["run"]), 1e-12):
            track["run"], track["run_x"], track["stall"] = m, np.array(xk, float), 0
        else:
            track["stall"] += 1
            if track["stall"] >= (12 if boxed else 6):
                raise StopIteration

    if not boxed:
        return xl + np.clip(_free_runs(fun, jac, cons, cons_jac, merit, x0, k, epi, budget)[:k], 0.0, 1.0) * span
    consider(x0)                           # the start counts: the polish never returns anything worse
    x, left, last = x0, budget.polish_iter, np.inf
    for r in range(8):                     # restarts with a fresh quasi-Newton matrix
        track["stall"], track["run"], track["run_x"] = 0, np.inf, None
        half = 1.0 if ((r == 0 and not budget.trust) or not boxed) else budget.box
        box = list(zip(np.maximum(0.0, x[:k] - half), np.minimum(1.0, x[:k] + half))) + ([(None, None)] if epi else [])
        res = minimize(fun, x, jac=jac, method="SLSQP", bounds=box,
                       constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
                       options={"maxiter": max(left, 1), "ftol": budget.ftol}, callback=watch)
        consider(res.x)
        left -= int(res.nit)
        m_end = merit(res.x)
        if m_end < track["run"]:
            track["run"], track["run_x"] = m_end, np.array(res.x, float)
        if m_end < track["imerit"]:
            track["imerit"], track["ibest"] = m_end, np.array(res.x, float)
        if not boxed:                      # free: from the best iterate so far (the start not counted)
            if left <= 0 or not track["imerit"] < last - budget.ftol * max(abs(last), 1e-12):
                break
            last, x = track["imerit"], track["ibest"]
            continue
        improved = track["run"] < last - budget.ftol * max(abs(last), 1e-12)
        if not np.isfinite(last):          # the first run: any finite end improves on nothing (inf - inf is NaN)
            improved = bool(np.isfinite(track["run"]))
        if left <= 0 or track["run_x"] is None or not improved:
            break
        last, x = track["run"], res.x      # boxed: on from the last iterate, in a box around it
    x = track["best"]
    return xl + np.clip(x[:k], 0.0, 1.0) * span


def _starts(Z: np.ndarray, table: pd.DataFrame, objective: str, bounds, xl, xu, n: int,
            min_dist: float = 0.1) -> list[np.ndarray]:
    """Up to ``n`` polish starts: the best feasible designs, each at least ``min_dist`` (normalised
    coordinates, max norm) from those already chosen, so that the starts lie in different basins."""
    viol = _violation(table, bounds)
    f = table[objective].to_numpy(float)
    idx = [i for i in np.argsort(np.where(viol <= 0, f, np.inf)) if viol[i] <= 0 and np.isfinite(f[i])]
    U = (Z - xl) / (xu - xl)
    chosen: list[int] = []
    for i in idx:
        if all(np.max(np.abs(U[i] - U[j])) >= min_dist for j in chosen):
            chosen.append(int(i))
        if len(chosen) >= n:
            break
    return [Z[i] for i in chosen]


def _land(evaluate: Evaluate, z_bad: np.ndarray, z_ok: np.ndarray, bounds: Sequence[Bound], counter: dict,
          rounds: int = 10, n: int = 15) -> np.ndarray:
    """Feasible design closest to ``z_bad`` on the segment from the feasible ``z_ok`` (batched bisection)."""
    lo, hi = 0.0, 1.0            # s = 0: z_ok (feasible), s = 1: z_bad (infeasible)
    for _ in range(rounds):
        s = np.linspace(lo, hi, n + 2)[1:-1]
        Z = z_ok[None, :] + s[:, None] * (z_bad - z_ok)[None, :]
        table = evaluate(Z).reset_index(drop=True)
        counter["evaluations"] += len(Z)
        counter["calls"] += 1
        feas = _violation(table, bounds) <= 0
        grid = np.concatenate([[lo], s, [hi]])
        fe = np.concatenate([[True], feas, [False]])
        viol = np.concatenate([[-np.inf], _violation(table, bounds), [np.inf]])
        first_bad = int(np.argmax(~fe))
        lo, hi = float(grid[first_bad - 1]), float(grid[first_bad])
        if hi - lo < 1e-12 or viol[first_bad - 1] >= -LAND_STOP:
            break
    return z_ok + lo * (z_bad - z_ok)


def _polish_landed(evaluate: Evaluate, xl, xu, objective: str, bounds, z0: np.ndarray, budget: RefineBudget,
                   boxed: bool) -> tuple[np.ndarray, pd.DataFrame, dict]:
    """One polish from ``z0`` (a failed one keeps its start), landed on the held bound when it ends outside;
    returns (design, its exact index row, evaluations and calls used)."""
    counter = {"evaluations": 0, "calls": 0}
    try:
        z_pol = _polish(evaluate, xl, xu, objective, bounds, z0, budget, counter, boxed)
    except (ValueError, np.linalg.LinAlgError):
        z_pol = z0
    t = evaluate(z_pol[None, :]).reset_index(drop=True)
    counter["evaluations"] += 1
    counter["calls"] += 1
    if _violation(t, bounds)[0] > 0 and np.isfinite(_violation(t, bounds)[0]):
        z_pol = _land(evaluate, z_pol, z0, bounds, counter)
        t = evaluate(z_pol[None, :]).reset_index(drop=True)
        counter["evaluations"] += 1
        counter["calls"] += 1
    return z_pol, t, counter


def refine(evaluate: Evaluate, xl: np.ndarray, xu: np.ndarray, objective: str, held: Bound,
           bounds: Sequence[Bound] = (), Z0: np.ndarray | None = None, budget: RefineBudget = RefineBudget(),
           seed: int = 1, penalty_last: bool = False) -> RefineResult:
    """Minimise ``objective`` subject to ``held`` and ``bounds`` (see the module docstring).

    Parameters
    ----------
    evaluate : callable
        ``Z (P x k, optimiser coordinates) -> index table`` with a boolean
        ``stable`` column and the objective and bound columns; one call per
        population.
    xl, xu : ndarray
        Bounds of the optimiser coordinates.
    objective : str
        Column minimised (the criterion's minimised index).
    held : Bound
        The criterion's held index and target, ``held.column <= held.value``.
    bounds : sequence of Bound
        The other inequalities (study constraints, then the Section 6.1 penalty
        when ``penalty_last``).
    Z0 : ndarray, optional
        Initial designs (the front in optimiser coordinates).
    budget : RefineBudget
        DE population and generations, SLSQP iterations, finite-difference step.
    seed : int
        Seed of the DE stage.

    Returns
    -------
    RefineResult
        ``met`` False (with the reason in ``note``) when no design meets the bounds.

    Notes
    -----
    Solves min m(z) s.t. h(z) <= h*, g(z) <= 0 (criteria of thesis Section 6.3
    with the Section 6.1 penalty); DE then SLSQP then a bisection landing on
    h = h* to :data:`LAND_RTOL`.
    """
    xl, xu = np.asarray(xl, float), np.asarray(xu, float)
    allb = [held] + list(bounds)
    counter = {"evaluations": 0, "calls": 0}
    Zp, _ = _de_stage(evaluate, xl, xu, objective, allb, penalty_last, Z0, budget, seed, counter)
    table = evaluate(Zp).reset_index(drop=True)
    counter["evaluations"] += len(Zp)
    counter["calls"] += 1
    i = _best(table, objective, allb)
    stages = {"de_evaluations": counter["evaluations"]}
    if i is None:
        return RefineResult(False, np.full(len(xl), np.nan), None, np.nan, counter["evaluations"], counter["calls"],
                            stages, f"no design meets {held.label or held.column} and the bounds after "
                            f"{budget.gens} DE generations")
    z_de = Zp[i]
    f_de = float(table[objective].iloc[i])
    stages["de_value"] = f_de
    z_best, f_best, row_best = z_de, f_de, table.iloc[i]
    if budget.polish_iter > 0:
        polished = []
        starts = _starts(Zp, table, objective, allb, xl, xu, budget.starts)
        modes = (True,) if budget.trust else (False, True)
        tasks = [partial(_polish_landed, xl=xl, xu=xu, objective=objective, bounds=allb, z0=z, budget=budget,
                         boxed=m) for z in starts for m in modes]
        for z_pol, t, used in side_by_side(evaluate, tasks):
            counter["evaluations"] += used["evaluations"]
            counter["calls"] += used["calls"]
            ok = _violation(t, allb)[0] <= 0
            polished.append(float(t[objective].iloc[0]) if ok else np.nan)
            if ok and float(t[objective].iloc[0]) <= f_best:
                z_best, f_best, row_best = z_pol, float(t[objective].iloc[0]), t.iloc[0]
        stages["polish_values"] = polished
        stages["polish_value"] = float(np.nanmin(polished)) if np.isfinite(polished).any() else np.nan
    stages.update(evaluations=counter["evaluations"], calls=counter["calls"])
    h = float(row_best[held.column])
    stages["held_rel_gap"] = (held.value - h) / abs(held.value) if held.value else held.value - h
    return RefineResult(True, z_best, row_best, f_best, counter["evaluations"], counter["calls"], stages, "")


class _Turn:
    """Whose turn it is to run Python among the threads of :func:`side_by_side` (and of the calls it
    nests): one at a time, handed on when a thread waits for its batch or for its own side-by-side
    threads.  Threads that run Python together hand the GIL back and forth at every NumPy or compiled
    call, a cost that one thread at a time does not pay; the batches and each thread's designs are the
    same either way."""

    def __init__(self):
        self.lock = threading.Lock()
        self.local = threading.local()

    def take(self) -> None:
        self.lock.acquire()
        self.local.held = True

    def give(self) -> bool:
        """Hand the turn on if this thread has it; whether it had."""
        if getattr(self.local, "held", False):
            self.local.held = False
            self.lock.release()
            return True
        return False


_TURN = _Turn()


class Batcher:
    """One evaluator call for the requests of several concurrent refinements.

    Each of ``clients`` threads calls :meth:`evaluate`; the call returns when
    every client still running has a request waiting (or has left with
    :meth:`leave`).  The requests are stacked, evaluated in one call of
    ``evaluate`` (a batched evaluator's throughput grows with the population,
    and its fixed cost per call is paid once) and their tables handed back.
    A design's indices do not depend on the other designs of its batch, so
    each refinement sees the values it would see alone.
    """

    def __init__(self, evaluate: Evaluate, clients: int):
        self.fn, self.active = evaluate, int(clients)
        self.cond = threading.Condition()
        self.pending: list[list] = []            # [Z, table or None, error or None]
        self.calls = 0

    def evaluate(self, Z: np.ndarray) -> pd.DataFrame:
        slot = [np.asarray(Z, float), None, None]
        had = False
        with self.cond:
            self.pending.append(slot)
            self._flush_if_ready()
            if slot[1] is None and slot[2] is None:
                had = _TURN.give()
                while slot[1] is None and slot[2] is None:
                    self.cond.wait()
        if had:
            _TURN.take()
        if slot[2] is not None:
            raise slot[2]
        return slot[1]

    def leave(self) -> None:
        with self.cond:
            self.active -= 1
            self._flush_if_ready()

    def _flush_if_ready(self) -> None:
        if not self.pending or len(self.pending) < self.active:
            return
        batch, self.pending = self.pending, []
        sizes = [len(s[0]) for s in batch]
        try:
            table = self.fn(np.vstack([s[0] for s in batch])).reset_index(drop=True)
            self.calls += 1
            at = np.cumsum([0] + sizes)
            for s, a, b in zip(batch, at[:-1], at[1:]):
                s[1] = table.iloc[a:b].reset_index(drop=True)
        except BaseException as exc:  # noqa: BLE001 - handed to every waiting client
            for s in batch:
                s[2] = exc
        self.cond.notify_all()


def side_by_side(evaluate: Evaluate, tasks: Sequence[Callable[[Evaluate], object]]) -> list:
    """``[task(evaluate) for task in tasks]``, run in threads whose evaluator calls are joined
    (:class:`Batcher`) and whose Python runs one thread at a time (:class:`_Turn`); a task may itself
    run tasks side by side on the evaluator it is given.

    Each task gets what it would get alone (its designs are evaluated independently of the others in
    the batch); an error in one task is raised after all have stopped.
    """
    if len(tasks) <= 1:
        return [task(evaluate) for task in tasks]
    batcher = Batcher(evaluate, len(tasks))
    out: list = [None] * len(tasks)

    def work(i: int) -> None:
        _TURN.take()
        try:
            out[i] = tasks[i](batcher.evaluate)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the caller's thread
            out[i] = exc
        finally:
            try:
                batcher.leave()
            finally:
                _TURN.give()

    threads = [threading.Thread(target=work, args=(i,), name=f"railopt-refine-{i}", daemon=True)
               for i in range(len(tasks))]
    had = _TURN.give()
    try:
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        if had:
            _TURN.take()
    for r in out:
        if isinstance(r, BaseException):
            raise r
    return out


def refine_many(evaluate: Evaluate, jobs: Sequence[dict]) -> list[RefineResult]:
    """:func:`refine` of several problems on one evaluator, side by side (:func:`side_by_side`).

    ``jobs``: the keyword arguments of :func:`refine` for each problem (without ``evaluate``); each result
    is the one :func:`refine` returns for its job alone.
    """
    return side_by_side(evaluate, [partial(_refine_job, job=j) for j in jobs])


def _refine_job(evaluate: Evaluate, job: dict) -> RefineResult:
    return refine(evaluate, **job)


def near_bounds(z: np.ndarray, xl: np.ndarray, xu: np.ndarray, names: Sequence[str], frac: float = 0.01) -> list[str]:
    """Names of the coordinates within ``frac`` of their bound range from a bound (``name (min)`` / ``(max)``)."""
    z, xl, xu = (np.asarray(a, float) for a in (z, xl, xu))
    span = xu - xl
    out = []
    for j, name in enumerate(names):
        if not np.isfinite(z[j]):
            continue
        if z[j] - xl[j] <= frac * span[j]:
            out.append(f"{name} (min)")
        elif xu[j] - z[j] <= frac * span[j]:
            out.append(f"{name} (max)")
    return out


def _criterion_job(study, crit, front: pd.DataFrame, penalty_J1sup: float | None, seed: int,
                   extra: np.ndarray | None) -> dict:
    """The :func:`refine` keyword arguments of one criterion of ``study`` (optimiser coordinates)."""
    from .problem import bounds_of, encode
    params = [f.column for f in study.free]
    lo, hi = study.bounds
    xl, xu = encode(study, lo[None, :])[0], encode(study, hi[None, :])[0]
    b = study.optimizer.refine
    budget = RefineBudget(pop=int(b["pop"]), gens=int(b["gens"]), polish_iter=int(b["polish"]),
                          starts=int(b.get("starts", 2)), trust=bool(b.get("trust", 0)))
    Z0 = encode(study, front[params].to_numpy(float)) if len(front) and all(p in front for p in params) else None
    if extra is not None and len(extra):
        Ze = encode(study, np.atleast_2d(extra))
        Z0 = Ze if Z0 is None else np.vstack([Ze, Z0])
    held = Bound(crit.column, "max", float(crit.target), f"{crit.column} <= {crit.target:.6g}")
    return dict(xl=xl, xu=xu, objective=crit.minimise, held=held, bounds=bounds_of(study, penalty_J1sup), Z0=Z0,
                budget=budget, seed=seed, penalty_last=penalty_J1sup is not None)


def _criterion_outcome(study, crit, job: dict, res: RefineResult, time_s: float) -> tuple[dict, dict]:
    """(criteria row values, run.json entry) of a refined criterion."""
    from .problem import decode
    params = [f.column for f in study.free]
    budget = job["budget"]
    info = {"evaluations": res.evaluations, "calls": res.calls, "time_s": round(time_s, 3),
            **{k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in res.stages.items()}}
    if not res.met:
        return {"met": False, "values": {}, "note": res.note}, {**info, "met": False, "note": res.note}
    x = decode(study, res.z[None, :])[0]
    row = res.row
    values = dict(zip(params, x))
    values.update({c: row[c] for c in row.index if c != "stable"})
    names = [f.path for f in study.free]
    binding = near_bounds(res.z, job["xl"], job["xu"], names)
    h = float(row[crit.column])
    note = (f"refined: min {crit.minimise} s.t. {crit.column} <= {crit.target:.6g}, the study's bounds and the "
            f"penalty; DE {budget.gens} generations from the front then SLSQP ({res.evaluations} evaluations); "
            f"{crit.column} = {h:.6g} ({100 * (h - crit.target) / crit.target:+.3g} % of the target)")
    if binding:
        note += f"; at a bound: {', '.join(binding)}"
    info.update(met=True, value=float(res.value), held_value=h, near_bounds=binding)
    return {"met": True, "values": values, "note": note, "z": res.z}, info


def _study_evaluate(study, evaluate: Evaluate | None) -> Evaluate:
    """Optimiser coordinates -> index table (default: the guarded batched evaluator of ``study``)."""
    from .problem import decode, evaluate_chunk
    phys = evaluate or (lambda X: evaluate_chunk(study, X)[0])
    return lambda Z: phys(decode(study, Z))


def refine_study_criteria(study, crits: Sequence, front: pd.DataFrame, penalty_J1sup: float | None, seed: int,
                          evaluate: Evaluate | None = None, extras: Sequence[np.ndarray | None] | None = None,
                          ) -> list[tuple[dict, dict]]:
    """Refine criteria of ``study`` from its front, side by side (:func:`refine_many`: their evaluator calls
    joined); returns per criterion (criteria row values, run.json entry), the one it gets alone.

    ``crits``: :class:`.criteria.Criterion` objects (held ``c.column <= c.target``, ``c.minimise``
    minimised); the study's constraints and the Section 6.1 penalty (``penalty_J1sup``) are bounds too.
    ``evaluate``: physical parameters -> index table (default the guarded batched evaluator);
    ``extras``: per criterion more initial designs (physical), e.g. its front pick.  ``time_s`` of each
    entry is the wall time of the joint refinement.
    """
    import time as _time
    extras = list(extras) if extras is not None else [None] * len(crits)
    jobs = [_criterion_job(study, c, front, penalty_J1sup, seed, e) for c, e in zip(crits, extras)]
    t0 = _time.perf_counter()
    results = refine_many(_study_evaluate(study, evaluate), jobs)
    dt = _time.perf_counter() - t0
    return [_criterion_outcome(study, c, j, r, dt) for c, j, r in zip(crits, jobs, results)]
