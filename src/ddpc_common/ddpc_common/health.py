"""A node's health as ROS tools show it: one ``diagnostic_msgs/DiagnosticStatus`` per node on the standard
``/diagnostics`` topic (``rqt_robot_monitor``, Foxglove's diagnostics panel, ``ros2 topic echo /diagnostics``),
published at a fixed period as diagnostic_updater does, also while the node waits (node_base.DdpcNode). No
middleware: the node turns a :class:`Health` into its message.

Levels are diagnostic_msgs' own: OK, WARN (the loop runs, degraded: a fallback, the watchdog, an unexpected
writer, late or held flows, a filter reset), ERROR (the node took its safe action on a conflict).
"""

from __future__ import annotations

from dataclasses import dataclass

OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}
TOPIC = "/diagnostics"  # absolute, as diagnostic_updater publishes it: one topic for every node of the system


@dataclass(frozen=True)
class Health:
    level: int  # OK, WARN or ERROR
    name: str  # the node's fully qualified name
    message: str  # what is wrong, or "ok"
    hardware_id: str  # what the node runs: plant, estimator or controller
    values: tuple[tuple[str, str], ...]  # key-value pairs: the node's diagnostics fields and its state


def level_of(problems) -> int:
    """The worst level of ``problems`` ([(level, text)]), OK for none."""
    return max((problem_level for problem_level, _ in problems), default=OK)


def health(name: str, hardware_id: str, fields, values, problems) -> Health:
    """The status of node ``name`` from its diagnostics ``fields`` and ``values`` and its ``problems``
    ([(level, text)]): the worst level, the problems' texts, every field as a key-value pair."""
    problems = list(problems)
    level = level_of(problems)
    message = "; ".join(text for _, text in problems) or "ok"
    pairs = tuple((field, value if isinstance(value, str) else f"{float(value):g}")
                  for field, value in zip(fields, values))
    return Health(level, name, message, hardware_id, pairs)
