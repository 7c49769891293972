"""Who may publish what a node subscribes to, and who sent the message in hand.

A well-formed message from the wrong writer (a second controller, an operator's
``ros2 topic pub``, an attacker) passes every check of the contract. So each
node names, per subscribed topic, the ROS nodes it expects to write it
(parameters ``levels_writers``, ``flows_writers``, ``weights_writers``: node
names relative to the node's namespace or absolute, fnmatch patterns, comma
separated, ``*`` for anyone), and the node learns who wrote each message: the
writer's gid comes with every message (attributed.py), and the ROS graph
(``get_publishers_info_by_topic``) names the ROS node that owns it. A writer
that belongs to no ROS node (a bare DDS program) is unexpected. A container's
nodes, whose messages come without their writer, still see every writer on
their topics in the graph: an unexpected one there puts them into their safe
action. SROS2 access control (docs/security.md) refuses such writers first.

Nothing here imports middleware.
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass

from .errors import ParameterError
from .parameters import ParameterSpec


@dataclass(frozen=True)
class Writer:
    """A DDS writer: its GUID (hex) and the fully qualified name of its ROS node (None: not a ROS node)."""

    gid: str
    node: str | None = None

    def __str__(self) -> str:
        return f"{self.node or 'a writer of no ROS node'} (gid {self.gid})"


@dataclass(frozen=True)
class MessageSource:
    """What the runtime knows of the message being delivered: its writer and its source timestamp."""

    writer: Writer | None = None  # None: not known (a container's node, or a writer the graph names only later)
    stamp: float | None = None  # s since the epoch, when the writer wrote it; None: unknown


UNKNOWN = MessageSource()


def later(stamp: float | None, other: float | None) -> float | None:
    """The later of two source times of one value, None (unknown) if either is: of a value written twice,
    the later writing is the one judged for causality, and one of unknown time is not judged at all."""
    return None if stamp is None or other is None else max(stamp, other)


# s: a writer whose ROS node is not yet known (its ros_discovery_info entry can arrive after its first data;
# rmw then names it _NODE_NAME_UNKNOWN_) is given this long before it counts as unexpected
GRAPH_GRACE = 0.5
# s: a writer that discovery shows and the graph does not name yet is reported as of no ROS node only after
# this long (its messages are judged after GRAPH_GRACE): on a loaded host a run's own estimator stayed unnamed
# for longer than GRAPH_GRACE and was reported as an intruder, its messages all accepted
DISCOVERY_GRACE = 5.0
UNKNOWN_NODE_NAMES = ("_NODE_NAME_UNKNOWN_", "_NODE_NAMESPACE_UNKNOWN_")  # rmw_dds_common's placeholders

PLANT_NAMES = "plant_node,quadruple_tank_node"  # the simulated plants the project ships

# who writes each ddpc topic in a namespace: the nodes' *_writers defaults, and what a recorder trusts for its metrics
ROLE_WRITERS = {"levels": PLANT_NAMES, "plant/diagnostics": PLANT_NAMES, "flows": "controller_node",
                "reference": "controller_node", "controller/diagnostics": "controller_node",
                "weights": "estimator_node", "estimator/diagnostics": "estimator_node", "setpoint": "*"}


def writers_parameter(topic: str, default: str, role: str) -> ParameterSpec:
    return ParameterSpec(f"{topic}_writers", default,
                         f"ROS nodes that may publish {topic} ({role}): names relative to this node's namespace or "
                         "absolute, fnmatch patterns, comma-separated; '*' for anyone")


def _patterns(text: str, namespace: str) -> tuple[str, ...]:
    """The absolute node-name patterns of a ``*_writers`` parameter; () means anyone."""
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise ParameterError(f"writers parameter {text!r} is empty: valid is node names, patterns, or '*'")
    if "*" in names:
        return ()
    prefix = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return tuple(name if name.startswith("/") else f"{prefix}/{name}" for name in names)


class WriterPolicy:
    """Which writers a node accepts on each of its topics, and which unexpected ones it has already reported."""

    def __init__(self, namespace: str, allowed: dict[str, str]):
        self.allowed = {topic: _patterns(text, namespace) for topic, text in allowed.items()}
        self.reported: dict[str, Writer] = {}  # gid -> unexpected writer seen on any topic

    def expected(self, topic: str) -> str:
        patterns = self.allowed.get(topic, ())
        return ", ".join(patterns) if patterns else "anyone"

    def permits(self, topic: str, writer: Writer | None) -> bool:
        """True unless ``writer`` is known and not among the topic's expected writers."""
        patterns = self.allowed.get(topic, ())
        if writer is None or not patterns:
            return True
        return writer.node is not None and any(fnmatch.fnmatchcase(writer.node, p) for p in patterns)

    def new_unexpected(self, topic: str, writers) -> list[Writer]:
        """The writers in ``writers`` (discovered on ``topic``) that are unexpected and not reported yet."""
        fresh = []
        for writer in writers:
            if not self.permits(topic, writer) and writer.gid not in self.reported:
                self.reported[writer.gid] = writer
                fresh.append(writer)
        return fresh
