"""``railopt run``, ``railopt compare`` and ``railopt sweep`` (thesis 6.1; docs/MODEL.md Section 6, docs/STUDY.md).

Thin: parse, call :mod:`railopt.optimize`, print.  Every study problem is one
line ``error: file: key: message`` on stderr with exit code 2; ``compare``
exits 0 within tolerance and 1 outside, with a one-line reason.
"""

import json
from pathlib import Path
from typing import Annotated, Optional

import typer

from .cli_common import fail as _fail

__all__ = ["register", "sweep_order"]


def _open(path: Path, sets):
    from .study import StudyError, load_study
    try:
        return load_study(path, sets or [])
    except StudyError as exc:
        _fail(str(exc))


def _summary(res) -> list[str]:
    info = res.info
    lines = [f"{res.study.name}: {info['generations']} generations, {info['evaluations']} evaluations, "
             f"{info['evaluations_per_s']} evaluations/s, wall {info['wall_time_s']:.1f} s; "
             f"front of {info['front_size']} design(s) in {res.out}"]
    if info.get("evaluation_failures"):
        lines.append(f"  warning: {info['evaluation_failures']} evaluation(s) failed and counted as infeasible "
                     f"(first: {info['first_failure']})")
    if info["penalty"]["J1sup_passive_pct_g"] is not None:
        lines.append(f"  penalty: J1sup <= {info['penalty']['J1sup_passive_pct_g']:.4f} %g "
                     f"({info['penalty']['source']})")
    j3 = "J3ac_kN" if res.study.kind == "vertical" and res.study.config.actuator != "ideal" else "J3_kN"
    refined = "pick" in res.criteria and (res.criteria["pick"] == "refined").any()
    for _, r in res.criteria.iterrows():
        if str(r["criterion"]) == "-":
            continue
        kind = str(r.get("pick", "front"))
        label = f"criterion {r['criterion']}" + (" (front pick)" if kind == "front" and refined else "")
        if bool(r["met"]):
            parts = [f"J1sup {r['J1sup_pct_g']:.3f} %g", f"J2 {r['J2_cm']:.2f} cm"]
            if j3 == "J3ac_kN":
                parts += [f"J3ac (applied) {r['J3ac_kN']:.2f} kN", f"J3c (commanded) {r['J3c_kN']:.2f} kN"]
            else:
                parts.append(f"J3 {r['J3_kN']:.2f} kN")
            if res.study.comfort_column != "J1sup_pct_g":
                parts.insert(1, f"{res.study.comfort_column} {r[res.study.comfort_column]:.3f}")
            pct = r.get("improvement_J1_vs_S0_pct")
            if pct == pct:
                parts.append(f"J1 {pct + 0.0:+.1f} % vs S0")
            for key, lab in (("change_J3_vs_FS0_pct", "J3"), ("improvement_J1_vs_FS0_pct", "J1")):
                v = r.get(key)
                if v == v and v is not None:
                    parts.append(f"{lab} {v + 0.0:+.1f} % vs F&S0")
            lines.append(f"  {label}: {', '.join(parts)} ({r['method']})")
        else:
            lines.append(f"  {label}: {r['note']}")
    ref = info.get("refinement", {})
    for name, e in (ref.get("criteria") or {}).items():
        if e.get("met") and e.get("gap_pct") is not None:
            lines.append(f"  criterion {name}: front pick {e['minimised']} {e['front_value']:.4g}, refined "
                         f"{e['value']:.4g} (front pick {e['gap_pct']:+.2f} % against the refined value)")
    return lines


def run_one(study, resume: bool, progress: Optional[bool], results_root=None, json_out: bool = False,
            quiet: bool = False, force: bool = False):
    from .optimize.runner import run_study
    from .study import StudyError
    log = (lambda m: typer.echo(m, err=True)) if not quiet else None
    try:
        res = run_study(study, resume=resume, force=force, progress=progress, results_root=results_root, log=log)
    except StudyError as exc:
        _fail(str(exc))
    if json_out:
        typer.echo(json.dumps({**res.info, "out": str(res.out)}, indent=2))
    elif not quiet:
        for line in _summary(res):
            typer.echo(line)
    return res


def run_seeds(study, n: int, resume: bool, progress: Optional[bool], results_root=None, force: bool = False) -> None:
    """``run --seeds N``: seeds k = seed .. seed + N - 1 into ``<out>/seed_<k>/``; the spread of each criterion.

    The references come from the results root (``--results-root``, else the parent of ``<out>``), shared by
    the seeds.  With ``--dask`` every seed's populations are evaluated on the cluster; the seeds run one
    after the other.
    """
    from .optimize.summary import seed_spread
    from .results import write_csv
    from .study import with_overrides
    out = Path(study.output)
    root = Path(results_root) if results_root else out.parent
    tables = {}
    for k in range(study.seed, study.seed + n):
        st = with_overrides(study, seed=k, output=str(out / f"seed_{k}"))
        typer.echo(f"== seed {k} -> {st.output}")
        res = run_one(st, resume, progress, root, quiet=True, force=force)
        tables[k] = res.criteria
    spread = seed_spread(tables)
    write_csv(out / "seeds.csv", spread)
    typer.echo(f"{study.name}: {n} seed(s); spread of each criterion value (minimised index) in {out / 'seeds.csv'}")
    for _, r in spread.iterrows():
        vals = "  ".join(f"{r[f'seed_{k}']:.5g}" for k in tables)
        typer.echo(f"  {r['criterion']:>4} {r['pick']:<8} {r['minimised']:<12} {vals}   spread "
                   f"{r['spread_pct']:.3f} % ({int(r['n_met'])} met)")


def sweep_order(studies) -> list:
    """Passive studies first, then F&S0 of each strategy, then the other vertical ones, then lateral."""
    def rank(st):
        if st.kind != "vertical":
            return 3
        if st.config.strategy == "passive":
            return 0
        return 1 if st.config.layout == "S0" else 2
    return sorted(studies, key=lambda st: (rank(st), st.name))


def _study_files(paths: list[Path]) -> list[Path]:
    files: list[Path] = []
    for p in paths:
        if p.is_dir():
            files += sorted(f for f in p.glob("*.yaml") if not f.name.startswith("search_"))  # railopt search
        else:
            files.append(p)
    return files


def register(app) -> None:
    """Add ``run``, ``compare`` and ``sweep`` to the typer app."""

    @app.command("run")
    def run_cmd(
        study: Annotated[Path, typer.Argument(help="study YAML file")],
        set_: Annotated[Optional[list[str]], typer.Option("--set", help="override a value: path=value")] = None,
        pop: Annotated[Optional[int], typer.Option(help="population size (default: optimizer.pop)")] = None,
        gens: Annotated[Optional[int], typer.Option(help="generations (default: optimizer.gens)")] = None,
        seed: Annotated[Optional[int], typer.Option(help="random seed (default: the study's seed)")] = None,
        out: Annotated[Optional[str], typer.Option(help="output folder (default: the study's output)")] = None,
        resume: Annotated[bool, typer.Option("--resume", help="continue from the checkpoint in the output folder")]
        = False,
        force: Annotated[bool, typer.Option("--force", help="write into a non-empty folder that is not a railopt "
                                            "run, or replace an interrupted run's checkpoint")] = False,
        dask: Annotated[Optional[str], typer.Option(
            help="Dask scheduler: local, local:N (process workers), host:port, tcp://host:port, or 'study' to "
                 "confirm the study file's optimizer.dask (a study file alone never chooses a scheduler)")]
        = None,
        results_root: Annotated[Optional[Path], typer.Option(
            "--results-root", help="folder with the reference results (passive_sN, <strategy>_s0)")] = None,
        progress: Annotated[Optional[bool], typer.Option("--progress/--no-progress",
                                                         help="progress: a bar on a terminal, one line per generation elsewhere (default: on)")] = None,
        seeds: Annotated[Optional[int], typer.Option(
            "--seeds", help="run N seeds (the study's seed and the next N-1) into OUT/seed_<k>/ and report the "
            "spread of each criterion value (OUT/seeds.csv)")] = None,
        json_out: Annotated[bool, typer.Option("--json", help="print run.json instead of a summary")] = False,
    ):
        """Optimise a study (GA for passive, NSGA-II for active): front.csv, criteria.csv, run.json."""
        from .study import StudyError, with_overrides
        st = _open(study, set_)
        try:
            st = with_overrides(st, pop=pop, gens=gens, seed=seed, output=out, dask=dask)
        except StudyError as exc:
            _fail(str(exc))
        if seeds is not None:
            if seeds < 1:
                _fail(f"{study}: --seeds: expected a whole number >= 1, got {seeds}")
            run_seeds(st, seeds, resume, progress, results_root, force=force)
            return
        run_one(st, resume, progress, results_root, json_out, force=force)

    @app.command("compare")
    def compare_cmd(
        front: Annotated[Path, typer.Argument(help="front.csv (or its results folder) to check")],
        baseline: Annotated[Path, typer.Argument(help="baseline front.csv (or its results folder)")],
        tol: Annotated[Optional[float], typer.Option(help="both tolerances at once (hv ratio >= 1 - tol, IGD <= tol)")]
        = None,
        hv_tol: Annotated[Optional[float], typer.Option("--hv-tol", help="allowed hypervolume loss (default 0.05)")]
        = None,
        igd_tol: Annotated[Optional[float], typer.Option("--igd-tol", help="allowed IGD (default 0.05)")] = None,
        objectives: Annotated[Optional[str], typer.Option(
            help="comma-separated objectives (default: the baseline's study.resolved.yaml)")] = None,
        json_out: Annotated[bool, typer.Option("--json", help="print the measures as JSON")] = False,
    ):
        """Hypervolume ratio and IGD of FRONT against BASELINE; exit 0 within tolerance, 1 outside."""
        from .optimize.compare import HV_TOL, IGD_TOL, compare_files
        h = hv_tol if hv_tol is not None else (tol if tol is not None else HV_TOL)
        g = igd_tol if igd_tol is not None else (tol if tol is not None else IGD_TOL)
        if not (0 <= h < 1) or g < 0:
            _fail("--tol/--hv-tol must be in [0, 1) and --igd-tol >= 0")
        try:
            c = compare_files(front, baseline, h, g, objectives.split(",") if objectives else None)
        except (FileNotFoundError, ValueError) as exc:
            _fail(str(exc))
        for w in c.warnings:
            typer.echo(f"warning: {w}", err=True)
        if json_out:
            typer.echo(json.dumps({k: (None if isinstance(v, float) and v != v else v)
                                   for k, v in c.as_dict().items()}))
        else:
            typer.echo(f"{front} vs {baseline}: {c.reason}")
        raise typer.Exit(0 if c.ok else 1)

    @app.command("sweep")
    def sweep_cmd(
        paths: Annotated[Optional[list[Path]], typer.Argument(help="study files or folders (default: configs)")]
        = None,
        quick: Annotated[bool, typer.Option("--quick", help="reduced population and generations")] = False,
        out: Annotated[Optional[Path], typer.Option(
            help="results root: each study writes to OUT/<name> and finds its references there")] = None,
        pop: Annotated[Optional[int], typer.Option(help="population size for every study")] = None,
        gens: Annotated[Optional[int], typer.Option(help="generations for every study")] = None,
        resume: Annotated[bool, typer.Option("--resume", help="resume each study from its checkpoint")] = False,
        dry_run: Annotated[bool, typer.Option("--dry-run", help="say what would run, in which order, and stop")] = False,
        summary_only: Annotated[bool, typer.Option("--summary-only",
                                                   help="only tabulate the criteria already in the results")] = False,
    ):
        """Run every study: passive first, then F&S0 of each strategy, then the rest, then lateral."""
        from .study import StudyError, load_study, with_overrides
        files = _study_files(paths or [Path("configs")])
        studies, skipped = [], []
        for f in files:
            try:
                st = load_study(f)
            except StudyError as exc:
                _fail(str(exc))
            if not st.free:
                skipped.append(f"{f} (no free parameters)")
                continue
            studies.append(st)
        if quick:
            pop = pop or 12
            gens = gens or 3
            out = out or Path("results/quick")
        order = sweep_order(studies)
        for s in skipped:
            typer.echo(f"skip {s}")
        failures = []
        for st in order:
            if summary_only:
                break
            typer.echo(f"== {st.path} ({st.name})")
            if dry_run:
                dest = out / st.name if out else Path(st.output)
                typer.echo(f"   would run: pop {pop or st.optimizer.pop}, gens {gens or st.optimizer.gens} -> {dest}")
                continue
            st = with_overrides(st, pop=pop, gens=gens, output=str(out / st.name) if out else None)
            try:
                run_one(st, resume, None, out)
            except typer.Exit as exc:
                if exc.exit_code:
                    failures.append(st.path)
            except Exception as exc:  # keep sweeping; report at the end
                typer.echo(f"error: {st.path}: {type(exc).__name__}: {exc}", err=True)
                failures.append(st.path)
        if not dry_run:
            from .optimize.summary import format_summary, summary_table
            from .results import write_csv
            table = summary_table(order, (lambda st: out / st.name) if out else (lambda st: Path(st.output)))
            if len(table):
                dest = (out or Path("results")) / "sweep" / "summary.csv"
                write_csv(dest, table)
                for line in format_summary(table):
                    typer.echo(line)
                typer.echo(f"summary: {dest}")
        if failures:
            typer.echo(f"error: {len(failures)} of {len(order)} studies failed: {', '.join(failures)}", err=True)
            raise typer.Exit(1)
        if dry_run:
            typer.echo(f"dry run: {len(order)} studies would run, in this order; nothing was run")
        elif not summary_only:
            typer.echo(f"sweep: {len(order)} studies done" + (f" under {out}" if out else ""))
