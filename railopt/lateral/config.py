"""Configuration of a lateral study below the study-file boundary (validated, frozen)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .response import Curve, LateralTrack

__all__ = ["Speeds", "LateralConfig"]


@dataclass(frozen=True)
class Speeds:
    """Speed range of the stability indices (m/s): grid ``min..max`` with ``n`` points; the
    critical-speed search runs to ``search_max``."""

    min: float = 5.0
    max: float = 55.0
    n: int = 11
    search_max: float = 150.0

    @property
    def grid(self) -> np.ndarray:
        return np.linspace(self.min, self.max, self.n)


@dataclass(frozen=True)
class LateralConfig:
    layout: str = "none"                      # primary-yaw network: none, L1, L2, custom
    network: str | None = None                # the network string of a custom layout
    strategy: str = "passive"                 # passive or absolute_stiffness
    actuator: str = "ideal"
    track: LateralTrack = field(default_factory=LateralTrack)
    curve: Curve = field(default_factory=Curve)
    speeds: Speeds = field(default_factory=Speeds)
