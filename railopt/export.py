"""One design out of the tool: ``design.json``, ``design.mat`` and ``design.py``.

A design chosen from a results folder (a criterion pick I/II/III, the passive
optimum, or a row of ``front.csv``) is written as

* the passive secondary at one bogie: the network strings (airspring, layout and
  the two in parallel), every element value with its unit, and the admittance
  ``Y(s) = F / (relative velocity)`` as numerator and denominator coefficients,
  highest power first (MATLAB ``tf`` / ``control.tf`` order);
* the controller block as a state space with named inputs (plant outputs) and
  outputs (commanded forces ``Fc1, Fc2``); for the LQG strategy also the
  regulator gain K (``F_c = -K [x; x_id]``, Eq. 5.12) and the estimator gain L
  (Eq. 5.13-5.15), which exist nowhere else;
* the actuator block (``Fc_in -> Fa``) and its parameters;
* the plant (vehicle with its passive secondary, inputs ``vw1..4, Fu1, Fu2``)
  and the closed loop of the vehicle (inputs ``vw1..4``) with named states,
  inputs and outputs and the unit of every signal;
* the indices of the design as stored in the results folder.

Every state space is ``x' = A x + B u, y = C x + D u`` in SI units.
``design.mat`` holds the same content as MATLAB structs (``scipy.io.savemat``);
``design.py`` rebuilds python-control ``StateSpace`` and ``TransferFunction``
objects from ``design.json`` and needs only numpy and python-control.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd
import yaml

from . import results as rs
from .optimize import criteria as _criteria
from .controllers import ACTUATORS, LQG_MEASUREMENTS, STRATEGIES, lqg_design
from .linear import SSBatch
from .networks import admittance_poly, parse_network
from .study import Study, StudyError, parse_study
from .system import IDEAL_ACTUATOR, build, build_plant, secondary_network
from .vehicle import AIRSPRINGS

__all__ = ["ExportError", "Design", "load_design", "design_record", "write_design", "pick_row",
           "signal_unit", "ss_record", "ss_from_record", "DESIGN_PY", "FORMAT_VERSION", "ROW_OFFSET"]

FORMAT_VERSION = 1

#: number of the first design row of front.csv in the ``front_rows`` column of criteria.csv (and in ``--pick ROW``)
ROW_OFFSET = int(getattr(_criteria, "ROW_OFFSET", 0))


class ExportError(ValueError):
    """A results folder or pick that cannot be exported (one-line message)."""


@dataclass(frozen=True)
class Design:
    """A study with the values of one chosen design."""

    study: Study
    values: dict[str, np.ndarray]      # flat design values, arrays of length 1
    label: str                         # what was picked, in words
    indices: dict[str, Any]            # index columns of the picked row (edge units)
    params: dict[str, float]           # free parameters of the pick (column name -> value)


# ----------------------------------------------------------------------------- the pick

def _read_csv(path: Path) -> pd.DataFrame:
    if not path.is_file():
        raise ExportError(f"{path}: not found (run `railopt run` on the study first)")
    return pd.read_csv(path)


def pick_row(results_dir: Path, pick: str) -> tuple[pd.Series, str]:
    """The row of ``criteria.csv`` or ``front.csv`` that ``pick`` names, and a label.

    ``pick`` is a criterion (``I``, ``II``, ``III``, ``optimum``), where a
    ``refined`` row of that criterion is preferred to the front pick when
    ``criteria.csv`` has one (its ``method`` column), or a row number of
    ``front.csv`` as the ``front_rows`` column of ``criteria.csv`` numbers
    them (:data:`ROW_OFFSET`: the number of the first design row).
    """
    results_dir = Path(results_dir)
    if pick.strip().isdigit():
        front = _read_csv(results_dir / "front.csv")
        i = int(pick) - ROW_OFFSET
        first, last = ROW_OFFSET, len(front) - 1 + ROW_OFFSET
        if not 0 <= i < len(front):
            raise ExportError(f"{results_dir / 'front.csv'}: --pick {pick}: the front has rows {first}..{last} "
                              f"(numbered as in criteria.csv front_rows: the first design is row {first})")
        return front.iloc[i], f"front.csv row {pick} (first design = row {first})"
    crit = _read_csv(results_dir / "criteria.csv")
    names = [str(c) for c in crit["criterion"]]
    allowed = sorted({n for n in names if n != "-"})
    rows = crit[[n == pick for n in names]]
    if rows.empty:
        raise ExportError(f"{results_dir / 'criteria.csv'}: --pick {pick}: no such criterion; allowed: "
                          f"{', '.join(allowed + [f'a front.csv row number (first design = {ROW_OFFSET})'])}")
    met = rows[rows["met"].astype(str).str.lower().isin(("true", "1"))]
    if met.empty:
        note = str(rows.iloc[0].get("note", "") or "")
        raise ExportError(f"{results_dir / 'criteria.csv'}: criterion {pick} is not met ({note})")
    methods = met["method"].astype(str)
    refined = met[methods.str.contains("refined")]
    row = (refined if len(refined) else met).iloc[0]
    return row, f"criterion {pick} ({row['method']})"


def _study_of(results_dir: Path) -> Study:
    path = results_dir / "study.resolved.yaml"
    if not path.is_file():
        raise ExportError(f"{path}: not found; is {results_dir} a results folder of `railopt run`?")
    try:
        return parse_study(yaml.safe_load(path.read_text()), path)
    except StudyError as exc:
        raise ExportError(str(exc)) from None


def load_design(results_dir: str | Path, pick: str) -> Design:
    """The study of ``results_dir`` with the free parameters of the picked row (see :func:`pick_row`)."""
    results_dir = Path(results_dir)
    study = _study_of(results_dir)
    if study.kind != "vertical":
        raise ExportError(f"{results_dir}: export writes vertical (side-view) studies; this one is {study.kind}")
    row, label = pick_row(results_dir, pick)
    missing = [f.column for f in study.free if f.column not in row.index]
    if missing:
        raise ExportError(f"{results_dir}: the picked row has no column {', '.join(missing)}")
    X = np.array([[float(row[f.column]) for f in study.free]]) if study.free else None
    if X is not None and not np.all(np.isfinite(X)):
        raise ExportError(f"{results_dir}: {label} has no parameter values")
    values = study.design_values(X)
    params = {f.column: float(row[f.column]) for f in study.free}
    skip = set(params) | {"criterion", "pick", "target_column", "target", "tolerance", "minimised", "met", "method",
                          "front_rows", "note", "stable"}
    indices = {str(k): rs.json_safe(v.item() if hasattr(v, "item") else v) for k, v in row.items() if k not in skip}
    return Design(study, values, label, indices, params)


# ----------------------------------------------------------------------------- records

_FORCES = ("F", "Fk", "Fs", "Fc", "Fa", "Fu", "F_net", "Fc_in")


def signal_unit(name: str) -> str:
    """SI unit of a named signal or state of the vehicle model (``-`` for internal realisation states)."""
    base = name.split(":", 1)[-1]
    if base.startswith(("acc_", "zDddot")):
        return "m/s^2"
    if base.startswith("beta") and base.endswith("_dot"):
        return "rad/s"
    if base.startswith(("vel_", "zDdot", "epdot", "vw")) or base.endswith("_dot"):
        return "m/s"
    if base.startswith(("zD", "ep")) and base[-1].isdigit():
        return "m"
    if base.startswith("z_") or base.startswith("xid"):
        return "m" if base.startswith("z_") else "m s"
    if base.startswith("beta"):
        return "rad"
    if any(base.rstrip("0123456789") == f for f in _FORCES):
        return "N"
    return "-"


def ss_record(sys: SSBatch, k: int = 0, description: str = "") -> dict:
    """One system of a batch as plain lists with its signal names and units."""
    A, B, C, D = (np.asarray(M[k], float) for M in (sys.A, sys.B, sys.C, sys.D))
    return {"description": description, "n_states": A.shape[0], "n_inputs": B.shape[1], "n_outputs": C.shape[0],
            "states": list(sys.states), "inputs": list(sys.inputs), "outputs": list(sys.outputs),
            "units": {"states": [signal_unit(s) for s in sys.states], "inputs": [signal_unit(s) for s in sys.inputs],
                      "outputs": [signal_unit(s) for s in sys.outputs]},
            "A": A.tolist(), "B": B.tolist(), "C": C.tolist(), "D": D.tolist()}


def ss_from_record(rec: Mapping) -> SSBatch:
    """Inverse of :func:`ss_record` (a batch of one)."""
    n, m, p = int(rec["n_states"]), int(rec["n_inputs"]), int(rec["n_outputs"])
    mats = [np.asarray(rec[key], float).reshape(shape) for key, shape in
            (("A", (n, n)), ("B", (n, m)), ("C", (p, n)), ("D", (p, m)))]
    return SSBatch.from_arrays(*mats, states=rec["states"], inputs=rec["inputs"], outputs=rec["outputs"])


def _network_record(text: str | None, values: Mapping[str, np.ndarray], units: Mapping[str, str]) -> dict | None:
    """Network string, element values with units and the admittance coefficients (highest power first)."""
    if not text:
        return None
    tree = parse_network(text)
    num, den = admittance_poly(tree, values)
    lead = den[0, -1]
    num, den = num / lead, den / lead          # monic denominator
    return {"network": str(text),
            "elements": {nm: {"value": float(np.asarray(values[nm]).ravel()[0]), "unit": units.get(nm, "")}
                         for nm in tree.names()},
            "admittance": {"meaning": "Y(s) = force / relative velocity (N s/m), coefficients highest power first, "
                                      "denominator monic",
                           "num": num[0, ::-1].tolist(), "den": den[0, ::-1].tolist()}}


def _param_block(study: Study, specs) -> dict:
    return {p.name: {"value": float(study.values[p.name]) if p.name in study.values else None,
                     "unit": p.unit, "doc": p.doc} for p in specs}


def _lqg_gains(values: Mapping[str, np.ndarray], plant: SSBatch, study: Study) -> dict:
    """Regulator and estimator gains of the design (the arguments :func:`railopt.controllers.lqg_block` uses)."""
    v = {k: float(np.asarray(values[k]).ravel()[0]) for k in ("rho", "acc_max", "xid_max", "sigma_Fc_max",
                                                                "meas_noise")}
    track = study.config.track
    p_noise = (2 * np.pi) ** 2 * track.Omega * track.V
    K, L = lqg_design(plant, 0, v["rho"], v["acc_max"], v["xid_max"], v["sigma_Fc_max"], p_noise, v["meas_noise"])
    return {"K": {"meaning": "regulator gain, F_c = -K [x; x_id] (Eq. 5.12)", "rows": ["Fc1", "Fc2"],
                  "columns": list(plant.states) + ["x_id1", "x_id2"], "value": np.asarray(K).tolist()},
            "L": {"meaning": "Kalman estimator gain, x_hat' = A x_hat + B_u F_c + L (y_m - C_m x_hat - D_mu F_c) "
                             "(Eq. 5.13-5.15)",
                  "rows": list(plant.states), "columns": list(LQG_MEASUREMENTS), "value": np.asarray(L).tolist()},
            "process_noise_intensity": p_noise}


def design_record(design: Design) -> dict:
    """Everything ``design.json`` holds (see the module docstring)."""
    study, values = design.study, design.values
    cfg = study.config
    units = dict(study.units)
    plant, _ = build_plant(values, cfg)
    strat = STRATEGIES[cfg.strategy]
    ctrl = strat.build(values, plant, cfg.track) if strat.build else None
    aspec = ACTUATORS[cfg.actuator]
    act = aspec.build(values, plant, cfg.track) if aspec.build else None
    if act is None:
        act = IDEAL_ACTUATOR
    cl = build(values, cfg)
    stable = bool(np.all(np.linalg.eigvals(cl.sys.A[0]).real < 0))
    controller = None
    if ctrl is not None:
        controller = {"strategy": cfg.strategy, "doc": strat.doc, "parameters": _param_block(study, strat.params),
                      "linear": strat.linear,
                      "wiring": "each input is the plant output of the same name; outputs are the commanded forces",
                      "state_space": ss_record(ctrl, 0, "controller: plant outputs -> Fc1, Fc2")}
        if not strat.linear:
            controller["note"] = "the linear part only; the nonlinear term is evaluated by time-domain simulation"
        if cfg.strategy == "lqg":
            controller["gains"] = _lqg_gains(values, plant, study)
    layout_params = [nm for nm in (parse_network(cfg.layout_network).names() if cfg.layout_network else [])]
    return {
        "format": "railopt design", "format_version": FORMAT_VERSION,
        "study": study.name, "source": design.label,
        "conventions": "SI units; x' = A x + B u, y = C x + D u; positive force pushes the body up and the bogie "
                       "down; z_D = z_b - (z_v +/- l_v beta_v)",
        "layout": cfg.layout, "strategy": cfg.strategy, "actuator": cfg.actuator, "airspring": cfg.airspring,
        "free_parameters": {f.path: {"value": float(np.asarray(values[f.key]).ravel()[0]), "unit": f.unit,
                                     "min": f.lo, "max": f.hi, "scale": "log" if f.log else "linear"}
                            for f in study.free},
        "values": {k: {"value": float(np.asarray(v).ravel()[0]), "unit": units.get(k, "")}
                   for k, v in values.items()},
        "track": {"Omega": cfg.track.Omega, "V": cfg.track.V, "eps": cfg.track.eps,
                  "units": {"Omega": "m", "V": "m/s", "eps": "s"}},
        "secondary": {"per_bogie": True,
                      "airspring": _network_record(AIRSPRINGS[cfg.airspring], values, units),
                      "layout": _network_record(cfg.layout_network, values, units),
                      "total": _network_record(str(secondary_network(cfg)), values, units),
                      "layout_parameters": layout_params},
        "controller": controller,
        "actuator_block": {"type": cfg.actuator, "doc": aspec.doc, "parameters": _param_block(study, aspec.params),
                           "state_space": ss_record(act, 0, "actuator: Fc_in1, Fc_in2 (commanded) -> Fa1, Fa2 "
                                                            "(applied)")},
        "plant": ss_record(plant, 0, "vehicle with its passive secondary: track velocities vw1..4 and actuator "
                                     "forces Fu1, Fu2 -> measurements"),
        "closed_loop": {**ss_record(cl.sys, 0, "vehicle + secondary + controller + actuator: track velocities "
                                              "vw1..4 (wheelsets 1..4, delayed copies of one track) -> outputs"),
                        "stable": stable},
        "indices": design.indices,
    }


def _mat_ss(rec: Mapping) -> dict:
    n, m, p = rec["n_states"], rec["n_inputs"], rec["n_outputs"]
    out = {key: np.asarray(rec[key], float).reshape(shape)
           for key, shape in (("A", (n, n)), ("B", (n, m)), ("C", (p, n)), ("D", (p, m)))}
    for key in ("states", "inputs", "outputs"):
        out[key] = np.array(rec[key], dtype=object).reshape(-1, 1)
    return out


def _mat_network(rec: Mapping | None) -> dict:
    if rec is None:
        return {}
    return {"network": rec["network"], "num": np.asarray(rec["admittance"]["num"], float)[None, :],
            "den": np.asarray(rec["admittance"]["den"], float)[None, :],
            "elements": np.array(list(rec["elements"]), dtype=object).reshape(-1, 1),
            "element_values": np.array([e["value"] for e in rec["elements"].values()], float)}


def mat_dict(rec: Mapping) -> dict:
    """The ``design.mat`` variables (MATLAB structs and cell arrays of names)."""
    out = {"study": rec["study"], "source": rec["source"], "layout": rec["layout"], "strategy": rec["strategy"],
           "actuator": rec["actuator"],
           "values": {k.replace(":", "_"): v["value"] for k, v in rec["values"].items()},
           "plant": _mat_ss(rec["plant"]), "closed_loop": _mat_ss(rec["closed_loop"]),
           "actuator_ss": _mat_ss(rec["actuator_block"]["state_space"]),
           "secondary": {k: _mat_network(rec["secondary"][k]) for k in ("airspring", "layout", "total")
                         if rec["secondary"][k] is not None},
           "indices": {k: (np.nan if v is None else v) for k, v in rec["indices"].items()
                       if isinstance(v, (int, float)) or v is None}}
    if rec["controller"] is not None:
        out["controller"] = _mat_ss(rec["controller"]["state_space"])
        gains = rec["controller"].get("gains")
        if gains:
            out["lqg_K"] = np.asarray(gains["K"]["value"], float)
            out["lqg_L"] = np.asarray(gains["L"]["value"], float)
    return out


DESIGN_PY = '''"""python-control objects of the railopt design in design.json (written by `railopt export`).

    python design.py            # prints a summary
    from design import load; d = load()   # d["closed_loop"], d["controller"], d["admittance"]["total"], ...

Needs numpy and python-control only.  State spaces: x' = A x + B u, y = C x + D u in SI units.
"""
import json
from pathlib import Path

import control
import numpy as np

HERE = Path(__file__).resolve().parent


def state_space(rec):
    """control.StateSpace with the named states, inputs and outputs of a design.json record."""
    n, m, p = rec["n_states"], rec["n_inputs"], rec["n_outputs"]
    A = np.asarray(rec["A"], float).reshape(n, n)
    B = np.asarray(rec["B"], float).reshape(n, m)
    C = np.asarray(rec["C"], float).reshape(p, n)
    D = np.asarray(rec["D"], float).reshape(p, m)
    return control.ss(A, B, C, D, states=rec["states"] or None, inputs=rec["inputs"], outputs=rec["outputs"])


def admittance(rec):
    """control.TransferFunction Y(s) = force / relative velocity of a network record."""
    return control.tf(rec["admittance"]["num"], rec["admittance"]["den"])


def load(path=HERE / "design.json"):
    d = json.loads(Path(path).read_text())
    out = {"record": d, "plant": state_space(d["plant"]), "closed_loop": state_space(d["closed_loop"]),
           "actuator": state_space(d["actuator_block"]["state_space"]),
           "admittance": {k: admittance(v) for k, v in d["secondary"].items()
                          if isinstance(v, dict) and "admittance" in v}}
    ctrl = d["controller"]
    out["controller"] = state_space(ctrl["state_space"]) if ctrl else None
    if ctrl and ctrl.get("gains"):
        out["K"] = np.asarray(ctrl["gains"]["K"]["value"], float)
        out["L"] = np.asarray(ctrl["gains"]["L"]["value"], float)
    return out


if __name__ == "__main__":
    d = load()
    r = d["record"]
    print(f"{r['study']}: {r['source']}; layout {r['layout']}, strategy {r['strategy']}, actuator {r['actuator']}")
    print(f"closed loop: {r['closed_loop']['n_states']} states, inputs {r['closed_loop']['inputs']}")
    for name, Y in d["admittance"].items():
        print(f"admittance ({name}): {r['secondary'][name]['network']}")
    if d["controller"] is not None:
        print(f"controller: inputs {list(d['controller'].input_labels)} -> {list(d['controller'].output_labels)}")
'''


def write_design(design: Design, out_dir: str | Path) -> list[Path]:
    """Write ``design.json``, ``design.mat`` and ``design.py`` into ``out_dir`` (atomically)."""
    import io

    import scipy.io

    out_dir = Path(out_dir)
    rec = design_record(design)
    paths = [rs.write_text(out_dir / "design.json", json.dumps(rs.json_safe(rec), indent=1) + "\n")]
    buf = io.BytesIO()
    scipy.io.savemat(buf, mat_dict(rec), long_field_names=True, do_compression=True, oned_as="row")
    paths.append(rs.atomic_write(out_dir / "design.mat", buf.getvalue()))
    paths.append(rs.write_text(out_dir / "design.py", DESIGN_PY))
    return paths
