"""Signals the controller follows: the training excitation (41) and the
piecewise-constant references (42-43). Times in s, flows in m^3/s, levels in m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ControllerParameterError


@dataclass(frozen=True)
class PiecewiseConstant:
    """value(t) = values[i] for ends[i-1] < t <= ends[i]; the last value holds after the last end.

    Eq. 42 is ``PiecewiseConstant((400, 700, 1500), (0.15, 0.3, 0.15))``.
    """

    ends: tuple[float, ...]
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.ends) != len(self.values) or not self.values:
            raise ControllerParameterError("piecewise reference needs as many end times as values (>= 1)")
        if any(b <= a for a, b in zip(self.ends, self.ends[1:])):
            raise ControllerParameterError(f"piecewise reference end times {self.ends} must increase strictly")
        if not all(math.isfinite(v) for v in (*self.ends, *self.values)):
            raise ControllerParameterError("piecewise reference times and values must be finite")

    def __call__(self, time: float) -> float:
        for end, value in zip(self.ends, self.values):
            if time <= end:
                return float(value)
        return float(self.values[-1])


def paper_references() -> tuple[PiecewiseConstant, PiecewiseConstant]:
    """h1_ref (eq. 42) and h2_ref (eq. 43), m."""
    return (
        PiecewiseConstant((400.0, 700.0, 1500.0), (0.15, 0.3, 0.15)),
        PiecewiseConstant((400.0, 700.0, 1000.0, 1500.0), (0.2, 0.4, 0.2, 0.05)),
    )


@dataclass(frozen=True)
class TrainingExcitation:
    """Eq. 41: Q1 = Q2 = u_t when t* mod 10 is even, else 0, for 0 <= t* <= duration.

    u_t = amplitude cos(2 pi t* / period + phase_i) + offset. With Ts = 5 s the samples
    alternate between u_t (t* = 0, 10, 20 ...) and 0 (t* = 5, 15, ...).

    ``phases`` (rad, one per input; empty: all 0, the paper's Q1 = Q2) shifts each
    input's cosine: with different phases the inputs are no longer equal, so the
    model can tell them apart (the paper's (41) never excites Q1 - Q2).
    """

    duration: float = 100.0  # s
    amplitude: float = 2e-5  # m^3/s
    offset: float = 8e-5  # m^3/s
    period: float = 100.0  # s
    inputs: int = 2
    phases: tuple[float, ...] = ()  # rad

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration) and self.duration >= 0):
            raise ControllerParameterError(f"training duration={self.duration!r} is invalid: finite and >= 0 s")
        if not (math.isfinite(self.period) and self.period > 0):
            raise ControllerParameterError(f"training period={self.period!r} is invalid: finite and > 0 s")
        if self.phases and (len(self.phases) != self.inputs or not all(math.isfinite(p) for p in self.phases)):
            raise ControllerParameterError(f"training phases={list(self.phases)} are invalid: valid is none or "
                                           f"{self.inputs} finite values in rad, one per input")

    def active(self, time: float) -> bool:
        return time <= self.duration + 1e-9

    def __call__(self, time: float) -> np.ndarray:
        even = (int(round(time)) % 10) % 2 == 0  # "t* mod 10 is even", t* in whole seconds
        if not even:
            return np.zeros(self.inputs)
        phases = self.phases or (0.0,) * self.inputs
        # math.cos, not np.cos: the paper's case stays bit-identical (the closed loop amplifies round-off)
        return np.array([self.amplitude * math.cos(2.0 * math.pi * time / self.period + phase) + self.offset
                         for phase in phases])
