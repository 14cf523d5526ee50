"""``railopt export``: one design of a results folder as design.json, design.mat and design.py.

Thin: parse, call :mod:`railopt.export`, print the files written.
"""

from pathlib import Path
from typing import Annotated, Optional

import typer

__all__ = ["register"]


def register(app) -> None:
    """Add ``export`` to the typer app."""

    @app.command("export")
    def export_cmd(
        results_dir: Annotated[Path, typer.Argument(help="results folder of one study (results/<study>)",
                                                    metavar="RESULTS_DIR")],
        pick: Annotated[str, typer.Option(
            "--pick", metavar="I|II|III|optimum|ROW",
            help="criterion pick (a refined row is preferred when criteria.csv has one), or a front.csv row "
                 "number as the front_rows column of criteria.csv numbers it")] = "I",
        out: Annotated[Optional[Path], typer.Option(
            "--out", metavar="DIR", help="output folder (default: RESULTS_DIR/design_<pick>)")] = None,
    ):
        """Write the chosen design: networks and admittances, controller (with LQG gains K, L), actuator,
        closed-loop state space with named signals, indices (design.json, design.mat, design.py)."""
        from .export import ExportError, load_design, write_design
        try:
            design = load_design(results_dir, pick)
            files = write_design(design, out or results_dir / f"design_{pick}")
        except ExportError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2)
        typer.echo(f"{design.study.name}: {design.label}")
        for f in files:
            typer.echo(str(f))
