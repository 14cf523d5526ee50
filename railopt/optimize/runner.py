"""``railopt run``: a seeded GA / NSGA-II run of a study, checkpointed every generation (thesis 6.1).

Flow: references (penalty threshold, S0, F&S0; :mod:`.references`) ->
:class:`~railopt.optimize.problem.StudyProblem` -> pymoo GA (one objective,
Eq. 6.2) or NSGA-II (several, Eq. 6.1) driven generation by generation ->
front, criterion picks, result files (all written atomically,
:mod:`railopt.results`).

Checkpoint and resume: after every generation a callback records compact
arrays — the surviving population's X, F, G, CV and its per-individual
survival data (rank, crowding) — with the algorithm's random generator state,
generation and evaluation counters in ``<out>/checkpoint.npz`` (never pymoo's
``save_history``, which deep-copies the algorithm each generation).  The
file is serialised and written (temporary file, fsync, rename) on a
background thread while the next generation runs; each write
waits for the one before, and the run waits for the last before it ends,
stops or is killed by the test hook.
``resume=True`` rebuilds the algorithm from it, so an interrupted run continues
to exactly the result of an uninterrupted one with the same seed.  A study
whose settings differ from the checkpoint's (other than the number of
generations) is refused.  Survival data pymoo leaves unset (infeasible designs
have no rank or crowding) is stored as NaN and restored as unset.  A loaded
checkpoint is checked (:func:`validate_state`: SHA-256, shapes, finiteness,
bounds, generation counter against the history, a re-evaluation of the
stored designs) before anything is restored.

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

from .. import one_blas_thread
from .. import results as rs
from ..distributed import open_client
from ..evaluator import evaluate_study
from ..rundir import RunFolder, RunFolderError
from ..rundir import oserror as rundir_oserror
from ..study import Study, StudyError
from . import criteria as crit
from .population import SURVIVAL_DATA, fast_population_access, individuals
from .nsga2 import make_nsga2
from .problem import StudyProblem, decode, encode, evaluate_chunk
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


def algorithm_arrays(algorithm) -> dict[str, np.ndarray]:
    """:func:`population_arrays` of ``algorithm.pop``, or the same arrays from the algorithm's own
    columns where it keeps them (:meth:`railopt.optimize.nsga2.ColumnNSGA2.population_arrays`), so
    that no individuals are built for the history row and the checkpoint."""
    own = getattr(algorithm, "population_arrays", None)
    arrays = own() if own is not None else None
    return population_arrays(algorithm.pop) if arrays is None else arrays


def population_from_arrays(arrays: dict[str, np.ndarray]) -> Population:
    n = len(arrays["X"])
    data = {k: a for k in SURVIVAL_DATA if (a := arrays.get(f"data_{k}")) is not None and len(a) == n}
    return individuals(arrays["X"], arrays["F"], arrays["G"], np.zeros((n, 0)), arrays["CV"], data)


_HIST_INT = ("generation", "evaluations", "feasible", "front_size")


def validate_state(path: Path, arrays: dict[str, np.ndarray], meta: dict, problem: StudyProblem) -> None:
    """Check a loaded checkpoint against the study's problem before anything is restored.

    Shapes (population x variables / objectives / constraints), finiteness,
    decision bounds, the generation counter against the stored history, the
    generator state, and finally that a re-evaluation of the stored designs
    gives the stored objectives and constraints.  Raises
    :class:`~railopt.results.CheckpointError` (one line).
    """
    def bad(msg):
        raise rs.CheckpointError(f"{path}: {msg}; run without --resume (and --force) to start again")
    for k in ("X", "F", "G", "CV", "hist_generation", "hist_evaluations"):
        if k not in arrays:
            bad(f"the checkpoint has no {k} member")
    X, F, G, CV = (np.asarray(arrays[k]) for k in ("X", "F", "G", "CV"))
    if any(a.dtype.kind != "f" for a in (X, F, G, CV)):
        bad("the population arrays are not floating point")
    n = len(X)
    if not 1 <= n <= problem.study.optimizer.pop:
        bad(f"the population has {n} designs, expected 1..{problem.study.optimizer.pop}")
    for name, a, cols in (("X", X, problem.n_var), ("F", F, problem.n_obj), ("G", G, problem.n_ieq_constr),
                          ("CV", CV, 1)):
        if a.shape != (n, cols):
            bad(f"{name} has shape {a.shape}, expected ({n}, {cols})")
        if not np.isfinite(a).all():
            bad(f"{name} holds non-finite values")
    span = problem.xu - problem.xl
    if ((X < problem.xl - 1e-9 * span) | (X > problem.xu + 1e-9 * span)).any():
        bad("X holds designs outside the study's bounds")
    for k in SURVIVAL_DATA:
        a = arrays.get(f"data_{k}")
        if a is None or a.shape != (n,):
            bad(f"the survival data {k} is missing or of the wrong length")
    hist = {k[5:]: np.asarray(v) for k, v in arrays.items() if k.startswith("hist_")}
    lens = {len(v) for v in hist.values()}
    if len(lens) != 1 or any(v.ndim != 1 for v in hist.values()):
        bad("the history columns differ in length")
    n_hist = lens.pop()
    n_gen, n_eval = meta.get("n_gen"), meta.get("n_eval")
    if not isinstance(n_gen, int) or isinstance(n_gen, bool) or not 1 <= n_gen:
        bad(f"n_gen {n_gen!r} is not a generation number")
    if n_gen != n_hist or not np.array_equal(hist["generation"], np.arange(1, n_hist + 1)):
        bad(f"n_gen {n_gen} does not match the history of {n_hist} generation(s)")
    if not isinstance(n_eval, int) or isinstance(n_eval, bool) or n_eval != int(hist["evaluations"][-1]) \
            or n_eval < n:
        bad(f"n_eval {n_eval!r} does not match the history")
    rng = meta.get("rng")
    try:
        np.random.default_rng().bit_generator.state = rng
    except Exception:  # noqa: BLE001 - any malformed generator state
        bad("the random generator state is not valid")
    if not isinstance(meta.get("fingerprint"), str):
        bad("the checkpoint has no study fingerprint")
    saved = (problem.n_evaluated, problem.failures, problem.failure_message)
    F2, G2 = problem.evaluate(X, return_values_of=["F", "G"])
    problem.n_evaluated, problem.failures, problem.failure_message = saved
    if not (np.allclose(F2, F, rtol=1e-9, atol=0) and np.allclose(G2, G, rtol=1e-9, atol=1e-12)):
        bad("the stored objectives or constraints are not those of the stored designs")
    from pymoo.core.individual import calc_cv
    cv = np.array([calc_cv(g, np.zeros(0)) for g in G]).reshape(n, -1)
    if cv.shape != CV.shape or not np.allclose(cv, CV, rtol=1e-12, atol=1e-15):
        bad("the stored constraint violations do not match the constraints")


def restore(algorithm, arrays: dict[str, np.ndarray], meta: dict) -> None:
    """Put a set-up algorithm into the state recorded after generation ``meta['n_gen']``."""
    algorithm.pop = population_from_arrays(arrays)
    algorithm.off = None
    algorithm.random_state.bit_generator.state = meta["rng"]
    algorithm.evaluator.n_eval = int(meta["n_eval"])
    algorithm.is_initialized = True
    algorithm.start_time = time.time()
    algorithm.n_iter = int(meta["n_gen"])
    algorithm._set_optimum()
    algorithm.termination.update(algorithm)
    algorithm.n_iter = int(meta["n_gen"]) + 1


# ----------------------------------------------------------------------------- callback

_WRITER: ThreadPoolExecutor | None = None
_WRITER_PID = 0


def _writer() -> ThreadPoolExecutor:
    """One background thread for the checkpoint writes (again in a forked child process)."""
    global _WRITER, _WRITER_PID
    if _WRITER is None or _WRITER_PID != os.getpid():
        _WRITER = ThreadPoolExecutor(max_workers=1, thread_name_prefix="railopt-checkpoint")
        _WRITER_PID = os.getpid()
    return _WRITER


class Recorder(Callback):
    """After each generation: a compact history row, the checkpoint, the progress line."""

    def __init__(self, study: Study, problem: StudyProblem, folder: RunFolder, meta: dict, progress: bool,
                 history: list[dict], elapsed0: float, stop_after: int | None = None):
        super().__init__()
        self.study, self.problem, self.folder, self.meta = study, problem, folder, meta
        self.progress, self.history, self.elapsed0 = progress, history, elapsed0
        self.stop_after = stop_after
        if progress is True:    # bar on a terminal, one line per generation elsewhere (railopt.progress)
            from ..progress import progress_for
            self.progress = progress_for(study.optimizer.gens, len(history))
        self.t0 = time.perf_counter()
        self._pending = None
        self._columns = {k: [h[k] for h in history] for k in (history[0] if history else ())}   # the history by column
        self._meta_json = json.dumps(rs.json_safe(meta), sort_keys=True)     # the part that stays the same
        kill = os.environ.get(KILL_AFTER_ENV)
        self.kill_after = int(kill) if kill and kill.isdigit() else None

    def elapsed(self) -> float:
        return self.elapsed0 + time.perf_counter() - self.t0

    def notify(self, algorithm):
        g = int(algorithm.n_iter)
        arrays = algorithm_arrays(algorithm)
        feas = arrays["CV"][:, 0] <= 0
        row = {"generation": g, "evaluations": int(algorithm.evaluator.n_eval), "feasible": int(feas.sum()),
               "elapsed_s": round(self.elapsed(), 3)}
        F = arrays["F"][feas]
        row["front_size"] = int(len(NonDominatedSorting().do(F, only_non_dominated_front=True))) if len(F) else 0
        for j, col in enumerate(self.problem.columns):
            row[f"min_{col}"] = float(F[:, j].min()) if len(F) else float("nan")
        row["hypervolume"] = hypervolume(F, self.meta.get("hv_ref"), self.problem.columns)
        self.history.append(row)
        for k, v in row.items():
            if k not in self._columns:  # a column the resumed history lacks: NaN for its earlier generations
                self._columns[k] = [float("nan")] * (len(self.history) - 1)
            self._columns[k].append(v)
        if self.study.optimizer.checkpoint:
            meta = {"n_gen": g, "n_eval": row["evaluations"], "elapsed_s": row["elapsed_s"],
                    "rng": algorithm.random_state.bit_generator.state, "run_id": self.folder.run_id}
            hist = {f"hist_{k}": np.array(self._columns[k], dtype=float) for k in row}
            self.folder.mark_written()
            self.flush()
            # serialised here; written, synced and renamed on the writer thread (system calls, which release the
            # GIL: a thread running much Python would hold it against the next generation's mating)
            data = rs.checkpoint_bytes({**arrays, **hist}, rs.merged_json(self._meta_json, meta))
            self._pending = _writer().submit(rs.atomic_write, self.folder.checkpoint, data)
            if g >= self.study.optimizer.gens:      # the last one before the progress line and the results
                self.flush()
        if self.progress:
            self.progress.update(g, row, self.problem.columns)
        if self.kill_after is not None and g >= self.kill_after:
            self.flush()
            os.kill(os.getpid(), signal.SIGKILL)
        if self.stop_after is not None and g >= self.stop_after and g < self.study.optimizer.gens:
            self.flush()
            raise Interrupted(g)

    def flush(self) -> None:
        """Wait for the checkpoint being written (its write, fsync and rename run beside the next
        generation); a failed write is a :class:`StudyError` on ``--out``."""
        pending, self._pending = self._pending, None
        if pending is None:
            return
        try:
            pending.result()
        except OSError as exc:
            raise self._write_error(exc) from None

    def _write_error(self, exc: OSError) -> StudyError:
        """A failed checkpoint write (on the writer thread) as one line on ``--out``."""
        return StudyError(self.study.path, "--out", str(rundir_oserror(self.folder.out, exc, "write the checkpoint")))


def _history_from_arrays(arrays: dict[str, np.ndarray]) -> list[dict]:
    keys = [k[5:] for k in arrays if k.startswith("hist_")]
    n = len(arrays[f"hist_{keys[0]}"]) if keys else 0
    rows = []
    for i in range(n):
        r = {}
        for k in keys:
            v = float(arrays[f"hist_{k}"][i])
            r[k] = int(v) if k in _HIST_INT else v
        rows.append(r)
    return rows


# ----------------------------------------------------------------------------- front

def front_table(study: Study, problem: StudyProblem, pop: Population) -> pd.DataFrame:
    """Non-dominated feasible designs of ``pop``: parameter columns with units, then every index."""
    X, F, CV = pop.get("X", "F", "CV")
    feas = np.asarray(CV, float).reshape(len(pop), -1)[:, 0] <= 0
    params = [f.column for f in study.free]
    if not feas.any():
        return pd.DataFrame(columns=params + study.objective_columns)
    Z, F = np.asarray(X, float)[feas], np.asarray(F, float)[feas]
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
    from pymoo.indicators.hv import HV
    r = np.array([ref[c] for c in columns], float)
    F = F[np.all(F < r, axis=1)]
    return float(HV(ref_point=r)(F)) if len(F) else 0.0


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


def _load_state(study: Study, folder: RunFolder, log) -> tuple[dict, dict] | None:
    """The checkpoint to resume from (container and hash checked), or None when there is none."""
    ckpt = folder.checkpoint
    if not ckpt.exists():
        if log:
            log(f"no checkpoint in {folder.out}; starting from generation 1")
        return None
    try:
        arrays, meta = rs.load_checkpoint(ckpt)
    except rs.CheckpointError as exc:
        raise StudyError(study.path, "--resume", f"{exc}; run without --resume (and --force) to start again") from None
    pen = meta.get("penalty_J1sup")
    if pen is not None and (isinstance(pen, bool) or not isinstance(pen, (int, float)) or not math.isfinite(pen)
                            or pen <= 0):
        raise StudyError(study.path, "--resume", f"{ckpt}: the checkpoint's penalty threshold is not a positive "
                         "number; run without --resume (and --force) to start again")
    return arrays, meta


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
        if state is not None and state[1].get("penalty_J1sup", None) is not None:
            penalty = Reference(state[1]["penalty_J1sup"], str(state[1].get("penalty_source", "checkpoint")))
        elif state is not None and "penalty_J1sup" in state[1]:
            penalty = Reference(None, str(state[1].get("penalty_source", "checkpoint")))
        else:
            penalty = passive_reference(study, root, compute=True, log=log,
                                        run=lambda st: run_study(st, progress=False, results_root=root))
        fp = fingerprint(study, penalty.value)
        if state is not None and state[1].get("fingerprint") != fp:
            raise StudyError(study.path, "--resume", f"the checkpoint in {ckpt} is of a different study or settings "
                             "(only --gens may change on resume); run without --resume to start again")
        s0 = s0_reference(study) if study.kind == "vertical" else Reference(None, "n/a")
        hv_ref = hv_reference(study, s0.value)
        if client is None:
            client = _client(study, stack)
        problem = StudyProblem(study, penalty.value, client)
        algorithm = make_algorithm(study)
        history: list[dict] = []
        meta = {"fingerprint": fp, "seed": study.seed, "penalty_J1sup": penalty.value,
                "penalty_source": penalty.source, "study": study.name, "hv_ref": hv_ref}
        elapsed0, resumed_from = 0.0, None
        if state is not None:
            try:
                validate_state(ckpt, state[0], state[1], problem)
            except rs.CheckpointError as exc:
                raise StudyError(study.path, "--resume", str(exc)) from None
            if isinstance(state[1].get("run_id"), str):
                folder.run_id = state[1]["run_id"]
            history = _history_from_arrays(state[0])
            elapsed0 = float(state[1].get("elapsed_s", 0.0))
            resumed_from = int(state[1]["n_gen"])
        recorder = Recorder(study, problem, folder, meta, progress, history, elapsed0, stop_after)
        algorithm.setup(problem, termination=("n_gen", study.optimizer.gens), seed=study.seed, callback=recorder,
                        verbose=False)
        if state is not None:
            restore(algorithm, state[0], state[1])
            problem.n_evaluated = int(state[1]["n_eval"])
        try:
            try:
                with fast_population_access():
                    while algorithm.has_next():
                        algorithm.next()
            except BaseException:                   # the error in flight wins; the last write still completes
                with contextlib.suppress(StudyError):
                    recorder.flush()
                raise
            recorder.flush()
        except Interrupted:
            if recorder.progress:
                recorder.progress.close()
            return RunResult(study, out, pd.DataFrame(), pd.DataFrame(),
                             {"interrupted_after_generation": recorder.history[-1]["generation"]}, False)
        if recorder.progress:
            recorder.progress.close()
        opt_time = recorder.elapsed()
        n_eval = int(algorithm.evaluator.n_eval)
        front = front_table(study, problem, algorithm.pop)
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
            "pop": study.optimizer.pop, "generations": int(recorder.history[-1]["generation"]) if recorder.history
            else 0, "evaluations": n_eval,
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
                            "final": recorder.history[-1].get("hypervolume") if recorder.history else None},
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
                 "history.csv": rs.csv_bytes(pd.DataFrame(recorder.history)),
                 "study.resolved.yaml": rs.yaml_bytes(study.resolved)}
        try:
            info = folder.commit(files, info)
        except RunFolderError as exc:
            raise StudyError(study.path, "--out", str(exc)) from None
        return RunResult(study, out, front, criteria, info, True)
