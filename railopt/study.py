"""Vertical study files: YAML in, a validated frozen :class:`Study` out (reference: ``docs/STUDY.md``).

Validation happens here, at the boundary, and nowhere below (the pieces
shared with lateral studies are in :mod:`railopt.studyfile`).  Every problem
is reported as one line naming the file, the key and what is allowed::

    configs/x.yaml: layout.type: unknown layout 'S9'; allowed: S0, S1, ..., custom

A study file::

    name: passive_s2                 # default: the file name
    vehicle: {base: reference, airspring: nishimura, c_r: 9.6e4}
    layout: {type: S2, c1: 3.0e4, b1: 2000}
    strategy: {type: passive}
    actuator: {type: ideal}
    track: {Omega: 1.1e-7, V: 55, eps: 0.008, gradient: {accel: 0.4, duration: 1.0}}
    free: {layout.c1: [1.0e3, 1.0e6], layout.b1: {min: 10, max: 1.0e5, scale: log}}
    # [a, b] is short for {min: a, max: b, scale: log} (log: every design parameter's default scale)
    objectives: [J1sup]
    optimizer: {algorithm: ga, pop: 40, gens: 30}
    seed: 1
    output: results/passive_s2
"""
from __future__ import annotations

import copy
import os
import warnings
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from . import envelope as _envelope
from .vocabulary import COMFORT_GROUPS, comfort_columns, comfort_groups_for
from .controllers import ACTUATORS, STRATEGIES
from .distributed import AddressError, parse_address
from .errors import StudyWarning
from .networks import LAYOUTS, ParamSpec, parse_network
from .studyfile import (ALGORITHMS, CONFIG_DIR, CUSTOM_ELEMENTS, MAX_GENS, MAX_POP, OPTIMIZER_KEYS,  # noqa: F401
                        TOP_KEYS, TRACK_ENVELOPE, VEHICLE_DIR, FreeParam, Optimizer, Study, StudyError,
                        check_envelope, check_resources, custom_specs, free_param, layout_specs, name_of,
                        parse_constraints, parse_optimizer, parse_seed_output, read_vehicle, show, study_name)
from .studyfile import mapping as _mapping
from .studyfile import num as _num
from .studyfile import read_yaml as _read_yaml
from .studyfile import unknown as _unknown
from .system import Config
from .track import Track
from .vehicle import AIRSPRINGS, VEHICLE_KEYS
from .vocabulary import CONSTRAINT_COLUMNS, OBJECTIVES

__all__ = ["Study", "StudyError", "StudyWarning", "FreeParam", "Optimizer", "load_study", "parse_study", "apply_sets",
           "OBJECTIVES", "VEHICLE_DIR", "CONFIG_DIR", "with_overrides", "parse_constraints", "parse_reference",
           "CONSTRAINT_COLUMNS", "REFERENCE_KEYS", "DASK_FROM_STUDY", "REFERENCE_SUFFIXES", "random_designs"]

TRACK_KEYS = {"Omega": "m", "V": "m/s", "eps": "s", "gradient": None, "spectrum": None, "level": None,
              "class": None, "file": None, "order": None, "units": None,
              "fit": None}          # fit: written by the resolved study of a measured spectrum (recomputed on reading)
GRADIENT_KEYS = {"accel": "m/s^2", "duration": "s", "start": "s", "t_end": "s", "dt_max": "s"}
# masses, inertias, lengths and stiffnesses must be > 0; dampings may be 0
_ZERO_OK = {"c_r", "c_g", "c_p", "c_b1"}


def _vehicle(file, raw: dict) -> tuple[dict, str, dict]:
    airspring = raw.pop("airspring", "nishimura")
    name_of(file, "vehicle.airspring", airspring, AIRSPRINGS, "airspring")
    out, base = read_vehicle(file, raw, VEHICLE_KEYS, _ZERO_OK, "reference", extra_keys=("airspring",))
    return out, airspring, {"base": base, "airspring": airspring, **out}


def _params(file, section: str, raw: dict, specs: tuple[ParamSpec, ...], vehicle: dict) -> dict:
    names = [p.name for p in specs]
    _unknown(file, section, raw, ("type",) + tuple(names) if section != "layout" else ("type", "network") + tuple(names))
    out = {}
    for p in specs:
        if p.name in raw:
            out[p.name] = _num(file, f"{section}.{p.name}", raw[p.name], positive=p.log, nonneg=True)
            check_envelope(file, f"{section}.{p.name}", p.name, p.unit, out[p.name])
        else:
            out[p.name] = float(vehicle[p.default]) if isinstance(p.default, str) else float(p.default)
    return out


def _typed_section(file, section: str, data: Mapping, registry: Mapping, default: str, vehicle: dict):
    """``strategy:`` or ``actuator:``: its ``type`` (one of ``registry``), spec and parameter values."""
    raw = _mapping(file, section, data.get(section, {"type": default}))
    kind = name_of(file, f"{section}.type", raw.get("type", default), registry, section)
    spec = registry[kind]
    return kind, spec, _params(file, section, raw, spec.params, vehicle)


def parse_study(data: Mapping, file: str | Path = "<study>") -> Study:
    """Validate a study mapping (already read from YAML)."""
    data = copy.deepcopy(dict(data))
    _unknown(file, "", data, TOP_KEYS)
    kind = data.get("kind", "vertical")
    if kind == "lateral":
        try:
            from .lateral.study import parse_lateral_study
        except ImportError:
            raise StudyError(file, "kind", "lateral studies are not available in this build") from None
        return parse_lateral_study(data, file)
    name_of(file, "kind", kind, ("vertical", "lateral"), "kind")
    name = study_name(file, data)
    vraw = _mapping(file, "vehicle", data.get("vehicle"))
    vehicle, airspring, vres = _vehicle(file, vraw)
    units = {k: u for k, (u, _) in VEHICLE_KEYS.items()}
    # layout
    lraw = _mapping(file, "layout", data.get("layout", {"type": "S0"}))
    ltype, lspecs, network = layout_specs(file, lraw, LAYOUTS, "S0", VEHICLE_KEYS)
    layout = _params(file, "layout", lraw, lspecs, vehicle)
    units.update({p.name: p.unit for p in lspecs})
    # strategy and actuator
    stype, sspec, strategy = _typed_section(file, "strategy", data, STRATEGIES, "passive", vehicle)
    atype, aspec, actuator = _typed_section(file, "actuator", data, ACTUATORS, "ideal", vehicle)
    if ltype == "custom":
        for p in lspecs:
            for section, spec, t in (("strategy", sspec.params, stype), ("actuator", aspec.params, atype)):
                if any(q.name == p.name for q in spec):
                    raise StudyError(file, "layout.network", f"element name {p.name!r} clashes with the {section} "
                                     f"parameter {section}.{p.name} ({t}); rename the element")
    units.update({p.name: p.unit for p in sspec.params + aspec.params})
    # track
    traw = _mapping(file, "track", data.get("track"))
    _unknown(file, "track", traw, tuple(TRACK_KEYS))
    graw = _mapping(file, "track.gradient", traw.get("gradient"))
    _unknown(file, "track.gradient", graw, tuple(GRADIENT_KEYS))
    d = Track()

    def tv(key, raw_, default, **kw):
        where = f"track.{key}" if key in TRACK_KEYS else f"track.gradient.{key}"
        v = _num(file, where, raw_.get(key, default), **kw)
        unit, lo, hi = TRACK_ENVELOPE[key]
        if not lo <= v <= hi:
            raise StudyError(file, where, f"{v:g} {unit} is outside the physical range [{lo:g}, {hi:g}] {unit}")
        return v

    def terr(key, msg):
        raise StudyError(file, key, msg)
    spectrum, spec_resolved = _envelope.parse_spectrum(file, traw, terr)
    track = Track(
        Omega=tv("Omega", traw, d.Omega, positive=True), V=tv("V", traw, d.V, positive=True),
        eps=tv("eps", traw, d.eps, positive=True),
        grad_accel=tv("accel", graw, d.grad_accel, nonneg=True),
        grad_duration=tv("duration", graw, d.grad_duration, positive=True),
        grad_start=tv("start", graw, d.grad_start, nonneg=True),
        t_end=tv("t_end", graw, d.t_end, positive=True),
        dt_max=tv("dt_max", graw, d.dt_max, positive=True),
        spectrum=spectrum,
    )
    if track.t_end <= track.grad_start + track.grad_duration:
        raise StudyError(file, "track.gradient.t_end", f"must be longer than start + duration "
                         f"({track.grad_start + track.grad_duration:g} s), got {track.t_end:g}")
    # values: vehicle, then layout, strategy, actuator (a layout may override a device value, e.g. c_b1)
    values = {**vehicle, **layout, **strategy, **actuator}
    sections = {"vehicle": set(VEHICLE_KEYS), "layout": set(layout), "strategy": set(strategy),
                "actuator": set(actuator)}
    # free parameters
    fraw = _mapping(file, "free", data.get("free"))
    free = []
    for path, spec in fraw.items():
        sec, _, key = str(path).partition(".")
        if sec not in sections or key not in sections[sec]:
            allowed = [f"{s}.{k}" for s in ("layout", "strategy", "actuator") for k in sorted(sections[s])]
            raise StudyError(file, f"free.{path}", f"not a parameter of this study; allowed: {', '.join(allowed) or 'none'}"
                             " (or vehicle.<key>)")
        pspec = next((p for p in tuple(lspecs) + sspec.params + aspec.params if p.name == key and sec != "vehicle"),
                     None)
        free.append(free_param(file, path, key, spec, pspec, units.get(key, "-")))
    # objectives
    default_obj = ["J1sup"] if stype == "passive" else ["J1sup", "J3", "J2"]
    objectives = data.get("objectives", default_obj)
    if isinstance(objectives, str):
        objectives = [objectives]
    if not isinstance(objectives, list) or not objectives:
        raise StudyError(file, "objectives", f"expected a list; allowed: {', '.join(OBJECTIVES)}")
    for o in objectives:
        name_of(file, "objectives", o, OBJECTIVES, "objective")
    if len(set(objectives)) != len(objectives):
        raise StudyError(file, "objectives", "an objective is named twice")
    # optimizer
    optimizer, opt_resolved = parse_optimizer(file, _mapping(file, "optimizer", data.get("optimizer")),
                                              len(objectives))
    check_resources(file, track, optimizer.pop, optimizer.gens, len(lspecs) if ltype == "custom" else 0)
    seed, output = parse_seed_output(file, data, name)
    constraints = parse_constraints(file, data.get("constraints"))
    reference = parse_reference(file, data.get("reference"))
    criteria = parse_criteria(file, data.get("criteria"))
    scenarios = _envelope.parse_scenarios(file, data.get("scenarios"), terr)
    comfort = _comfort_groups(file, data.get("comfort"), [OBJECTIVES[o] for o in objectives] + list(constraints))
    if not sspec.linear and (spectrum is not None or comfort):
        raise StudyError(file, "track.spectrum" if spectrum is not None else "comfort",
                         f"the nonlinear strategy {stype} is evaluated in the time domain on the thesis track "
                         "with the unweighted indices only")
    config = Config(layout=ltype, network=network, airspring=airspring, strategy=stype, actuator=atype, track=track,
                    comfort=comfort)
    resolved = {
        "name": name, "kind": "vertical", "description": data.get("description", ""),
        "vehicle": vres,
        "layout": {"type": ltype, **({"network": network} if network else {}), **layout},
        "strategy": {"type": stype, **strategy}, "actuator": {"type": atype, **actuator},
        "track": {**({"Omega": track.Omega, "eps": track.eps} if spectrum is None else {}), "V": track.V,
                  **spec_resolved,
                  "gradient": {"accel": track.grad_accel, "duration": track.grad_duration,
                               "start": track.grad_start, "t_end": track.t_end, "dt_max": track.dt_max}},
        "free": {f.path: {"min": f.lo, "max": f.hi, "scale": "log" if f.log else "linear"} for f in free},
        "objectives": list(objectives), "constraints": constraints, "reference": reference,
        "optimizer": opt_resolved,
        "seed": seed, "output": output, "criteria": [dict(c) for c in criteria],
        **({"comfort": list(comfort)} if comfort else {}),
        **({"scenarios": {"speeds": list(scenarios.speeds), "loads": dict(scenarios.loads),
                          "aggregate": scenarios.aggregate}} if scenarios else {}),
    }
    # warned only once the whole file is valid (an error stays the one line printed)
    if ltype == "custom" and any(p.name not in lraw for p in lspecs):
        warnings.warn(StudyWarning(f"{file}: layout: no value for " + ", ".join(
            f"{p.name} (default {layout[p.name]:g} {p.unit})" for p in lspecs if p.name not in lraw)))
    return Study(name, str(file), config, values, units, tuple(free), tuple(objectives), optimizer, seed, output,
                 resolved, "vertical", str(data.get("description", "")), constraints, reference, scenarios,
                 criteria)


def _comfort_groups(file, raw, columns) -> tuple[str, ...]:
    """Ride-comfort index groups: those the objectives and constraints use, plus ``comfort: [Wb, NMV, ...]``."""
    if raw is None:
        raw = []
    if isinstance(raw, str):
        raw = [raw]
    if not isinstance(raw, list):
        raise StudyError(file, "comfort", f"expected a list; allowed: {', '.join(COMFORT_GROUPS)}")
    for g in raw:
        if g not in COMFORT_GROUPS:
            raise StudyError(file, "comfort", f"unknown comfort index group {g!r}; allowed: {', '.join(COMFORT_GROUPS)}")
    return comfort_groups_for(list(columns) + [c for g in raw for c in comfort_columns((g,))])



#: ``reference:`` keys (Section 6.1 penalty and the criteria percentages, docs/MODEL.md Section 6)
REFERENCE_KEYS = {
    "passive": "passive study file, results folder or front.csv whose best J1sup is the penalty threshold",
    "passive_J1sup": "penalty threshold in %g (overrides 'passive')",
    "s0": "passive S0 study file evaluated at its default design (criterion I target, percentages vs S0)",
    "s0_J1sup": "J1sup of S0 in %g (overrides 's0')",
    "fs0": "F&S0 results folder, criteria.csv or study file (percentages vs F&S0)",
}


#: the forms a ``reference:`` path may take ("" a results folder, i.e. no suffix)
REFERENCE_SUFFIXES = {"passive": (".yaml", ".yml", ".csv", ""), "s0": (".yaml", ".yml"),
                      "fs0": (".yaml", ".yml", ".csv", "")}


def parse_reference(file, raw) -> dict[str, Any]:
    """``reference:`` section: where the penalty threshold and the criteria references come from."""
    raw = _mapping(file, "reference", raw)
    _unknown(file, "reference", raw, tuple(REFERENCE_KEYS))
    out: dict[str, Any] = {}
    for key, value in raw.items():
        if key.endswith("_J1sup"):
            out[key] = _num(file, f"reference.{key}", value, positive=True)
            if out[key] > 100:
                raise StudyError(file, f"reference.{key}", f"{out[key]:g} %g is outside the physical range "
                                 "(0, 100] %g of a ride-comfort index")
        elif not isinstance(value, str) or not value.strip() or len(value) > 4096 or "\x00" in value:
            raise StudyError(file, f"reference.{key}", f"expected a path: {REFERENCE_KEYS[key]}")
        else:
            suffix = Path(value).suffix.lower()
            allowed = REFERENCE_SUFFIXES[key]
            if suffix not in allowed:
                forms = ", ".join(f"a {x} file" if x else "a results folder" for x in allowed)
                raise StudyError(file, f"reference.{key}", f"{show(value)} is not {forms.replace(', a', ' or a')}; "
                                 f"{REFERENCE_KEYS[key]}")
            out[key] = value
    return out


#: ``--dask study``: use (and so confirm) the scheduler address the study file names
DASK_FROM_STUDY = "study"


#: ``criteria:`` entry keys; the held index is kept at or below the target, the minimised one minimised
CRITERIA_KEYS = ("name", "held", "target", "tolerance", "minimised")
#: default criteria (thesis Section 6.3): I at 0.70 x S0 (a 30 % ride improvement), II at J2 = 3.5 cm, III at 10 kN
DEFAULT_CRITERIA = (
    {"name": "I", "held": "J1sup", "target": 0.70, "relative_to": "S0", "tolerance": 0.01, "minimised": "J3"},
    {"name": "II", "held": "J2", "target": 3.5, "relative_to": None, "tolerance": 0.1, "minimised": "J1sup"},
    {"name": "III", "held": "J3", "target": 10.0, "relative_to": None, "tolerance": 0.2, "minimised": "J1sup"},
)


def parse_criteria(file, raw) -> tuple[dict, ...]:
    """``criteria:`` list of ``{name, held, target, tolerance, minimised}`` (default: the thesis's three).

    ``held`` and ``minimised`` are objective names (J1sup, J2, J3, ...) or index columns; ``target`` is a
    number in the held index's unit, or ``"<f> x S0"`` (f times S0's value of the held index, e.g.
    ``0.70 x S0``; the resolved form is ``target: 0.7, relative_to: S0``); ``tolerance`` the half-width of
    the band of a front pick, in the same unit.
    """
    if raw is None:
        return tuple(dict(c) for c in DEFAULT_CRITERIA)
    if not isinstance(raw, list) or not raw:
        raise StudyError(file, "criteria", "expected a list of {name, held, target, tolerance, minimised}")
    names = dict(OBJECTIVES)
    allowed = ", ".join(dict.fromkeys(list(names) + list(CONSTRAINT_COLUMNS)))
    out, seen = [], set()
    for i, item in enumerate(raw):
        key = f"criteria[{i}]"
        item = _mapping(file, key, item)
        _unknown(file, key, item, CRITERIA_KEYS + ("relative_to",))
        for k in CRITERIA_KEYS:
            if k not in item:
                raise StudyError(file, f"{key}.{k}", f"missing; an entry needs {', '.join(CRITERIA_KEYS)}")
        name = str(item["name"])
        if name in seen or name in ("optimum", "-"):
            raise StudyError(file, f"{key}.name", f"duplicate or reserved criterion name {name!r}")
        seen.add(name)
        for k in ("held", "minimised"):
            v = str(item[k])
            if v not in names and v not in CONSTRAINT_COLUMNS:
                raise StudyError(file, f"{key}.{k}", f"unknown index {v!r}; allowed: {allowed}")
        if item["held"] == item["minimised"]:
            raise StudyError(file, f"{key}.minimised", "must differ from the held index")
        target, rel = item["target"], item.get("relative_to")
        if rel not in (None, "S0"):
            raise StudyError(file, f"{key}.relative_to", f"allowed: S0 or null, got {rel!r}")
        if isinstance(target, str):
            text = target.replace("*", " x ").split()
            if len(text) != 3 or text[1] != "x" or text[2] != "S0":
                raise StudyError(file, f"{key}.target", f"expected a number or '<factor> x S0', got {target!r}")
            target, rel = _num(file, f"{key}.target", text[0], positive=True), "S0"
        else:
            target = _num(file, f"{key}.target", target, positive=True)
        tol = _num(file, f"{key}.tolerance", item["tolerance"], positive=True)
        out.append({"name": name, "held": str(item["held"]), "target": target, "relative_to": rel,
                    "tolerance": tol, "minimised": str(item["minimised"])})
    return tuple(out)


def with_overrides(study: Study, pop: int | None = None, gens: int | None = None, seed: int | None = None,
                   output: str | None = None, dask: str | None = None) -> Study:
    """The study with command-line overrides of its optimiser settings, seed and output folder.

    ``dask``: a scheduler address (see :mod:`railopt.distributed`), or
    ``"study"`` to confirm the study file's own ``optimizer.dask``; a study
    file's address is used only once confirmed so.
    """
    import dataclasses
    for name, v, least, most in (("--pop", pop, 4, MAX_POP), ("--gens", gens, 1, MAX_GENS),
                                 ("--seed", seed, 0, 2**32 - 1)):
        if v is not None and not least <= v <= most:
            raise StudyError(study.path, name, f"expected a whole number >= {least} and <= {most}, got {v}")
    opt = dataclasses.replace(study.optimizer, **{k: v for k, v in (("pop", pop), ("gens", gens)) if v is not None})
    track = getattr(study.config, "track", None)
    net = getattr(study.config, "network", None)
    check_resources(study.path, track if isinstance(track, Track) else None, opt.pop, opt.gens,
                    len(parse_network(net).names()) if isinstance(net, str) else 0)
    if dask is not None:
        if dask == DASK_FROM_STUDY:
            if not study.optimizer.dask:
                raise StudyError(study.path, "--dask", "'--dask study' confirms the study's optimizer.dask, "
                                 "but the study names no scheduler")
            opt = dataclasses.replace(opt, dask_origin="--dask study")
        else:
            try:
                parse_address(dask)
            except AddressError as exc:
                raise StudyError(study.path, "--dask", str(exc)) from None
            opt = dataclasses.replace(opt, dask=dask, dask_origin="--dask")
    resolved = copy.deepcopy(dict(study.resolved))
    resolved.setdefault("optimizer", {}).update({"pop": opt.pop, "gens": opt.gens, "dask": opt.dask})
    seed = study.seed if seed is None else seed
    if output is not None and not str(output).strip():
        raise StudyError(study.path, "--out", "expected a folder path, got an empty string")
    output = study.output if output is None else str(output)
    resolved["seed"] = seed
    # the resolved study records a folder it can be loaded back with ('..' only as an absolute path)
    resolved["output"] = os.path.abspath(output) if ".." in Path(output).parts else output
    return dataclasses.replace(study, optimizer=opt, seed=seed, output=output, resolved=resolved)


def apply_sets(data: dict, sets: list[str], file: str | Path = "<study>") -> dict:
    """Apply ``--set path=value`` overrides (dotted paths, YAML scalars) to a raw study mapping."""
    data = copy.deepcopy(data)
    for item in sets or []:
        if "=" not in item:
            raise StudyError(file, item, "--set takes path=value, e.g. layout.b1=600 or vehicle.c_r=5e4")
        path, _, text = item.partition("=")
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            value = text
        if isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                pass
        keys = path.strip().split(".")
        if keys[0] == "free" and len(keys) >= 3:      # free-parameter paths hold a dot: free.layout.b1.max
            keys = ["free", f"{keys[1]}.{keys[2]}", *keys[3:]]
        node = data
        for k in keys[:-1]:
            if node.get(k) is None:
                node[k] = {}
            if isinstance(node[k], list) and len(node[k]) == 2 and keys[0] == "free":
                node[k] = {"min": node[k][0], "max": node[k][1]}
            if not isinstance(node[k], dict):
                raise StudyError(file, path, f"{k!r} is not a section")
            node = node[k]
        node[keys[-1]] = value
    return data


def load_study(path: str | Path, sets: list[str] | None = None) -> Study:
    """Read, override (``--set``) and validate a study file."""
    path = Path(path)
    data = _read_yaml(path)
    return parse_study(apply_sets(data, sets or [], path), path)


def random_designs(study: Study, count: int, seed: int) -> np.ndarray:
    """``count`` designs drawn uniformly (log-uniformly for a log-scaled parameter) inside the bounds of
    ``study``'s free parameters, ``(count, k)`` in physical units (for benchmarks and route checks)."""
    rng = np.random.default_rng(seed)
    u = rng.random((count, len(study.free)))
    X = np.empty_like(u)
    for k, f in enumerate(study.free):
        X[:, k] = np.exp(np.log(f.lo) + u[:, k] * np.log(f.hi / f.lo)) if f.log else f.lo + u[:, k] * (f.hi - f.lo)
    return X
