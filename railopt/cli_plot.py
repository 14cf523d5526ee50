"""``railopt plot`` and ``railopt report``, and the figure hooks of ``eval --plot`` / ``modes --plot``.

Thin: parse, call :mod:`railopt.plots`, print the files written.
"""

from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from .cli_common import fail as _fail

__all__ = ["register", "plot_design", "plot_modes"]


class Format(str, Enum):
    png = "png"
    pdf = "pdf"
    svg = "svg"


def plot_design(study, out_dir=None) -> list[str]:
    """Figures of one design (``railopt eval STUDY --plot [--out DIR]``): PSDs, gradient response, admittance."""
    from .plots import plot_design as _plot
    return _plot(study, out_dir=out_dir)


def plot_modes(study, out_dir=None) -> list[str]:
    """Gain responses of Fig. 3.9 (``railopt modes STUDY --plot [--out DIR]``)."""
    from .plots import plot_modes as _plot
    return _plot(study, out_dir=out_dir)


def register(app) -> None:
    """Add ``plot`` and ``report`` to the typer app."""

    @app.command("plot")
    def plot_cmd(results_dir: Annotated[Path, typer.Argument(help="results folder of one study (results/<study>)")],
                 compare: Annotated[Optional[list[Path]], typer.Option(
                     "--compare", help="another results folder whose front and picks are drawn alongside (repeat for several)")] = None,
                 fmt: Annotated[Format, typer.Option("--format", help="image format")] = Format.png):
        """Trade-off curves, PSDs, dynamic stiffness, power bars, tuning patterns into RESULTS_DIR/plots/."""
        from .plots import ResultsError, plot_results
        try:
            files = plot_results(results_dir, list(compare or []), fmt.value)
        except ResultsError as exc:
            _fail(str(exc))
        if not files:
            typer.echo(f"{results_dir}: nothing to draw (a lateral study gets a tuning pattern only, "
                       "for a front of two or more designs)")
        for f in files:
            typer.echo(f)

    @app.command("report")
    def report_cmd(results_root: Annotated[Path, typer.Argument(help="folder holding results/<study> folders")]
                   = Path("results"),
                   quiet: Annotated[bool, typer.Option("--quiet", help="print only the index path")] = False,
                   redraw: Annotated[bool, typer.Option("--redraw", help="redraw figures that are up to date")]
                   = False,
                   baselines: Annotated[bool, typer.Option(
                       "--baselines", help="also draw the CI baselines (results/baselines), labelled as such")]
                   = False):
        """Figures for every study below RESULTS_ROOT and a static index.html grouped by strategy and layout
        (CI baselines left out unless --baselines)."""
        from .plots import ResultsError, build_report
        try:
            index = build_report(results_root, log=None if quiet else typer.echo, redraw=redraw, baselines=baselines)
        except ResultsError as exc:
            _fail(str(exc))
        typer.echo(str(index))
