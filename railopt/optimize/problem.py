"""The pymoo problem of a study (thesis Section 6.1, Eq. 6.1–6.2).

Decision variables are the study's free parameters, in log10 space where the
parameter is log-scaled (``FreeParam.log``) and in physical units otherwise.
One call evaluates the whole population through
:func:`railopt.evaluator.evaluate_study` (the batched path); with a Dask client
the population is split into one chunk per worker and the chunks go through
pymoo's :class:`~pymoo.parallelization.dask.DaskParallelization` runner.

Objectives (all minimised) are ``study.objective_columns``: J1sup alone for a
passive study (Eq. 6.2), (J1sup, J3, J2) for an active one (Eq. 6.1).

Inequality constraints ``G <= 0`` (pymoo's constraint domination ranks every
feasible design above every infeasible one, and infeasible ones by their
total violation):

* ``G[:, 0]`` stability: 0 for a stable closed loop with finite indices,
  ``n_constraints`` for an unstable one (so an unstable design is always worse
  than any stable one that merely violates a bound);
* one column per bound of ``study.constraints`` (``{column: {min|max: v}}``),
  the normalised excess ``g = (v - bound) / max(|bound|, 1)`` squashed to
  ``g / (1 + g)`` when positive;
* the Section 6.1 penalty: designs worse in J1sup than the passive optimum of
  the same layout violate ``(J1sup - J1sup_passive) / J1sup_passive <= 0``.

Unstable rows hold no indices; their objectives are set to the finite
placeholder :data:`INFEASIBLE_F`, which constraint domination never compares
(they never reach a front or a CSV).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, partial
from typing import Mapping, Sequence

import numpy as np
import pandas as pd
from pymoo.core.problem import Problem

from ..evaluator import evaluate_study
from ..fast.bounds import bound_violations, index_outputs
from ..study import Study

__all__ = ["StudyProblem", "Bound", "encode", "decode", "objective_matrix", "constraint_matrix", "violations",
           "bound_scales", "table_matrix", "bounds_of",
           "INFEASIBLE_F", "evaluate_chunk", "ReplayMismatch"]

#: objective value given to infeasible designs (never compared: constraint domination ranks them by CV)
INFEASIBLE_F = 1e9


@dataclass(frozen=True)
class Bound:
    """One inequality on an index column: ``column >= value`` (kind 'min') or ``<= value`` (kind 'max')."""

    column: str
    kind: str
    value: float
    label: str = ""


def encode(study: Study, X: np.ndarray) -> np.ndarray:
    """Physical parameters (P x k) -> decision variables (log10 where the parameter is log-scaled)."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    log = study.scaling[0]
    Z = X.copy()
    Z[:, log] = np.log10(X[:, log])
    return Z


def decode(study: Study, Z: np.ndarray) -> np.ndarray:
    """Decision variables -> physical parameters, clipped to the study bounds."""
    Z = np.atleast_2d(np.asarray(Z, dtype=float))
    log, lo, hi = study.scaling
    X = Z.copy()
    X[:, log] = 10.0 ** Z[:, log]
    return np.clip(X, lo, hi)


def bounds_of(study: Study, penalty_J1sup: float | None = None) -> list[Bound]:
    """The study's constraint bounds plus the Section 6.1 penalty bound, in column order."""
    out = [Bound(col, kind, float(v), f"{col} {'>=' if kind == 'min' else '<='} {v:g}")
           for col, spec in study.constraints.items() for kind, v in spec.items()]
    if penalty_J1sup is not None:
        out.append(Bound("J1sup_pct_g", "max", float(penalty_J1sup), "penalty: J1sup <= passive optimum"))
    return out


def table_matrix(table: pd.DataFrame, columns: Sequence[str]) -> np.ndarray:
    """The named columns of an index table as one float matrix (P x len(columns); ``stable`` as 1.0 /
    0.0): copied from the table's NumPy blocks (:func:`_block_rows`), else read in one conversion of the
    table (pandas takes about 30 us per column read)."""
    where = [table.columns.get_loc(c) for c in columns]
    rows = _block_rows(table, where)
    if rows is not None:
        return rows.T
    try:
        values = table.to_numpy(dtype=float)
    except (TypeError, ValueError):             # a non-numeric column: one column at a time
        return np.column_stack([table[c].to_numpy(dtype=float) for c in columns]) if columns \
            else np.zeros((len(table), 0))
    return values[:, where]


def _block_rows(table: pd.DataFrame, where: Sequence[int]) -> np.ndarray | None:
    """The columns at positions ``where`` as the rows of a float array (len(where) x P), copied from the
    2-d NumPy blocks pandas holds them in (``blknos``/``blklocs`` of its block manager): the values
    ``to_numpy(dtype=float)`` gives, in the same layout once transposed, at a third of its cost on a
    fresh table; ``None`` where a column is not a float or bool NumPy block or the internals differ."""
    try:
        mgr = table._mgr
        blocks, blknos, blklocs = mgr.blocks, mgr.blknos, mgr.blklocs
        out = np.empty((len(where), len(table)))
        for j, w in enumerate(where):
            v = blocks[blknos[w]].values
            if not (isinstance(v, np.ndarray) and v.ndim == 2 and v.dtype.kind in "fb"):
                return None
            out[j] = v[blklocs[w]]
    except (AttributeError, IndexError, TypeError, ValueError):
        return None
    return out


def table_columns(table: pd.DataFrame, columns: Sequence[str]) -> dict[str, np.ndarray]:
    """The named columns of an index table as float arrays (:func:`table_matrix`), by name."""
    values = table_matrix(table, columns)
    return {c: values[:, j] for j, c in enumerate(columns)}


def feasible_rows(table: pd.DataFrame | Mapping[str, np.ndarray], columns: Sequence[str]) -> np.ndarray:
    """Stable rows whose ``columns`` are all finite (``table``: an index table or its columns by name)."""
    ok = np.asarray(table["stable"], dtype=bool).copy()
    for c in columns:
        ok &= np.isfinite(np.asarray(table[c], dtype=float))
    return ok


def objective_matrix(table: pd.DataFrame | Mapping[str, np.ndarray], columns: Sequence[str],
                     ok: np.ndarray) -> np.ndarray:
    """``F`` (P x n_obj); infeasible rows get :data:`INFEASIBLE_F`."""
    F = np.empty((len(ok), len(columns)))
    for j, c in enumerate(columns):
        F[:, j] = np.asarray(table[c], dtype=float)
    F[~ok] = INFEASIBLE_F
    return F


def bound_scales(bounds: Sequence[Bound], penalty_last: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per bound the value, the scale and the sign of :func:`violations`: a bound's excess is
    ``(v - value) / scale`` (sign +1, a ``max`` bound) or ``(value - v) / scale`` (sign -1, a ``min``
    bound), with scale ``max(|value|, 1)``; the penalty (the last bound where ``penalty_last``) is
    relative, scale ``value``."""
    value = np.array([b.value for b in bounds], dtype=float)
    scale = np.array([max(abs(b.value), 1.0) for b in bounds], dtype=float)
    sign = np.array([-1.0 if b.kind == "min" else 1.0 for b in bounds])
    if penalty_last and len(bounds):
        scale[-1], sign[-1] = value[-1], 1.0
    return value, scale, sign


def violations(B: np.ndarray, value: np.ndarray, scale: np.ndarray, sign: np.ndarray,
               ok: np.ndarray) -> np.ndarray:
    """``G`` (P x (1 + k)) from the bounded columns ``B`` (P x k) and :func:`bound_scales`: stability
    first (``k + 1`` where not ``ok``), then each bound's excess ``g``, ``<= 0`` where met and squashed to
    ``g / (1 + g)`` in ``(0, 1)`` where violated, 0 where not ``ok`` (see the module docstring); a ``min``
    bound's excess is ``(value - v) / scale`` (+0.0 where the bound is met exactly)."""
    return bound_violations(np.ascontiguousarray(B, dtype=float), value, scale, sign,
                            np.ascontiguousarray(ok, dtype=bool))


def constraint_matrix(table: pd.DataFrame | Mapping[str, np.ndarray], bounds: Sequence[Bound], ok: np.ndarray,
                      penalty_last: bool = False) -> np.ndarray:
    """``G`` (P x (1 + len(bounds))) of an index table or its columns by name (:func:`violations`)."""
    B = np.column_stack([np.asarray(table[b.column], dtype=float) for b in bounds]) if bounds \
        else np.zeros((len(ok), 0))
    return violations(B, *bound_scales(bounds, penalty_last), ok)


def evaluate_chunk(study: Study, X: np.ndarray) -> tuple[pd.DataFrame, int, str]:
    """Index table of a population or a chunk of one (what a Dask worker runs), guarded.

    The batched evaluation first; if it raises, row by row, and rows that raise
    become infeasible (``stable`` False) like an unstable design, as pymoo
    advises for failed simulations.  Returns (table, failed rows, first error
    message).  If every row fails, the error is raised.
    """
    try:
        return evaluate_study(study, X), 0, ""
    except Exception as exc:  # noqa: BLE001 - re-raised below when nothing evaluates
        first = exc
    rows, message = [], ""
    for x in X:
        try:
            rows.append(evaluate_study(study, x[None, :]))
        except Exception as exc:  # noqa: BLE001
            message = message or f"{type(exc).__name__}: {exc}"
            rows.append(None)
    failed = sum(r is None for r in rows)
    if failed == len(X):
        raise first
    template = next(r for r in rows if r is not None)
    blank = template.iloc[:1].copy()
    for c in blank.columns:
        blank[c] = False if c == "stable" else np.nan
    return pd.concat([r if r is not None else blank for r in rows], ignore_index=True), failed, message


class ReplayMismatch(Exception):
    """The algorithm asked for other designs than the journal recorded in generation ``args[0]``."""


class StudyProblem(Problem):
    """pymoo problem of a study: vectorised evaluation, constraints for infeasible designs.

    ``penalty_J1sup`` (%g): the passive optimum of the same layout (Section 6.1),
    or None for no penalty.  ``client``: a ``dask.distributed.Client`` or None.
    """

    def __init__(self, study: Study, penalty_J1sup: float | None = None, client=None):
        self.study = study
        self.penalty_J1sup = penalty_J1sup
        self.columns = list(study.objective_columns)
        self.limits = bounds_of(study, penalty_J1sup)
        self.client = client
        self.n_evaluated = 0
        self.failures = 0
        self.failure_message = ""
        #: the evaluations of this generation (``(X, F, G)`` per call) while a journal is kept, else None
        self.recorded: list | None = None
        #: recorded evaluations served in order while a resumed run replays its journal (``replay``)
        self.replaying: list = []
        lo, hi = study.bounds
        xl, xu = encode(study, lo[None, :])[0], encode(study, hi[None, :])[0]
        super().__init__(n_var=len(study.free), n_obj=len(self.columns), n_ieq_constr=1 + len(self.limits),
                         xl=xl, xu=xu)

    def __getstate__(self):
        state = self.__dict__.copy()
        state["client"] = None
        return state

    @property
    def needed_columns(self) -> list[str]:
        return list(dict.fromkeys(self.columns + [b.column for b in self.limits]))

    def table(self, Z: np.ndarray) -> pd.DataFrame:
        """Index table of the decision vectors ``Z`` (one vectorised call, or one per Dask worker)."""
        X = decode(self.study, Z)
        self.n_evaluated += len(X)
        if self.client is None or len(X) < 2:
            return self._guarded(X)
        from pymoo.parallelization.dask import DaskParallelization
        n = max(1, min(len(X), len(self.client.scheduler_info().get("workers", {})) or 1))
        chunks = [c for c in np.array_split(X, n) if len(c)]
        parts = DaskParallelization(self.client)(partial(evaluate_chunk, self.study), chunks)
        for _, failed, message in parts:
            self._count(failed, message)
        return pd.concat([p[0] for p in parts], ignore_index=True)

    def _guarded(self, X: np.ndarray) -> pd.DataFrame:
        table, failed, message = evaluate_chunk(self.study, X)
        self._count(failed, message)
        return table

    def _count(self, failed: int, message: str) -> None:
        self.failures += failed
        self.failure_message = self.failure_message or message

    def _evaluate(self, Z, out, *args, **kwargs):
        if self.replaying:
            out.update(self._replayed(np.asarray(Z, dtype=float)))
            return
        out.update(self.outputs(self.table(Z)))
        if self.recorded is not None:
            self.recorded.append((np.array(Z, dtype=float), out["F"], out["G"]))

    def replay(self, calls: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]) -> None:
        """Serve the next evaluations from ``calls`` (generation, X, F, G), in order."""
        self.replaying = list(reversed(calls))

    def _replayed(self, Z: np.ndarray) -> dict[str, np.ndarray]:
        """The recorded F and G of the next call, after checking that ``Z`` is its X to the bit."""
        g, X, F, G = self.replaying.pop()
        if Z.shape != X.shape or Z.tobytes() != X.tobytes():
            self.replaying = []
            raise ReplayMismatch(g)
        self.n_evaluated += len(Z)
        return {"F": F.copy(), "G": G.copy()}

    def outputs(self, table: pd.DataFrame) -> Mapping[str, np.ndarray]:
        """``{"F": ..., "G": ...}`` of an index table: :func:`feasible_rows`, :func:`objective_matrix` and
        :func:`constraint_matrix` on the columns needed (:func:`table_matrix`), in one compiled call
        (:func:`railopt.fast.bounds.index_outputs`)."""
        read, objectives, bounded, scales = self._layout
        R = np.ascontiguousarray(table_matrix(table, read).T)       # the block rows themselves, not a copy
        F, G = index_outputs(R, objectives, bounded, *scales, INFEASIBLE_F)
        return {"F": F, "G": G}

    @cached_property
    def _layout(self) -> tuple[list[str], np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """What :meth:`outputs` reads: ``stable`` and the needed columns, the positions of the objectives
        and of the bounded columns among them, and :func:`bound_scales`."""
        needed = self.needed_columns
        return (["stable"] + needed, np.array([1 + needed.index(c) for c in self.columns], dtype=np.int64),
                np.array([1 + needed.index(b.column) for b in self.limits], dtype=np.int64),
                bound_scales(self.limits, self.penalty_J1sup is not None))
