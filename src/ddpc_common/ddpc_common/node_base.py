"""What every ddpc node shares, as an ``rclpy.node.Node``: its parameters declared from their specs, the ddpc
topics (``std_msgs/Float64MultiArray`` in the contract's layout) with each message's writer, validation and
counting of what it receives, who may write what, its status on ``/diagnostics`` at a fixed period, and its
live parameters.

A node class (plant, estimator, controller, a user's plant) subclasses :class:`DdpcNode` and works over a
pure block that imports no middleware (ThreeTankPlant, NetworkEstimator, AdaptiveController).
"""

from __future__ import annotations

import array
import collections
import contextlib
import functools
import json
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterEvent, SetParametersResult
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from . import contract, health
from .attributed import AttributedSubscription
from .errors import ParameterError
from .live_parameters import LiveParameters, describe_change, validate_change
from .ros import LOCKSTEP_WRITER_QOS, READER_QOS, RECORDER_QOS, WRITER_QOS, init
from .ros_parameters import declare_all, overrides, parameter
from .writers import DISCOVERY_GRACE, GRAPH_GRACE, UNKNOWN, UNKNOWN_NODE_NAMES, MessageSource, Writer, WriterPolicy

OPERATIONS_CALLER = "scenario operations"
ROS_CLIENT = "a ROS 2 parameter client"  # rclpy does not say who called the parameter services

LOG_INTERVAL = 1.0  # s: at most one log line per kind of rejected message per second
WRITER_CHECK_PERIOD = 1.0  # s: how often a node looks at the writers discovered on its topics
PHASE_TOLERANCE = 0.005  # s a phased sample timer may start after its instant; later, it waits for the next one
PHASE_RETRIES = 5  # instants a phased sample timer skips at most before it starts anyway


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


def _destroyed_if_it_raises(init_method):
    """``init_method`` of a node class, destroying the node if it raises once rcl has it: a node that failed on
    a parameter otherwise keeps its writers, services and graph entry until the garbage collector takes it, and
    meanwhile the loops on its topics see writers of no ROS node (tests/nodes/test_contract_and_parameters.py)."""
    @functools.wraps(init_method)
    def guarded(self, *args, **kwargs):
        try:
            init_method(self, *args, **kwargs)
        except BaseException:
            if getattr(self, "_built_in_rcl", False):
                self._built_in_rcl = False  # the class's own __init__ and its base's: destroyed once
                self.destroy_node()
            raise

    return guarded


class DdpcNode(Node):
    """An rclpy node on the ddpc topics, named ``default_name`` unless given another name. ``specs``: the
    parameters it declares (ParameterSpecs, groups, deprecated names); ``parameters`` are the values rclpy
    resolved from the command line, params files and ``values`` (plain Python, by name: tests, tools,
    in-process stacks), checked against their specs.

    ``attributed`` (the default): every message comes with its writer and source time, and a writer the
    node does not expect has its messages refused one by one; such a node spins on rclpy's
    SingleThreadedExecutor (ros.NodeExecutor). A container of hundreds of nodes spins on the EventsExecutor
    with ``attributed=False``: its messages come without writer or time, so an unexpected writer found in
    the graph on a guarded topic puts the node into its safe action (it cannot tell whose messages it holds).

    ``receive`` validates a message against the contract and its writer against the node's
    :class:`~ddpc_common.writers.WriterPolicy`, and counts rejects. ``safe_mode`` (a reason, or "") latches
    when the node can no longer trust an input: a conflict (two different messages for one sample). Each
    node then takes its safe action for the rest of the run.
    """

    default_name = "ddpc_node"
    specs: tuple | list = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "__init__" in cls.__dict__:
            cls.__init__ = _destroyed_if_it_raises(cls.__dict__["__init__"])

    @_destroyed_if_it_raises
    def __init__(self, node_name: str | None = None, *, namespace: str | None = None, values: dict | None = None,
                 attributed: bool = True, **node_options):
        init()
        super().__init__(node_name or self.default_name, namespace=namespace or None,
                         parameter_overrides=overrides(self.specs, values or {}), **node_options)
        self._built_in_rcl = True  # from here on a failure destroys the node (_destroyed_if_it_raises)
        self.parameters = declare_all(self, self.specs)
        self.attributed = attributed  # each message's writer and source time known (attributed.py)
        self.done = False  # finished (samples reached): the executor retires the node
        self.keeps_all = False  # a subscription keeps every sample (the executor destroys the node soon after it ends)
        self.source: MessageSource = UNKNOWN  # of the message being delivered
        self.rejected = collections.Counter()
        self._last_log: dict[str, float] = {}
        self.safe_mode = ""
        self.policy = WriterPolicy(self.get_namespace(), {})
        self._guarded: list[contract.TopicSpec] = []
        self._subscriptions_by_topic: dict[str, object] = {}  # an AttributedSubscription, or rclpy's Subscription
        self._callbacks: dict[str, object] = {}
        self._publishers_by_topic: dict[str, object] = {}
        self._taps: dict[str, list] = {}  # topic -> record(sample, time s, values) of what this node publishes
        self._writer_names: dict[str, Writer] = {}  # gid -> the writer, its ROS node named by the graph
        self._unnamed_since: dict[str, float] = {}  # gid -> when the graph first showed it without a node
        self._first_unnamed_message: dict[str, float] = {}  # gid -> when its first message came, unnamed
        self._writer_counts: dict[str, int] = {}  # topic -> matched writers at the last check
        self._writers_changed: set[str] = set()  # guarded topics whose matched writers changed since their check
        self._health = None  # (kind, fields, values, problems) of the newest sample, published by the timer
        self._health_publisher = None
        self._published_level = None
        self._progress_at = time.monotonic()  # when the node last completed a sample (or started)
        self.live = None
        self._duties: list[list] = []  # [period s, callback, next due (monotonic s), its own timer or None]

    @property
    def full_name(self) -> str:
        return f"{self.get_namespace().rstrip('/')}/{self.get_name()}"

    def finish(self) -> None:
        """The run is over (``samples`` reached): no more callbacks; the executor retires the node."""
        self.done = True

    # ---- periodic duties (the writer check, announcements, health) -----------------------------------------

    def every(self, period: float, callback) -> None:
        """``callback`` every ``period`` s: on a timer of this node's own, until an executor adopts its duties."""
        self._duties.append([period, callback, time.monotonic() + period, self.create_timer(period, callback)])

    def adopt_duties(self) -> None:
        """From now on :meth:`run_due_duties` runs the duties, called by the executor (ros.NodeExecutor) when
        they are due: in a container a timer per duty and node cost more CPU than the duties' work (100 idle
        controllers: 0.48-0.62 ms/s CPU each on their own timers, 0.095 in one pass)."""
        for duty in self._duties:
            if duty[3] is not None:
                self.destroy_timer(duty[3])
                duty[3] = None

    def run_due_duties(self, now: float) -> float | None:
        """Run the adopted duties that are due at monotonic time ``now``; the monotonic time the next one is due
        (None if no duty was adopted)."""
        due = None
        for duty in self._duties:
            if duty[3] is None:
                if now >= duty[2]:
                    duty[2] = now + duty[0]
                    duty[1]()
                due = duty[2] if due is None else min(due, duty[2])
        return due

    # ---- the ddpc topics -------------------------------------------------------------------------------

    def array_publisher(self, spec: contract.TopicSpec):
        """publish(sample, time s, values) on ``spec``'s topic, in the contract's layout: KEEP_ALL in lockstep
        (ros.py says why), KEEP_LAST(QUEUE_DEPTH) in realtime, where a reader that stopped must not hold up the
        loop."""
        lockstep = self.parameters.get("mode") == "lockstep"
        publisher = self.create_publisher(Float64MultiArray, spec.name, LOCKSTEP_WRITER_QOS if lockstep else WRITER_QOS)
        self._publishers_by_topic[spec.name] = publisher
        layouts: dict[tuple, list] = {}

        def publish(sample: int, time_s: float, values) -> None:
            dims, offset, data = contract.encode(spec, sample, time_s, values)
            key = tuple(dims)
            if key not in layouts:
                layouts[key] = [MultiArrayDimension(label=label, size=size, stride=stride)
                                for label, size, stride in dims]
            message = Float64MultiArray()
            message.layout.dim = layouts[key]
            message.layout.data_offset = offset
            message.data = array.array("d", data)
            self._write(spec, publisher, message)
            for record in self._taps.get(spec.name, ()):
                record(sample, time_s, values)

        return publish

    def tap(self, topic: str, record) -> None:
        """``record(sample, time s, values)`` with every message this node publishes on ``topic`` (a container
        counts its nodes' diagnostics so, without a DDS reader: stack/tally.py)."""
        self._taps.setdefault(topic, []).append(record)

    def _write(self, spec: contract.TopicSpec, publisher, message) -> None:
        publisher.publish(message)

    def array_subscription(self, spec: contract.TopicSpec, callback, keep_all: bool = False) -> None:
        """``callback(dims, data_offset, data)`` for every message on ``spec``'s topic; while it runs,
        ``self.source`` says who wrote the message and when (an ``attributed`` node; otherwise unknown)."""
        qos_profile = RECORDER_QOS if keep_all else READER_QOS
        if self.attributed:
            subscription = AttributedSubscription(self, Float64MultiArray, spec.name, qos_profile,
                                                  lambda received: self._on_received(spec, received))
            self.add_waitable(subscription)
        else:
            # rmw's matched event says when a writer comes or goes: the writer check then looks at this topic
            # only, instead of counting the writers of every guarded topic every second (a container's duty)
            events = SubscriptionEventCallbacks(matched=lambda _: self.writers_matched(spec.name))
            subscription = self.create_subscription(Float64MultiArray, spec.name,
                                                    lambda message: self._on_message(spec, message), qos_profile,
                                                    event_callbacks=events)
        self._subscriptions_by_topic[spec.name] = subscription
        self._callbacks[spec.name] = callback
        self.keeps_all = self.keeps_all or keep_all

    def _on_received(self, spec: contract.TopicSpec, received) -> None:
        self.deliver(spec.name, *contract.unpack(received.message),
                     MessageSource(self._writer(spec.name, received.gid), received.stamp))

    def _on_message(self, spec: contract.TopicSpec, message) -> None:
        self.deliver(spec.name, *contract.unpack(message))

    def deliver(self, topic: str, dims, data_offset: int, data, source: MessageSource = UNKNOWN) -> None:
        """Run the callback of ``topic`` on one message from ``source`` (what the middleware does; tests call it)."""
        self.source = source
        try:
            self._callbacks[topic](dims, data_offset, data)
        finally:
            self.source = UNKNOWN

    def _writer(self, topic: str, gid: str) -> Writer | None:
        """The writer of gid on ``topic``, its ROS node from the graph (looked up once per writer); None while
        the graph does not name it yet, for GRAPH_GRACE s after its first message (rmw's graph information
        can come after a writer's first data), then a writer of no ROS node."""
        writer = self._writer_names.get(gid)
        if writer is not None:
            return writer
        for found in self.writers_of(topic):
            if found.node is not None:
                self._writer_names.setdefault(found.gid, found)
        if gid in self._writer_names:
            return self._writer_names[gid]
        first = self._first_unnamed_message.setdefault(gid, time.monotonic())
        return Writer(gid, None) if time.monotonic() - first >= GRAPH_GRACE else None

    def writers_of(self, topic: str, grace: float = GRAPH_GRACE) -> list[Writer]:
        """The publishers the ROS graph shows on the (remapped) topic, with their nodes. One the graph does not
        name yet (rmw's _NODE_NAME_UNKNOWN_) is left out for ``grace`` s, then counts as of no node."""
        found = []
        for info in self.get_publishers_info_by_topic(self._subscriptions_by_topic[topic].topic_name):
            gid = bytes(info.endpoint_gid).hex()
            if info.node_name in UNKNOWN_NODE_NAMES or info.node_namespace in UNKNOWN_NODE_NAMES:
                first = self._unnamed_since.setdefault(gid, time.monotonic())
                if time.monotonic() - first >= grace:
                    found.append(Writer(gid, None))
            else:
                found.append(Writer(gid, f"{info.node_namespace.rstrip('/')}/{info.node_name}"))
        return found

    def subscriber_count(self, spec: contract.TopicSpec) -> int:
        """Readers matched by this node's writer of ``spec``."""
        return self._publishers_by_topic[spec.name].get_subscription_count()

    def publisher_count(self, spec: contract.TopicSpec) -> int:
        """Writers matched by this node's reader of ``spec``."""
        subscription = self._subscriptions_by_topic[spec.name]
        return subscription.get_publisher_count() if isinstance(subscription, AttributedSubscription) else \
            subscription.handle.get_publisher_count()

    def sample_timer(self, period: float, callback, phase: float = 0.0) -> None:
        """``callback`` every ``period`` s; with ``phase`` > 0 (0 <= phase < period) at the instants of the node's
        clock that are ``phase`` s into a period (:func:`phase_instant`), whenever the node was built.

        The instants are the clock's, not counted from the node's construction: a container builds its nodes
        one after the other for seconds before it spins, and a first timer of ``phase`` s counted from each
        construction fired for every node built more than a period before the spin at once, so their samples
        were no longer spread (most of a 100-loop fleet sampled in one batch, 60-70 ms from levels to flows)."""
        if self.get_parameter("use_sim_time").value:
            self.get_logger().warning("use_sim_time is true: this node's timer runs on /clock, and samples only "
                                      "while something publishes /clock (a realtime run needs use_sim_time false)")
        if phase <= 0.0:
            self.create_timer(period, callback)
            return
        first: dict = {"tries": 0, "armed": None}

        def now() -> float:
            return self.get_clock().now().nanoseconds * 1e-9

        def arm() -> None:
            armed_at = now()
            first["at"] = phase_instant(armed_at, period, phase)
            shot = first["armed"] = object()
            first["timer"] = self.create_timer(first["at"] - armed_at, lambda: start(shot))

        def start(shot) -> None:  # one shot at a phase instant, then every ``period`` s
            # only the shot armed last, once: a one-shot is a periodic rcl timer destroyed in its callback, and one
            # that fired again before its destruction took effect started a second periodic timer (a loop of a
            # 100-loop fleet at --rate 10 sampled twice a period, every other sample late)
            if shot is not first["armed"]:
                return
            first["armed"] = None
            self.destroy_timer(first["timer"])
            if now() - first["at"] > PHASE_TOLERANCE and first["tries"] < PHASE_RETRIES:
                first["tries"] += 1  # the executor was busy (building other nodes): the next instant
                arm()
                return
            callback()
            self.create_timer(period, callback)

        arm()

    def destroy_node(self) -> None:
        for subscription in getattr(self, "_subscriptions_by_topic", {}).values():
            if isinstance(subscription, AttributedSubscription):
                self.remove_waitable(subscription)
                subscription.destroy()
        self._subscriptions_by_topic = {}
        super().destroy_node()

    # ---- health on /diagnostics ------------------------------------------------------------------------

    health_kind = "node"  # the status's hardware_id before the first sample: plant, estimator, controller

    def report_health(self, kind: str, fields, values, problems=()) -> None:
        """The status of the sample just completed: the health timer publishes the newest every
        ``health_period`` s; a change of its level is published at once."""
        self._health = (kind, tuple(fields), list(values), list(problems))
        self._progress_at = time.monotonic()
        if self._health_publisher is not None and health.level_of(self._problems()) != self._published_level:
            self.publish_health()

    def start_health_timer(self) -> None:
        """Publish the status every ``health_period`` s (as diagnostic_updater does), also while waiting."""
        period = self.parameters.get("health_period", 0.0)
        if period > 0.0:
            self._health_publisher = self.create_publisher(DiagnosticArray, health.TOPIC, WRITER_QOS)
            self.every(period, self.publish_health)

    def awaited(self) -> str:
        """What the node waits for while no sample completes, for the stale status ("no levels for 30 s")."""
        return "input"

    def stale_after(self) -> float:
        """s without a completed sample after which the status says what the node waits for: two health
        periods, or two sample periods of a realtime node if longer."""
        period = self.parameters.get("health_period", 1.0)
        if self.parameters.get("mode") == "realtime" and "rate" in self.parameters:
            period = max(period, self.parameters["sample_time"] / self.parameters["rate"])
        return 2.0 * period

    def _problems(self) -> list[tuple[int, str]]:
        """The newest sample's problems, the staleness and the guards'."""
        problems = list(self._health[3]) if self._health else []
        idle = time.monotonic() - self._progress_at
        if idle > self.stale_after():
            since = "since it started" if self._health is None else "since its last sample"
            problems.append((health.WARN, f"no {self.awaited()} for {idle:.0f} s ({since})"))
        if self.safe_mode:
            problems.append((health.ERROR, f"safe mode: {self.safe_mode}"))
        if self.policy.reported:
            problems.append((health.WARN, f"{len(self.policy.reported)} unexpected writer(s)"))
        return problems

    def status(self) -> health.Health:
        """The node's status now: the newest sample's fields and problems, the staleness and the guards'."""
        kind, fields, values, _ = self._health or (self.health_kind, (), [], [])
        return health.health(self.full_name, kind, fields, values, self._problems())

    def publish_health(self) -> None:
        """One ``diagnostic_msgs/DiagnosticArray`` with :meth:`status` on /diagnostics."""
        if self.done or self._health_publisher is None:
            return
        self._publish_status(self.status())

    def _publish_status(self, status: health.Health) -> None:
        self._published_level = status.level
        if not self._health_publisher.get_subscription_count():
            return  # nobody listens (DDS would drop it): a fleet's hundreds of statuses a second are not built
        message = DiagnosticArray()
        message.header.stamp = self.get_clock().now().to_msg()
        message.status = [DiagnosticStatus(level=bytes([status.level]), name=status.name, message=status.message,
                                           hardware_id=status.hardware_id,
                                           values=[KeyValue(key=k, value=v) for k, v in status.values])]
        self._health_publisher.publish(message)

    # ---- live parameters -------------------------------------------------------------------------------

    def serve_live_parameters(self, items, check, errors: tuple[type[Exception], ...] = ()) -> None:
        """Make the node's ``live`` parameters writable while it runs: ``ros2 param set`` (rclpy's parameter
        services, checked against the descriptors by rclpy), ``ddpc param set`` and the scenario's
        ``operations`` all go through one :class:`~ddpc_common.live_parameters.LiveParameters` with the
        node's ``check`` of the whole change; the node applies what :meth:`due_changes` returns at its next
        sample."""
        self.live = LiveParameters(items, self.parameters, check, self.get_logger(), errors)
        self.operations = operations_from_json(self.parameters.get("operations", ""), self.live.specs)
        self.changes_applied = 0
        self.applied_changes = collections.deque(maxlen=1000)  # (sample, caller, changes): the newest thousand
        self._caller = ROS_CLIENT
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._introspect_set_services()
        self._announced_to = 0  # /parameter_events readers matched at the last announcement
        self.every(WRITER_CHECK_PERIOD, self._announce_parameters)

    def _introspect_set_services(self) -> None:
        """Service introspection (METADATA) on the set-parameters services: every request taken is announced
        on ``<service>/_service_event`` with the client's GID, which the ROS graph names, so a console or
        ``ros2 service echo`` tells who changed what (ddpc_common.parameter_callers). The clock lives as long
        as the services: rcl keeps a pointer to it."""
        from rclpy.clock import Clock, ClockType
        from rclpy.qos import qos_profile_services_default
        from rclpy.service_introspection import ServiceIntrospectionState

        self._introspection_clock = Clock(clock_type=ClockType.SYSTEM_TIME)
        for service in self.services:
            if service.srv_name.rsplit("/", 1)[-1] in ("set_parameters", "set_parameters_atomically"):
                service.configure_introspection(self._introspection_clock, qos_profile_services_default,
                                                ServiceIntrospectionState.METADATA)

    def _announce_parameters(self) -> None:
        """Announce every parameter on /parameter_events again, as rclpy did when it declared them, each time a
        new reader matched, until the first change: a recorder (``ddpc run``'s, ``ros2 bag record -a``)
        usually matches only after the node declared them, and then its bag would not have the configuration
        the node started with (bags/bag_facts.py)."""
        readers = self._parameter_event_publisher.get_subscription_count()
        if readers <= self._announced_to or self.changes_applied or self.live.pending:
            self._announced_to = max(self._announced_to, readers)
            return
        self._announced_to = readers
        event = ParameterEvent(node=self.get_fully_qualified_name(), stamp=self.get_clock().now().to_msg())
        event.new_parameters = [self.get_parameter(name).to_parameter_msg() for name in self.live.specs]
        self._parameter_event_publisher.publish(event)

    def _on_set_parameters(self, changed) -> SetParametersResult:
        ours = {p.name: p.value for p in changed if p.name in self.live.specs}
        if not ours:  # use_sim_time and the like: rclpy's own
            return SetParametersResult(successful=True)
        ours = {name: list(value) if isinstance(value, (list, tuple, array.array)) else value
                for name, value in ours.items()}
        accepted, reason = self.live.set_parameters(ours, self._caller)
        return SetParametersResult(successful=accepted, reason=reason)

    def set_live_parameters(self, changes: dict, caller: str) -> tuple[bool, str]:
        """Change live parameters from inside the node (a scenario's operations) as a client would: through
        rclpy's set_parameters, so /parameter_events announces it, as ``caller``. (accepted, reason)."""
        self._caller = caller
        try:
            result = self.set_parameters_atomically([parameter(self.live.specs[name], value)
                                                     for name, value in changes.items()])
        finally:
            self._caller = ROS_CLIENT
        return result.successful, result.reason

    def due_changes(self, sample: int, time_s: float) -> list[tuple[dict, str, dict]]:
        """What to apply before sample ``sample`` at ``time_s``: the scenario's operations due by then (set
        through rclpy, so they are announced on /parameter_events like any other change), then every
        accepted change, oldest first, each logged as the audit trail: who, what, old -> new, from which
        sample. [(changes, caller, old values)]."""
        while self.operations and self.operations[0][0] <= time_s + 1e-9:
            at, changes = self.operations.pop(0)
            accepted, reason = self.set_live_parameters(changes, OPERATIONS_CALLER)
            if not accepted:
                self.get_logger().error(f"sample {sample}: the operation at {at:g} s was refused: {reason}")
        taken = self.live.take()
        for changes, caller, old in taken:
            self.changes_applied += 1
            self.applied_changes.append((sample, caller, dict(changes)))
            self.get_logger().info(f"sample {sample}: {caller} set {describe_change(changes, old)}")
        return taken

    # ---- guards ----------------------------------------------------------------------------------------

    def guard_writers(self, topics: dict[contract.TopicSpec, str]) -> None:
        """Accept each topic only from the writers its ``*_writers`` parameter names, and watch discovery."""
        self.policy = WriterPolicy(self.get_namespace(), {spec.name: text for spec, text in topics.items()})
        self._guarded = list(topics)
        self._writers_changed.update(spec.name for spec in topics)
        self.every(WRITER_CHECK_PERIOD, self.check_writers)

    def writers_matched(self, topic: str) -> None:
        """rmw's matched event on ``topic``'s subscription: a writer came or went; the next writer check lists
        the topic's writers (what the middleware calls; tests call it)."""
        self._writers_changed.add(topic)

    def check_writers(self) -> None:
        """Report every unexpected writer discovered on a guarded topic, once, before it sends anything.

        Listing a topic's writers is a graph query, made only on a topic whose writers changed: rmw's matched
        event marks it (:meth:`writers_matched`; also when one writer left and another came between two
        checks), or, on an attributed node's subscriptions, which have no such event, a changed count."""
        for spec in self._guarded:
            if self.attributed and self.publisher_count(spec) != self._writer_counts.get(spec.name):
                self._writers_changed.add(spec.name)
            if spec.name not in self._writers_changed:
                continue
            count = self.publisher_count(spec)
            writers = self.writers_of(spec.name, DISCOVERY_GRACE)
            if len(writers) >= count:
                self._writer_counts[spec.name] = count  # else some are still resolving: look again next time
                self._writers_changed.discard(spec.name)
            for writer in writers:
                self._writer_names.setdefault(writer.gid, writer)
            for writer in self.policy.new_unexpected(spec.name, writers):
                refused = "its messages are refused" if self.attributed else \
                    "messages here come without their writer: safe action from now on"
                self.get_logger().error(f"unexpected writer on {spec.name}: {writer}; expected "
                                        f"{self.policy.expected(spec.name)}; {refused}")
                if not self.attributed:
                    self.enter_safe_mode(f"unexpected writer {writer} on {spec.name}")

    def enter_safe_mode(self, reason: str) -> None:
        if not self.safe_mode:
            self.safe_mode = reason
            self.get_logger().error(f"safe action for the rest of the run: {reason}")
            self.publish_health()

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
            for fresh in self.policy.new_unexpected(spec.name, [writer]):
                self.get_logger().error(f"unexpected writer on {spec.name}: {fresh}; expected "
                                        f"{self.policy.expected(spec.name)}; its messages are refused")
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
            self.get_logger().warning(text)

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


def phase_instant(now: float, period: float, phase: float) -> float:
    """The first instant at or after ``now`` that is ``phase`` s into a period of ``period`` s, periods counted
    from the clock's zero (the epoch for the system clock): plants in any process keep their phases."""
    return now + (phase - now) % period


def parameter_events_subscription(node, callback) -> None:
    """``callback(payload)`` for every /parameter_events message, serialized (CDR), as a bag stores it."""
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.qos import qos_profile_parameter_events

    node.create_subscription(ParameterEvent, "/parameter_events", callback, qos_profile_parameter_events, raw=True)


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

