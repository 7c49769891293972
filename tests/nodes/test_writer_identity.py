"""Who wrote a message: each message's gid, named by the ROS graph (node_base.DdpcNode._writer).

rmw's graph information can come after a writer's first data: a writer the graph does not name yet counts as
not known (its messages pass the writer policy) for GRAPH_GRACE s after its first message, then as a writer of
no ROS node (refused wherever writers are named). One the graph names is looked up once. Discovery reports a
writer the graph does not name only after DISCOVERY_GRACE s."""

import types

from ddpc_common.node_base import DdpcNode
from ddpc_common.writers import DISCOVERY_GRACE, GRAPH_GRACE, UNKNOWN_NODE_NAMES, Writer
from ddpc_plant.plant_node import PlantNode
from tests.nodes.fake_context import probe


def test_a_writer_named_late_is_accepted_and_one_never_named_is_refused_after_the_grace(monkeypatch):
    from ddpc_common import node_base

    clock = [500.0]
    monkeypatch.setattr(node_base.time, "monotonic", lambda: clock[0])
    node, ctx = probe(PlantNode, wait_for_subscribers=0, start_delay=0.0)
    assert node._writer("flows", "c0") is None  # not in the graph yet: not known
    ctx.discovered["flows"] = [Writer("c0", "/controller_node")]
    clock[0] += 0.1
    assert node._writer("flows", "c0") == Writer("c0", "/controller_node")
    ctx.discovered["flows"] = []  # looked up once: the graph is not asked again
    assert node._writer("flows", "c0") == Writer("c0", "/controller_node")
    assert node._writer("flows", "fe") is None
    clock[0] += GRAPH_GRACE
    assert node._writer("flows", "fe") == Writer("fe", None)  # never named: a writer of no ROS node
    assert not node.policy.permits("flows", Writer("fe", None))


def test_discovery_reports_a_writer_the_graph_does_not_name_only_after_the_discovery_grace(monkeypatch):
    from ddpc_common import node_base

    clock = [500.0]
    monkeypatch.setattr(node_base.time, "monotonic", lambda: clock[0])
    node, ctx = probe(PlantNode, wait_for_subscribers=0, start_delay=0.0)
    unnamed = types.SimpleNamespace(endpoint_gid=bytes(range(16)), node_name=UNKNOWN_NODE_NAMES[0],
                                    node_namespace=UNKNOWN_NODE_NAMES[1])
    node.get_publishers_info_by_topic = lambda topic: [unnamed]  # what the graph shows before ros_discovery_info
    node.writers_of = types.MethodType(DdpcNode.writers_of, node)  # the node's own, not the probe's
    ctx.writer_count = 1
    node.check_writers()
    clock[0] += 2 * GRAPH_GRACE
    node.check_writers()
    assert node.policy.reported == {}  # its node may still be named
    clock[0] += DISCOVERY_GRACE
    node.check_writers()
    assert list(node.policy.reported.values()) == [Writer(bytes(range(16)).hex(), None)]


def test_the_grace_of_a_message_counts_from_its_first_message_not_from_when_discovery_saw_the_writer(monkeypatch):
    from ddpc_common import node_base

    clock = [500.0]
    monkeypatch.setattr(node_base.time, "monotonic", lambda: clock[0])
    node, ctx = probe(PlantNode, wait_for_subscribers=0, start_delay=0.0)
    gid = bytes(range(16))
    unnamed = types.SimpleNamespace(endpoint_gid=gid, node_name=UNKNOWN_NODE_NAMES[0],
                                    node_namespace=UNKNOWN_NODE_NAMES[1])
    node.get_publishers_info_by_topic = lambda topic: [unnamed]
    node.writers_of = types.MethodType(DdpcNode.writers_of, node)
    ctx.writer_count = 1
    node.check_writers()  # discovery sees it, not yet named
    clock[0] += 2 * GRAPH_GRACE
    assert node._writer("flows", gid.hex()) is None  # its first message: not known yet, not refused
    clock[0] += GRAPH_GRACE
    assert node._writer("flows", gid.hex()) == Writer(gid.hex(), None)
