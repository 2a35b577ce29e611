"""Sensor models of the glove's drives: encoder counts, potentiometer and load-cell
noise (seed 002's hardware, docs/glove.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from handsim.errors import HandsimError


@dataclass(frozen=True)
class SensorSpec:
    """Sensor models of the glove and its bench (seed 002, Sec. III-A and V-A).

    encoder_cpr : counts per motor-shaft revolution of the magnetic encoder (12, the
        Pololu magnetic encoder on the gear motor's back shaft); the motor position
        resolution is lead / (cpr · gear ratio), 4.4 µm for the LSEA.
    pot_noise : standard deviation (rad) of the angular potentiometer (Bourns 3382H)
        reading of the driven joint; 0.1° by default (an assumption: the seed reports
        vibration noise but no number).
    pot_resolution : quantisation of that reading (rad): 12-bit ADC over the
        potentiometer's 240° electrical travel (0.059°).
    load_cell_noise : standard deviation (N) of the load cell (ATI mini45 in the
        seed, resolution 0.25 N): 0.125 N, so that ±0.25 N is a 2-σ band.
    load_cell_resolution : quantisation of the load cell reading (N), 0.25 N.
    """

    encoder_cpr: int = 12
    pot_noise: float = math.radians(0.1)
    pot_resolution: float = math.radians(240.0) / 4096
    load_cell_noise: float = 0.125
    load_cell_resolution: float = 0.25

    def __post_init__(self) -> None:
        if not (isinstance(self.encoder_cpr, int) and self.encoder_cpr >= 1):
            raise HandsimError(f"encoder_cpr must be a positive integer, got {self.encoder_cpr!r}")
        for name in ("pot_noise", "pot_resolution", "load_cell_noise", "load_cell_resolution"):
            value = getattr(self, name)
            if not value >= 0:
                raise HandsimError(f"{name} must be >= 0, got {value!r}")


def quantise(x, step: float):
    """Round to a multiple of ``step`` (no rounding when step is 0)."""
    x = np.asarray(x, dtype=float)
    return x if step <= 0 else np.round(x / step) * step
