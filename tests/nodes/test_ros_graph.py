"""Cyclone-runtime nodes in the ROS 2 graph: ``ros_discovery_info`` as rmw_cyclonedds_cpp publishes it."""

import time

from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from ddpc_common import contract
from ddpc_common.node_base import ContextNode
from ddpc_common.runtime.cyclone_participant import DISCOVERY_TOPIC, discovery_qos, participant
from ddpc_common.runtime.cyclone_runtime import CycloneExecutor, CycloneNodeContext
from ddpc_common.runtime.ros_types import Gid, NodeEntitiesInfo, ParticipantEntitiesInfo

from .stack import fresh_namespace

# rmw_dds_common/msg/*.msg of ROS 2 Jazzy, as an independent serializer (rosbags) reads them
MSG = {
    "rmw_dds_common/msg/Gid": "char[16] data\n",
    "rmw_dds_common/msg/NodeEntitiesInfo": "string<=256 node_namespace\nstring<=256 node_name\n"
                                           "Gid[] reader_gid_seq\nGid[] writer_gid_seq\n",
    "rmw_dds_common/msg/ParticipantEntitiesInfo": "Gid gid\nNodeEntitiesInfo[] node_entities_info_seq\n",
}


def _typestore():
    store = get_typestore(Stores.EMPTY)
    for name, text in MSG.items():
        store.register(get_types_from_msg(text, name))
    return store


def test_graph_message_bytes_equal_an_independent_serializer():
    store = _typestore()
    t = store.types
    import numpy as np

    gids = [bytes(range(16)), bytes(range(100, 116)), bytes(range(200, 216))]
    ours = ParticipantEntitiesInfo(Gid(gids[0]), [NodeEntitiesInfo("/tank1", "plant_node", [Gid(gids[1])],
                                                                   [Gid(gids[2]), Gid(gids[1])]),
                                                  NodeEntitiesInfo("/", "controller_node", [], [])])
    theirs = t["rmw_dds_common/msg/ParticipantEntitiesInfo"](
        gid=t["rmw_dds_common/msg/Gid"](data=np.frombuffer(gids[0], dtype=np.uint8)),
        node_entities_info_seq=[
            t["rmw_dds_common/msg/NodeEntitiesInfo"](
                node_namespace="/tank1", node_name="plant_node",
                reader_gid_seq=[t["rmw_dds_common/msg/Gid"](data=np.frombuffer(gids[1], dtype=np.uint8))],
                writer_gid_seq=[t["rmw_dds_common/msg/Gid"](data=np.frombuffer(g, dtype=np.uint8))
                                for g in (gids[2], gids[1])]),
            t["rmw_dds_common/msg/NodeEntitiesInfo"](node_namespace="/", node_name="controller_node",
                                                     reader_gid_seq=[], writer_gid_seq=[]),
        ])
    assert ours.serialize() == bytes(store.serialize_cdr(theirs, "rmw_dds_common/msg/ParticipantEntitiesInfo"))
    assert ParticipantEntitiesInfo.__idl_typename__ == "rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"


def _latest(reader, executor, until, seconds=10.0):
    """The newest ros_discovery_info sample of this participant once ``until(sample)`` holds."""
    own = participant().guid.bytes
    deadline = time.monotonic() + seconds
    latest = None
    while time.monotonic() < deadline:
        executor.spin_once(0.05)
        for sample in reader.read():
            if bytes(sample.gid.data) == own:
                latest = sample
        if latest is not None and until(latest):
            return latest
    raise AssertionError(f"no matching ros_discovery_info within {seconds} s; last: {latest}")


def test_a_node_and_its_endpoints_are_announced_and_withdrawn():
    namespace = fresh_namespace()
    reader = DataReader(participant(), Topic(participant(), DISCOVERY_TOPIC, ParticipantEntitiesInfo),
                        qos=discovery_qos())
    context = CycloneNodeContext("graph_probe", namespace, {})
    context.publisher(contract.LEVELS)
    context.subscription(contract.FLOWS, lambda *message: None)
    executor = CycloneExecutor(ContextNode(context))

    def ours(sample):
        return [n for n in sample.node_entities_info_seq if n.node_name == "graph_probe"
                and n.node_namespace == namespace]

    sample = _latest(reader, executor, lambda s: bool(ours(s)))
    (node,) = ours(sample)
    assert [bytes(g.data) for g in node.writer_gid_seq] == [context.data_writers["levels"].guid.bytes]
    assert [bytes(g.data) for g in node.reader_gid_seq] == [context.readers[0][0].guid.bytes]
    context.shutdown()
    executor.spin_once(0.01)  # retires the node: its entities are deleted and it leaves the graph
    assert not executor.nodes
    _latest(reader, CycloneExecutor(), lambda s: not ours(s))
