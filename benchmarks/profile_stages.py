"""Where the time of an evaluation goes: the stages of the fast evaluator, then of a ``railopt run``.

Part 1, for 1000 random designs of a study (default ``configs/modal_s4.yaml``), on one thread, in
microseconds per design: the closed-loop assembly (:func:`railopt.system.build`), each stage of the
compiled stochastic kernel (balancing, Schur, matrix exponentials, delay terms, Sylvester solves,
residual check, output covariance, gradient step matrices, stopping data), the gradient recursion,
the Python around the kernels, and the index formulas.  The kernel stages are timed by running the
real kernel's source compiled once more with a stop after each stage (cumulative times, differenced),
so the profile follows the kernel as it is.

Part 2: one ``railopt run`` of the study at its shipped settings without refinement (references
present), split into the evaluator, the rest of pymoo's generation loop, the per-generation callback
(history, checkpoint), and what follows the loop (front, criteria, files).

Timings of one process on a shared machine: compare numbers from one run only.
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import collections
import inspect
import re
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from railopt import evaluator  # noqa: E402
from railopt.analysis import indices  # noqa: E402
from railopt.fast import evaluator as fast  # noqa: E402
from railopt.fast import kernels  # noqa: E402
from railopt.study import load_study, random_designs  # noqa: E402
from railopt.system import build  # noqa: E402

#: (label, the kernel line the stage ends before): a stop is inserted before the first line matching
STAGES = [("balancing and the change to the half bases", r"_schur\(Ae\)"),
          ("Schur forms (Francis QR, two halves)", r"_augmented_schur\(Te"),
          ("matrix exponentials (one per half)", r"be = np\.zeros"),
          ("delay terms and Q", r"_lyapunov\(Tfe, Qee"),
          ("Lyapunov, Sylvester solves (three blocks)", r"_filtered_a\(Ae"),
          ("residual check", r"# Y = C X C\^T"),
          ("output covariance Y", r"# gradient data in the Schur"),
          ("gradient step matrices", r"S_e\[d\], M_e\[d\]"),
          ("stopping data (modal / Lyapunov)", None)]


def staged_kernel():
    """:func:`railopt.fast.kernels.phase_stochastic` compiled with an extra last argument ``stop``: the
    design loop continues after stage ``stop`` of :data:`STAGES` (0: the whole kernel)."""
    from numba import njit
    src = textwrap.dedent(inspect.getsource(kernels.phase_stochastic.py_func))
    src = src[src.index("def "):]
    src = re.sub(r"lo, hi\):", "lo, hi, stop):", src, count=1)
    lines = src.splitlines()
    for k, (_, pattern) in enumerate(STAGES, start=1):
        if pattern is None:
            continue
        at = next((i for i, ln in enumerate(lines) if re.search(pattern, ln)), None)
        if at is None:
            raise RuntimeError(f"profile_stages: the kernel has no line matching {pattern!r}; update STAGES")
        pad = lines[at][:len(lines[at]) - len(lines[at].lstrip())]
        lines[at:at] = [f"{pad}if stop == {k}:", f"{pad}    info[d] = OK", f"{pad}    continue"]
    src = "\n".join(lines).replace("def phase_stochastic(", "def _staged(", 1)
    scope = dict(vars(kernels))
    exec(compile(src, "<staged phase_stochastic>", "exec"), scope)
    return njit(nogil=True)(scope["_staged"])


def _once(f) -> float:
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


def _best(f, reps: int = 3) -> float:
    """Best of ``reps`` timed calls after one untimed call (compilation, caches)."""
    f()
    return min(_once(f) for _ in range(reps))


def profile_evaluator(path: Path, designs: int, seed: int) -> None:
    study = load_study(path)
    X = random_designs(study, designs, seed)
    values = study.design_values(X)
    t_build = _best(lambda: build(values, study.config))
    cl = build(values, study.config)
    tau = evaluator._tau(cl)
    args = {}
    real = kernels.phase_stochastic, kernels.phase_gradient

    def keep(name, f):
        def run(*a):
            args[name] = a
            return f(*a)
        return run
    call = lambda: fast.fast_stats(cl.sys, cl.config.track, tau, list(indices.STOCHASTIC_OUTPUTS),
                                   list(indices.GRADIENT_OUTPUTS), run=cl.ok, threads=1)
    kernels.phase_stochastic, kernels.phase_gradient = keep("s", real[0]), keep("g", real[1])
    try:
        call()
    finally:
        kernels.phase_stochastic, kernels.phase_gradient = real
    t_fast = _best(call)
    whole = lambda name, f: (lambda: f(*args[name][:-2], 0, designs))
    t_s = _best(whole("s", real[0]))
    t_g = _best(whole("g", real[1]))
    staged = staged_kernel()
    cum = [_best(lambda k=k: staged(*args["s"][:-2], 0, designs, k)) for k in range(1, len(STAGES))]
    cum.append(_best(lambda: staged(*args["s"][:-2], 0, designs, 0)))
    Y, peak, info = call()
    t_idx = _best(lambda: indices.indices_from_stats(Y[:, :17, :17], peak, cl.values["c_p"], info == 0))
    us = lambda t: 1e6 * t / designs
    print(f"{path.name}: {designs} designs, one thread, microseconds per design")
    rows = [("closed-loop assembly (system.build)", us(t_build))]
    prev = 0.0
    for (label, _), c in zip(STAGES, cum):
        rows.append((f"  kernel: {label}", us(c - prev)))
        prev = c
    rows += [("  (stochastic kernel as shipped)", us(t_s)),
             ("gradient recursion (kernel)", us(t_g)),
             ("Python around the kernels (fast_stats)", us(t_fast - t_s - t_g)),
             ("index formulas (indices_from_stats)", us(t_idx))]
    for label, v in rows:
        print(f"  {label:<52s} {v:8.1f}")
    run = fast.last_run
    print(f"  gradient steps taken: {run.get('gradient_steps', 0) / designs:.0f} per design of "
          f"{run.get('gradient_steps_full', 0) / designs:.0f}")


def profile_run(path: Path) -> None:
    from typer.testing import CliRunner

    from railopt.cli import app
    from railopt.optimize import nsga2, runner
    from pymoo.core.algorithm import Algorithm
    spent = collections.Counter()
    depth = collections.Counter()

    def timed(owner, name, key):
        f = owner.__dict__[name]

        def run(*a, **k):               # the outermost call only (ColumnNSGA2.next may call Algorithm.next)
            depth[key] += 1
            t0, e0 = time.perf_counter(), evaluator.EVAL_STATS["seconds"]
            try:
                return f(*a, **k)
            finally:
                depth[key] -= 1
                if not depth[key]:
                    spent[key] += time.perf_counter() - t0
                    spent[key + " evaluator"] += evaluator.EVAL_STATS["seconds"] - e0
        setattr(owner, name, run)
        return owner, name, f
    with tempfile.TemporaryDirectory(prefix="railopt-profile-") as tmp:
        root = Path(tmp)
        go = lambda out: CliRunner().invoke(app, ["run", str(path), "--out", str(root / out), "--results-root",
                                                  str(root), "--no-progress", "--force", "--set",
                                                  "optimizer.refine.gens=0"])
        if go("warm").exit_code != 0:
            print(f"\nrailopt run {path.name}: failed")
            return
        saved = [timed(Algorithm, "next", "loop"), timed(nsga2.ColumnNSGA2, "next", "loop"),
                 timed(runner.Recorder, "notify", "callback")]
        try:
            before = dict(evaluator.EVAL_STATS)
            t0 = time.perf_counter()
            res = go("timed")
            wall = time.perf_counter() - t0
        finally:
            for owner, name, f in saved:
                setattr(owner, name, f)
    ev = evaluator.EVAL_STATS["seconds"] - before["seconds"]
    if res.exit_code != 0:
        print(f"\nrailopt run {path.name}: failed")
        return
    print(f"\nrailopt run {path.name} without refinement: wall {wall:.2f} s")
    rows = [("evaluator in the generation loop", spent["loop evaluator"]),
            ("pymoo's generation loop, less evaluator and callback",
             spent["loop"] - spent["callback"] - spent["loop evaluator"]),
            ("callback: history row, checkpoint to its writer", spent["callback"]),
            ("after the loop: front (re-evaluated), criteria, files", wall - spent["loop"]),
            ("  of which the evaluator", ev - spent["loop evaluator"])]
    for label, v in rows:
        print(f"  {label:<52s} {v:6.2f} s  {100 * v / wall:4.0f} %")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", nargs="?", default=str(ROOT / "configs" / "modal_s4.yaml"))
    ap.add_argument("--designs", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--no-run", action="store_true", help="skip the railopt run profile")
    args = ap.parse_args(argv)
    path = Path(args.study)
    profile_evaluator(path, args.designs, args.seed)
    if not args.no_run:
        profile_run(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
