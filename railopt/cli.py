"""railopt command line (typer).  Thin: parse, call, print.

Commands of other concerns register themselves from their own modules
(:mod:`railopt.cli_optimize`, :mod:`railopt.cli_plot`, :mod:`railopt.cli_quarter`,
:mod:`railopt.cli_export`).  Help is plain text (no rich markup, so ``a:b:n`` stays as
written) with plain metavars (``STUDY``, ``N``, ``PATH``); ``--version`` prints the version.

The command modules are written without ``from __future__ import annotations``: typer reads the
signature of every command each time it builds the command line, and string annotations made it
evaluate them all (about 18 ms of every ``railopt`` call).
"""

import json
import sys
import warnings
from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer
from typer.core import TyperGroup

from . import __version__
from .cli_common import fail
from .results import json_safe
from .study import Study, StudyError, StudyWarning, load_study
from .vocabulary import LABELS

_METAVARS = {"int": "N", "float": "X", "str": "TEXT", "path": "PATH", "file": "FILE", "directory": "DIR", "dir": "DIR"}


def _metavar(param, ctx) -> str | None:
    """Plain metavar for help: STUDY for arguments, N / X / TEXT / PATH / a|b|c for options."""
    if param.param_type_name == "argument":
        return param.name.upper() + ("..." if param.nargs != 1 else "")
    if getattr(param, "is_flag", False):
        return None
    shown = str(param.display_type(ctx) or "").strip("<>")
    if shown.startswith("list[") and shown.endswith("]"):
        shown = shown[5:-1]
    return _METAVARS.get(shown, shown or None)


def _plain_argument(param) -> None:
    """``STUDY`` in the usage line (``[STUDY]`` when optional) and no type beside it."""
    def usage_name() -> str:
        name = param.metavar or param.name.upper()
        return name if param.required else f"[{name}]"
    param._usage_display_name = usage_name
    param.display_type_rich = lambda ctx=None: None


def plain_metavars(cmd, ctx=None):
    """Give every parameter of ``cmd`` (and of its subcommands) an explicit plain metavar.

    Typer would show ``{study}``, ``<int>`` and ``<bool>``; parameters that already have a
    metavar keep it.
    """
    if getattr(cmd, "_plain_metavars", False):
        return cmd
    for param in cmd.params:
        if param.metavar is None:
            param.metavar = _metavar(param, ctx)
        if param.param_type_name == "argument":
            _plain_argument(param)
    if getattr(cmd, "short_help", None) is None and cmd.help:
        # the first paragraph, not the text up to the first full stop ("(Eq." would end it)
        cmd.short_help = " ".join(cmd.help.strip().split("\n\n")[0].split())
    cmd._plain_metavars = True
    for sub in getattr(cmd, "commands", {}).values():
        plain_metavars(sub, ctx)
    return cmd


class PlainGroup(TyperGroup):
    """Typer group whose commands show plain metavars and literal help text (no rich markup)."""

    def get_command(self, ctx, cmd_name):
        cmd = super().get_command(ctx, cmd_name)
        return plain_metavars(cmd, ctx) if cmd is not None else None


def _version(value: bool) -> None:
    if value:
        typer.echo(f"railopt {__version__}")
        raise typer.Exit()


def _format_warning(message, category, filename, lineno, line=None, _default=warnings.formatwarning):
    if issubclass(category, StudyWarning):
        return f"warning: {message}\n"
    return _default(message, category, filename, lineno, line)


warnings.formatwarning = _format_warning

app = typer.Typer(cls=PlainGroup, no_args_is_help=True, add_completion=False, rich_markup_mode=None,
                  help="Multiobjective design of railway secondary suspensions with inerters and active control.")


@app.callback()
def _root(version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                                help="print the version and exit")] = False):
    """Multiobjective design of railway secondary suspensions with inerters and active control."""


class Method(str, Enum):
    """Stochastic route: covariance (Lyapunov, compiled kernels for populations), reference
    (Lyapunov, plain SciPy), frequency (frequency-domain integration, the independent check)."""
    covariance = "covariance"
    reference = "reference"
    frequency = "frequency"


StudyArg = Annotated[Path, typer.Argument(help="study YAML file", exists=False)]
SetOpt = Annotated[Optional[list[str]], typer.Option("--set", help="override a value: path=value, e.g. layout.b1=600")]
JsonOpt = Annotated[bool, typer.Option("--json", help="print JSON instead of a table")]


def open_study(path: Path, sets: list[str] | None) -> Study:
    try:
        return load_study(path, sets or [])
    except StudyError as exc:
        fail(str(exc))


INDEX_LABELS = [(column, label, unit) for column, (label, unit) in LABELS.items()]


def eval_vertical(study: Study, method: str) -> dict:
    """All indices of the study's design point (a dict of edge-unit values)."""
    from .evaluator import evaluate_study
    row = evaluate_study(study, None, method).iloc[0].to_dict()
    out = {k: json_safe(v) for k, v in row.items()}
    out["stable"] = bool(row["stable"])
    return out


OutOpt = Annotated[Optional[Path], typer.Option("--out", metavar="DIR",
                                                 help="folder for the --plot figures (default: <study output>/plots)")]


def design_values(study: Study, path: Path) -> list[dict]:
    """Every value the design was evaluated with (defaults included), with its unit and whether ``--set`` or
    the study file changed it from the file's own value."""
    try:
        plain = load_study(path).values
    except StudyError:
        plain = {}
    return [{"name": k, "value": float(v), "unit": study.units.get(k, "-"), "set": plain.get(k, v) != v}
            for k, v in study.values.items()]


def echo_values(rows: list[dict], per_line: int = 3) -> None:
    """The design values as ``name = value unit`` columns (``*``: changed by --set)."""
    typer.echo("  design values (defaults included; * = from --set):")
    cells = [f"{r['name'] + ('*' if r['set'] else '')} = {r['value']:.6g} {r['unit']}" for r in rows]
    width = max((len(c) for c in cells), default=0) + 2
    for i in range(0, len(cells), per_line):
        typer.echo("    " + "".join(c.ljust(width) for c in cells[i:i + per_line]).rstrip())


@app.command("eval")
def eval_cmd(study: StudyArg, set_: SetOpt = None, json_out: JsonOpt = False,
             method: Annotated[Method, typer.Option(help="stochastic route")] = Method.covariance,
             plot: Annotated[bool, typer.Option("--plot", help="draw PSDs, gradient response and admittance")] = False,
             out_dir: OutOpt = None):
    """Evaluate one design: print every index (J1–J4, P_s, P_p) and the design values used."""
    st = open_study(study, set_)
    values = design_values(st, study)
    if st.kind != "vertical":
        from .lateral.cli import eval_lateral
        res = eval_lateral(st, json_out, plot=plot, out_dir=out_dir)
        if not json_out:
            echo_values(values)
        return res
    out = eval_vertical(st, method.value)
    from .controllers import STRATEGIES
    route = method.value if STRATEGIES[st.config.strategy].linear else "time-domain simulation"
    out = {"study": st.name, "layout": st.config.layout, "strategy": st.config.strategy,
           "actuator": st.config.actuator, "method": route, **out,
           "values": {r["name"]: r["value"] for r in values}, "units": {r["name"]: r["unit"] for r in values}}
    if plot:
        from .cli_plot import plot_design
        out["plots"] = plot_design(st, out_dir)
    if json_out:
        typer.echo(json.dumps(out, indent=2))
        return
    typer.echo(f"{st.name}: layout {st.config.layout}, strategy {st.config.strategy}, "
               f"actuator {st.config.actuator} ({route})")
    if not out["stable"]:
        typer.echo("  closed loop UNSTABLE: infeasible design, no indices")
    else:
        for key, label, unit in INDEX_LABELS:
            if key in out and out[key] is not None:
                typer.echo(f"  {label:<22} {out[key]:>11.4f} {unit}")
    echo_values(values)
    if "plots" in out:
        for p in out["plots"]:
            typer.echo(f"  plot: {p}")


@app.command("modes")
def modes_cmd(study: StudyArg, set_: SetOpt = None, json_out: JsonOpt = False,
              speeds: Annotated[Optional[str], typer.Option(help="lateral studies: speed range a:b:n in m/s")] = None,
              plot: Annotated[bool, typer.Option("--plot", help="draw the gain responses (Fig. 3.9)")] = False,
              out_dir: OutOpt = None):
    """Natural and damped frequencies and damping ratios of the vehicle modes."""
    st = open_study(study, set_)
    if st.kind != "vertical":
        from .lateral.cli import modes_lateral
        return modes_lateral(st, json_out, speeds, plot=plot, out_dir=out_dir)
    from .analysis.modes import modes
    from .system import build
    cl = build(st.design_values(), st.config)
    rows = [{k: json_safe(v) for k, v in r.items()} for r in modes(cl.sys, cl.values)]
    plots = []
    if plot:
        from .cli_plot import plot_modes
        plots = plot_modes(st, out_dir)
    if json_out:
        typer.echo(json.dumps(rows if not plots else {"modes": rows, "plots": plots}, indent=2))
        return
    typer.echo(f"{st.name}: modes of the closed loop ({st.config.layout}, {st.config.strategy})")
    typer.echo(f"  {'mode':<16} {'natural Hz':>10} {'damped Hz':>10} {'damping':>8}")
    for r in rows:
        typer.echo(f"  {r['name']:<16} {r['freq_hz']:>10.3f} {r['damped_freq_hz']:>10.3f} {r['damping_ratio']:>8.3f}")
    for p in plots:
        typer.echo(f"  plot: {p}")


def _register_extensions() -> None:
    for mod in ("cli_optimize", "cli_plot", "cli_quarter", "cli_export", "cli_search"):
        try:
            module = __import__(f"railopt.{mod}", fromlist=["register"])
        except ImportError:
            continue
        register = getattr(module, "register", None)
        if register:
            register(app)


_register_extensions()


def main() -> None:
    from . import threads_from_env
    try:
        threads_from_env(1)
    except ValueError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(2)
    try:
        app()
    except StudyError as exc:  # defensive: every command should already catch these
        typer.echo(f"error: {exc}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
