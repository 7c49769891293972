"""The references the controller follows: piecewise-constant profiles (eqs. 42-43).
Times in s, levels in m. The training excitation (41) is in excitation.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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


def schedule(ends, values) -> tuple[PiecewiseConstant, ...]:
    """One profile per controlled output from a table: row i (l values, m) holds for ends[i-1] < t <= ends[i].

    ``values`` is a list of rows of l values, or its row-major flattening. The paper's
    (42-43) on their common end times 400, 700, 1000, 1500 s is ``schedule((400, 700,
    1000, 1500), ((0.15, 0.2), (0.3, 0.4), (0.15, 0.2), (0.15, 0.05)))``.
    """
    ends = tuple(float(end) for end in ends)
    flat = [float(v) for row in values for v in (row if isinstance(row, (list, tuple)) else (row,))]
    if not ends or not flat or len(flat) % len(ends):
        raise ControllerParameterError(f"reference schedule: {len(flat)} values for {len(ends)} end times; valid is "
                                       "one row of l values per end time (l >= 1)")
    controlled = len(flat) // len(ends)
    return tuple(PiecewiseConstant(ends, tuple(flat[i::controlled])) for i in range(controlled))


def schedule_table(references) -> tuple[tuple[float, ...], tuple[tuple[float, ...], ...]]:
    """The inverse of :func:`schedule`: (ends, rows) on the union of the profiles' end times."""
    ends = tuple(sorted({end for profile in references for end in profile.ends}))
    return ends, tuple(tuple(profile(end) for profile in references) for end in ends)
