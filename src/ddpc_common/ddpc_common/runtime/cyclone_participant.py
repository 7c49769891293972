"""The process's Cyclone DDS participant, the ddpc QoS, and the ROS 2 graph information.

What makes the Cyclone runtime wire-compatible with ROS 2 (rmw_cyclonedds_cpp):

* DDS topic ``rt/<namespace>/<topic>``, type ``std_msgs::msg::dds_::Float64MultiArray_``
  (final structs, so XCDR1 as rmw_cyclonedds writes it);
* the QoS of :mod:`ddpc_common.qos` plus the USER_DATA ``typehash=...;`` entry
  ROS 2 Jazzy puts on every endpoint, and ``enclave=/;`` on the participant;
* ``ros_discovery_info``: the participant's nodes with their readers' and
  writers' GUIDs (``rmw_dds_common/msg/ParticipantEntitiesInfo``, reliable,
  transient local, keep last 1), so ``ros2 node list`` / ``ros2 node info``
  show nodes that run without ROS 2;
* a loopback-only domain configuration unless the user configured Cyclone (dds_config.py).
"""

from __future__ import annotations

import atexit
import time

from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from ..contract import full_topic
from ..qos import (
    FLOAT64_MULTI_ARRAY_TYPEHASH,
    PARTICIPANT_ENTITIES_INFO_TYPEHASH,
    QUEUE_DEPTH,
)
from .dds_config import domain_id, effective_config
from .ros_types import (
    Float64MultiArray,
    Gid,
    MultiArrayDimension,
    MultiArrayLayout,
    NodeEntitiesInfo,
    ParticipantEntitiesInfo,
)

DISCOVERY_TOPIC = "ros_discovery_info"


def to_dds(dims, data_offset, data) -> Float64MultiArray:
    return Float64MultiArray(
        MultiArrayLayout([MultiArrayDimension(label, size, stride) for label, size, stride in dims], data_offset),
        list(data),
    )


def endpoint_qos(keep_all: bool = False, depth: int = QUEUE_DEPTH,
                 typehash: str = FLOAT64_MULTI_ARRAY_TYPEHASH) -> Qos:
    """The QoS of every ddpc endpoint; ``keep_all`` for readers that must not drop (recorders); ``typehash``
    the endpoint's message type (Float64MultiArray, or DiagnosticArray on /diagnostics)."""
    return Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.Volatile,
        Policy.History.KeepAll if keep_all else Policy.History.KeepLast(depth),
        Policy.Userdata(f"typehash={typehash};".encode()),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )


def discovery_qos(keep_all: bool = False) -> Qos:
    """``ros_discovery_info`` as rmw_cyclonedds_cpp publishes and reads it, with the same USER_DATA on
    both (a reader without it made rmw_cyclonedds_cpp warn "Failed to parse type hash" for every
    Cyclone-runtime process); ``keep_all`` for our reader (see :class:`RosGraph`)."""
    return Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.TransientLocal,
        Policy.History.KeepAll if keep_all else Policy.History.KeepLast(1),
        Policy.Userdata(f"typehash={PARTICIPANT_ENTITIES_INFO_TYPEHASH};".encode()),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )


def dds_topic_name(namespace: str, topic: str, remaps: dict | None = None) -> str:
    """``rt/<namespace>/<topic>``, after the ROS remapping rules ``remaps`` (relative or absolute names)."""
    qualified = full_topic(namespace, topic)
    for name in (topic, qualified):
        if remaps and name in remaps:
            target = remaps[name]
            qualified = target if target.startswith("/") else full_topic(namespace, target)
            break
    return "rt" + qualified


def gid(entity) -> Gid:
    """The ROS 2 Jazzy GID of a DDS entity: its 16-byte GUID."""
    return Gid(entity.guid.bytes)


def _node_name(info: NodeEntitiesInfo) -> str:
    return f"{info.node_namespace.rstrip('/')}/{info.node_name}"


class RosGraph:
    """The ``ros_discovery_info`` of this participant, and what the others publish.

    Nodes register with :meth:`update` whenever they create endpoints and with
    :meth:`remove` when they close; :meth:`flush` then republishes the whole list,
    as rmw_dds_common's graph cache expects, once for all the changes since the
    last publish and at most every PUBLISH_INTERVAL s (the executor flushes before
    each wait). Publishing at every change, as rmw does, costs a container of n
    nodes about 4 n messages of up to n entries each: at 1000 nodes some 10^8
    bytes to every other participant, which overflowed the loopback socket
    buffers for minutes and kept discovery from completing (issue 12); nodes
    finishing one after the other did the same at the end. :meth:`node_of` finds the ROS node
    that owns a writer GUID, here or in any participant that published its
    ``ros_discovery_info`` (rmw_cyclonedds_cpp does, and so do our nodes).
    """

    def __init__(self, participant: DomainParticipant):
        self._gid = gid(participant)
        topic = Topic(participant, DISCOVERY_TOPIC, ParticipantEntitiesInfo)
        self._writer = DataWriter(participant, topic, qos=discovery_qos())
        # keep every participant's latest list: the topic is keyless, so a keep-last-1 reader would lose some
        self._reader = DataReader(participant, topic, qos=discovery_qos(keep_all=True))
        self._nodes: dict[int, NodeEntitiesInfo] = {}
        self._remote: dict[bytes, list[NodeEntitiesInfo]] = {}  # participant GID -> its nodes
        self._changed = False  # nodes changed since the last publish
        self._next_publish = 0.0  # monotonic time from which the next change may go out

    def _refresh(self) -> None:
        for sample in self._reader.take(N=1024):
            if sample.sample_info.valid_data:
                self._remote[bytes(sample.gid.data)] = list(sample.node_entities_info_seq)

    def node_of(self, writer_guid: bytes) -> str | None:
        """The fully qualified name of the ROS node whose writer has ``writer_guid``, or None."""
        for attempt in range(2):
            for nodes in (self._nodes.values(), *self._remote.values()):
                for info in nodes:
                    if any(bytes(g.data) == writer_guid for g in info.writer_gid_seq):
                        return _node_name(info)
            if attempt == 0:
                self._refresh()
        return None

    def update(self, key: int, namespace: str, name: str, readers, writers) -> None:
        self._nodes[key] = NodeEntitiesInfo("/" + namespace.strip("/"), name, [gid(r) for r in readers],
                                            [gid(w) for w in writers])
        self._changed = True

    def remove(self, key: int) -> None:
        if self._nodes.pop(key, None) is not None:
            self._changed = True

    PUBLISH_INTERVAL = 0.2  # s between publishes; below writers.GRAPH_GRACE, how long a new writer's node may be unknown

    def flush(self) -> float | None:
        """Publish the list if it changed and PUBLISH_INTERVAL has passed since the last publish; the
        seconds until a pending change can go out (for the executor's wait), or None if none is pending."""
        now = time.monotonic()
        if self._changed and now >= self._next_publish:
            self.publish()
        return max(0.0, self._next_publish - now) if self._changed else None

    def message(self) -> ParticipantEntitiesInfo:
        return ParticipantEntitiesInfo(self._gid, list(self._nodes.values()))

    def publish(self) -> None:
        self._changed = False
        self._next_publish = time.monotonic() + self.PUBLISH_INTERVAL
        self._writer.write(self.message())


_participant: DomainParticipant | None = None
_domain: Domain | None = None
_graph: RosGraph | None = None


def participant() -> DomainParticipant:
    """The process's participant, created once with the loopback configuration by default; deleted, with its
    domain, when the interpreter exits (:func:`close_participant`)."""
    global _participant, _domain
    if _participant is None:
        ident = domain_id()
        config = effective_config()
        if config is not None:
            _domain = Domain(ident, config)
        _participant = DomainParticipant(ident, qos=Qos(Policy.Userdata(b"enclave=/;")))
        atexit.register(close_participant)
    return _participant


def close_participant() -> None:
    """Delete the process's participant and its domain, and with them every DDS entity of the process; Cyclone's
    threads are stopped and joined before this returns. For the end of a process: the entities made on the
    participant (the process's /diagnostics writer among them) are no use afterwards.

    Run at exit (atexit), while the interpreter is still whole. Left to the interpreter's finalization, the
    entities still referenced then (the process's /diagnostics and /parameter_events writers, the
    ros_discovery_info endpoints, the participant) were deleted while it clears the modules, and a process could
    hang there for ever: deleting a reader or writer waits for Cyclone's gc thread, and that thread runs
    cyclonedds-python's sertype_free, which takes the GIL (PyGILState_Ensure) after checking that Python is not
    finalizing. When finalization starts between that check and the GIL, CPython ends the thread
    (PyThread_exit_thread), and the next deletion waits for it in dds_writer_close. Once the domain is gone
    no Cyclone thread is left to be ended, and what finalization deletes is already deleted (dds_delete
    returns at once on a stale handle)."""
    global _participant, _domain, _graph
    entities = [entity for entity in (_participant, _domain) if entity is not None]
    _participant, _domain, _graph = None, None, None
    for entity in entities:  # the participant, then the domain it was made in (an implicit one goes with it)
        entity.__del__()


def ros_graph() -> RosGraph:
    """The process's :class:`RosGraph`, created with the participant's first node."""
    global _graph
    if _graph is None:
        _graph = RosGraph(participant())
    return _graph
