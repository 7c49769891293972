"""The fleet overview: one row per loop on the domain, from ``/diagnostics`` (state, mode, alarms) and the
loop's own topics (late samples, Σe²/N so far), filterable. No middleware.

A loop is the namespace of its nodes' statuses (``/fleet/loop0001/controller_node`` belongs to
``/fleet/loop0001``). A node is **stale** when no status of it arrived for ``STALE_PERIODS`` of its own
period (the median of its last intervals; ``DEFAULT_PERIOD`` before the second status, diagnostic_updater's
1 s), and a loop with a stale node shows STALE first: a node that stopped or waits without saying so is as
visible as one that reports a fault.
"""

from __future__ import annotations

import collections
import statistics
from dataclasses import dataclass, field

LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}  # diagnostic_msgs' levels (STALE = 3 there too)
STALE = 3
STALE_PERIODS = 3.0
DEFAULT_PERIOD = 1.0  # s, diagnostic_updater's default period
AGE_STEP = 5  # s, the resolution of a row's "last status": a row moves when it steps, not every second


def loop_of(node: str) -> str:
    """The namespace of a fully qualified node name ("/" for a node in the root namespace)."""
    head = node.rstrip("/").rsplit("/", 1)[0]
    return head or "/"


@dataclass
class NodeStatus:
    """The newest status of one node and when statuses arrived (monotonic s)."""

    name: str
    level: int
    message: str
    values: dict[str, str]
    received: float
    intervals: collections.deque = field(default_factory=lambda: collections.deque(maxlen=8))

    @property
    def period(self) -> float:
        return statistics.median(self.intervals) if self.intervals else DEFAULT_PERIOD

    def age(self, now: float) -> float:
        return now - self.received

    def stale(self, now: float) -> bool:
        return self.age(now) > STALE_PERIODS * self.period


@dataclass
class Row:
    loop: str
    state: str  # OK, WARN, ERROR or STALE
    mode: str  # the controller's control_mode ("" before its first status)
    alarms: str  # every node's message that is not "ok", and why a node is stale
    late: int | None  # late samples seen (None: the loop's plant diagnostics not seen)
    e2: float | None  # Σe²/N so far, m² (None: nothing counted yet)
    samples: int  # the newest sample seen
    age: float  # s since the loop's newest status

    def as_dict(self) -> dict:
        return {"loop": self.loop, "state": self.state, "mode": self.mode, "alarms": self.alarms,
                "late": "–" if self.late is None else self.late,
                "e2": "–" if self.e2 is None else f"{self.e2:.4e}", "sample": self.samples,
                "age": f"{AGE_STEP * int(self.age // AGE_STEP)} s"}


class FleetTable:
    """Every loop seen on ``/diagnostics``; ``figures(loop)`` gives (late, Σe²/N, sample) of a loop the
    console follows (its LoopView), else (None, None, -1)."""

    def __init__(self, figures=None):
        self.nodes: dict[str, NodeStatus] = {}
        self.loops: dict[str, list[str]] = {}  # loop -> its nodes, in the order first seen
        self._figures = figures or (lambda loop: (None, None, -1))
        self.version = 0  # bumped by every status: a page redraws only when it moved

    def on_status(self, name: str, level: int, message: str, values: dict[str, str], now: float) -> None:
        status = self.nodes.get(name)
        if status is None:
            self.nodes[name] = NodeStatus(name, level, message, dict(values), now)
            self.loops.setdefault(loop_of(name), []).append(name)
        else:
            status.intervals.append(now - status.received)
            status.level, status.message, status.values, status.received = level, message, dict(values), now
        self.version += 1

    def row(self, loop: str, now: float) -> Row:
        statuses = [self.nodes[name] for name in self.loops.get(loop, [])]
        alarms, level = [], 0
        for status in statuses:
            short = status.name.rsplit("/", 1)[-1]
            stale = status.stale(now)
            level = max(level, STALE if stale else status.level)
            if stale:
                alarms.append(f"{short}: no status for {status.age(now):.0f} s (period {status.period:.3g} s)")
            if status.message and status.message != "ok":
                alarms.append(f"{short}: {status.message}")
        mode = next((s.values["control_mode"] for s in statuses if "control_mode" in s.values), "")
        late, e2, sample = self._figures(loop)
        age = min((s.age(now) for s in statuses), default=0.0)
        return Row(loop, LEVELS.get(level, str(level)), mode, "; ".join(alarms), late, e2, sample, age)

    def rows(self, now: float, text: str = "") -> list[Row]:
        """Every loop's row, sorted by loop; only those whose row mentions ``text`` (any case) if given."""
        rows = [self.row(loop, now) for loop in sorted(self.loops)]
        if not text:
            return rows
        needle = text.lower()
        return [row for row in rows if needle in " ".join(str(v) for v in row.as_dict().values()).lower()]
