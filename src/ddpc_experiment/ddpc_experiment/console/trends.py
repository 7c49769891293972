"""One loop's trend: what arrived for each sample, kept in arrival order so a page draws only what is new.

A series is a named line of the trend (``tank 1``, ``reference 1``, ``pump 2``, ``flow_max 1``, ...), each
point (t_k, value) of sample k. The page asks for the points after the last serial it drew
(:meth:`Trend.since`), or for the whole run on request (:meth:`Trend.window`).
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

CAPACITY = 200_000  # points kept per trend: a day of a 5 s loop with 20 series, about 40 MB at most


@dataclass(frozen=True)
class Point:
    serial: int  # arrival order in this trend, from 1
    series: str
    sample: int
    time: float  # s, the sample time t_k
    value: float


class Trend:
    """The newest ``capacity`` points of one loop, in arrival order; each series in the order first seen.
    ``panel`` of a series says where the page draws it: "outputs" or "inputs"."""

    def __init__(self, capacity: int = CAPACITY):
        self.points: collections.deque[Point] = collections.deque(maxlen=capacity)
        self.panels: dict[str, str] = {}  # series -> panel, in the order first seen
        self.serial = 0
        self.last_time = -math.inf  # s, the newest sample time seen

    def add(self, panel: str, series: str, sample: int, time: float, value: float) -> None:
        if not math.isfinite(value):
            return
        self.panels.setdefault(series, panel)
        self.serial += 1
        self.points.append(Point(self.serial, series, sample, time, float(value)))
        self.last_time = max(self.last_time, time)

    def since(self, serial: int) -> list[Point]:
        """The points after ``serial`` (0: every point kept), oldest first."""
        if not self.points or serial >= self.points[-1].serial:
            return []
        first = self.points[0].serial
        start = max(0, serial + 1 - first)
        return [self.points[i] for i in range(start, len(self.points))]

    def window(self, seconds: float | None) -> list[Point]:
        """The points of the last ``seconds`` of sample time (None: every point kept), oldest first."""
        if seconds is None:
            return list(self.points)
        start = self.last_time - seconds
        return [point for point in self.points if point.time >= start]


def by_series(points) -> dict[str, tuple[list[float], list[float]]]:
    """{series: (times, values)} of ``points``, in order."""
    out: dict[str, tuple[list[float], list[float]]] = {}
    for point in points:
        times, values = out.setdefault(point.series, ([], []))
        times.append(point.time)
        values.append(point.value)
    return out
