"""From design values to closed-loop systems (data flow: study -> systems).

:func:`build` wires, by signal name, the side-view vehicle, the passive
secondary network at each bogie (airspring in parallel with the layout), the
controller and the actuator into one batch whose inputs are the track
velocities ``vw1..vw4`` at the wheelsets.  Its outputs are the plant outputs
of :func:`railopt.vehicle.side_view` plus ``Fs1, Fs2`` (passive secondary force
less its inerter term, for the dissipated power), ``Fc1, Fc2`` (commanded) and
``Fa1, Fa2`` (applied actuator forces).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from . import SizedValues, population_size
from .controllers import ACTUATORS, STRATEGIES
from .linear import SSBatch, connect, rename, static_gain
from .networks import LAYOUTS, Parallel, decompose, parse_network
from .track import Track
from .vehicle import AIRSPRINGS, side_view

__all__ = ["Config", "ClosedLoop", "build", "build_plant", "secondary_network", "IDEAL_ACTUATOR"]


@dataclass(frozen=True)
class Config:
    """The structural choices of a study (everything but the numbers)."""

    layout: str = "S0"
    network: str | None = None          # user-written network (layout 'custom')
    airspring: str = "nishimura"
    strategy: str = "passive"
    actuator: str = "ideal"
    track: Track = Track()
    #: ride-comfort index groups to compute (railopt.analysis.ride.GROUPS: Wb, Wk, NMV, Wz)
    comfort: tuple[str, ...] = ()

    @property
    def layout_network(self) -> str | None:
        if self.layout == "custom":
            return self.network
        return LAYOUTS[self.layout].network


@dataclass(frozen=True)
class ClosedLoop:
    sys: SSBatch            # inputs vw1..vw4
    ok: np.ndarray          # realisable designs (stability is checked downstream)
    values: Mapping[str, np.ndarray]
    config: Config


_TREES: dict = {}


def secondary_network(config: Config):
    """Tree of the whole passive secondary at one bogie: airspring ∥ layout (parsed once per text)."""
    key = (AIRSPRINGS[config.airspring], config.layout_network)
    tree = _TREES.get(key)
    if tree is None:
        air = parse_network(key[0])
        tree = air if not key[1] else Parallel((air, parse_network(key[1])))
        if len(_TREES) > 256:
            _TREES.clear()
        _TREES[key] = tree
    return tree


def as_arrays(values: Mapping[str, float | np.ndarray], P: int | None = None) -> dict[str, np.ndarray]:
    """Broadcast every value to an array ``(P,)`` of its own (a 2-D value is kept as it is)."""
    P = P or population_size(values)
    out = SizedValues()
    for k, v in values.items():
        if isinstance(v, float):
            out[k] = np.full(P, v)
        elif isinstance(v, np.ndarray) and v.shape == (P,) and v.dtype == np.float64:
            out[k] = v.copy()
        elif np.ndim(v) <= 1:
            out[k] = np.broadcast_to(np.asarray(v, dtype=float), (P,)).copy()
        else:
            out[k] = np.asarray(v)
    out.size = max((v.size for v in out.values()), default=P)     # as population_size finds it
    return out


def _is_arrays(values: Mapping[str, np.ndarray]) -> bool:
    """Every value already an array ``(P,)`` of floats (or a 2-D array), as :func:`as_arrays` returns."""
    P = None
    for v in values.values():
        if not isinstance(v, np.ndarray) or v.dtype != np.float64 or v.ndim == 0:
            return False
        if v.ndim == 1:
            if P is None:
                P = v.shape[0]
            elif v.shape[0] != P:
                return False
    return True


#: blocks of one design for all, made once and shared by every build and the export (connect applies a
#: block of one design to every design; nothing writes their matrices): the passive force less the
#: inerter term, Fs_i = Fk_i + F_net,i, and the ideal actuator, Fa_i = Fc_i
_PASSIVE_FORCE = static_gain(np.eye(2, 4) + np.eye(2, 4, 2), ("sFk1", "sFk2", "sFn1", "sFn2"), ("Fs1", "Fs2"))
IDEAL_ACTUATOR = static_gain(np.eye(2), ("Fc_in1", "Fc_in2"), ("Fa1", "Fa2"))


def _plant_wiring(values: Mapping[str, np.ndarray], config: Config):
    """The blocks of the vehicle with its passive secondary and their wiring: ``(blocks, connections,
    inputs, outputs, ok)`` for :func:`railopt.linear.connect` (inputs ``vw1..4, Fu1, Fu2``)."""
    P = population_size(values)
    dec = decompose(secondary_network(config), values, P, prefix="sec")
    veh = side_view(values, dec.k0, dec.c0, dec.b0)
    blocks = [veh]
    conn: dict = {}
    for i in (1, 2):
        net = rename(dec.residual, states=f"b{i}_", inputs={"v": f"v_net{i}"}, outputs={"F": f"F_net{i}"})
        blocks.append(net)
        conn[f"v_net{i}"] = {f"zDdot{i}": 1.0}
        conn[f"F{i}"] = {f"F_net{i}": 1.0}
    # passive force less the inerter term: Fs = k0 zD + c0 zD' + F_net
    blocks.append(_PASSIVE_FORCE)
    for i in (1, 2):
        conn[f"sFk{i}"] = {f"Fk{i}": 1.0}
        conn[f"sFn{i}"] = {f"F_net{i}": 1.0}
    inputs = {f"vw{j}": {f"vw{j}": 1.0} for j in range(1, 5)}
    inputs.update({f"Fu{i}": {f"F{i}": 1.0} for i in (1, 2)})
    outputs = list(veh.outputs) + ["Fs1", "Fs2"]
    return blocks, conn, inputs, outputs, dec.ok


def build_plant(values: Mapping[str, np.ndarray], config: Config) -> tuple[SSBatch, np.ndarray]:
    """Vehicle with its passive secondary: inputs ``vw1..4, Fu1, Fu2``."""
    values = values if _is_arrays(values) else as_arrays(values)
    blocks, conn, inputs, outputs, ok = _plant_wiring(values, config)
    return connect(blocks, conn, inputs, outputs), ok


#: each plant force input and the applied actuator force that feeds it
FORCE_INPUTS = {"Fu1": "Fa1", "Fu2": "Fa2"}


def _loop_wiring(ctrl: SSBatch, act: SSBatch, open_inputs: tuple[str, ...]) -> dict:
    """Connections of the controller and actuator inputs (to the plant's outputs and the commanded forces)."""
    conn: dict = {}
    for name in ctrl.inputs:
        if name not in open_inputs:
            conn[name] = {name.split(":", 1)[-1]: 1.0}
    for name in act.inputs:
        if name.startswith("Fc_in"):
            conn[name] = {f"Fc{name[-1]}": 1.0}
        else:
            conn[name] = {name.split(":", 1)[-1]: 1.0}
    return conn


def _flattened(plant_conn: dict, plant_inputs: dict, loop_conn: dict) -> dict:
    """The connections of one connect of the plant's blocks with the controller and actuator: the plant's
    own, the loop's, and each applied force wired straight to the block inputs its plant force input
    (:data:`FORCE_INPUTS`) feeds."""
    conn = {dest: dict(srcs) for dest, srcs in plant_conn.items()}
    conn.update(loop_conn)
    for fu, fa in FORCE_INPUTS.items():
        for dest, gain in plant_inputs[fu].items():
            into = conn.setdefault(dest, {})
            into[fa] = into.get(fa, 0.0) + gain
    return conn


def build(values: Mapping[str, np.ndarray], config: Config, ctrl: SSBatch | None = None,
          open_inputs: tuple[str, ...] = ()) -> ClosedLoop:
    """Closed loop for a population of designs (all values arrays ``(P,)`` or scalars).

    ``ctrl`` replaces the study strategy's controller block; controller inputs
    named in ``open_inputs`` are left unconnected and become inputs of the closed
    loop after ``vw1..vw4``; the strategy's own ``open_inputs`` (the force of a
    static nonlinearity, fed by the time-domain route) are always left open.

    The plant's blocks, the controller and the actuator are connected at once
    (one :func:`railopt.linear.connect`); a strategy whose design reads the
    plant's matrices (``StrategySpec.needs_plant``: LQG) gets the plant connected
    first (:func:`build_plant`), then the loop around it.
    """
    values = as_arrays(values)
    P = population_size(values)
    strategy = STRATEGIES[config.strategy]
    nested = ctrl is None and strategy.build is not None and strategy.needs_plant
    if nested:
        plant, ok = build_plant(values, config)
    else:
        blocks, plant_conn, plant_inputs, plant_outputs, ok = _plant_wiring(values, config)
        plant = None
    if ctrl is None and strategy.build:
        ctrl = strategy.build(values, plant, config.track)
        open_inputs = tuple(open_inputs) + tuple(i for i in strategy.open_inputs if i not in open_inputs)
    if ctrl is None:
        ctrl = static_gain(np.zeros((P, 2, 0)), (), ("Fc1", "Fc2"))
    act_spec = ACTUATORS[config.actuator]
    act = act_spec.build(values, plant, config.track) if act_spec.build else None
    if act is None:
        act = IDEAL_ACTUATOR
    conn = _loop_wiring(ctrl, act, tuple(open_inputs))
    inputs = [f"vw{j}" for j in range(1, 5)] + list(open_inputs)
    if nested:
        plant = rename(plant, inputs={fu: f"{fu}_in" for fu in FORCE_INPUTS})
        conn.update({f"{fu}_in": {fa: 1.0} for fu, fa in FORCE_INPUTS.items()})
        sys = connect([plant, ctrl, act], conn, inputs, list(plant.outputs) + ["Fc1", "Fc2", "Fa1", "Fa2"])
    else:
        sys = connect(blocks + [ctrl, act], _flattened(plant_conn, plant_inputs, conn), inputs,
                      plant_outputs + ["Fc1", "Fc2", "Fa1", "Fa2"])
    for block in (ctrl, act):               # a block that could not be designed for a design (NaN): not realisable
        ok = ok & block.finite()            # (a block of one design applies to all)
    return ClosedLoop(sys, ok, values, config)
