"""Electromechanical secondary actuator with a PI force loop (thesis 3.6, Eq. 3.77–3.81, Fig. 3.12–3.16).

A motor drives a lead screw through a coupling; the nut (mass m_sc) pushes the
body through the screw/bushing stiffness k_sc and friction c_sc.  With the
coupling deflection ``psi = n_sc theta_m - z_m`` and the screw deflection
``delta = z_m - z_act`` as states, only the actuator *velocity* z'_act enters
(the block needs no displacement input):

    L_arm i'   = -R_arm i - K_emf theta'_m + v_c                    (Eq. 3.78)
    J_m theta''_m = K_t i - n_sc k_c psi - c_m theta'_m              (Eq. 3.77)
    m_sc z''_m = -k_sc delta - c_sc (z'_m - z'_act) + k_c psi        (Eq. 3.79)
    F_act      =  k_sc delta + c_sc (z'_m - z'_act)                  (Eq. 3.80)

Coordinates are measured from the actuator's base (the bogie); the base
acceleration acting on the small nut mass and the rotor is neglected, as in
Eq. 3.79.  A positive F_act pushes the body up (Eq. 3.38), so the extension is
``z_act,i = -z_D,i`` and the block's vehicle input is ``z'_D,i``.

Force control (Eq. 3.81, Fig. 3.14): ``v_c = k_pc (1 + 1/(T_ic s)) (F_c - F_act)``.
The open-loop comparison of Fig. 3.15–3.16 drives ``v_c = K F_c`` with K giving
a unit static force gain on a blocked actuator, ``K = R_arm n_sc / K_t``.

Parameter values: ``configs/actuator/electromechanical.yaml`` (provenance there).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from . import population_size
from .linear import SSBatch, append, connect
from .networks import ParamSpec

__all__ = ["EM_KEYS", "ACTUATOR_DIR", "load_defaults", "ELECTROMECHANICAL_PARAMS", "motor_screw", "pi_controller",
           "actuator_alone", "electromechanical_block", "unit_gain", "bandwidth"]

ACTUATOR_DIR = Path(__file__).resolve().parent.parent / "configs" / "actuator"

#: parameter -> (unit, meaning, bounds)
EM_KEYS: dict[str, tuple[str, str, tuple[float, float]]] = {
    "n_sc": ("m/rad", "screw pitch (lead / 2 pi)", (1e-4, 1e-2)),
    "J_m": ("kg m^2", "rotor inertia", (1e-5, 1e-1)),
    "c_m": ("N m s/rad", "motor viscous friction", (0.0, 1.0)),
    "K_t": ("N m/A", "motor torque constant", (0.05, 20.0)),
    "K_emf": ("V s/rad", "back-emf constant", (0.05, 20.0)),
    "R_arm": ("Ohm", "armature resistance", (1e-3, 100.0)),
    "L_arm": ("H", "armature inductance", (1e-5, 1.0)),
    "k_c": ("N/m", "coupling stiffness (linear equivalent)", (1e5, 1e10)),
    "m_sc": ("kg", "screw mass (concentrated)", (0.1, 200.0)),
    "k_sc": ("N/m", "screw and bushing stiffness", (1e5, 1e10)),
    "c_sc": ("N s/m", "screw and bushing friction", (0.0, 1e6)),
    "k_pc": ("V/N", "PI force-loop proportional gain (Eq. 3.81)", (1e-4, 1.0)),
    "T_ic": ("s", "PI force-loop integral time (Eq. 3.81)", (1e-3, 10.0)),
}


def load_defaults(path: Path | None = None) -> dict[str, float]:
    """Actuator values from ``configs/actuator/electromechanical.yaml`` (every key of EM_KEYS, SI)."""
    path = path or ACTUATOR_DIR / "electromechanical.yaml"
    raw = yaml.safe_load(path.read_text())
    missing = [k for k in EM_KEYS if k not in raw]
    unknown = [k for k in raw if k not in EM_KEYS]
    if missing or unknown:
        raise ValueError(f"{path}: missing {missing}, unknown {unknown}; allowed: {', '.join(EM_KEYS)}")
    return {k: float(raw[k]) for k in EM_KEYS}


ELECTROMECHANICAL_PARAMS: tuple[ParamSpec, ...] = tuple(
    ParamSpec(k, unit, value, bounds, bounds[0] > 0, True, doc)
    for (k, (unit, doc, bounds)), value in zip(EM_KEYS.items(), load_defaults().values()))


def _get(values, key, P) -> np.ndarray:
    return np.broadcast_to(np.asarray(values[key], float), (P,)).copy()


def motor_screw(values, P: int, tag: str = "") -> SSBatch:
    """Uncontrolled actuator, Eq. 3.77–3.80: inputs ``v_c, zact_dot``, output ``F_act``.

    States ``i, theta'_m, psi = n theta - z_m, delta = z_m - z_act, z'_m``.
    """
    g = {k: _get(values, k, P) for k in EM_KEYS}
    n, L, R, Ke, Kt, J, cm = g["n_sc"], g["L_arm"], g["R_arm"], g["K_emf"], g["K_t"], g["J_m"], g["c_m"]
    kc, ksc, csc, msc = g["k_c"], g["k_sc"], g["c_sc"], g["m_sc"]
    A = np.zeros((P, 5, 5))
    B = np.zeros((P, 5, 2))
    A[:, 0, 0], A[:, 0, 1] = -R / L, -Ke / L
    B[:, 0, 0] = 1.0 / L
    A[:, 1, 0], A[:, 1, 1], A[:, 1, 2] = Kt / J, -cm / J, -n * kc / J
    A[:, 2, 1], A[:, 2, 4] = n, -1.0
    A[:, 3, 4] = 1.0
    B[:, 3, 1] = -1.0
    A[:, 4, 2], A[:, 4, 3], A[:, 4, 4] = kc / msc, -ksc / msc, -csc / msc
    B[:, 4, 1] = csc / msc
    C = np.zeros((P, 1, 5))
    C[:, 0, 3], C[:, 0, 4] = ksc, csc
    D = np.zeros((P, 1, 2))
    D[:, 0, 1] = -csc
    states = tuple(f"act{tag}_{s}" for s in ("i", "w", "psi", "delta", "vm"))
    return SSBatch(A, B, C, D, states, (f"v_c{tag}", f"zact_dot{tag}"), (f"F_act{tag}",))


def pi_controller(values, P: int, tag: str = "") -> SSBatch:
    """PI force loop, Eq. 3.81: ``v_c = k_pc (1 + 1/(T_ic s)) (F_c - F_act)``; inputs ``F_ref, F_meas``."""
    k, T = _get(values, "k_pc", P), _get(values, "T_ic", P)
    A = np.zeros((P, 1, 1))
    B = np.zeros((P, 1, 2))
    B[:, 0, 0], B[:, 0, 1] = 1.0, -1.0
    C = (k / T)[:, None, None] * np.ones((P, 1, 1))
    D = np.zeros((P, 1, 2))
    D[:, 0, 0], D[:, 0, 1] = k, -k
    return SSBatch(A, B, C, D, (f"act{tag}_pi",), (f"F_ref{tag}", f"F_meas{tag}"), (f"v_pi{tag}",))


def unit_gain(values, P: int = 1) -> np.ndarray:
    """Open-loop static drive ``K = R_arm n_sc / K_t`` (V/N): unit force gain on a blocked actuator."""
    return _get(values, "R_arm", P) * _get(values, "n_sc", P) / _get(values, "K_t", P)


def actuator_alone(values, loop: str = "pi", tag: str = "") -> SSBatch:
    """The actuator of Fig. 3.14 alone: inputs ``Fc, zact_dot``, output ``F_act``.

    ``loop="pi"``: the PI force loop of Eq. 3.81; ``loop="open"``: ``v_c = K F_c``
    with the unit-gain K of :func:`unit_gain` (the comparison of Fig. 3.15–3.16).
    """
    P = population_size(values)
    motor = motor_screw(values, P, tag)
    if loop == "open":
        K = unit_gain(values, P)
        sys = SSBatch(motor.A, motor.B * np.stack([K, np.ones(P)], axis=1)[:, None, :], motor.C,
                      motor.D * np.stack([K, np.ones(P)], axis=1)[:, None, :], motor.states,
                      (f"Fc{tag}", f"zact_dot{tag}"), motor.outputs)
        return sys
    if loop != "pi":
        raise ValueError(f"unknown actuator loop {loop!r}; allowed: pi, open")
    pi = pi_controller(values, P, tag)
    return connect([motor, pi], {f"v_c{tag}": {f"v_pi{tag}": 1.0}, f"F_meas{tag}": {f"F_act{tag}": 1.0}},
                   {f"Fc{tag}": {f"F_ref{tag}": 1.0}, f"zact_dot{tag}": {f"zact_dot{tag}": 1.0}},
                   [f"F_act{tag}"])


def electromechanical_block(values, plant=None, track=None) -> SSBatch:
    """Both secondary actuators with their PI force loops: inputs ``Fc_in1, Fc_in2, act:zDdot1, act:zDdot2``.

    The extension of actuator i is ``z_act,i = -z_D,i`` (it lengthens when the
    body rises over the bogie), so ``z'_act,i = -z'_D,i``.  Outputs ``Fa1, Fa2``.
    """
    blocks = []
    for i in (1, 2):
        a = actuator_alone(values, "pi", tag=str(i))
        a = SSBatch(a.A, a.B * np.array([1.0, -1.0]), a.C, a.D * np.array([1.0, -1.0]), a.states,
                    (f"Fc_in{i}", f"act:zDdot{i}"), (f"Fa{i}",))
        blocks.append(a)
    return append(*blocks)


def bandwidth(sys: SSBatch, inp: str, out: str, level_db: float = -3.0,
              f: np.ndarray | None = None) -> np.ndarray:
    """Lowest frequency (Hz) at which ``|G|`` falls ``level_db`` below its static value, per design."""
    f = np.logspace(-2, 3, 4001) if f is None else f
    G = np.abs(sys.select([inp], [out]).freqresp(2 * np.pi * f)[:, :, 0, 0])
    ref = np.abs(sys.select([inp], [out]).freqresp(np.array([0.0]))[:, 0, 0, 0])
    below = G < ref[:, None] * 10 ** (level_db / 20)
    idx = np.argmax(below, axis=1)
    return np.where(below.any(axis=1), f[idx], np.inf)
