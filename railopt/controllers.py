"""Active secondary control strategies (thesis Ch. 5.3) as state-space blocks.

A strategy is a registry entry: its parameters (name, unit, default, bounds)
and a ``build(params, plant, track)`` function that returns a controller block
whose outputs are the commanded forces ``Fc1, Fc2`` and whose inputs are named
outputs of the plant (``vel_L``, ``zD1``, ``acc_L``, …).  The plant is the
vehicle with its passive secondary (inputs ``vw1..4`` and ``Fu1, Fu2``), so any
strategy combines with any layout.  ``passive`` has no controller.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from .linear import SSBatch
from .networks import ParamSpec

__all__ = ["StrategySpec", "STRATEGIES", "ActuatorSpec", "ACTUATORS"]


@dataclass(frozen=True)
class StrategySpec:
    name: str
    params: tuple[ParamSpec, ...] = field(default_factory=tuple)
    build: Callable[..., SSBatch | None] | None = None
    linear: bool = True
    doc: str = ""
    #: for nonlinear strategies: ``evaluate(values, config) -> index DataFrame`` (time-domain route)
    evaluate: Callable[..., object] | None = None

    def param(self, name: str) -> ParamSpec:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)


@dataclass(frozen=True)
class ActuatorSpec:
    name: str
    params: tuple[ParamSpec, ...] = field(default_factory=tuple)
    build: Callable[..., SSBatch | None] | None = None   # None: ideal, F_act = F_c
    doc: str = ""

    def param(self, name: str) -> ParamSpec:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)


STRATEGIES: dict[str, StrategySpec] = {
    "passive": StrategySpec("passive", (), None, True, "no active control"),
}

ACTUATORS: dict[str, ActuatorSpec] = {
    "ideal": ActuatorSpec("ideal", (), None, "F_act = F_c"),
}
