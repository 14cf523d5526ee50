"""``railopt run``: a seeded GA / NSGA-II run of a study, checkpointed every generation (thesis 6.1).

Flow: references (penalty threshold, S0, F&S0; :mod:`.references`) ->
:class:`~railopt.optimize.problem.StudyProblem` -> pymoo GA (one objective,
Eq. 6.2) or NSGA-II (several, Eq. 6.1) driven generation by generation ->
front, criterion picks, result files (all written atomically,
:mod:`railopt.results`).

Checkpoint and resume: after every generation a callback appends that
generation's evaluations (the designs X and their F and G, bit for bit) to the
journal ``<out>/checkpoint.journal`` (:mod:`railopt.journal`; never pymoo's
``save_history``, which deep-copies the algorithm each generation): one
``write``, which survives the process being killed, with an ``fdatasync`` at
most once a second on a background thread and at the end.  ``resume=True``
replays the algorithm from the seed, serving every evaluation from the journal
and checking that the algorithm asks for the recorded designs to the bit, and
then continues live: an interrupted run ends in exactly the result of an
uninterrupted one with the same seed, and nothing computed before the
interruption is computed again.  A study whose settings differ from the
journal's (other than the number of generations) is refused.  A loaded journal
is checked (:func:`validate_journal`: CRC-32 of every record, shapes,
finiteness, bounds, counters, a re-evaluation of the last generation's
designs) before anything is replayed; a partly written last record is dropped
and that generation computed again.

The output folder is a transaction (:mod:`railopt.rundir`): locked for the
run, refused when foreign or holding an interrupted run (unless ``force``),
and the result files are committed together at the end, with the run id and
their digests in ``run.json``.

Outputs in the study's output folder: ``front.csv`` (non-dominated feasible
designs: free parameters with units, then every index), ``criteria.csv``,
``history.csv`` (one compact row per generation), ``run.json`` and
``study.resolved.yaml``.
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import math
import os
import platform
import signal
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd
from pymoo.core.callback import Callback
from pymoo.core.population import Population
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting
from pymoo.util.normalization import NoNormalization

from .. import one_blas_thread
from .. import journal
from .. import results as rs
from ..distributed import open_client
from ..evaluator import evaluate_study
from ..journal import Journal
from ..rundir import RunFolder, RunFolderError, fsync_dir
from ..rundir import oserror as rundir_oserror
from ..study import Study, StudyError
from . import criteria as crit
from .population import SURVIVAL_DATA, fast_population_access
from .nsga2 import make_nsga2
from .problem import ReplayMismatch, StudyProblem, decode, encode, evaluate_chunk
from .references import Reference, check_reference_paths, fs0_reference, passive_reference, s0_reference
from .references import results_root as results_root_of

__all__ = ["run_study", "RunResult", "make_algorithm", "front_table", "fingerprint", "Interrupted",
           "KILL_AFTER_ENV"]

#: test hook: SIGKILL the process right after the checkpoint of this generation (simulates a killed run)
KILL_AFTER_ENV = "RAILOPT_KILL_AFTER_GEN"


class Interrupted(Exception):
    """Raised (internally) when a run stops early on request; the checkpoint is on disk."""


@dataclass
class RunResult:
    study: Study
    out: Path
    front: pd.DataFrame
    criteria: pd.DataFrame
    info: dict[str, Any] = field(default_factory=dict)
    completed: bool = True


def make_algorithm(study: Study):
    """pymoo GA (single objective) or NSGA-II (:func:`railopt.optimize.nsga2.make_nsga2`), duplicates eliminated."""
    if study.optimizer.algorithm == "ga":
        if len(study.objectives) != 1:
            raise StudyError(study.path, "optimizer.algorithm",
                             f"ga takes one objective, got {len(study.objectives)}; allowed: nsga2")
        from pymoo.algorithms.soo.nonconvex.ga import GA
        return GA(pop_size=study.optimizer.pop, eliminate_duplicates=True)
    return make_nsga2(study.optimizer.pop)


def fingerprint(study: Study, penalty: float | None) -> str:
    """Hash of everything that fixes a run's trajectory (all but the number of generations and the output)."""
    res = json.loads(json.dumps(rs.json_safe(study.resolved)))
    res.pop("output", None)
    res.pop("name", None)
    res.pop("description", None)
    opt = dict(res.get("optimizer", {}))
    for k in ("gens", "dask", "checkpoint", "refine"):
        opt.pop(k, None)
    res["optimizer"] = opt
    res.pop("criteria", None)
    res["penalty_J1sup"] = penalty
    return hashlib.sha256(json.dumps(res, sort_keys=True).encode()).hexdigest()[:16]


# ----------------------------------------------------------------------------- state

def population_arrays(pop: Population) -> dict[str, np.ndarray]:
    """Compact arrays of a population (what the checkpoint stores).

    Survival data (rank, crowding, ...) is stored for every individual, NaN
    where pymoo left it unset (infeasible designs get no rank or crowding), so
    a mixed feasible/infeasible population is restored exactly.
    """
    X, F, G, CV = pop.get("X", "F", "G", "CV")
    out = {"X": np.asarray(X, float), "F": np.asarray(F, float), "G": np.asarray(G, float),
           "CV": np.asarray(CV, float).reshape(len(pop), -1)}
    for k in SURVIVAL_DATA:
        vals = [ind.data.get(k) for ind in pop]
        out[f"data_{k}"] = np.array([np.nan if v is None else float(v) for v in vals], dtype=float)
    return out


def algorithm_arrays(algorithm, copy: bool = True) -> dict[str, np.ndarray]:
    """:func:`population_arrays` of ``algorithm.pop``, or the same arrays from the algorithm's own
    columns where it keeps them (:meth:`railopt.optimize.nsga2.ColumnNSGA2.population_arrays`), so
    that no individuals are built for the history row and the checkpoint; ``copy`` False: the columns
    themselves where the algorithm keeps them, for a reader that keeps none of them."""
    own = getattr(algorithm, "population_arrays", None)
    arrays = own(copy) if own is not None else None
    return population_arrays(algorithm.pop) if arrays is None else arrays


def front_size(algorithm, arrays: dict[str, np.ndarray], feas: np.ndarray) -> int:
    """The number of non-dominated designs among the feasible ones of the population: the feasible designs
    NSGA-II's survival just ranked 0 (every feasible survivor was ranked in this survival, and front 0
    either survives whole, dominating every other survivor, or fills the population alone), otherwise
    pymoo's non-dominated sorting of their objectives."""
    if not feas.any():
        return 0
    if getattr(algorithm, "ranks_survivors", False) and "data_rank" in arrays:
        return int(np.count_nonzero(arrays["data_rank"][feas] == 0))
    return int(len(NonDominatedSorting().do(arrays["F"][feas], only_non_dominated_front=True)))


def validate_journal(path: Path, journal: Journal, problem: StudyProblem) -> None:
    """Check a loaded journal against the study's problem before anything is replayed.

    Shapes (calls of at most a population x variables / objectives / constraints), finiteness,
    decision bounds, the evaluation counters, and finally that a re-evaluation of the last
    generation's designs gives the recorded objectives and constraints.  Raises
    :class:`~railopt.results.CheckpointError` (one line).
    """
    def bad(msg):
        raise rs.CheckpointError(f"{path}: {msg}; run without --resume (and --force) to start again")
    shape = [problem.n_var, problem.n_obj, problem.n_ieq_constr]
    if journal.meta["shape"] != shape:
        bad(f"the journal's shape {journal.meta['shape']} (variables, objectives, constraints) is not the "
            f"study's {shape}")
    if not journal.generations:
        return
    span, n_eval = problem.xu - problem.xl, 0
    for gen in journal.generations:
        for X, F, G in gen.calls:
            if not 1 <= len(X) <= max(problem.study.optimizer.pop, 1):
                bad(f"generation {gen.generation} records a call of {len(X)} designs, expected "
                    f"1..{problem.study.optimizer.pop}")
            for name, a in (("X", X), ("F", F), ("G", G)):
                if not np.isfinite(a).all():
                    bad(f"generation {gen.generation}'s {name} holds non-finite values")
            if ((X < problem.xl - 1e-9 * span) | (X > problem.xu + 1e-9 * span)).any():
                bad(f"generation {gen.generation} holds designs outside the study's bounds")
            n_eval += len(X)
        if gen.n_eval != n_eval:
            bad(f"generation {gen.generation} counts {gen.n_eval} evaluations where its records hold {n_eval}")
    calls = [c for gen in journal.generations for c in gen.calls]
    if not calls:
        return
    if not reproduces(problem, *calls[-1]):
        bad("the recorded objectives or constraints are not those of the recorded designs")


def reproduces(problem: StudyProblem, X: np.ndarray, F: np.ndarray, G: np.ndarray) -> bool:
    """Whether a fresh evaluation of ``X`` gives ``F`` and ``G`` (to 1e-9; not counted, not recorded)."""
    saved = (problem.n_evaluated, problem.failures, problem.failure_message, problem.recorded, problem.replaying)
    problem.recorded, problem.replaying = None, []
    try:
        F2, G2 = problem.evaluate(X, return_values_of=["F", "G"])
    finally:
        problem.n_evaluated, problem.failures, problem.failure_message, problem.recorded, problem.replaying = saved
    return bool(np.allclose(F2, F, rtol=1e-9, atol=0) and np.allclose(G2, G, rtol=1e-9, atol=1e-12))


# ----------------------------------------------------------------------------- callback

_WRITER: ThreadPoolExecutor | None = None
_WRITER_PID = 0
#: the longest time between two fdatasync calls of the journal (s): what an operating-system crash may lose
SYNC_INTERVAL_S = 1.0
_fdatasync = getattr(os, "fdatasync", os.fsync)


def _writer() -> ThreadPoolExecutor:
    """One background thread for the journal's fdatasync (again in a forked child process)."""
    global _WRITER, _WRITER_PID
    if _WRITER is None or _WRITER_PID != os.getpid():
        _WRITER = ThreadPoolExecutor(max_workers=1, thread_name_prefix="railopt-checkpoint")
        _WRITER_PID = os.getpid()
    return _WRITER


class Recorder(Callback):
    """After each generation: a compact history row, the generation's journal record, the progress line.

    ``replay``: the journal a resumed run replays (its generations get their recorded elapsed time and
    failures and are not written again; the journal is opened for appending after the last of them,
    or after generation ``gens`` where that comes first).
    """

    def __init__(self, study: Study, problem: StudyProblem, folder: RunFolder, meta: dict, progress: bool,
                 replay: Journal | None = None, stop_after: int | None = None):
        super().__init__()
        self.study, self.problem, self.folder, self.meta = study, problem, folder, meta
        self.history: list[dict] = []
        #: the history rows whose hypervolume :meth:`rows` computes, with the feasible objectives it is of
        self._hv_due: list[tuple[dict, np.ndarray]] = []
        self.replay = replay
        #: the generations served from the journal, and the elapsed time recorded after the last of them
        self.replayed = min(len(replay.generations), study.optimizer.gens) if replay is not None else 0
        self.elapsed0 = replay.generations[self.replayed - 1].elapsed_s if self.replayed else 0.0
        self.stop_after = stop_after
        if progress is True:    # bar on a terminal, one line per generation elsewhere (railopt.progress)
            from ..progress import progress_for
            progress = progress_for(study.optimizer.gens, self.replayed)
        self.progress = progress
        self.t0 = time.perf_counter()
        self._fd: int | None = None
        self._pending = None
        self._wake: threading.Event | None = None
        self._synced = 0.0              # when the last fdatasync ended
        self._durable = 0               # the bytes it made durable
        if study.optimizer.checkpoint:
            problem.recorded = []
        kill = os.environ.get(KILL_AFTER_ENV)
        self.kill_after = int(kill) if kill and kill.isdigit() else None

    def elapsed(self) -> float:
        return self.elapsed0 + time.perf_counter() - self.t0

    def notify(self, algorithm):
        g = int(algorithm.n_iter)
        arrays = algorithm_arrays(algorithm, copy=False)     # read here; what is kept (F of the feasible) is a copy
        feas = arrays["CV"][:, 0] <= 0
        replayed = g <= self.replayed
        if replayed:
            rec = self.replay.generations[g - 1]
            elapsed = rec.elapsed_s
            if g == self.replayed:                  # the replay's population, checked; live from here on
                self._verify(arrays)
                self.t0 = time.perf_counter()
                self.problem.failures, self.problem.failure_message = rec.failures, rec.failure_message
        else:
            elapsed = self.elapsed()
        row = {"generation": g, "evaluations": int(algorithm.evaluator.n_eval), "feasible": int(feas.sum()),
               "elapsed_s": round(elapsed, 3)}
        F = arrays["F"][feas]
        row["front_size"] = front_size(algorithm, arrays, feas)
        for j, col in enumerate(self.problem.columns):
            row[f"min_{col}"] = float(F[:, j].min()) if len(F) else float("nan")
        row["hypervolume"] = None                   # computed by rows(), after the run
        self._hv_due.append((row, F))
        self.history.append(row)
        if replayed:
            return
        if self.problem.recorded is not None:
            calls, self.problem.recorded = self.problem.recorded, []
            self._append(g, row["evaluations"], elapsed, calls, last=g >= self.study.optimizer.gens)
        if self.progress:
            self.progress.update(g, row, self.problem.columns)
        if self.kill_after is not None and g >= self.kill_after:
            self.flush()
            os.kill(os.getpid(), signal.SIGKILL)
        if self.stop_after is not None and g >= self.stop_after and g < self.study.optimizer.gens:
            self.flush()
            raise Interrupted(g)

    def rows(self) -> list[dict]:
        """The history rows with their hypervolumes, computed here for the generations since the last call
        (one loop after the run instead of one call a generation between two evaluations; the same values)."""
        ref = self.meta.get("hv_ref")
        for row, F in self._hv_due:
            row["hypervolume"] = hypervolume(F, ref, self.problem.columns)
        self._hv_due = []
        return self.history

    def _verify(self, arrays: dict[str, np.ndarray]) -> None:
        """The population the replay reached, re-evaluated: its recorded objectives and constraints must be
        those of its designs (another model, or a journal altered with valid CRCs in a way that reaches
        the population, fails here)."""
        if not reproduces(self.problem, arrays["X"], arrays["F"], arrays["G"]):
            raise rs.CheckpointError(f"{self.folder.checkpoint}: the replayed population's recorded objectives or "
                                     "constraints are not those of its designs; run without --resume (and --force) "
                                     "to start again")

    def _append(self, g: int, n_eval: int, elapsed: float, calls: list, last: bool) -> None:
        """Append generation ``g``'s record (the first with the journal's head, written atomically), with
        an fdatasync on the writer thread due :data:`SYNC_INTERVAL_S` after the last one, or now at the
        last generation."""
        p = self.problem
        record = journal.generation_bytes(g, n_eval, elapsed, calls, self._durable, p.failures, p.failure_message)
        try:
            if self._fd is None:
                self._open(record)
            else:
                rs.write_all(self._fd, record)
        except OSError as exc:
            raise self._write_error(exc) from None
        if last:
            self.flush()
        elif self._pending is None or self._pending.done():     # else the sync due covers this record too
            self._check()
            self._wake = threading.Event()
            self._pending = _writer().submit(self._sync_at, self._fd, self._synced + SYNC_INTERVAL_S, self._wake)

    def _sync_at(self, fd: int, due: float, wake: threading.Event) -> None:
        """On the writer thread: :meth:`_sync` at ``due`` (or when woken)."""
        wake.wait(max(0.0, due - time.perf_counter()))
        self._sync(fd)

    def _sync(self, fd: int) -> None:
        """fdatasync, recording when it ended and the bytes it made durable (the size before it)."""
        size = os.fstat(fd).st_size
        _fdatasync(fd)
        self._synced, self._durable = time.perf_counter(), size

    def _open(self, record: bytes) -> None:
        """The journal opened for appending: a new one holding ``record`` after its head (written, synced
        and renamed, then the folder synced), or (resumed) the replayed one, cut after its last sound
        record and synced, with ``record`` appended."""
        path = self.folder.checkpoint
        self.folder.mark_written()
        if self.replay is None:
            rs.atomic_write(path, journal.header_bytes({**self.meta, "run_id": self.folder.run_id}) + record)
            fsync_dir(path.parent)
            self._fd = os.open(path, os.O_WRONLY | os.O_APPEND | getattr(os, "O_CLOEXEC", 0))
            self._synced, self._durable = time.perf_counter(), os.fstat(self._fd).st_size
            return
        fd = os.open(path, os.O_WRONLY | getattr(os, "O_CLOEXEC", 0))
        try:
            os.ftruncate(fd, self.replay_size())
            self._sync(fd)
            os.lseek(fd, 0, os.SEEK_END)
        except OSError:
            os.close(fd)
            raise
        self._fd = fd
        rs.write_all(fd, record)

    def replay_size(self) -> int:
        """Where the journal is cut before the first live record: after the last replayed generation."""
        return self.replay.ends[self.replayed - 1] if self.replayed else self.replay.head

    def _check(self) -> None:
        """Wait for the fdatasync in flight and raise its error, if it failed."""
        pending = self._pending
        if pending is None:
            return
        try:
            pending.result()
        except OSError as exc:
            self._pending = None
            raise self._write_error(exc) from None
        self._pending = None

    def flush(self) -> None:
        """Make the journal durable now: wake the fdatasync due and wait for it, then one more; a failure
        is a :class:`StudyError` on ``--out``."""
        if self._wake is not None:
            self._wake.set()
        self._check()
        if self._fd is not None:
            try:
                self._sync(self._fd)
            except OSError as exc:
                raise self._write_error(exc) from None

    def close(self) -> None:
        """Close the journal (after :meth:`flush`, or after an error that wins over its writes)."""
        if self._wake is not None:
            self._wake.set()
        with contextlib.suppress(BaseException):
            self._check()
        if self._fd is not None:
            with contextlib.suppress(OSError):
                os.close(self._fd)
            self._fd = None

    def _write_error(self, exc: OSError) -> StudyError:
        """A failed journal write as one line on ``--out``."""
        return StudyError(self.study.path, "--out", str(rundir_oserror(self.folder.out, exc, "write the checkpoint")))


# ----------------------------------------------------------------------------- front

def front_table(study: Study, arrays: dict[str, np.ndarray]) -> pd.DataFrame:
    """Non-dominated feasible designs of a population (its :func:`algorithm_arrays`): parameter columns
    with units, then every index."""
    feas = arrays["CV"][:, 0] <= 0
    params = [f.column for f in study.free]
    if not feas.any():
        return pd.DataFrame(columns=params + study.objective_columns)
    Z, F = arrays["X"][feas], arrays["F"][feas]
    nd = NonDominatedSorting().do(F, only_non_dominated_front=True)
    Z = Z[np.sort(nd)]
    _, first = np.unique(Z, axis=0, return_index=True)
    Z = Z[np.sort(first)]
    Xp = decode(study, Z)
    table = evaluate_study(study, Xp)
    ok = table["stable"].to_numpy(bool)
    df = pd.concat([pd.DataFrame(Xp, columns=params), table.drop(columns=["stable"])], axis=1)[ok]
    order = np.lexsort([df[c].to_numpy() for c in reversed(study.objective_columns + params)])
    return df.iloc[order].reset_index(drop=True)


def criteria_table(study: Study, front: pd.DataFrame, s0: Reference, root: str | Path | None,
                   penalty: float | None = None, refine: bool = True, log: Callable[[str], None] | None = None,
                   ) -> tuple[pd.DataFrame, dict]:
    """criteria.csv: per criterion the refined and the front pick (active), the optimum (passive), or a
    not-applicable row (lateral); with the run.json entries (F&S0 source, refinement per criterion)."""
    params = [f.column for f in study.free]
    index_cols = [c for c in front.columns if c not in params]
    info: dict[str, Any] = {"fs0": {"source": "n/a", "study_hash": None}, "refinement": {}}
    if study.kind != "vertical":
        return pd.DataFrame([{"criterion": "-", "met": False, "method": "n/a",
                              "note": "criteria I-III are defined for vertical studies"}]), info
    if study.config.strategy == "passive" or len(study.objectives) == 1:
        return crit.passive_optimum_row(front, s0.value, params, index_cols, s0.source), info
    column_of = study.index_column
    defaults = [dict(c) for c in crit_defaults()]
    if [dict(c) for c in study.criteria or defaults] == defaults and study.comfort_column != "J1sup_pct_g":
        # the thesis's criteria on a weighted study hold and minimise its comfort index (S0 on the same)
        column_of = lambda name: study.comfort_column if name == "J1sup" else study.index_column(name)  # noqa: E731
    s0_row = s0.row or ({study.comfort_column: s0.value} if s0.value is not None else None)
    criteria, missing = crit.criteria_of(study.criteria or crit_defaults(), column_of, s0_row)
    refined: dict[str, dict] = {}

    def refiner(cs: list[crit.Criterion], front_picks: list[dict]) -> list[dict | None]:
        if not refine or int(study.optimizer.refine["gens"]) <= 0:
            return [None] * len(cs)
        from .refine import refine_study_criteria
        extras = []
        for front_pick in front_picks:
            met = front_pick.get("met") and all(np.isfinite(float(front_pick.get(p, np.nan))) for p in params)
            extras.append(np.array([[float(front_pick[p]) for p in params]]) if met else None)
        rows = []
        for c, (r, entry) in zip(cs, refine_study_criteria(study, cs, front, penalty, study.seed, extras=extras)):
            refined[c.name] = {**r, "entry": entry}
            vals = {k: v for k, v in r["values"].items() if k in params or k in index_cols}
            rows.append(crit.refined_row(c, r["met"], {**{k: np.nan for k in params + index_cols}, **vals},
                                         r["note"]))
        return rows

    kw = dict(to_z=lambda X: encode(study, X), from_z=lambda Z: decode(study, Z),
              evaluate=lambda X: evaluate_chunk(study, X)[0], criteria=criteria, missing=missing,
              comfort=study.comfort_column)
    if study.config.layout == "S0":
        own = crit.pick_all(front, s0.value, params, index_cols, fs0_table=None, s0_note=s0.source, refiner=refiner,
                            **kw)
        table = _self_percentages(own, s0.value)
        info["fs0"] = {"source": "this study (F&S0)", "study_hash": None}
    else:
        fs0, note, digest = fs0_reference(study, root, compute=True, log=log,
                                          run=lambda st: run_study(st, progress=False, results_root=root, log=log))
        table = crit.pick_all(front, s0.value, params, index_cols, fs0_table=fs0, fs0_note=note,
                              s0_note=s0.source, refiner=refiner, **kw)
        info["fs0"] = {"source": note, "study_hash": digest}
    for name, r in refined.items():
        e = dict(r["entry"])
        front_rows = table[(table["criterion"].astype(str) == name) & (table["pick"] == "front")]
        c = next(c for c in criteria if c.name == name)
        fv = float(front_rows.iloc[0][c.minimise]) if len(front_rows) and bool(front_rows.iloc[0]["met"]) else None
        e["front_value"] = fv
        e["gap_pct"] = (100.0 * (fv - e["value"]) / e["value"]) if fv is not None and e.get("met") else None
        e["minimised"], e["held"], e["target"] = c.minimise, c.column, c.target
        info["refinement"][name] = e
    return table, info


def crit_defaults():
    from ..study import DEFAULT_CRITERIA
    return DEFAULT_CRITERIA


def _self_percentages(table: pd.DataFrame, s0_J1sup: float | None) -> pd.DataFrame:
    """F&S0's own table: its percentages against itself (same kind of pick)."""
    rows = []
    for _, r in table.iterrows():
        r = r.to_dict()
        if r["met"]:
            ref = crit.fs0_pick(table, str(r["criterion"]), r["pick"])
            j3 = str(r["minimised"]) if str(r["minimised"]).startswith("J3") else "J3_kN"
            r.update(crit.percentages(r, s0_J1sup, ref, j3))
        rows.append(r)
    return pd.DataFrame(rows)[list(table.columns)]


def merge_front(study: Study, front: pd.DataFrame, criteria: pd.DataFrame) -> tuple[pd.DataFrame, dict, list]:
    """front.csv with the refined designs that no front design dominates (objectives minimised); designs
    they dominate leave.  Returns (front, old row -> new row, new rows of the refined designs)."""
    params = [f.column for f in study.free]
    objs = study.objective_columns
    ref = criteria[(criteria.get("pick", pd.Series(dtype=str)) == "refined") & (criteria["met"] == True)]  # noqa: E712
    if ref.empty or front.empty or not all(c in ref for c in objs + params):
        return front, {i: i for i in range(len(front))}, []
    cand = ref[[c for c in front.columns if c in ref]].drop_duplicates(subset=params)
    F = front[objs].to_numpy(float)
    keep = np.ones(len(front), bool)
    add = []
    for _, r in cand.iterrows():
        f = r[objs].to_numpy(float)
        if np.any(np.all(F <= f, axis=1) & np.any(F < f, axis=1)):
            continue
        keep &= ~(np.all(f <= F, axis=1) & np.any(f < F, axis=1))
        add.append(r)
    kept = front[keep].reset_index(drop=True)
    mapping = {int(old): new for new, old in enumerate(np.flatnonzero(keep))}
    if not add:
        return kept, mapping, []
    extra = pd.DataFrame(add)[list(front.columns)].reset_index(drop=True)
    merged = pd.concat([kept, extra], ignore_index=True)
    return merged, mapping, list(range(len(kept), len(merged)))


def relabel_rows(criteria: pd.DataFrame, mapping: dict[int, int]) -> pd.DataFrame:
    """``front_rows`` as spreadsheet rows of the written front.csv; a note where a row left the front."""
    criteria = criteria.copy()
    rows, notes = [], []
    for _, r in criteria.iterrows():
        old = "" if pd.isna(r["front_rows"]) else str(r["front_rows"])
        new = crit.spreadsheet_rows(old, mapping) if str(r.get("pick", "front")) == "front" else ""
        note = r.get("note", "")
        if old and not new:
            note = f"{note}; its front design(s) left front.csv, dominated by a refined design"
        rows.append(new)
        notes.append(note)
    criteria["front_rows"], criteria["note"] = rows, notes
    return criteria


def hv_reference(study: Study, s0: float | None) -> dict[str, float] | None:
    """Fixed hypervolume reference point per objective column (S0's J1sup, 30 kN, 10 cm), or None."""
    fixed = {"J3_kN": 30.0, "J3c_kN": 30.0, "J3ac_kN": 30.0, "J2_cm": 10.0}
    out = {}
    for c in study.objective_columns:
        if c.startswith("J1") and s0 is not None:
            out[c] = float(s0)
        elif c in fixed:
            out[c] = fixed[c]
        else:
            return None
    return out


def hypervolume(F: np.ndarray, ref: dict[str, float] | None, columns) -> float:
    """pymoo's hypervolume of the feasible objective vectors ``F`` against the fixed reference point."""
    if ref is None or not len(F):
        return float("nan")
    hv, r = _hv_indicator(tuple(float(ref[c]) for c in columns))
    F = F[(F < r).all(axis=1)]
    if not len(F):
        return 0.0
    # HV's ``do`` on a non-empty 2-d F with no normalisation is its ``_do`` (moocore's hypervolume)
    return float(hv._do(F) if type(hv.normalization) is NoNormalization else hv(F))


@functools.lru_cache(maxsize=16)
def _hv_indicator(ref: tuple[float, ...]):
    """pymoo's ``HV`` indicator of a reference point, made once (it keeps no state between calls), and the
    point as an array."""
    from pymoo.indicators.hv import HV
    return HV(ref_point=np.array(ref, float)), np.array(ref, float)


# ----------------------------------------------------------------------------- run

def _versions() -> dict[str, str]:
    """The versions a run records: railopt's installed distribution (``importlib.metadata``, read once per
    process), the libraries' own ``__version__`` (what their builds write from the same metadata; the scan of
    the installed distributions costs about 2 ms a package)."""
    import importlib
    out = {"python": platform.python_version(), "railopt": _installed("railopt")}
    for pkg in ("pymoo", "numpy", "scipy", "pandas"):
        v = getattr(importlib.import_module(pkg), "__version__", None)
        out[pkg] = v if isinstance(v, str) else _installed(pkg)
    return out


@functools.lru_cache(maxsize=None)
def _installed(package: str) -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version(package)
    except PackageNotFoundError:
        return "unknown"


def _client(study: Study, stack: contextlib.ExitStack):
    """A dask.distributed client for the study's confirmed ``optimizer.dask`` (None when it names none).

    A study file's own address is used only when the command line confirmed it
    (``--dask study``); the client and any local cluster close with ``stack``.
    """
    opt = study.optimizer
    if not opt.dask:
        return None
    if not opt.dask_confirmed:
        raise StudyError(study.path, "optimizer.dask", f"the study file names a Dask scheduler ({opt.dask}); "
                         "a study file alone may not choose where railopt connects: confirm it with "
                         "--dask study, or give --dask ADDRESS")
    key = "--dask" if opt.dask_origin == "--dask" else "optimizer.dask"
    return stack.enter_context(open_client(opt.dask, source=study.path, key=key))


def output_folder(study: Study) -> Path:
    """The run's output folder (``--out`` or the study's ``output``); an empty path is refused."""
    if not str(study.output).strip():
        raise StudyError(study.path, "--out", "expected a folder path, got an empty string")
    return Path(study.output)


@contextlib.contextmanager
def _locked(study: Study, out: Path, resume: bool, force: bool):
    """The locked run folder; its refusals and write failures become one-line study errors."""
    try:
        with RunFolder(out, resume=resume, force=force) as folder:
            yield folder
    except RunFolderError as exc:
        raise StudyError(study.path, "--out", str(exc)) from None


def _load_state(study: Study, folder: RunFolder, log) -> Journal | None:
    """The journal to resume from (every record checked), or None when there is none."""
    ckpt = folder.checkpoint
    if not ckpt.exists() and (folder.out / "checkpoint.npz").exists():
        raise StudyError(study.path, "--resume", f"{folder.out / 'checkpoint.npz'} is a checkpoint of an earlier "
                         "railopt (a snapshot, not a journal), which this one cannot continue; run without --resume "
                         "(and --force) to start again")
    if not ckpt.exists():
        if log:
            log(f"no checkpoint in {folder.out}; starting from generation 1")
        return None
    try:
        state = journal.load_journal(ckpt)
    except rs.CheckpointError as exc:
        raise StudyError(study.path, "--resume", f"{exc}; run without --resume (and --force) to start again") from None
    pen = state.meta.get("penalty_J1sup")
    if pen is not None and (isinstance(pen, bool) or not isinstance(pen, (int, float)) or not math.isfinite(pen)
                            or pen <= 0):
        raise StudyError(study.path, "--resume", f"{ckpt}: the checkpoint's penalty threshold is not a positive "
                         "number; run without --resume (and --force) to start again")
    if state.torn and log:
        log(f"{ckpt}: dropped a partly written record after generation {len(state.generations)}; "
            "it is computed again")
    return state


def run_study(study: Study, *, resume: bool = False, force: bool = False, progress: bool | None = None,
              results_root: str | Path | None = None, stop_after: int | None = None,
              log: Callable[[str], None] | None = None, client=None) -> RunResult:
    """Optimise ``study`` and write its result files (see the module docstring).

    ``progress``: per-generation progress on stderr (default on): a bar on a
    terminal, one plain line per generation elsewhere.  ``results_root``: where reference results live and are
    computed into when missing (default: the parent folder of the study's output).  ``stop_after``: stop after that
    generation as if interrupted (the checkpoint stays for ``resume``).
    ``client``: a ``dask.distributed.Client`` (else ``study.optimizer.dask``).
    ``force``: write into a non-empty folder that is not a railopt run, or
    over an interrupted run's checkpoint (:mod:`railopt.rundir`).
    """
    if not study.free:
        raise StudyError(study.path, "free", "nothing to optimise: declare free parameters with bounds")
    t_start = time.perf_counter()
    progress = True if progress is None else progress
    out = output_folder(study)
    check_reference_paths(study)
    root = results_root_of(study, results_root)
    stack = contextlib.ExitStack()
    with stack:
        stack.enter_context(one_blas_thread())      # the same answer whatever the session imported first
        folder = stack.enter_context(_locked(study, out, resume, force))
        ckpt = folder.checkpoint
        state = _load_state(study, folder, log) if resume else None
        meta0 = state.meta if state is not None else {}
        if state is not None and meta0.get("penalty_J1sup", None) is not None:
            penalty = Reference(meta0["penalty_J1sup"], str(meta0.get("penalty_source", "checkpoint")))
        elif state is not None and "penalty_J1sup" in meta0:
            penalty = Reference(None, str(meta0.get("penalty_source", "checkpoint")))
        else:
            penalty = passive_reference(study, root, compute=True, log=log,
                                        run=lambda st: run_study(st, progress=False, results_root=root))
        fp = fingerprint(study, penalty.value)
        if state is not None and meta0.get("fingerprint") != fp:
            raise StudyError(study.path, "--resume", f"the checkpoint in {ckpt} is of a different study or settings "
                             "(only --gens may change on resume); run without --resume to start again")
        s0 = s0_reference(study) if study.kind == "vertical" else Reference(None, "n/a")
        hv_ref = hv_reference(study, s0.value)
        if client is None:
            client = _client(study, stack)
        problem = StudyProblem(study, penalty.value, client)
        algorithm = make_algorithm(study)
        meta = {"fingerprint": fp, "seed": study.seed, "penalty_J1sup": penalty.value,
                "penalty_source": penalty.source, "study": study.name, "hv_ref": hv_ref,
                "shape": [problem.n_var, problem.n_obj, problem.n_ieq_constr]}
        if state is not None:
            try:
                validate_journal(ckpt, state, problem)
            except rs.CheckpointError as exc:
                raise StudyError(study.path, "--resume", str(exc)) from None
            if isinstance(meta0.get("run_id"), str):
                folder.run_id = meta0["run_id"]
            problem.replay([(gen.generation, *call) for gen in state.generations for call in gen.calls])
        recorder = Recorder(study, problem, folder, meta, progress, state, stop_after)
        resumed_from = recorder.replayed if state is not None else None
        elapsed0 = recorder.elapsed0
        algorithm.setup(problem, termination=("n_gen", study.optimizer.gens), seed=study.seed, callback=recorder,
                        verbose=False)
        try:
            try:
                with fast_population_access():
                    while algorithm.has_next():
                        algorithm.next()
                recorder.flush()
            except rs.CheckpointError as exc:
                raise StudyError(study.path, "--resume", str(exc)) from None
            except ReplayMismatch as exc:
                raise StudyError(study.path, "--resume", f"{ckpt}: the run does not replay: generation {exc.args[0]} "
                                 "asks for other designs than the checkpoint recorded (another railopt, pymoo or NumPy, "
                                 "or another machine?); run without --resume (and --force) to start again") from None
            finally:
                recorder.close()
        except Interrupted:
            if recorder.progress:
                recorder.progress.close()
            return RunResult(study, out, pd.DataFrame(), pd.DataFrame(),
                             {"interrupted_after_generation": recorder.history[-1]["generation"]}, False)
        if recorder.progress:
            recorder.progress.close()
        opt_time = recorder.elapsed()
        history = recorder.rows()
        n_eval = int(algorithm.evaluator.n_eval)
        front = front_table(study, algorithm_arrays(algorithm))
        t_post = time.perf_counter()
        criteria, cinfo = criteria_table(study, front, s0, root, penalty.value, log=log)
        front, mapping, refined_rows = merge_front(study, front, criteria)
        if "front_rows" in criteria:
            criteria = relabel_rows(criteria, mapping)
        binding = {k: v.get("near_bounds", []) for k, v in cinfo["refinement"].items() if v.get("near_bounds")}
        if log:
            for k, names in binding.items():
                log(f"criterion {k}: refined design within 1 % of a bound: {', '.join(names)}")
        info = {
            "study": study.name, "file": study.path, "kind": study.kind,
            "layout": study.config.layout, "strategy": study.config.strategy, "actuator": study.config.actuator,
            "versions": _versions(), "seed": study.seed, "algorithm": study.optimizer.algorithm,
            "pop": study.optimizer.pop, "generations": int(history[-1]["generation"]) if history else 0,
            "evaluations": n_eval,
            "wall_time_s": None, "optimisation_time_s": round(opt_time, 3),
            "evaluations_per_s": round(n_eval / opt_time, 2) if opt_time > 0 else None,
            "evaluation_failures": problem.failures, "first_failure": problem.failure_message or None,
            "resumed_from_generation": resumed_from, "objectives": study.objective_columns,
            "front_size": len(front), "dask": study.optimizer.dask if client is not None else None,
            "fingerprint": fp, "results_root": str(root),
            "penalty": {"J1sup_passive_pct_g": penalty.value, "source": penalty.source,
                        "study_hash": penalty.study_hash},
            "s0": {study.comfort_column: s0.value, "source": s0.source, "study_hash": s0.study_hash},
            "fs0": cinfo["fs0"]["source"], "fs0_study_hash": cinfo["fs0"]["study_hash"],
            "hypervolume": {"reference_point": hv_ref,
                            "final": history[-1].get("hypervolume") if history else None},
            "refinement": {"budget": dict(study.optimizer.refine), "criteria": cinfo["refinement"],
                           "time_s": round(time.perf_counter() - t_post, 3),
                           "front_rows_added": [r + crit.ROW_OFFSET for r in refined_rows]},
            "bounds_binding": binding,
            "criteria_met": {f"{r['criterion']}" + ("" if str(r.get("pick", "front")) == "front" else " refined"):
                             bool(r["met"]) for _, r in criteria.iterrows()},
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S"), "host": platform.node(),
        }
        # wall time: this call (references, optimisation, front, criteria) plus the earlier sessions of a resumed run
        info["wall_time_s"] = round(time.perf_counter() - t_start + elapsed0, 3)
        files = {"front.csv": rs.csv_bytes(front), "criteria.csv": rs.csv_bytes(criteria),
                 "history.csv": rs.csv_bytes(pd.DataFrame(history)),
                 "study.resolved.yaml": rs.yaml_bytes(study.resolved)}
        try:
            info = folder.commit(files, info)
        except RunFolderError as exc:
            raise StudyError(study.path, "--out", str(exc)) from None
        return RunResult(study, out, front, criteria, info, True)
