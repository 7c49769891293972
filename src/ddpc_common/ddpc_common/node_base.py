"""What every ddpc node shares: receiving with validation and counting, and an executor base.

A node is a small class over a pure block. It talks only to a *context*
(:class:`~ddpc_common.context.NodeContext`: publisher, subscription, timer,
logger, parameters, shutdown) that one of the runtimes provides: rclpy where
it imports, Cyclone DDS otherwise. ``node_main.run_node`` is the executables' main.
"""

from __future__ import annotations

import collections
import contextlib
import json
import math
import signal
import threading
import time

import numpy as np

from . import contract, health
from .errors import ParameterError
from .live_parameters import LiveParameters, describe_change, validate_change
from .writers import UNKNOWN, WriterPolicy

OPERATIONS_CALLER = "scenario operations"

LOG_INTERVAL = 1.0  # s: at most one log line per kind of rejected message per second
WRITER_CHECK_PERIOD = 0.25  # s: how often a node looks at the writers discovered on its topics


@contextlib.contextmanager
def configuration(*error_types: type[Exception]):
    """Turn the pure blocks' own validation errors, raised while a node builds them from
    its parameters, into :class:`ParameterError` (exit status 2 at start-up)."""
    try:
        yield
    except error_types as error:
        raise ParameterError(str(error)) from error


class RecentValues:
    """What a node acted on for each of its last ``size`` samples of one topic: a later message for one
    of those samples is a re-send if it carries the same values, a conflict (two writers) if not."""

    def __init__(self, size: int = 64):
        self.size = size
        self.values: dict[int, np.ndarray] = {}

    def add(self, sample: int, values) -> None:
        self.values[sample] = np.array(values, dtype=float)
        if len(self.values) > self.size:
            del self.values[min(self.values)]

    def differs(self, sample: int, values, waiting: dict | None = None) -> bool | None:
        """None if ``sample`` is not among the recent ones (nor in ``waiting``, messages received but not yet
        acted on, by sample), else whether ``values`` differ from the first received."""
        first = waiting.get(sample) if waiting else None
        kept = first.values if first is not None else self.values.get(sample)
        return None if kept is None else not np.array_equal(kept, values)


class DdpcNode:
    """Base class: ``receive`` validates a message against the contract and its writer against the
    node's :class:`~ddpc_common.writers.WriterPolicy`, and counts rejects.

    ``safe_mode`` (a reason, or "") latches when the node can no longer trust an
    input: a conflict (two different messages for one sample), or an unexpected
    writer on a topic whose messages the runtime cannot attribute (rclpy). Each
    node then takes its safe action for the rest of the run.
    """

    def __init__(self, context):
        self.context = context
        self.parameters = context.parameters
        self.rejected = collections.Counter()
        self._last_log: dict[str, float] = {}
        self.safe_mode = ""
        self.policy = WriterPolicy(context.namespace, {})
        self._guarded: list[contract.TopicSpec] = []
        self._writer_counts: dict[str, int] = {}  # topic -> matched writers at the last check
        self._unsettled: set[str] = set()  # topics with writers whose ROS node was not known at the last check
        self._publish_health = None  # /diagnostics (health.py), made at the first status: tools publish none
        self._health_sent = (-math.inf, None)  # (monotonic time, level) of the last status published

    def publish_health(self, time_s: float, kind: str, fields, values, problems=()) -> None:
        """The node's status on /diagnostics (health.py): its diagnostics ``fields`` and ``values``, the
        node's own ``problems`` ([(level, text)]) and the guards' (a conflict: ERROR; unexpected writers: WARN)."""
        guards = [(health.ERROR, f"safe mode: {self.safe_mode}")] if self.safe_mode else []
        if self.policy.reported:
            guards.append((health.WARN, f"{len(self.policy.reported)} unexpected writer(s)"))
        problems = [*problems, *guards]
        level, period, now = health.level_of(problems), self.parameters.get("health_period", 1.0), time.monotonic()
        if not period or (level == self._health_sent[1] and now - self._health_sent[0] < period):
            return  # health_period: at most one status a period, unless the level changed; nothing built
        status = health.health(f"{self.context.namespace.rstrip('/')}/{self.context.name}", kind, fields, values,
                               problems)
        if self._publish_health is None:
            self._publish_health = self.context.health_publisher()
        self._publish_health(status, time_s)
        self._health_sent = (now, status.level)

    def serve_live_parameters(self, items, check, errors: tuple[type[Exception], ...] = ()) -> None:
        """Make the node's ``live`` parameters writable while it runs (issue 17): ``ros2 param set``, ``ddpc
        param set`` and the scenario's ``operations`` (the node parameter) all go through one
        :class:`~ddpc_common.live_parameters.LiveParameters` with the node's ``check`` of the whole change; the
        node applies what :meth:`due_changes` returns at its next sample."""
        self.live = LiveParameters(items, self.parameters, check, self.context.logger, errors)
        self.operations = operations_from_json(self.parameters.get("operations", ""), self.live.specs)
        self.changes_applied = 0
        self.applied_changes = collections.deque(maxlen=1000)  # (sample, caller, changes): the newest thousand
        self.context.serve_parameters(self.live, offer=self.parameters.get("parameter_services", True))

    def due_changes(self, sample: int, time_s: float) -> list[tuple[dict, str, dict]]:
        """What to apply before sample ``sample`` at ``time_s``: the scenario's operations due by then (set
        through the runtime, so they are announced on /parameter_events like any other change), then every
        accepted change, oldest first, each logged as the audit trail: who, what, old -> new, from which
        sample. [(changes, caller, old values)]."""
        while self.operations and self.operations[0][0] <= time_s + 1e-9:
            at, changes = self.operations.pop(0)
            accepted, reason = self.context.set_parameters(changes, OPERATIONS_CALLER)
            if not accepted:
                self.context.logger.error(f"sample {sample}: the operation at {at:g} s was refused: {reason}")
        taken = self.live.take()
        for changes, caller, old in taken:
            self.changes_applied += 1
            self.applied_changes.append((sample, caller, dict(changes)))
            self.context.logger.info(f"sample {sample}: {caller} set {describe_change(changes, old)}")
        return taken

    def guard_writers(self, topics: dict[contract.TopicSpec, str]) -> None:
        """Accept each topic only from the writers its ``*_writers`` parameter names, and watch discovery."""
        self.policy = WriterPolicy(self.context.namespace, {spec.name: text for spec, text in topics.items()})
        self._guarded = list(topics)
        self.context.timer(WRITER_CHECK_PERIOD, self.check_writers)

    def check_writers(self) -> None:
        """Report every unexpected writer discovered on a guarded topic, once, before it sends anything.

        The writers are listed only when the topic's count of matched writers changed, or some of them
        were still waiting for their ROS node last time: listing them costs a DDS call per writer."""
        for spec in self._guarded:
            count = self.context.publisher_count(spec)
            if count == self._writer_counts.get(spec.name) and spec.name not in self._unsettled:
                continue
            self._writer_counts[spec.name] = count
            writers = self.context.writers(spec)
            if len(writers) < count:
                self._unsettled.add(spec.name)  # some still resolving: look again next time
            else:
                self._unsettled.discard(spec.name)
            for writer in self.policy.new_unexpected(spec.name, writers):
                refused = "its messages are refused" if self.context.attributes_writers else \
                    "this runtime cannot tell its messages apart: safe action from now on"
                self.context.logger.error(f"unexpected writer on {spec.name}: {writer}; expected "
                                          f"{self.policy.expected(spec.name)}; {refused}")
                if not self.context.attributes_writers:
                    self.enter_safe_mode(f"unexpected writer {writer} on {spec.name}")

    def enter_safe_mode(self, reason: str) -> None:
        if not self.safe_mode:
            self.safe_mode = reason
            self.context.logger.error(f"safe action for the rest of the run: {reason}")

    def written_before_levels(self, what: str, sample: int, written: float | None,
                              levels_written: float | None) -> bool:
        """True (and counted as causality) if a message of ``sample`` was written before the levels of that
        sample were, beyond ``clock_tolerance``; False when either time is unknown."""
        if written is None or levels_written is None:
            return False
        if written >= levels_written - self.parameters["clock_tolerance"]:
            return False
        self.reject("causality", f"{what} for sample {sample} written {levels_written - written:.3f} s before "
                                 "its levels")
        return True

    def conflict(self, text: str) -> None:
        """A second, different message for a sample already received: count it and latch the safe mode."""
        self.reject("conflict", text)
        self.enter_safe_mode(text)

    @property
    def source(self):
        """The :class:`~ddpc_common.writers.MessageSource` of the message being delivered."""
        return getattr(self.context, "source", None) or UNKNOWN

    def describe(self) -> str:
        """One line for the start-up log: what this node runs (subclasses say more)."""
        return ""

    def summary(self) -> str:
        """One line for the log at the end."""
        guard = self.summary_guard()
        return f"rejected {self.rejected_total} message(s)" + (f"; {guard}" if guard else "")

    def receive(self, spec: contract.TopicSpec, dims, data_offset, data, shape=None, expected: str = ""):
        """The decoded :class:`~ddpc_common.contract.ArrayMessage`, or None if rejected (and counted).

        ``expected``: what a wrong shape should have been, in its sender's terms (an operator's setpoint)."""
        writer = self.source.writer
        if not self.policy.permits(spec.name, writer):
            self.reject("intruder", f"{spec.name} from {writer}: expected {self.policy.expected(spec.name)}")
            self.policy.new_unexpected(spec.name, [writer])
            return None
        try:
            return contract.decode(spec, dims, data_offset, data, shape)
        except contract.ContractError as error:
            text = str(error)
            if expected and error.kind == "shape":
                text = f"{spec.name}: {expected} ({text})"
            self.reject(error.kind, text)
            return None

    def reject(self, kind: str, text: str) -> None:
        self.rejected[kind] += 1
        self.warn_limited(f"reject:{kind}", f"rejected message ({kind}, {self.rejected[kind]} so far): {text}")

    def warn_limited(self, key: str, text: str) -> None:
        """A warning, at most once per LOG_INTERVAL for each ``key``."""
        now = time.monotonic()
        if now - self._last_log.get(key, -LOG_INTERVAL) >= LOG_INTERVAL:
            self._last_log[key] = now
            self.context.logger.warning(text)

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def rejected_counts(self) -> list[float]:
        """The tail of every diagnostics payload (contract.REJECT_FIELDS): one count per reject kind, then
        the unexpected writers seen."""
        return [float(self.rejected[kind]) for kind in contract.REJECT_KINDS] + [float(len(self.policy.reported))]

    def summary_guard(self) -> str:
        parts = []
        if self.policy.reported:
            parts.append(f"{len(self.policy.reported)} unexpected writer(s)")
        if self.safe_mode:
            parts.append(f"safe mode: {self.safe_mode}")
        return "; ".join(parts)


class ContextNode:
    """The smallest node: a context and nothing else (tools that only publish or subscribe)."""

    def __init__(self, context):
        self.context = context


class NodeExecutor:
    """Spins nodes (objects with a ``context``) until all of them asked to shut down.

    A runtime implements ``_attach(node)``, ``_detach(node)`` and ``_dispatch(timeout)``
    (wait up to ``timeout`` s and run what is due).

    A node that shut down gets no more callbacks at once, and leaves the executor once every
    reader acknowledged what it wrote, or after LINGER s: its last messages are delivered, and
    the other nodes of the process keep running meanwhile (a container of 1000 plants whose
    plants finished one after the other used to stall for 1 s at each, issue 12). Its DDS
    entities are deleted when no other node of the executor runs any more: deleting a node's
    endpoints in a participant with thousands of them costs 5-30 ms, which at the end of a
    fleet run delayed the loops still running by up to 1.5 s. A node with a keep-all reader
    (a recorder) is closed at once, as its reader would otherwise keep filling.
    """

    LINGER = 1.0  # s a finished node waits for its readers' acknowledgements

    def __init__(self, *nodes):
        self.nodes = []
        self._finishing: dict[int, float] = {}  # id(node) -> monotonic time it closes at the latest
        self._retired: list = []  # nodes off the executor whose entities are deleted once no node runs
        for node in nodes:
            self.add_node(node)

    def add_node(self, node) -> None:
        self.nodes.append(node)
        self._attach(node)

    def spin_once(self, timeout: float = 0.1) -> None:
        self._dispatch(timeout)
        now = time.monotonic()
        for node in [n for n in self.nodes if n.context.done]:
            if id(node) not in self._finishing:
                self._detach(node)
                self._finishing[id(node)] = now + self.LINGER
            if node.context.acknowledged():
                self._retire(node)
            elif now >= self._finishing[id(node)]:
                node.context.logger.info(f"not every reader acknowledged within {self.LINGER:g} s (reader gone?)")
                self._retire(node)

    def _retire(self, node) -> None:
        """Take a node off the executor; delete its entities now if it has a keep-all reader or it was
        the last node, else once the last one leaves."""
        if self._finishing.pop(id(node), None) is None:
            self._detach(node)
        self.nodes.remove(node)
        if self.nodes and not getattr(node.context, "keeps_all", False):
            self._retired.append(node)
            return
        node.context.close()
        if not self.nodes:
            for retired in self._retired:
                retired.context.close()
            self._retired = []

    def shutdown(self) -> None:
        """Retire every node (for ``finally`` blocks of tools and tests); a node that shut down
        first gets the rest of its LINGER for its readers' acknowledgements."""
        now = time.monotonic()
        for node in list(self.nodes):
            if node.context.done:
                node.context.acknowledged(self._finishing.get(id(node), now + self.LINGER) - now)
            self._retire(node)

    def spin(self) -> None:
        while self.nodes:
            self.spin_once()

    def spin_until_interrupted(self) -> int:
        """``spin()`` for a command's main, until every node is done or a SIGINT (Ctrl-C) or SIGTERM asks the
        process to stop: 0, or the number of that signal. The nodes stay up until the caller has logged
        their last line (on rclpy it reaches ``/rosout``: the context is still valid)."""
        asked: list[int] = []
        previous = {}
        if threading.current_thread() is threading.main_thread():
            for number in (signal.SIGINT, signal.SIGTERM):
                previous[number] = signal.signal(number, lambda received, _frame: asked.append(received))
        try:
            while self.nodes and not asked:
                self.spin_once()
        except KeyboardInterrupt:  # a SIGINT handler of someone else's raised it
            asked.append(signal.SIGINT)
        finally:
            for number, handler in previous.items():
                signal.signal(number, handler)
        return asked[0] if asked else 0

    def _attach(self, node) -> None:
        raise NotImplementedError

    def _detach(self, node) -> None:
        raise NotImplementedError

    def _dispatch(self, timeout: float) -> None:
        raise NotImplementedError


def operations_from_json(text: str, specs: dict) -> list[tuple[float, dict]]:
    """The ``operations`` parameter: [{"at": s, "set": {name: value}}] as [(time, checked changes)] by time."""
    if not text:
        return []
    try:
        items = json.loads(text)
        operations = sorted(((float(item["at"]), validate_change(specs, dict(item["set"]))) for item in items),
                            key=lambda op: op[0])
    except (ValueError, KeyError, TypeError) as error:
        raise ParameterError(f"parameter 'operations' is invalid: {error}: valid is JSON, a list of "
                             "{\"at\": s, \"set\": {name: value}} with live parameters of this node") from None
    return operations
