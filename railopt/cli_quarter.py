"""``railopt qv``: quarter-vehicle analysis of the inerter's potential (thesis Ch. 4).

    railopt qv eval [STUDY] [--set b=440] [--json]
    railopt qv map b c_r [--x-range 0:5000:41] [--y-range 1e4:4e5:41] [--out DIR]
    railopt qv power c_r b ...
    railopt qv energy [--b 0,500,2000]
    railopt qv optimise [--free b,c_r] [--bounds b=0:5000]

STUDY is a passive vertical study file (default ``configs/quarter_reference.yaml``);
its vehicle, airspring, layout and track are used.  ``--set name=value`` sets a
quarter-vehicle parameter (``b, m_qv, beta_m, k_s, c_r, k_a, ...``); a dotted
``--set path=value`` overrides the study file as in ``railopt eval``.
"""

import json
import math
import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from .cli_common import fail as _fail
from .results import json_safe

__all__ = ["register", "qv_app", "DEFAULT_STUDY"]

DEFAULT_STUDY = Path(__file__).resolve().parent.parent / "configs" / "quarter_reference.yaml"

qv_app = typer.Typer(no_args_is_help=True, add_completion=False,
                     help="Quarter-vehicle analysis of the inerter's potential (thesis Ch. 4).")

StudyOpt = Annotated[Optional[Path], typer.Option("--study", help="study YAML file (default: quarter_reference)",
                                                  dir_okay=False)]
SetOpt = Annotated[Optional[list[str]], typer.Option(
    "--set", help="quarter parameter name=value (b, m_qv, beta_m, k_s, c_r, k_a, k_r, m_b, k_p, c_p) "
                  "or a study path=value")]
JsonOpt = Annotated[bool, typer.Option("--json", help="print JSON instead of text")]
OutOpt = Annotated[Optional[Path], typer.Option("--out", help="output folder (default: the study's output)",
                                                file_okay=False)]


def _setup(study: Path | None, sets: list[str] | None, where: str):
    """(QuarterSetup, quarter overrides, study) from the study file and ``--set`` items."""
    from .quarter.analysis import QuarterSetup
    from .quarter.model import QV_PARAMS, QuarterError
    from .study import StudyError, load_study
    path = Path(study) if study is not None else DEFAULT_STUDY
    study_sets, overrides = [], {}
    for item in sets or []:
        name, eq, text = item.partition("=")
        name = name.strip()
        if not eq or not name:
            _fail(f"{where}: --set {item!r}: expected name=value, e.g. b=440 or vehicle.c_r=5e4")
        if "." in name:
            study_sets.append(item)
            continue
        if name not in QV_PARAMS:
            _fail(f"{where}: --set {name}: unknown quarter-vehicle parameter; allowed: {', '.join(QV_PARAMS)} "
                  "(or a study path such as vehicle.c_r)")
        try:
            overrides[name] = float(text)
        except ValueError:
            _fail(f"{where}: --set {name}: expected a number, got {text!r}")
    try:
        st = load_study(path, study_sets)
        setup = QuarterSetup.from_study(st)
        setup.values(overrides)                       # validates the overrides
    except StudyError as exc:
        _fail(str(exc))
    except QuarterError as exc:
        _fail(f"{path}: {exc}")
    return setup, overrides, st


def _unit_tag(name: str) -> str:
    from .quarter.model import QV_PARAMS
    from .studyfile import unit_tag as tag
    t = tag(QV_PARAMS[name].unit)
    return f"{name}_{t}" if t else name


def _csv(df, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    df.to_csv(tmp, index=False, float_format="%.8g", na_rep="")
    tmp.replace(path)
    return path


def _echo_json(obj) -> None:
    typer.echo(json.dumps(json_safe(obj), indent=2))


# ---------------------------------------------------------------------------
@qv_app.command("eval")
def eval_cmd(study: Annotated[Optional[Path], typer.Argument(help="study YAML file (default: quarter_reference)",
                                                             dir_okay=False)] = None,
             set_: SetOpt = None, json_out: JsonOpt = False):
    """J1, ΔJ1 (Eq. 4.1), deflection RMS and dissipated powers P_p, P_s (Eq. 4.2-4.3) of one setting."""
    from .quarter.analysis import evaluate_quarter, nominal_j1
    setup, ov, st = _setup(study, set_, "qv eval")
    row = evaluate_quarter(setup, ov).iloc[0].to_dict()
    values = {k: float(v[0]) for k, v in setup.values(ov).items()
              if k in ("m_qv", "m_b", "beta_m", "b", "k_a", "k_s", "k_r", "c_r", "k_p", "c_p")}
    out = {"study": st.name, "airspring": setup.airspring, "layout": st.config.layout, "values": values,
           "J1_nominal_pct_g": nominal_j1(setup), **{k: json_safe(v) for k, v in row.items()}}
    out["stable"] = bool(row["stable"])
    if json_out:
        return _echo_json(out)
    typer.echo(f"{st.name}: quarter vehicle (Fig. 4.1), m_qv {values['m_qv']:.6g} kg, m_b {values['m_b']:.6g} kg, "
               f"b {values['b']:.6g} kg, airspring {setup.airspring}, layout {st.config.layout}")
    if not out["stable"]:
        typer.echo("  UNSTABLE: infeasible setting, no indices")
        return
    for key, label, unit in (("J1_pct_g", "J1 sprung-mass acc.", "%g"), ("J1_nominal_pct_g", "J1 nominal (b = 0)", "%g"),
                             ("dJ1_pct", "dJ1 (Eq. 4.1)", "%"), ("sigmaD_mm", "sigma z_D", "mm"),
                             ("peakD_mm", "gradient peak z_D", "mm"), ("J2_cm", "J2 (peak + 3 sigma)", "cm"),
                             ("sigmaP_mm", "sigma e_p (primary)", "mm"), ("Pp_W", "P_p primary", "W"),
                             ("Ps_W", "P_s secondary", "W"), ("Pin_W", "P_in from the track", "W")):
        typer.echo(f"  {label:<22} {out[key]:>11.4f} {unit}")


def _grid(x: str, y: str, x_range, y_range, where: str):
    from .quarter.analysis import Grid, check_axes, parse_range
    from .quarter.model import QuarterError
    try:
        check_axes(x, y)
        return Grid(x, y, parse_range(x_range, x), parse_range(y_range, y))
    except QuarterError as exc:
        _fail(f"{where}: {exc}")


XArg = Annotated[str, typer.Argument(help="x-axis parameter: m_qv, b, beta_m, k_s, c_r, k_a (or k_r, m_b, k_p, c_p)")]
YArg = Annotated[str, typer.Argument(help="y-axis parameter (as X)")]
XRange = Annotated[Optional[str], typer.Option("--x-range", help="a:b:n, linear (default: the parameter's range, 41)")]
YRange = Annotated[Optional[str], typer.Option("--y-range", help="a:b:n, linear (default: the parameter's range, 41)")]


def _run_map(x, y, x_range, y_range, study, set_, out, powers: bool, where: str):
    from .quarter.analysis import grid_map, grid_optimum
    from .quarter.model import QuarterError
    grid = _grid(x, y, x_range, y_range, where)
    setup, ov, st = _setup(study, set_, where)
    for name in (x, y):
        ov.pop(name, None)
    if {x, y} & {"beta_m", "m_b"}:
        ov.pop("m_b" if "beta_m" in (x, y) else "beta_m", None)
    t0 = time.perf_counter()
    try:
        df = grid_map(setup, grid, ov, powers=powers)
    except QuarterError as exc:
        _fail(f"{where}: {exc}")
    seconds = time.perf_counter() - t0
    opt = grid_optimum(df, grid)
    folder = Path(out) if out is not None else Path(st.output)
    stem = f"{'power' if powers else 'map'}_{x}_{y}"
    cols = {x: _unit_tag(x), y: _unit_tag(y)}
    written = [_csv(df.rename(columns=cols), folder / f"{stem}.csv")]
    from .quarter import plots
    if powers:
        written += plots.plot_power_maps(df, grid, folder / f"{stem}.png", folder / f"{stem}_surface.png")
    else:
        written.append(plots.plot_dj1_map(df, grid, opt, folder / f"{stem}.png"))
    return grid, df, opt, seconds, written


def _report_map(grid, df, opt, seconds, written, json_out, powers: bool):
    summary = {"x": grid.x, "y": grid.y, "points": int(df.shape[0]), "unstable": int((~df["stable"]).sum()),
               "seconds": seconds, "grid_optimum": opt, "files": [str(p) for p in written]}
    if powers:
        ok = df["stable"]
        summary["ranges_W"] = {c: [float(df.loc[ok, c].min()), float(df.loc[ok, c].max())]
                               for c in ("Pp_W", "Ps_W", "Ptot_W")} if ok.any() else {}
    if json_out:
        return _echo_json(summary)
    typer.echo(f"{grid.x} x {grid.y}: {grid.xs.size} x {grid.ys.size} grid in {seconds:.2f} s"
               f" ({summary['unstable']} unstable)")
    if opt:
        typer.echo(f"  grid optimum: {grid.x} = {opt[grid.x]:.6g}, {grid.y} = {opt[grid.y]:.6g}, "
                   f"J1 = {opt['J1_pct_g']:.4f} %g, dJ1 = {opt['dJ1_pct']:.3f} %")
    for key, (lo, hi) in summary.get("ranges_W", {}).items():
        typer.echo(f"  {key:<7} {lo:10.2f} .. {hi:10.2f} W")
    for p in written:
        typer.echo(f"  wrote {p}")


@qv_app.command("map")
def map_cmd(x: XArg, y: YArg, x_range: XRange = None, y_range: YRange = None, study: StudyOpt = None,
            set_: SetOpt = None, out: OutOpt = None, json_out: JsonOpt = False):
    """ΔJ1 over a grid of two parameters (Fig. 4.2 a-e): CSV and contour plot, grid optimum marked."""
    _report_map(*_run_map(x, y, x_range, y_range, study, set_, out, False, "qv map"), json_out, False)


@qv_app.command("power")
def power_cmd(x: XArg, y: YArg, x_range: XRange = None, y_range: YRange = None, study: StudyOpt = None,
              set_: SetOpt = None, out: OutOpt = None, json_out: JsonOpt = False):
    """P_p, P_s and P_p + P_s over a grid (Fig. 4.7-4.10): CSV, contour and surface plots."""
    _report_map(*_run_map(x, y, x_range, y_range, study, set_, out, True, "qv power"), json_out, True)


def _floats(text: str, where: str, key: str) -> list[float]:
    try:
        vals = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        _fail(f"{where}: {key}: expected comma-separated numbers, got {text!r}")
    if not vals:
        _fail(f"{where}: {key}: expected at least one number")
    return vals


@qv_app.command("energy")
def energy_cmd(b: Annotated[str, typer.Option("--b", help="inertances in kg, comma-separated")] = "0,500,2000",
               freqs: Annotated[str, typer.Option("--freqs", help="periodic-input frequencies in Hz")] =
               "0.25,0.5,1,2,5,10,15",
               amplitude_mm: Annotated[float, typer.Option("--amplitude-mm", help="track displacement amplitude "
                                                           "of the periodic input")] = 1.0,
               force_kn: Annotated[float, typer.Option("--force-kN", help="force on the sprung mass (ramp "
                                                       "height and periodic amplitude)")] = 5.0,
               rise_s: Annotated[float, typer.Option("--rise-s", help="rise time of the force ramp")] = 0.1,
               study: StudyOpt = None, set_: SetOpt = None, out: OutOpt = None, json_out: JsonOpt = False):
    """Kinetic energy of the sprung mass (Section 4.3): U_1 vs dU_1/dt (Fig. 4.4-4.5), U_1 vs U_b (Fig. 4.6)."""
    from .quarter import energy, plots
    where = "qv energy"
    bs = _floats(b, where, "--b")
    fs = _floats(freqs, where, "--freqs")
    if any(v < 0 for v in bs):
        _fail(f"{where}: --b: inertances must be >= 0")
    if any(f <= 0 for f in fs):
        _fail(f"{where}: --freqs: frequencies must be > 0")
    for key, v in (("--amplitude-mm", amplitude_mm), ("--force-kN", force_kn), ("--rise-s", rise_s)):
        if not (math.isfinite(v) and v > 0):
            _fail(f"{where}: {key}: must be > 0, got {v:g}")
    setup, ov, st = _setup(study, set_, where)
    ov.pop("b", None)
    det = energy.deterministic(setup, bs, force=1e3 * force_kn, rise=rise_s, overrides=ov)
    curves, summary = energy.periodic(setup, bs, fs, amplitude=1e-3 * amplitude_mm, force=1e3 * force_kn,
                                      overrides=ov)
    folder = Path(out) if out is not None else Path(st.output)
    written = [_csv(det, folder / "energy_deterministic.csv"), _csv(curves, folder / "energy_periodic.csv"),
               _csv(summary, folder / "energy_periodic_summary.csv"),
               plots.plot_deterministic(det, folder / "energy_deterministic.png"),
               *plots.plot_periodic(curves, folder / "energy_periodic.png")]
    peaks = (det.groupby(["input", "b_kg"])[["U1_J", "dU1_W", "Ub_J"]].max().reset_index())
    res = {"b_kg": bs, "freqs_Hz": fs, "deterministic_peaks": peaks.to_dict(orient="records"),
           "periodic": summary.to_dict(orient="records"), "files": [str(p) for p in written]}
    if json_out:
        return _echo_json(res)
    typer.echo("deterministic inputs: peak U_1, dU_1/dt, U_b")
    for r in res["deterministic_peaks"]:
        typer.echo(f"  {r['input']:<6} b = {r['b_kg']:8.6g} kg: U_1 {r['U1_J']:10.4g} J, "
                   f"dU_1/dt {r['dU1_W']:10.4g} W, U_b {r['Ub_J']:10.4g} J")
    typer.echo("periodic inputs: period-mean U_1 and U_b (track input)")
    for r in res["periodic"]:
        if r["input"] == "track":
            typer.echo(f"  b = {r['b_kg']:8.6g} kg, {r['f_Hz']:6.3g} Hz: U_1 {r['U1_mean_J']:10.4g} J, "
                       f"U_b {r['Ub_mean_J']:10.4g} J")
    for p in written:
        typer.echo(f"  wrote {p}")


@qv_app.command("optimise")
def optimise_cmd(free: Annotated[str, typer.Option("--free", help="free parameters, comma-separated")] = "b",
                 bounds: Annotated[Optional[list[str]], typer.Option("--bounds", help="name=min:max (default: "
                                                                     "the parameter's map range)")] = None,
                 study: StudyOpt = None, set_: SetOpt = None, json_out: JsonOpt = False):
    """Bounded deterministic minimum of J1 over the free parameters (SciPy); reports the optimum and ΔJ1."""
    from .quarter.analysis import optimise
    from .quarter.model import QuarterError
    where = "qv optimise"
    names = [n.strip() for n in free.split(",") if n.strip()]
    bnd = {}
    for item in bounds or []:
        name, eq, text = item.partition("=")
        parts = text.split(":")
        try:
            if not eq or len(parts) != 2:
                raise ValueError
            bnd[name.strip()] = (float(parts[0]), float(parts[1]))
        except ValueError:
            _fail(f"{where}: --bounds {item!r}: expected name=min:max, e.g. b=0:5000")
    setup, ov, st = _setup(study, set_, where)
    for n in names:
        ov.pop(n, None)
    if "beta_m" in names:
        ov.pop("m_b", None)
    t0 = time.perf_counter()
    try:
        res = optimise(setup, names, bnd, ov)
    except QuarterError as exc:
        _fail(f"{where}: {exc}")
    res["seconds"] = time.perf_counter() - t0
    res["study"] = st.name
    if json_out:
        return _echo_json(res)
    opt = ", ".join(f"{k} = {v:.6g} {_unit(k)}" for k, v in res["optimum"].items())
    typer.echo(f"{st.name}: minimum of J1 over {', '.join(names)}: {opt}")
    typer.echo(f"  J1 = {res['J1_pct_g']:.4f} %g (nominal, b = 0: {res['J1_nominal_pct_g']:.4f} %g), "
               f"dJ1 = {res['dJ1_pct']:.3f} %")
    if res["at_bound"]:
        typer.echo(f"  at a bound: {', '.join(res['at_bound'])} (widen --bounds to look further)")
    if not res["converged"]:
        typer.echo("  warning: L-BFGS-B did not report convergence")


def _unit(name: str) -> str:
    from .quarter.model import QV_PARAMS
    u = QV_PARAMS[name].unit
    return "" if u == "-" else u


def register(app) -> None:
    """Add the ``qv`` command group to the typer app."""
    app.add_typer(qv_app, name="qv")
