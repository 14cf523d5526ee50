"""Building blocks of every study file, vertical and lateral: the error, the value checks, the study record.

A study file is validated at the boundary (:mod:`railopt.study` for vertical
studies, :mod:`railopt.lateral.study` for lateral ones) with the pieces
defined here once: the one-line :class:`StudyError` (``file: key: message``
naming what is allowed), the number, mapping and unknown-key checks, the
vehicle-file reader, the ``free:``, ``constraints:`` and ``optimizer:``
sections, and the validated :class:`Study` record.  The reference of every
key is ``docs/STUDY.md``.
"""
from __future__ import annotations

import copy
import functools
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Mapping

import numpy as np
import yaml

from .distributed import AddressError, parse_address
from .errors import StudyError
from .networks import NetworkError, ParamSpec, parse_network
from .system import Config
from .vocabulary import CONSTRAINT_COLUMNS, OBJECTIVES

__all__ = ["CONFIG_DIR", "VEHICLE_DIR", "TOP_KEYS", "TOP_KEY_DOCS", "OPTIMIZER_KEYS", "OPTIMIZER_KEY_DOCS", "ALGORITHMS", "StudyError", "FreeParam",
           "Optimizer", "Study", "unit_tag", "num", "mapping", "unknown", "read_yaml", "read_vehicle",
           "CUSTOM_ELEMENTS", "custom_specs", "layout_specs", "parse_constraints", "free_param", "parse_optimizer", "parse_seed_output",
           "show", "name_of", "check_envelope", "envelope", "ENVELOPE_BY_UNIT", "ENVELOPE_BY_KEY", "TRACK_ENVELOPE",
           "MAX_POP", "MAX_GENS", "MAX_SPEEDS", "check_resources", "study_name", "study_output", "vehicle_file",
           "MAX_FILE_BYTES"]

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"
VEHICLE_DIR = CONFIG_DIR / "vehicle"


#: top-level keys of a study file (vertical and lateral) and what each holds
TOP_KEY_DOCS = {
    "name": "study name (default: the file name); names the results folder",
    "description": "free text, copied to the results",
    "kind": "vertical (default: side-view vehicle) or lateral (plan-view bogie)",
    "vehicle": "base vehicle file (configs/vehicle/<base>.yaml or a path) and any value overridden",
    "layout": "passive layout type and its parameters (custom: a user-written network)",
    "strategy": "control strategy type and its parameters",
    "actuator": "actuator type and its parameters (vertical studies)",
    "track": "track description (roughness, speed, filter; gradient or curve)",
    "free": "parameters the optimiser varies: section.key: [min, max] or {min, max, scale}",
    "objectives": "indices to minimise (names of docs/INDICES.md)",
    "constraints": "bounds on indices: name or column: {min, max} in the column's unit",
    "reference": "where the penalty threshold and the criteria references come from",
    "optimizer": "algorithm and its settings",
    "seed": "random seed (whole number >= 0)",
    "output": "results folder (default results/<name>)",
    "scenarios": "operating envelope: speeds (m/s), loads {name: body-mass factor}, aggregate worst|mean",
    "comfort": "extra ride-comfort index groups: Wb, Wk, NMV, Wz (EN 12299, ISO 2631-1, Sperling)",
    "criteria": "design criteria: list of {name, held, target, tolerance, minimised} (default: the thesis's three)",
}
TOP_KEYS = tuple(TOP_KEY_DOCS)
#: ``optimizer:`` keys and what each sets
OPTIMIZER_KEY_DOCS = {
    "algorithm": "ga (one objective) or nsga2 (several); default by the number of objectives",
    "pop": "population size (whole number >= 4)",
    "gens": "generations (whole number >= 1)",
    "dask": "Dask scheduler: local, local:N, host:port or tcp://host:port; used only when the command line "
            "confirms it with --dask study",
    "checkpoint": "append every generation to the checkpoint journal, for --resume (true/false, default true)",
    "penalty": "penalise designs worse in J1sup than the passive optimum of the layout (default true)",
    "refine": "criterion refinement budget {pop, gens, polish, starts, trust}: DE population and generations, "
              "SLSQP iterations and starts (gens 0: off); trust 1: every SLSQP run in a trust box around its "
              "start (default 0: a free first run and a free polish besides)",
}
#: ``optimizer.refine`` keys and their least values
REFINE_KEYS = {"pop": 8, "gens": 0, "polish": 0, "starts": 1, "trust": 0}
#: ``optimizer.refine`` keys that are flags (0 or 1), recorded only when the study file sets them
REFINE_FLAGS = ("trust",)
OPTIMIZER_KEYS = tuple(OPTIMIZER_KEY_DOCS)
ALGORITHMS = ("ga", "nsga2")


@dataclass(frozen=True)
class FreeParam:
    path: str            # e.g. "layout.b1"
    key: str             # key in the flat value dict, e.g. "b1"
    lo: float
    hi: float
    log: bool
    unit: str

    @property
    def column(self) -> str:
        """CSV column name with the unit, e.g. ``b1_kg``."""
        return f"{self.key}_{unit_tag(self.unit)}"


@dataclass(frozen=True)
class Optimizer:
    algorithm: str = "ga"
    pop: int = 40
    gens: int = 30
    dask: str | None = None
    checkpoint: bool = True
    penalty: bool = True
    #: where ``dask`` came from: "optimizer.dask" (the study file alone: not used until confirmed),
    #: "--dask" (the command line) or "--dask study" (the study's address, confirmed on the command line)
    dask_origin: str = "optimizer.dask"
    #: criterion refinement budget: DE population, DE generations, SLSQP iterations, SLSQP starts
    #: (gens 0: no refinement)
    refine: Mapping[str, int] = field(default_factory=lambda: {"pop": 40, "gens": 12, "polish": 100, "starts": 2})

    @property
    def dask_confirmed(self) -> bool:
        """True when the command line gave or confirmed the scheduler address."""
        return self.dask_origin != "optimizer.dask"


@dataclass(frozen=True)
class Study:
    name: str
    path: str
    config: Config
    values: Mapping[str, float]
    units: Mapping[str, str]
    free: tuple[FreeParam, ...]
    objectives: tuple[str, ...]
    optimizer: Optimizer
    seed: int
    output: str
    resolved: Mapping[str, Any] = field(repr=False, default_factory=dict)
    kind: str = "vertical"
    description: str = ""
    constraints: Mapping[str, Any] = field(default_factory=dict)
    reference: Mapping[str, Any] = field(default_factory=dict)
    #: speeds x load cases the indices are aggregated over (None: the single track.V, nominal load)
    envelope: Any = None
    #: design criteria (thesis Section 6.3, ``criteria:``); empty: none (lateral)
    criteria: tuple = ()
    #: objective name -> index column (a lateral study has its own)
    objective_map: ClassVar[Mapping[str, str]] = OBJECTIVES

    def design_values(self, X: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Flat value dict for a population: fixed values, then the free ones from ``X`` (P x k)."""
        if X is None:
            return {k: np.array([v]) for k, v in self.values.items()}
        X = np.atleast_2d(np.asarray(X, dtype=float))
        keys, column = self._fixed
        out = dict(zip(keys, np.repeat(column, X.shape[0], axis=1)))    # one row of one block per fixed value
        for j, fp in enumerate(self.free):
            out[fp.key] = X[:, j].copy()
        return out

    @functools.cached_property
    def _fixed(self) -> tuple[list[str], np.ndarray]:
        """The names of ``values`` and their values as one column (read-only), made once."""
        keys = list(self.values)
        column = np.array([self.values[k] for k in keys], dtype=float)[:, None]
        column.setflags(write=False)
        return keys, column

    @property
    def objective_columns(self) -> list[str]:
        """Index-table columns the optimiser minimises, in objective order."""
        return [self.index_column(o) for o in self.objectives]

    def index_column(self, name: str) -> str:
        """Index column of an objective or criterion name; ``J3`` is the applied force (J3ac) with a real
        actuator, the commanded one (J3c) with an ideal one."""
        if name == "J3" and self.kind == "vertical" and self.config.actuator != "ideal":
            return "J3ac_kN"
        return self.objective_map.get(name, name)

    @property
    def comfort_column(self) -> str:
        """The ride index the criteria use: the first objective's column if it is a comfort index, else J1sup."""
        from .vocabulary import COMFORT_GROUPS, comfort_columns
        c = self.objective_columns[0] if self.objectives else "J1sup_pct_g"
        return c if c in comfort_columns(COMFORT_GROUPS) else "J1sup_pct_g"

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([f.lo for f in self.free]), np.array([f.hi for f in self.free])

    @functools.cached_property
    def scaling(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(log-scaled mask, lower bounds, upper bounds) of the free parameters, read-only, made once
        (what :func:`railopt.optimize.problem.decode` reads for every population)."""
        out = (np.array([f.log for f in self.free], dtype=bool), *self.bounds)
        for a in out:
            a.setflags(write=False)
        return out


def unit_tag(unit: str) -> str:
    """The unit as it is written in a CSV column name (``N s/m`` -> ``Ns_per_m``)."""
    return {"N/m": "N_per_m", "N s/m": "Ns_per_m", "kg": "kg", "Hz": "Hz", "m": "m", "s": "s", "kg m^2": "kgm2",
            "m/s": "m_per_s", "-": "", "N m/rad": "Nm_per_rad", "N m s/rad": "Nms_per_rad"}.get(
        unit, unit.replace(" ", "").replace("/", "_per_").replace("^", "").replace("(", "").replace(")", ""))


def show(value, limit: int = 40) -> str:
    """A short printable rendering of a value for an error message (never a long quote of a file)."""
    if isinstance(value, (dict, list, tuple, set)):
        return f"a {'mapping' if isinstance(value, dict) else 'list'}"
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


#: physical envelope by unit: plausible values of a railway-vehicle suspension model, SI; an input outside is
#: refused before any evaluation (far outside, the stochastic routes lose their accuracy without a word)
ENVELOPE_BY_UNIT: dict[str, tuple[float, float]] = {
    "N/m": (1.0, 1e11), "N s/m": (0.0, 1e9), "kg": (1e-3, 1e7), "kg m^2": (1e-6, 1e9), "m": (1e-3, 100.0),
    "Hz": (1e-4, 1e3), "s": (1e-6, 1e5), "N s/m^2": (0.0, 1e12), "N": (1e-3, 1e9), "m/s^2": (1e-6, 100.0),
    "m s": (1e-9, 1e3), "(m/s^2)^2 s": (1e-20, 1e3), "m/rad": (1e-6, 1.0), "N m s/rad": (0.0, 1e9),
    "N m/rad": (1.0, 1e11), "N m/A": (1e-4, 1e4), "V s/rad": (1e-4, 1e4), "Ohm": (1e-6, 1e4), "H": (1e-9, 100.0),
    "V/N": (1e-8, 100.0), "m/s": (0.1, 150.0),
}
#: tighter envelopes of particular values (key -> (min, max)), same units as their specs; T_sim: at least
#: 60 s, so each of the 20 batches of the batch-means error spans several body periods (shorter records make
#: the batches correlated and the stated sampling error too small)
ENVELOPE_BY_KEY: dict[str, tuple[float, float]] = {
    "m_v": (100.0, 1e6), "m_b": (10.0, 1e5), "m_w": (10.0, 1e5), "I_vy": (10.0, 1e9), "I_by": (1.0, 1e7),
    "l_v": (0.5, 50.0), "l_b": (0.1, 10.0), "T_sim": (60.0, 1e5), "sim_seed": (0.0, 4294967295.0),
    "rho": (1e-6, 1e9), "lam": (1e-4, 1.0), "r0": (0.1, 2.0),
}
#: resource limits checked before anything is allocated (see :func:`check_resources`)
MAX_POP = 10000
MAX_GENS = 100000
MAX_EVALUATIONS = 50_000_000
MAX_GRADIENT_STEPS = 2_000_000
MAX_MEMORY_BYTES = 16 << 30
#: most elements of a user-written network
MAX_NETWORK_ELEMENTS = 200
#: most speeds of a lateral speed sweep (``track.speeds.n``, ``--speeds a:b:n``)
MAX_SPEEDS = 2000
#: track values: (unit, min, max)
TRACK_ENVELOPE = {"Omega": ("m", 1e-12, 1e-3), "V": ("m/s", 0.1, 150.0), "eps": ("s", 1e-5, 1.0),
                  "accel": ("m/s^2", 0.0, 10.0), "duration": ("s", 1e-3, 100.0), "start": ("s", 0.0, 100.0),
                  "t_end": ("s", 1e-2, 1000.0), "dt_max": ("s", 1e-5, 0.1)}


def envelope(key: str, unit: str) -> tuple[float, float] | None:
    """Plausible range of a value (:data:`ENVELOPE_BY_KEY`, else by unit), or None when there is none."""
    return ENVELOPE_BY_KEY.get(key) or ENVELOPE_BY_UNIT.get(unit)


def check_envelope(file, where: str, key: str, unit: str, value: float) -> float:
    """``value`` if it lies in the physical envelope of ``key`` (unit ``unit``), else one line naming it."""
    rng = envelope(key, unit)
    if rng is not None and not rng[0] <= value <= rng[1]:
        u = "" if unit in ("-", "") else f" {unit}"
        raise StudyError(file, where, f"{value:g}{u} is outside the physical range [{rng[0]:g}, {rng[1]:g}]{u} "
                         f"railopt accepts for {key}")
    return value


def name_of(file, key, value, allowed, what: str = "name"):
    """A name from a fixed set: a string in ``allowed`` (else one line naming them)."""
    if not isinstance(value, str):
        raise StudyError(file, key, f"expected a {what}, got {show(value)}; allowed: {', '.join(map(str, allowed))}")
    if value not in allowed:
        raise StudyError(file, key, f"unknown {what} {show(value)}; allowed: {', '.join(map(str, allowed))}")
    return value


def num(file, key, value, positive=False, nonneg=False) -> float:
    """``value`` as a finite float (``positive``: > 0, ``nonneg``: >= 0), else a :class:`StudyError` at ``key``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        if not isinstance(value, str) or len(value) > 64:
            raise StudyError(file, key, f"expected a number, got {show(value)}")
        try:
            value = float(value)
        except ValueError:
            raise StudyError(file, key, f"expected a number, got {show(value)}") from None
    try:
        value = float(value)
    except OverflowError:
        raise StudyError(file, key, "expected a finite number, got a number too large for a float") from None
    if not math.isfinite(value):
        raise StudyError(file, key, f"expected a finite number, got {show(value)}")
    if positive and value <= 0:
        raise StudyError(file, key, f"must be > 0, got {value:g}")
    if nonneg and value < 0:
        raise StudyError(file, key, f"must be >= 0, got {value:g}")
    return value


def mapping(file, key, value) -> dict:
    """``value`` as a dict (None: empty), else a :class:`StudyError` at ``key``."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise StudyError(file, key, f"expected a mapping (key: value), got {type(value).__name__} {show(value)}")
    return dict(value)


def unknown(file, key, got: Mapping, allowed) -> None:
    """A :class:`StudyError` naming the ``allowed`` keys for the first key of ``got`` not among them."""
    for k in got:
        if not isinstance(k, str) or k not in allowed:
            k = k if isinstance(k, str) and len(k) <= 40 and k.isprintable() else show(k)
            raise StudyError(file, f"{key}.{k}" if key else str(k),
                             f"unknown key; allowed: {', '.join(map(str, allowed))}")


#: largest study or vehicle file read (bytes); a study is a page of YAML
MAX_FILE_BYTES = 1 << 20
#: largest number of YAML nodes in a study or vehicle file
MAX_YAML_NODES = 20000


def _read_text(path: Path, what: str = "file") -> str:
    """The UTF-8 text of a regular file of at most :data:`MAX_FILE_BYTES` (never blocks on a FIFO)."""
    import stat as _stat
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise StudyError(path, "-", "file not found") from None
    except OSError as exc:
        raise StudyError(path, "-", f"cannot read {what} ({exc.strerror})") from None
    if _stat.S_ISDIR(st.st_mode):
        raise StudyError(path, "-", f"is a folder, not a {what}")
    if not _stat.S_ISREG(st.st_mode):
        raise StudyError(path, "-", f"not a regular file (a device, FIFO or socket); expected a {what}")
    if st.st_size > MAX_FILE_BYTES:
        raise StudyError(path, "-", f"{st.st_size} bytes; a {what} may have at most {MAX_FILE_BYTES} bytes")
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise StudyError(path, "-", f"cannot read {what} ({exc.strerror})") from None
    if len(data) > MAX_FILE_BYTES:
        raise StudyError(path, "-", f"a {what} may have at most {MAX_FILE_BYTES} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise StudyError(path, "-", f"not UTF-8 text (byte {exc.start}); save the {what} as UTF-8") from None


class _Loader(yaml.SafeLoader):
    """Safe YAML without aliases (no 'billion laughs') and with a node budget."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            raise yaml.YAMLError(f"YAML aliases (*name) are not allowed in railopt files (line {mark.line + 1})")
        self._nodes = getattr(self, "_nodes", 0) + 1
        if self._nodes > MAX_YAML_NODES:
            raise yaml.YAMLError(f"more than {MAX_YAML_NODES} YAML nodes")
        return super().compose_node(parent, index)

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            k = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
            if k is not None and k in seen:
                shown = k if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.]{0,39}", k) else "a key"
                raise yaml.YAMLError(f"duplicate key {shown} at line {key_node.start_mark.line + 1}")
            seen.add(k)
        return super().construct_mapping(node, deep)


@functools.lru_cache(maxsize=16)
def _parse_yaml(text: str):
    """The YAML document ``text`` (:class:`_Loader`), parsed once per text in a process: a run reads its
    vehicle file once for each study it loads (the study, its references); callers get a deep copy."""
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass


def read_yaml(path: Path, what: str = "study file") -> dict:
    """The mapping of a YAML study or vehicle file (a regular UTF-8 file, no aliases); one-line errors."""
    text = _read_text(path, what)
    try:
        data = copy.deepcopy(_parse_yaml(text))
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = exc.problem if isinstance(exc.problem, str) and len(exc.problem) < 80 else "syntax error"
        # the problem text of PyYAML may quote the file; keep only its fixed part
        problem = problem.split("'")[0].split('"')[0].strip() or "syntax error"
        raise StudyError(path, "-", f"not valid YAML{where}: {problem}") from None
    except yaml.YAMLError as exc:
        msg = str(exc)
        msg = msg if msg.startswith(("YAML aliases", "more than", "duplicate key")) else "not valid YAML"
        raise StudyError(path, "-", msg) from None
    except RecursionError:
        raise StudyError(path, "-", "YAML nested too deeply") from None
    if data is None:
        raise StudyError(path, "-", f"empty {what}; expected a mapping of keys (name, vehicle, layout, "
                         "strategy, free, ...)")
    if not isinstance(data, Mapping):
        raise StudyError(path, "-", f"a {what} must be a mapping of keys (name, vehicle, layout, ...)")
    return dict(data)


def vehicle_file(file, base, pattern: str = "*.yaml", what: str = "vehicle") -> Path:
    """The vehicle file ``vehicle.base`` names: a shipped name (``configs/vehicle/<name>.yaml``) or a
    path ending in ``.yaml`` (relative to the study file, then to the working directory)."""
    names = sorted(p.stem for p in VEHICLE_DIR.glob(pattern))
    allowed = f"allowed: {', '.join(names)} or a path ending in .yaml"
    if not isinstance(base, str) or not base or len(base) > 4096 or "\x00" in base:
        raise StudyError(file, "vehicle.base", f"expected a {what} name or a path to a {what} YAML file; {allowed}")
    if _NAME.fullmatch(base) and not base.endswith((".yaml", ".yml")):
        p = VEHICLE_DIR / f"{base}.yaml"
        if p.is_file() and p.match(pattern):
            return p
        raise StudyError(file, "vehicle.base", f"no {what} {show(base)}; {allowed}")
    if not base.endswith(".yaml"):
        raise StudyError(file, "vehicle.base", f"{show(base)} is not a {what} file; {allowed}")
    for c in (Path(file).parent / base, Path(base)):
        if c.is_file():
            return c
    raise StudyError(file, "vehicle.base", f"no {what} file {show(base)}; {allowed}")


def read_vehicle(file, raw: dict, keys: Mapping[str, tuple[str, str]], zero_ok, default_base: str,
                 what: str = "vehicle", pattern: str = "*.yaml", extra_keys: tuple[str, ...] = ()) -> tuple[dict, str]:
    """Vehicle values: the base file (``configs/vehicle/<base>.yaml`` or a path) overridden by the study's keys.

    ``keys`` maps each value to (unit, meaning); values must be > 0 except those in ``zero_ok`` (>= 0).
    ``extra_keys`` are other ``vehicle:`` keys the caller has already taken out (e.g. ``airspring``).
    An error names the file the offending value came from.
    """
    raw = dict(raw)
    base = raw.pop("base", default_base)
    vpath = vehicle_file(file, base, pattern, what)
    vals = read_yaml(vpath, f"{what} file")
    for k in vals:
        if not isinstance(k, str) or k not in keys:
            shown = k if isinstance(k, str) and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,39}", k) else "(a key)"
            raise StudyError(vpath, shown, f"unknown {what} key; allowed: {', '.join(keys)}")
    unknown(file, "vehicle", raw, ("base",) + tuple(extra_keys) + tuple(keys))
    vals.update(raw)
    out = {}
    for k, (unit, meaning) in keys.items():
        if k not in vals:
            raise StudyError(vpath, k, f"missing {what} value: {meaning}, a number in {unit} "
                             f"(set it in {vpath.name} or as vehicle.{k} in the study)")
        src, where = (file, f"vehicle.{k}") if k in raw else (vpath, k)
        out[k] = num(src, where, vals[k], positive=k not in zero_ok, nonneg=True)
        check_envelope(src, where, k, unit, out[k])
    return out, base


#: defaults of a user-written network's elements, by first letter: (unit, default, bounds)
CUSTOM_ELEMENTS = {"k": ("N/m", 1e6, (1e3, 1e8)), "c": ("N s/m", 3e4, (1e2, 1e6)), "b": ("kg", 1e3, (10.0, 1e5))}


def custom_specs(file, network, elements: Mapping[str, tuple] = CUSTOM_ELEMENTS) -> tuple[ParamSpec, ...]:
    """Parameter specs of a user-written network (``layout.network``), one per element."""
    if not isinstance(network, str):
        raise StudyError(file, "layout.network", "a custom layout needs a network, e.g. \"k1 - c1 - b1\"")
    try:
        tree = parse_network(network)
    except NetworkError as exc:
        raise StudyError(file, "layout.network", f"{exc}; a network joins elements k<i>, c<i>, b<i> with - "
                         "(series) and | (parallel), e.g. \"k1 - (c1 | b1)\"") from None
    return tuple(ParamSpec(name, *elements[name[0]]) for name in tree.names())


def layout_specs(file, raw: Mapping, layouts: Mapping, default: str, reserved, what: str = "layout",
                 elements: Mapping[str, tuple] = CUSTOM_ELEMENTS) -> tuple[str, tuple[ParamSpec, ...], str | None]:
    """The ``layout:`` section's type, its parameter specs and (custom) its network.

    Parameters
    ----------
    file : str or Path
        Study file, for the error messages.
    raw : mapping
        The ``layout:`` section.
    layouts : mapping
        Built-in layout name -> :class:`railopt.networks.LayoutSpec`.
    default : str
        Type when the section names none.
    reserved : container of str
        Names a custom network's elements must not take (the vehicle values).
    what : str
        What a layout is called in the messages.
    elements : mapping
        Defaults of a custom network's elements by first letter (:func:`custom_specs`).

    Returns
    -------
    ltype : str
    specs : tuple of ParamSpec
    network : str or None
        The user-written network of a ``custom`` layout.
    """
    ltype = name_of(file, "layout.type", raw.get("type", default), list(layouts) + ["custom"], what)
    if ltype != "custom":
        if "network" in raw:
            raise StudyError(file, "layout.network", f"only a custom layout takes a network; use layout.type: "
                             f"custom, or drop the network for {ltype}")
        return ltype, tuple(layouts[ltype].params), None
    specs = custom_specs(file, raw.get("network"), elements)
    for p in specs:
        if p.name in reserved:
            raise StudyError(file, "layout.network", f"element name {p.name!r} clashes with a vehicle value")
    return ltype, specs, raw.get("network")


def parse_constraints(file, raw, columns=CONSTRAINT_COLUMNS,
                      names: Mapping[str, str] = OBJECTIVES) -> dict[str, dict[str, float]]:
    """``constraints: {J2: {max: 3.5}, J1sup_pct_g: {min: 0, max: 3}}`` -> ``{column: {min|max: value}}``.

    Keys are index ``columns`` or objective ``names`` (J1sup, J2, ...); each bound is a
    mapping with ``min`` and/or ``max`` in the column's edge unit.
    """
    raw = mapping(file, "constraints", raw)
    out: dict[str, dict[str, float]] = {}
    allowed = ", ".join(dict.fromkeys([n for n, c in names.items() if c in columns] + list(columns)))
    for key, spec in raw.items():
        col = names.get(str(key), str(key))
        if col not in columns:
            raise StudyError(file, f"constraints.{key}", f"unknown index column; allowed: {allowed}")
        spec = mapping(file, f"constraints.{key}", spec)
        if not spec:
            raise StudyError(file, f"constraints.{key}", "needs min and/or max, e.g. {max: 3.5}")
        unknown(file, f"constraints.{key}", spec, ("min", "max"))
        bounds = {b: num(file, f"constraints.{key}.{b}", v) for b, v in spec.items()}
        if "min" in bounds and "max" in bounds and not bounds["min"] < bounds["max"]:
            raise StudyError(file, f"constraints.{key}", f"min ({bounds['min']:g}) must be below max ({bounds['max']:g})")
        out[col] = bounds
    return out


def free_param(file, path: str, key: str, spec, pspec: ParamSpec | None, unit: str) -> FreeParam:
    """One ``free:`` entry: ``[min, max]`` or ``{min:, max:, scale: log|linear}``; missing bounds
    and the scale default to the parameter's own spec (``pspec``; log when there is none)."""
    if isinstance(spec, (list, tuple)):
        if len(spec) != 2:
            raise StudyError(file, f"free.{path}", "bounds as [min, max] or {min:, max:, scale: log|linear}")
        spec = {"min": spec[0], "max": spec[1]}
    spec = mapping(file, f"free.{path}", spec)
    unknown(file, f"free.{path}", spec, ("min", "max", "scale"))
    lo_d, hi_d = pspec.bounds if pspec else (None, None)
    if spec.get("min", lo_d) is None or spec.get("max", hi_d) is None:
        raise StudyError(file, f"free.{path}", "needs min and max")
    lo = num(file, f"free.{path}.min", spec.get("min", lo_d))
    hi = num(file, f"free.{path}.max", spec.get("max", hi_d))
    scale = spec.get("scale", "log" if (pspec.log if pspec else True) else "linear")
    name_of(file, f"free.{path}.scale", scale, ("log", "linear"), "scale")
    if not lo < hi:
        raise StudyError(file, f"free.{path}", f"min ({lo:g}) must be below max ({hi:g})")
    if lo < 0 or (scale == "log" and lo <= 0):
        raise StudyError(file, f"free.{path}.min", "must be > 0 for a log scale" if scale == "log" else "must be >= 0")
    check_envelope(file, f"free.{path}.min", key, unit, lo)
    check_envelope(file, f"free.{path}.max", key, unit, hi)
    return FreeParam(str(path), key, lo, hi, scale == "log", unit)


_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,127}")


def study_name(file, data: Mapping) -> str:
    """``name``: a plain name (letters, digits, ``_ . + -``; no path), default the file's stem.

    It names the default output folder ``results/<name>``, so it may not
    hold a path separator or ``..``.
    """
    name = data.get("name")
    if name is None or name == "":
        name = Path(str(file)).stem
        if not _NAME.fullmatch(name) or ".." in name:
            name = "study"
    if not isinstance(name, str):
        raise StudyError(file, "name", f"expected a name, got {type(name).__name__}")
    if not _NAME.fullmatch(name) or ".." in name:
        raise StudyError(file, "name", "expected a plain name of up to 128 letters, digits, '_', '.', '+' or '-' "
                         "(no '/' and no '..'), e.g. modal_s4")
    return name


def study_output(file, data: Mapping, name: str) -> str:
    """``output``: the results folder (default ``results/<name>``).

    A study file may not climb out of a folder with ``..`` (``--out`` on the
    command line may name any folder); a non-empty folder that is not a
    railopt run is refused when the run opens it (:mod:`railopt.rundir`).
    """
    output = data.get("output", f"results/{name}")
    if not isinstance(output, str) or not output.strip() or "\x00" in output:
        raise StudyError(file, "output", "expected a folder path, e.g. results/my_study")
    p = Path(output)
    if ".." in p.parts or output.startswith("~"):
        raise StudyError(file, "output", "a study file may not name a folder with '..' or '~' "
                         "(e.g. results/my_study); use --out for another place")
    return output


def parse_seed_output(file, data: Mapping, name: str) -> tuple[int, str]:
    """The ``seed:`` (whole number 0 <= seed < 2^32, default 1) and ``output:`` (:func:`study_output`) keys."""
    seed = data.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise StudyError(file, "seed", f"expected a whole number 0 <= seed < 2^32, got {show(seed)}")
    return seed, study_output(file, data, name)


def parse_optimizer(file, raw: dict, nobj: int, pop: int = 40, gens: int = 30) -> tuple[Optimizer, dict]:
    """Validate an ``optimizer:`` section; returns the settings and their resolved mapping."""
    unknown(file, "optimizer", raw, OPTIMIZER_KEYS)
    algorithm = raw.get("algorithm", "ga" if nobj == 1 else "nsga2")
    name_of(file, "optimizer.algorithm", algorithm, ALGORITHMS, "algorithm")
    if algorithm == "ga" and nobj > 1:
        raise StudyError(file, "optimizer.algorithm", f"ga takes one objective, the study has {nobj}; allowed: nsga2")
    ints = {}
    for key, default, least in (("pop", pop, 4), ("gens", gens, 1)):
        v = raw.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or v < least:
            raise StudyError(file, f"optimizer.{key}", f"expected a whole number >= {least}, got {show(v)}")
        ints[key] = v
    dask = raw.get("dask")
    if dask is not None:
        try:
            parse_address(dask)
        except AddressError as exc:
            raise StudyError(file, "optimizer.dask", str(exc)) from None
    for key in ("checkpoint", "penalty"):
        if key in raw and not isinstance(raw[key], bool):
            raise StudyError(file, f"optimizer.{key}", "expected true or false")
    refine = dict(Optimizer().refine)
    rraw = mapping(file, "optimizer.refine", raw.get("refine"))
    unknown(file, "optimizer.refine", rraw, tuple(REFINE_KEYS))
    for key, least in REFINE_KEYS.items():
        if key in REFINE_FLAGS:
            if key in rraw:
                v = rraw[key]
                if isinstance(v, bool) or v not in (0, 1):
                    raise StudyError(file, f"optimizer.refine.{key}", f"expected 0 or 1, got {v!r}")
                refine[key] = int(v)
            continue
        v = rraw.get(key, refine[key])
        if isinstance(v, bool) or not isinstance(v, int) or v < least:
            raise StudyError(file, f"optimizer.refine.{key}", f"expected a whole number >= {least}, got {v!r}")
        refine[key] = v
    opt = Optimizer(algorithm, ints["pop"], ints["gens"], dask, raw.get("checkpoint", True), raw.get("penalty", True),
                    refine=refine)
    return opt, {"algorithm": algorithm, "pop": opt.pop, "gens": opt.gens, "dask": dask,
                 "checkpoint": opt.checkpoint, "penalty": opt.penalty, "refine": dict(refine)}


def check_resources(file, track, pop: int, gens: int, n_network: int = 0) -> None:
    """Refuse, before anything is allocated, settings whose size no evaluation could hold.

    Estimates: evaluations ``pop x gens``; gradient time-grid points
    ``t_end / dt`` with the smallest step the grid may take,
    ``min(dt_max / 10, 1 mm / V)``; covariance memory ``pop x n^2`` with ``n``
    states (about 40 for the vehicle, track and controllers plus two per
    network element and bogie), sixteen such arrays of 8 bytes.
    """
    if pop > MAX_POP:
        raise StudyError(file, "optimizer.pop", f"{pop} designs per generation is more than the {MAX_POP} railopt "
                         "allows")
    if gens > MAX_GENS:
        raise StudyError(file, "optimizer.gens", f"{gens} generations is more than the {MAX_GENS} railopt allows")
    if pop * gens > MAX_EVALUATIONS:
        raise StudyError(file, "optimizer", f"pop x gens = {pop * gens} evaluations is more than the "
                         f"{MAX_EVALUATIONS} railopt allows")
    n = 40 + 4 * n_network
    mem = pop * n * n * 8 * 16
    if mem > MAX_MEMORY_BYTES:
        raise StudyError(file, "optimizer.pop", f"about {mem / 2**30:.0f} GiB for {pop} designs of about {n} "
                         f"states; the limit is {MAX_MEMORY_BYTES >> 30} GiB: use a smaller population")
    if track is not None:
        dt_lo = min(track.dt_max / 10, 1e-3 / track.V)
        steps = track.t_end / dt_lo
        if steps > MAX_GRADIENT_STEPS:
            raise StudyError(file, "track.gradient", f"the gradient simulation may need {steps:.3g} time steps "
                             f"(t_end {track.t_end:g} s, steps down to {dt_lo:.3g} s); the limit is "
                             f"{MAX_GRADIENT_STEPS:g}: shorten t_end or raise dt_max")
        if pop * steps * 8 * 8 > MAX_MEMORY_BYTES:
            raise StudyError(file, "track.gradient", f"the gradient responses of {pop} designs over {steps:.3g} "
                             f"steps need more than {MAX_MEMORY_BYTES >> 30} GiB: use a smaller population or "
                             "a shorter t_end")
