"""Short fixed-seed runs that CI compares with the stored fronts in ``results/baselines/``.

    python -m railopt.optimize.baselines refresh   # rewrite results/baselines/ (make baselines)
    python -m railopt.optimize.baselines check     # run again, compare, exit 1 on a regression (make ci-fronts)

Each entry runs a shipped study at a reduced population and generation count
with its own seed, in order (passive first), with the run folder as the
results root: an active study takes its penalty threshold from the run of its
passive layout and its F&S0 from the run of its strategy on S0 in the same
folder, so the set is self-contained and does not depend on what
``results/`` holds.  ``check``
compares each fresh front with its baseline by hypervolume ratio and IGD
(:mod:`.compare`); a model change that moves the fronts shows up here.
"""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..results import CHECKPOINT
from ..study import CONFIG_DIR, StudyError, load_study, with_overrides
from .compare import HV_TOL, IGD_TOL, compare_files
from .runner import run_study

__all__ = ["BaselineRun", "RUNS", "BASELINE_DIR", "run_all", "check", "refresh"]

BASELINE_DIR = Path("results/baselines")


@dataclass(frozen=True)
class BaselineRun:
    study: str                          # file under configs/
    pop: int
    gens: int
    sets: tuple[str, ...] = field(default_factory=tuple)


RUNS: tuple[BaselineRun, ...] = (
    BaselineRun("passive_s0.yaml", 8, 4),
    BaselineRun("passive_s4.yaml", 12, 5),
    BaselineRun("modal_s0.yaml", 12, 4),
    BaselineRun("modal_s4.yaml", 16, 4),
    BaselineRun("local_cf_s4.yaml", 12, 3),
    BaselineRun("lateral_abs.yaml", 8, 3),
)


def _load(run: BaselineRun, root: Path):
    path = CONFIG_DIR / run.study
    if not path.is_file():
        return None
    st = load_study(path, list(run.sets) + ["optimizer.refine.gens=0"])     # the NSGA-II front alone
    return with_overrides(st, pop=run.pop, gens=run.gens, output=str(root / st.name))


def run_all(root: Path, log=print) -> list[tuple[BaselineRun, str | None]]:
    """Run every entry into ``root/<name>``; returns (run, name or None when its study file is missing)."""
    done = []
    for run in RUNS:
        st = _load(run, root)
        if st is None:
            log(f"skip {run.study}: no {CONFIG_DIR / run.study}")
            done.append((run, None))
            continue
        t = time.perf_counter()
        res = run_study(st, progress=False, results_root=root)
        (Path(st.output) / CHECKPOINT).unlink(missing_ok=True)
        log(f"{st.name}: {res.info['evaluations']} evaluations, front {len(res.front)}, "
            f"{time.perf_counter() - t:.1f} s")
        done.append((run, st.name))
    return done


def refresh(root: Path = BASELINE_DIR, log=print) -> int:
    """Rewrite the baselines (``make baselines``)."""
    root.mkdir(parents=True, exist_ok=True)
    run_all(root, log)
    return 0


def check(baselines: Path = BASELINE_DIR, work: Path | None = None, hv_tol: float = HV_TOL,
          igd_tol: float = IGD_TOL, log=print) -> int:
    """Run the entries afresh and compare with ``baselines``; 0 when all are within tolerance."""
    tmp = None
    if work is None:
        tmp = tempfile.mkdtemp(prefix="railopt-ci-")
        work = Path(tmp)
    failures = 0
    try:
        for run, name in run_all(work, log):
            base = baselines / (name or Path(run.study).stem)
            if name is None:
                if (base / "front.csv").is_file():
                    log(f"FAIL {run.study}: study file missing but a baseline exists at {base}")
                    failures += 1
                continue
            if not (base / "front.csv").is_file():
                log(f"FAIL {name}: no baseline at {base}/front.csv (run `make baselines`)")
                failures += 1
                continue
            c = compare_files(work / name, base, hv_tol, igd_tol)
            log(f"{'ok  ' if c.ok else 'FAIL'} {name}: {c.reason}")
            failures += 0 if c.ok else 1
    finally:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
    log(f"fronts: {'all within tolerance' if not failures else f'{failures} outside tolerance'}")
    return 1 if failures else 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m railopt.optimize.baselines", description=__doc__.split("\n")[0])
    ap.add_argument("action", choices=["refresh", "check"])
    ap.add_argument("--dir", type=Path, default=BASELINE_DIR, help="baseline folder (default results/baselines)")
    ap.add_argument("--work", type=Path, default=None, help="check: keep the fresh runs in this folder")
    ap.add_argument("--hv-tol", type=float, default=HV_TOL)
    ap.add_argument("--igd-tol", type=float, default=IGD_TOL)
    a = ap.parse_args(argv)
    try:
        if a.action == "refresh":
            return refresh(a.dir)
        return check(a.dir, a.work, a.hv_tol, a.igd_tol)
    except StudyError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
