"""Operating envelope: speeds x load cases, and the track-spectrum and comfort sections of a study.

``scenarios:`` in a study::

    scenarios:
      speeds: [40, 70]                  # m/s
      loads: {tare: 1.0, crush: 1.3}    # body-mass factor of each load case
      aggregate: worst                  # or mean

A load case of factor ``lam`` scales the body mass and pitch inertia by
``lam`` and the airspring by its pressure law: at constant height the bag
pressure is proportional to the load, and the Nishimura stiffnesses
(``k_a``, ``k_s``, ``k_r``) are proportional to the pressure; the orifice damping
``c_r`` and, for the inerter-based airspring, the pipework loss ``c_g`` and the
air inertance ``b_g`` (proportional to the air density) are scaled by ``lam``
too, which keeps the airspring's corner frequencies (k_r / c_r, ...) and
therefore its loss-angle characteristic unchanged.  Nothing else (bogies,
primary, the layout's devices, controller gains) changes with load.

Every design is evaluated at every scenario; the designs x load cases of one
speed are one batched population (the wheelset delays and the track depend on
the speed, so each speed is one batch), and every index column is aggregated
over the scenarios as the worst (largest: every index is minimised) or the
mean.  A design unstable in any scenario is unstable.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from . import population_size, spectra

__all__ = ["Envelope", "LOAD_SCALED", "scale_load", "evaluate_envelope", "parse_scenarios", "parse_spectrum",
           "AGGREGATES"]

#: values scaled by the load factor (body inertia and the airspring, see the module docstring)
LOAD_SCALED = ("m_v", "I_vy", "k_a", "k_s", "k_r", "c_r", "c_g", "b_g")
AGGREGATES = ("worst", "mean")


@dataclass(frozen=True)
class Envelope:
    speeds: tuple[float, ...]
    loads: tuple[tuple[str, float], ...] = (("nominal", 1.0),)
    aggregate: str = "worst"

    @property
    def size(self) -> int:
        return len(self.speeds) * len(self.loads)


def scale_load(values: Mapping[str, np.ndarray], lam: float) -> dict[str, np.ndarray]:
    """Design values of one load case (factor ``lam`` on :data:`LOAD_SCALED`)."""
    return {k: (np.asarray(v, float) * lam if k in LOAD_SCALED else v) for k, v in values.items()}


def evaluate_envelope(values: Mapping[str, np.ndarray], config, env: Envelope, evaluate, method: str = "covariance",
                      per_scenario: bool = False):
    """Index table of a population over the envelope, aggregated per design.

    ``evaluate(values, config, method)`` is the one-scenario evaluation
    (:func:`railopt.evaluator.evaluate`).  Returns the aggregated table (one row per
    design; ``per_scenario``: also the list of ``(speed, load name, table)``).
    """
    P = population_size(values) if values else 1
    full = {k: np.broadcast_to(np.asarray(v, float), (P,)) for k, v in values.items()}
    tables, labels = [], []
    for V in env.speeds:
        cfg = dataclasses.replace(config, track=dataclasses.replace(config.track, V=float(V)))
        batch = {k: np.concatenate([scale_load(full, lam)[k] for _, lam in env.loads]) for k in full}
        df = evaluate(batch, cfg, method)
        for i, (name, _) in enumerate(env.loads):
            tables.append(df.iloc[i * P:(i + 1) * P].reset_index(drop=True))
            labels.append((float(V), name))
    cols = [c for c in tables[0].columns if c != "stable"]
    stack = np.stack([t[cols].to_numpy(dtype=float) for t in tables])          # (scenarios, P, cols)
    agg = np.max(stack, axis=0) if env.aggregate == "worst" else np.mean(stack, axis=0)
    out = pd.DataFrame(agg, columns=cols)
    stable = np.logical_and.reduce([t["stable"].to_numpy(dtype=bool) for t in tables])
    out.loc[~stable, :] = np.nan
    out["stable"] = stable
    if per_scenario:
        return out, [(V, n, t) for (V, n), t in zip(labels, tables)]
    return out


def parse_scenarios(file, raw, error) -> Envelope | None:
    """``scenarios:`` -> :class:`Envelope` (None when absent); ``error(key, message)`` raises the study error."""
    if raw is None:
        return None
    if not isinstance(raw, Mapping):
        error("scenarios", "expected a mapping with speeds, loads and aggregate")
    for k in raw:
        if k not in ("speeds", "loads", "aggregate"):
            error(f"scenarios.{k}", "unknown key; allowed: speeds, loads, aggregate")
    speeds = raw.get("speeds")
    if isinstance(speeds, (int, float)) and not isinstance(speeds, bool):
        speeds = [speeds]
    if not isinstance(speeds, list) or not speeds:
        error("scenarios.speeds", "expected a list of speeds in m/s, e.g. [40, 70]")
    out_speeds = []
    for v in speeds:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0:
            error("scenarios.speeds", f"expected speeds > 0 in m/s, got {v!r}")
        out_speeds.append(float(v))
    loads = raw.get("loads", {"nominal": 1.0})
    if not isinstance(loads, Mapping) or not loads:
        error("scenarios.loads", "expected a mapping of load-case name to body-mass factor, e.g. {tare: 1.0, crush: 1.3}")
    out_loads = []
    for name, lam in loads.items():
        if isinstance(lam, bool) or not isinstance(lam, (int, float)) or not np.isfinite(lam) or lam <= 0:
            error(f"scenarios.loads.{name}", f"expected a body-mass factor > 0, got {lam!r}")
        out_loads.append((str(name), float(lam)))
    agg = raw.get("aggregate", "worst")
    if agg not in AGGREGATES:
        error("scenarios.aggregate", f"unknown aggregate {agg!r}; allowed: {', '.join(AGGREGATES)}")
    return Envelope(tuple(out_speeds), tuple(out_loads), agg)


SPECTRUM_KEYS = {"thesis": (), "erri_b176": ("level",), "fra": ("class",), "measured": ("file", "order", "units")}


def parse_spectrum(file, traw: Mapping, error) -> tuple[spectra.Spectrum | None, dict]:
    """The ``track.spectrum`` choice and its keys -> spectrum (None: thesis) and its resolved mapping."""
    name = traw.get("spectrum", "thesis")
    if name not in spectra.SPECTRA:
        error("track.spectrum", f"unknown spectrum {name!r}; allowed: {', '.join(spectra.SPECTRA)}")
    for other, keys in SPECTRUM_KEYS.items():
        for k in keys:
            if k in traw and other != name:
                error(f"track.{k}", f"only the {other} spectrum takes {k}; this track's spectrum is {name}")
    if name != "thesis" and ("Omega" in traw or "eps" in traw):
        error("track.Omega" if "Omega" in traw else "track.eps",
              f"Omega and eps belong to the thesis spectrum; the {name} spectrum sets its own level and filter")
    if name == "thesis":
        return None, {"spectrum": "thesis"}
    if name == "erri_b176":
        level = traw.get("level", "low")
        if level not in spectra.ERRI_A:
            error("track.level", f"unknown ERRI B176 level {level!r}; allowed: low, high")
        return spectra.erri_b176(level), {"spectrum": name, "level": level}
    if name == "fra":
        k = traw.get("class", 4)
        if isinstance(k, bool) or k not in spectra.FRA_AV:
            error("track.class", f"unknown FRA class {k!r}; allowed: 1, 2, 3, 4, 5, 6")
        return spectra.fra(int(k)), {"spectrum": name, "class": int(k)}
    # measured
    path = traw.get("file")
    if not isinstance(path, str):
        error("track.file", "a measured spectrum needs file: a table of spatial frequency and one-sided PSD")
    p = Path(path)
    if not p.is_file():
        p = Path(file).parent / path
    if not p.is_file():
        error("track.file", f"no PSD table at {path}")
    order = traw.get("order", 3)
    if isinstance(order, bool) or not isinstance(order, int) or not 1 <= order <= 6:
        error("track.order", f"expected a whole number of poles 1..6, got {order!r}")
    units = traw.get("units", "rad")
    if units not in ("rad", "cycle"):
        error("track.units", f"unknown units {units!r}; allowed: rad (rad/m, m^2/(rad/m)), cycle (1/m, m^2/(1/m))")
    try:
        data = np.loadtxt(p, delimiter=None if p.suffix != ".csv" else ",", comments="#", ndmin=2,
                          skiprows=_header_rows(p))
    except ValueError as exc:
        error("track.file", f"cannot read the PSD table {p} ({exc})")
    if data.shape[1] < 2:
        error("track.file", f"{p}: expected two columns, spatial frequency and PSD")
    Om, S = data[:, 0], data[:, 1]
    if units == "cycle":
        Om, S = 2 * np.pi * Om, S / (2 * np.pi)
    try:
        fit = spectra.fit_measured(Om, S, order)
    except ValueError as exc:
        error("track.file", f"{p}: {exc}")
    spec = dataclasses.replace(fit.spectrum, label=f"measured {p.name} (order {order})")
    return spec, {"spectrum": name, "file": str(path), "order": order, "units": units,
                  "fit": {"rms_log10_error": fit.rms_log10_error, "max_rel_error": fit.max_rel_error,
                          "poles_rad_per_m": list(spec.poles), "zeros_rad_per_m": list(spec.zeros), "gain": spec.k}}


def _header_rows(p: Path) -> int:
    """Leading lines that are not numbers (a header)."""
    n = 0
    for line in p.read_text().splitlines():
        s = line.strip()
        if not s or s.startswith("#"):
            n += 1
            continue
        try:
            [float(x) for x in s.replace(",", " ").split()]
            return n
        except ValueError:
            n += 1
    return n
