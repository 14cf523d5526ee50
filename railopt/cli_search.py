"""``railopt search STUDY``: every series-parallel network within a budget (:mod:`railopt.search`).

Thin: parse, call :func:`railopt.search.run.run_search`, print.  A study
problem is one line ``error: file: key: message`` on stderr, exit code 2.
"""

from pathlib import Path
from typing import Annotated, Optional

import typer

__all__ = ["register"]


def search_cmd(
    study: Annotated[Path, typer.Argument(help="study YAML file with a search: section", dir_okay=False)],
    max_elements: Annotated[Optional[int], typer.Option(help="free elements in all (bush not counted)")] = None,
    springs: Annotated[Optional[int], typer.Option(help="at most this many free springs")] = None,
    dampers: Annotated[Optional[int], typer.Option(help="at most this many dampers")] = None,
    inerters: Annotated[Optional[int], typer.Option(help="at most this many inerters")] = None,
    bush: Annotated[Optional[bool], typer.Option("--bush/--no-bush", help="k1 fixed at k_e in series")] = None,
    static: Annotated[Optional[bool], typer.Option("--static/--no-static",
                                                   help="include networks with a static stiffness")] = None,
    criterion: Annotated[Optional[str], typer.Option(help="optimum (passive); I, II or III (active)")] = None,
    pop: Annotated[Optional[int], typer.Option(help="population of each network's optimisation")] = None,
    gens: Annotated[Optional[int], typer.Option(help="generations of each network's optimisation")] = None,
    dask: Annotated[Optional[str], typer.Option(help="local, local:N, host:port, tcp://host:port or serial")] = None,
    out: Annotated[Optional[Path], typer.Option(help="output folder (default search.output)")] = None,
    limit: Annotated[Optional[int], typer.Option(help="only the S0 baseline and the first N networks")] = None,
    set_: Annotated[Optional[list[str]], typer.Option("--set", help="override a study value: path=value")] = None,
):
    """Search every series-parallel spring-damper-inerter network within a budget; rank by a criterion."""
    from .study import StudyError, _read_yaml, apply_sets
    from .search.run import prepare, run_search
    flags = {"max_elements": max_elements, "springs": springs, "dampers": dampers, "inerters": inerters,
             "bush": bush, "static_stiffness": static, "criterion": criterion, "pop": pop, "gens": gens,
             "dask": dask, "output": str(out) if out is not None else None}
    try:
        data = apply_sets(_read_yaml(study), set_ or [], study)
        search = prepare(data, study, flags)
        if limit is not None and limit < 0:
            raise StudyError(study, "--limit", f"expected a whole number >= 0, got {limit}")
        df = run_search(search, log=lambda m: typer.echo(m, err=True), limit=limit)
    except StudyError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2)
    typer.echo(f"{search.base.name}: {len(df)} networks ranked by {search.cfg.criterion} "
               f"({df['ranked_by'].iloc[0]}); table {search.out / 'search.csv'}")
    for _, r in df.head(5).iterrows():
        typer.echo(f"  #{r['rank'] or '-':>3} {r['value'] if r['value'] == r['value'] else float('nan'):9.4f}  "
                   f"{r['network']}" + (f"  [{r['thesis']}]" if r['thesis'] else ""))
    for _, r in df[(df["thesis"].astype(str) != "") & ~df.index.isin(range(5))].iterrows():
        typer.echo(f"  #{r['rank'] or '-':>3} {r['value'] if r['value'] == r['value'] else float('nan'):9.4f}  "
                   f"{r['network']}  [{r['thesis']}]")


def register(app: typer.Typer) -> None:
    app.command("search")(search_cmd)
