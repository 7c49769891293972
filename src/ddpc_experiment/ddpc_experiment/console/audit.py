"""The audit trail as the console shows it: who changed what, from what to what, at which sample.

What comes from /parameter_events (the node, the new values, when), the old values from what the console
read before (GetParameters) or saw announced, who from the node's service introspection
(ddpc_common.parameter_callers: a change no request asked for is the node's own, a scenario's operations or
its own reset), and at which sample from the ``changes`` count of the node's diagnostics: the sample where the
count steps is the one the change took effect at (docs/operations.md). No middleware.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ddpc_common.parameter_callers import RequestLog

# rclpy's own parameters on every node: announced on /parameter_events, but not counted as the node's changes
ROS_OWN = ("use_sim_time", "start_type_description_service")
OWN = "the node itself (a scenario operation or its own reset)"


@dataclass
class Change:
    node: str
    stamp_ns: int  # when the node announced it
    values: dict[str, tuple[object, object]]  # name -> (old, new); old None when the console did not know it
    sample: int | None = None  # the sample it took effect at, once the node's count stepped
    caller: str = ""  # filled by AuditTrail.entries


@dataclass
class AuditTrail:
    values: dict[str, dict[str, object]] = field(default_factory=dict)  # node -> name -> value known
    changes: list[Change] = field(default_factory=list)  # oldest first
    requests: dict[str, RequestLog] = field(default_factory=dict)  # node -> its requests received
    counts: dict[str, int] = field(default_factory=dict)  # node -> changes count last seen
    introspected: set[str] = field(default_factory=set)  # nodes whose requests the console sees
    version: int = 0

    def know(self, node: str, values: dict[str, object]) -> None:
        self.values.setdefault(node, {}).update(values)

    def on_parameter_event(self, node: str, stamp_ns: int, changed: dict[str, object]) -> Change | None:
        changed = {name: value for name, value in changed.items() if name not in ROS_OWN}
        if not changed:
            return None
        known = self.values.setdefault(node, {})
        change = Change(node, stamp_ns, {name: (known.get(name), value) for name, value in changed.items()})
        known.update(changed)
        self.changes.append(change)
        self.version += 1
        return change

    def on_request(self, node: str, stamp_ns: int, caller: str) -> None:
        self.requests.setdefault(node, RequestLog()).received(stamp_ns, caller)
        self.version += 1

    def on_changes_count(self, node: str, sample: int, count: int) -> None:
        """The node's ``changes`` count at ``sample``: each step places that many of its oldest changes not yet
        placed at this sample. The first count seen is where the console starts counting."""
        previous = self.counts.get(node)
        self.counts[node] = count
        if previous is None or count <= previous:
            return
        waiting = [c for c in self.changes if c.node == node and c.sample is None]
        for change in waiting[:count - previous]:
            change.sample = sample
        self.version += 1

    def caller_of(self, change: Change) -> str:
        log = self.requests.get(change.node)
        caller = log.caller_at(change.stamp_ns) if log is not None else None
        if caller is not None:
            return caller
        return OWN if change.node in self.introspected else "not known (the node publishes no service events)"

    def entries(self, newest: int = 200) -> list[Change]:
        """The newest ``newest`` changes, newest first, each with its caller."""
        out = []
        for change in reversed(self.changes[-newest:]):
            change.caller = self.caller_of(change)
            out.append(change)
        return out
