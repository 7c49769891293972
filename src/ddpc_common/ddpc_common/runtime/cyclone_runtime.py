"""Runtime on the PyPI ``cyclonedds`` package, wire-compatible with ROS 2 (rmw_cyclonedds_cpp).

One participant per process (cyclone_participant.py); :class:`CycloneNodeContext`
gives a node its publishers, subscriptions and timers; :class:`CycloneExecutor`
spins any number of nodes with a Cyclone WaitSet and their timers. Every node
appears in the ROS 2 graph (``ros_discovery_info``).
"""

from __future__ import annotations

import ctypes
import heapq
import itertools
import logging
import math
import os
import time

from cyclonedds.core import (
    DDSException,
    InstanceState,
    ReadCondition,
    SampleState,
    ViewState,
    WaitSet,
)
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from .. import contract, health
from ..errors import RuntimeChoiceError
from ..node_base import NodeExecutor
from ..parameters import RosArguments, parse_ros_arguments, resolve_parameters
from ..qos import DIAGNOSTIC_ARRAY_TYPEHASH, READER_DEPTH
from ..writers import GRAPH_GRACE, MessageSource, Writer
from .cyclone_participant import (
    dds_topic_name,
    endpoint_qos,
    participant,
    ros_graph,
    to_dds,
)
from .ros_types import DiagnosticArray, DiagnosticStatus, Float64MultiArray, Header, KeyValue, Time

NAME = "cyclonedds"


def _unsigned(handle: int) -> int:
    """A publication handle as sample infos give it (matched-publication lists give it signed)."""
    return handle & (2**64 - 1)


def next_due(due: float, period: float, now: float) -> float:
    """The timer's next time on its own grid (``due`` + a whole number of periods) after ``now``.

    Ticks missed while the executor was busy are skipped, as rcl's timers skip them, and the
    timer keeps its phase: many timers spread over a period stay spread after a stall (building
    hundreds of nodes in a container takes seconds) instead of all firing together from then on.
    """
    following = due + period
    if following < now:
        following += (math.floor((now - following) / period) + 1) * period
    return following


_diagnostics: list = []  # the process's /diagnostics writer, once made


def diagnostics_writer(context) -> DataWriter:
    """The process's writer of /diagnostics, alive as long as the process; in the ROS graph under every node
    that publishes through it (``CycloneNodeContext.shared_writers``), none of which deletes it."""
    if not _diagnostics:
        topic = Topic(context._participant, dds_topic_name("", health.TOPIC.lstrip("/")), DiagnosticArray)
        _diagnostics.append(DataWriter(context._participant, topic, qos=endpoint_qos(
            typehash=DIAGNOSTIC_ARRAY_TYPEHASH)))
    context.shared_writers.append(_diagnostics[0])
    context._publish_graph()
    return _diagnostics[0]


class CycloneNodeContext:
    """What a ddpc node sees of its runtime: publishers, subscriptions, timers, logger, parameters."""

    def __init__(self, name: str, namespace: str, parameters: dict, remaps: dict | None = None):
        self.name = name
        self.namespace = namespace
        self.parameters = parameters
        self.remaps = dict(remaps or {})  # ROS remapping rules for topic names
        prefix = namespace.strip("/").replace("/", ".")
        self.logger = logging.getLogger(f"{prefix}.{name}" if prefix else name)
        self._participant = participant()
        self._graph = ros_graph()
        self._topics: dict[str, Topic] = {}
        self.data_writers: dict[str, DataWriter] = {}
        self.shared_writers: list[DataWriter] = []  # the process's, not this node's to delete (/diagnostics)
        self.readers: list[tuple[DataReader, ReadCondition, object]] = []
        self._sample_readers: set[int] = set()  # ids of readers whose callback takes the whole sample (services)
        self.announced_writers: list[DataWriter] = []  # in this node's graph entry, not a topic's: services' (deleted
        self.announced_readers: list[DataReader] = []  # with the node); readers here are not the executor's
        self.parameter_services = None  # CycloneParameterServices, once serve_parameters is called
        self._store = None  # the ParameterStore served
        self._reader_topics: dict[str, DataReader] = {}
        self.timers: list[list] = []  # [period, next_due, callback]
        self.done = False
        self.keeps_all = False  # a subscription keeps every sample (the executor closes the node at once)
        self.source: MessageSource | None = None  # of the sample being delivered
        self.attributes_writers = True  # each sample's publication handle names its writer
        self._writers: dict[int, Writer] = {}  # publication handle -> writer, once its ROS node is known
        self._unresolved_since: dict[int, float] = {}  # publication handle -> when first seen without a node
        self.pending: dict[int, list] = {}  # reader id -> samples waiting for their writer's node
        self._publish_graph()

    def _publish_graph(self) -> None:
        self._graph.update(id(self), self.namespace, self.name, [*(r for r, _, _ in self.readers),
                                                                 *self.announced_readers],
                           [*self.data_writers.values(), *self.shared_writers, *self.announced_writers])

    def _topic(self, name: str) -> Topic:
        if name not in self._topics:
            self._topics[name] = Topic(self._participant, dds_topic_name(self.namespace, name, self.remaps),
                                       Float64MultiArray)
        return self._topics[name]

    def publisher(self, spec: contract.TopicSpec):
        writer = DataWriter(self._participant, self._topic(spec.name), qos=endpoint_qos())
        self.data_writers[spec.name] = writer
        self._publish_graph()

        def publish(sample: int, time_s: float, values) -> None:
            writer.write(to_dds(*contract.encode(spec, sample, time_s, values)))

        return publish

    def health_publisher(self):
        """publish(health.Health, time s) on /diagnostics, through the process's one writer of it
        (diagnostics_writer: a container of a thousand nodes needs no thousand writers)."""
        writer = diagnostics_writer(self)

        def publish(status, time_s: float) -> None:
            writer.write(DiagnosticArray(Header(Time(*health.stamp(time_s)), ""), [DiagnosticStatus(
                status.level, status.name, status.message, status.hardware_id,
                [KeyValue(key, value) for key, value in status.values])]))

        return publish

    def subscription(self, spec: contract.TopicSpec, callback, keep_all: bool = False) -> None:
        """``callback(dims, data_offset, data)`` for every valid sample received.

        ``keep_all``: the reader keeps every sample until it is taken (a recorder
        that falls behind then loses nothing); otherwise the newest READER_DEPTH.
        """
        reader = DataReader(self._participant, self._topic(spec.name), qos=endpoint_qos(keep_all, READER_DEPTH))
        self.keeps_all = self.keeps_all or keep_all
        condition = ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any)
        self.readers.append((reader, condition, callback))
        self._reader_topics[spec.name] = reader
        self._publish_graph()

    def parameter_events(self, callback) -> None:
        """``callback(payload)`` for every /parameter_events message (rcl_interfaces/ParameterEvent), its CDR
        bytes as a bag stores them (a recorder's audit trail of parameter changes, issue 17)."""
        from . import rcl_interfaces_types as rcl
        from .parameter_services import events_qos

        reader = DataReader(self._participant, Topic(self._participant, "rt" + rcl.PARAMETER_EVENTS_TOPIC,
                                                     rcl.ParameterEvent), qos=events_qos())
        self.sample_subscription(reader, lambda sample: callback(sample.serialize()) or True)

    def sample_subscription(self, reader: DataReader, callback) -> None:
        """``callback(sample)`` for every valid sample of ``reader`` (any type), with :attr:`source` naming its
        writer, from the executor as the topics' callbacks; a callback that returns False has the sample
        delivered again later (its writer's later samples wait behind it)."""
        condition = ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any)
        self.readers.append((reader, condition, callback))
        self._sample_readers.add(id(reader))
        self._publish_graph()

    def serve_parameters(self, store, clients: str | None = None, offer: bool = True):
        """Offer the ROS 2 parameter services of this node on ``store`` (a parameter_services.ParameterStore)
        and announce its parameters on /parameter_events; ``clients``: the nodes that may call them (patterns
        as ``parameter_clients``; default the store's ``parameter_clients`` value, else anyone). Returns the
        :class:`~.parameter_services.CycloneParameterServices` (``announce(names)`` for changes made otherwise)."""
        from ..shared_parameters import PARAMETER_CLIENTS
        from .parameter_services import CycloneParameterServices, ParameterServer, fully_qualified

        if self.parameter_services is not None:
            raise RuntimeError(f"{fully_qualified(self.namespace, self.name)} serves its parameters already: "
                               "serve_parameters is called once per node")
        self._store = store
        if not offer:  # parameter_services false: changes from inside the node only (a fleet's)
            return None
        if clients is None:
            clients = store.values.get(PARAMETER_CLIENTS.name, PARAMETER_CLIENTS.default)
        server = ParameterServer(store, fully_qualified(self.namespace, self.name), clients, self.namespace,
                                 self.logger)
        self.parameter_services = CycloneParameterServices(self, server)
        return self.parameter_services

    def set_parameters(self, changes: dict, caller: str) -> tuple[bool, str]:
        """A change made inside the node (a scenario's operation): through its store, and announced on
        /parameter_events as a client's would be."""
        if self._store is None:
            return False, "this node has no live parameters"
        accepted, reason = self._store.set_parameters(changes, caller)
        if accepted and self.parameter_services is not None:
            self.parameter_services.announce(list(changes))
        return accepted, reason

    def timer(self, period: float, callback, phase: float = 0.0) -> None:
        """``callback`` every ``period`` s, on a grid of the monotonic clock shifted by ``phase`` s: timers of one
        period and phase fire together, so many nodes in one process wake the executor once, not once per node."""
        now = time.monotonic()
        self.timers.append([period, (math.floor((now - phase) / period) + 1) * period + phase, callback])

    def subscriber_count(self, spec: contract.TopicSpec) -> int:
        return self.data_writers[spec.name].get_publication_matched_status().current_count

    def publisher_count(self, spec: contract.TopicSpec) -> int:
        return self._reader_topics[spec.name].get_subscription_matched_status().current_count

    def writer_of(self, reader: DataReader, handle: int) -> Writer:
        """The writer behind a publication handle, with its ROS node from the graph (cached once known)."""
        handle = _unsigned(handle)
        if handle in self._writers:
            return self._writers[handle]
        try:
            guid = reader.get_matched_publication_data(handle).key.bytes
        except (DDSException, AttributeError):
            return Writer(gid=f"handle:{handle:x}", node=None)  # no longer matched and never seen: unknown
        writer = Writer(guid.hex(), self._graph.node_of(guid))
        if writer.node is not None:
            self._writers[handle] = writer
        return writer

    def resolving(self, handle: int, writer: Writer) -> bool:
        """True while a writer of no known ROS node is within GRAPH_GRACE of its first sighting."""
        if writer.node is not None:
            return False
        first = self._unresolved_since.setdefault(_unsigned(handle), time.monotonic())
        return time.monotonic() - first < GRAPH_GRACE

    def writers(self, spec: contract.TopicSpec) -> list[Writer]:
        """The writers matched on ``spec``; one whose ROS node may still be announced is left out for now."""
        reader = self._reader_topics[spec.name]
        found = [(handle, self.writer_of(reader, handle)) for handle in reader.get_matched_publications()]
        return [writer for handle, writer in found if not self.resolving(handle, writer)]

    def deliver(self, reader: DataReader, callback, sample) -> bool:
        """Deliver one sample with its source; False (not delivered, to be delivered later) while its writer is
        still resolving, or when a :meth:`sample_subscription`'s callback returned False."""
        info = sample.sample_info
        writer = self.writer_of(reader, info.publication_handle)
        if self.resolving(info.publication_handle, writer):
            return False
        self.source = MessageSource(writer, info.source_timestamp * 1e-9)
        try:
            if id(reader) in self._sample_readers:
                return callback(sample) is not False
            callback([(d.label, d.size, d.stride) for d in sample.layout.dim], sample.layout.data_offset,
                     sample.data)
        finally:
            self.source = None
        return True

    def close(self) -> None:
        """Delete this node's DDS entities now (cyclonedds-python deletes an entity in ``__del__``
        and offers no other call; waiting for the garbage collector would leave a KEEP_ALL reader
        filling up behind a finished node)."""
        self._graph.remove(id(self))
        for reader, condition, _ in self.readers:
            condition.__del__()
            reader.__del__()
        for writer in [*self.data_writers.values(), *self.announced_writers]:
            writer.__del__()
        for reader in self.announced_readers:
            reader.__del__()
        self.readers, self.data_writers, self._reader_topics, self.shared_writers = [], {}, {}, []
        self.announced_writers, self.announced_readers, self._sample_readers = [], [], set()
        self.parameter_services = None
        self.timers = []

    def shutdown(self) -> None:
        """Stop after the current callback; the executor closes the node once every reader has
        acknowledged what it wrote (NodeExecutor.LINGER at most), without holding up the process's other nodes."""
        self.done = True

    def acknowledged(self, timeout: float = 0.0) -> bool:
        """True once every matched reader acknowledged every sample written (waiting up to ``timeout`` s)."""
        deadline = time.monotonic() + timeout
        for writer in self.data_writers.values():
            try:
                if not writer.wait_for_acks(duration(microseconds=int(1e6 * max(0.0, deadline - time.monotonic())))):
                    return False
            except (DDSException, AttributeError):
                # cyclonedds 11.0.1 raises AttributeError on its own timeout path (pub.py wait_for_acks)
                return False
        return True


class CycloneExecutor(NodeExecutor):
    """Spins nodes on one Cyclone WaitSet plus their timers.

    The work per wake-up is that of the readers that have data and the timers that
    are due, not of every node: the WaitSet reports which conditions triggered
    (``dds_waitset_wait``'s attach arguments), and the timers are in a heap. With
    many nodes per process (``ddpc_container``) a scan of every reader and timer
    at each wake-up cost more than the control laws themselves (issue 12).
    cyclonedds-python's ``WaitSet.wait`` does not return which conditions
    triggered, so ``_wait`` calls its ``_waitset_wait`` with an array, and maps
    each attach argument (``WaitSet.attached``) back to its reader: internals of
    cyclonedds 11.0.1, the version requirements.txt pins.
    """

    def __init__(self, *nodes):
        self._waitset = WaitSet(participant())
        self._attached: dict[int, list] = {}  # node id -> conditions on the waitset
        self._by_address: dict[int, tuple] = {}  # attach argument -> (node, reader, condition, callback)
        self._address_of: dict[int, int] = {}  # id(condition) -> attach argument
        self._timers: list = []  # heap of (due, sequence, node, timer entry)
        self._timer_count: dict[int, int] = {}  # node id -> timers already in the heap
        self._sequence = itertools.count()
        self._waiting: dict[int, tuple] = {}  # id(reader) -> the reader's entry, while samples wait for their writer
        self._triggered = (ctypes.c_void_p * 64)()
        self._next_sweep = 0.0  # monotonic time of the next look at every node for readers or timers added
        super().__init__(*nodes)

    def _attach(self, node) -> None:
        """Put the node's new readers on the waitset and its new timers in the heap (after its callbacks too)."""
        attached = self._attached.setdefault(id(node), [])
        for reader, condition, callback in node.context.readers[len(attached):]:
            self._waitset.attach(condition)
            attached.append(condition)
            address = ctypes.addressof(self._waitset.attached[-1][1])  # what dds_waitset_wait reports for it
            self._by_address[address] = (node, reader, condition, callback)
            self._address_of[id(condition)] = address
        known = self._timer_count.get(id(node), 0)
        for entry in node.context.timers[known:]:
            heapq.heappush(self._timers, (entry[1], next(self._sequence), node, entry))
        self._timer_count[id(node)] = len(node.context.timers)
        if len(self._triggered) < len(self._by_address):
            self._triggered = (ctypes.c_void_p * (2 * len(self._by_address)))()

    def shutdown(self) -> None:
        super().shutdown()
        ros_graph().publish()

    def _retire(self, node) -> None:
        ros_graph().remove(id(node.context))  # out of the ROS graph now, even if its entities are deleted later
        super()._retire(node)

    def _detach(self, node) -> None:
        for condition in self._attached.pop(id(node), []):
            self._waitset.detach(condition)
            self._by_address.pop(self._address_of.pop(id(condition), None), None)
        self._timer_count.pop(id(node), None)
        self._waiting = {key: item for key, item in self._waiting.items() if item[0] is not node}

    def _wait(self, seconds: float) -> list[tuple]:
        """Block up to ``seconds``; the (node, reader, condition, callback) of every condition that triggered."""
        count = self._waitset._waitset_wait(self._waitset._ref, self._triggered, len(self._triggered),
                                            duration(microseconds=int(seconds * 1e6)))
        if count < 0:
            raise DDSException(count, "Occurred while waiting on the executor's waitset")
        found = (self._by_address.get(self._triggered[i]) for i in range(min(count, len(self._triggered))))
        return [item for item in found if item is not None]

    def _dispatch(self, timeout: float) -> None:
        graph_pending = ros_graph().flush()  # the endpoints created since the last wait, in one ros_discovery_info
        now = time.monotonic()
        wait = timeout if graph_pending is None else min(timeout, graph_pending)
        if self._timers:
            wait = min(wait, self._timers[0][0] - now)
        if self._waiting:
            wait = min(wait, 0.01)  # samples waiting for their writer's node: look again soon
        ready = {id(item[1]): item for item in self._wait(max(0.0, wait))}
        ready.update(self._waiting)
        touched = {}
        for key, (node, reader, condition, callback) in ready.items():
            if node.context.done:
                continue
            context = node.context
            queue = context.pending.get(id(reader), [])
            queue += [s for s in reader.take(N=64) if s.sample_info.valid_data]  # disposals are invalid
            waiting, blocked = [], set()
            for sample in queue:  # in order per writer: a writer's waiting sample holds back its later ones
                handle = sample.sample_info.publication_handle
                if handle in blocked or not context.deliver(reader, callback, sample):
                    blocked.add(handle)
                    waiting.append(sample)
            context.pending[id(reader)] = waiting
            if waiting:
                self._waiting[key] = (node, reader, condition, callback)
            else:
                self._waiting.pop(key, None)
            if condition.triggered:  # more than one take's worth: come back at once
                self._waiting[key] = (node, reader, condition, callback)
            touched[id(node)] = node
        now = time.monotonic()
        while self._timers and self._timers[0][0] <= now:
            _, _, node, entry = heapq.heappop(self._timers)
            if node.context.done or id(node) not in self._attached:
                continue
            entry[1] = next_due(entry[1], entry[0], now)
            heapq.heappush(self._timers, (entry[1], next(self._sequence), node, entry))
            entry[2]()
            touched[id(node)] = node
        if now >= self._next_sweep:  # readers or timers added outside any callback (a tool's own code)
            touched.update((id(node), node) for node in self.nodes)
            self._next_sweep = now + 1.0
        for node in touched.values():  # callbacks may have subscribed or added timers
            if not node.context.done and (len(node.context.readers) != len(self._attached.get(id(node), ()))
                                          or len(node.context.timers) != self._timer_count.get(id(node), 0)):
                self._attach(node)


def node_context(name: str, namespace: str = "", specs=(), overrides: dict | None = None) -> CycloneNodeContext:
    """A context with ``specs`` resolved from their defaults and ``overrides`` (validated)."""
    values = resolve_parameters(list(specs), RosArguments(parameters=dict(overrides or {})),
                                f"{namespace.rstrip('/')}/{name}")
    return CycloneNodeContext(name, namespace, values)


def executor(*nodes) -> CycloneExecutor:
    return CycloneExecutor(*nodes)


def check_security(environ=None) -> str | None:
    """Refuse ROS 2 security that this runtime cannot give; a warning to log when it runs without it.

    The PyPI cyclonedds build has no DDS Security plugins, so ``ROS_SECURITY_ENABLE=true`` with
    ``ROS_SECURITY_STRATEGY=Enforce`` (ROS 2's "never run unsecured") cannot be honoured: the node
    refuses to start. With the Permissive strategy ROS 2 itself runs a node unsecured when it lacks
    security files, and so does this runtime, saying so.
    """
    environ = os.environ if environ is None else environ
    if environ.get("ROS_SECURITY_ENABLE", "").lower() != "true":
        return None
    if environ.get("ROS_SECURITY_STRATEGY", "").lower() == "enforce":
        raise RuntimeChoiceError(
            "ROS_SECURITY_ENABLE=true with ROS_SECURITY_STRATEGY=Enforce, but the Cyclone DDS runtime (PyPI "
            "cyclonedds, no DDS Security plugins) cannot authenticate, encrypt or enforce permissions: run the "
            "nodes on rclpy with a ROS 2 that has SROS2 (docs/security.md), or unset ROS_SECURITY_ENABLE")
    return ("ROS_SECURITY_ENABLE=true (Permissive): the Cyclone DDS runtime has no DDS Security; running "
            "unsecured, as ROS 2 does in Permissive mode without security files (docs/security.md)")


def build_node(node_class, default_name: str, specs, argv: list[str]):
    """Parse the ROS command line, validate parameters and build ``node_class`` on Cyclone DDS."""
    warning = check_security()
    args = parse_ros_arguments(argv)
    name = args.node_name or default_name
    values = resolve_parameters(list(specs), args, f"{args.namespace.rstrip('/')}/{name}")
    node = node_class(CycloneNodeContext(name, args.namespace, values, args.remaps))
    if warning:
        node.context.logger.warning(warning)
    return node


def build_contained(node_class, name: str, namespace: str, specs, argv: list[str]):
    """One node of a container process: its parameters from the params files' section for
    ``namespace/name`` (``-p`` on the container's command line is not applied: it would reach every node)."""
    args = parse_ros_arguments(argv)
    args.parameters, args.node_parameters, args.namespace, args.node_name = {}, {}, namespace, name
    args.sources = [source for source in args.sources if source[0] == "file"]
    values = resolve_parameters(list(specs), args, f"{namespace.rstrip('/')}/{name}")
    return node_class(CycloneNodeContext(name, namespace, values, args.remaps))


def configure_logging() -> None:
    logging.basicConfig(level=logging.INFO, format="[%(levelname)s] [%(name)s]: %(message)s")
