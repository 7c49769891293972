"""Writer identity on the Cyclone runtime: a sample is traced to its writer's ROS node through
ros_discovery_info, whose entry may arrive after the writer's first data (it waits, up to GRAPH_GRACE)."""

import time

from cyclonedds.pub import DataWriter

from ddpc_common import contract
from ddpc_common.node_base import DdpcNode
from ddpc_common.runtime.cyclone_participant import endpoint_qos, ros_graph, to_dds
from ddpc_common.runtime.cyclone_runtime import CycloneExecutor, CycloneNodeContext
from ddpc_common.writers import GRAPH_GRACE

from .stack import fresh_namespace


class Probe(DdpcNode):
    """Accepts flows from controller_node only, and keeps what it accepted."""

    def __init__(self, context):
        super().__init__(context)
        self.accepted = []
        context.subscription(contract.FLOWS, self.on_flows)
        self.guard_writers({contract.FLOWS: "controller_node"})

    def on_flows(self, dims, offset, data):
        message = self.receive(contract.FLOWS, dims, offset, data, (2,))
        if message is not None:
            self.accepted.append(message.sample)


def _spin(executor, seconds):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        executor.spin_once(0.01)


def test_a_late_announced_writer_is_accepted_in_order_and_an_unannounced_one_refused_after_the_grace():
    namespace = fresh_namespace()
    probe = Probe(CycloneNodeContext("plant_node", namespace, {}))
    executor = CycloneExecutor(probe)
    topic = probe.context._topic("flows")
    late = DataWriter(probe.context._participant, topic, qos=endpoint_qos())  # its graph entry comes later
    bare = DataWriter(probe.context._participant, topic, qos=endpoint_qos())  # never announced
    announcement = object()  # the key of the late writer's node in this process's ros_discovery_info
    try:
        _spin(executor, 0.3)  # the writers match the probe's reader
        for k in (0, 1):
            late.write(to_dds(*contract.encode(contract.FLOWS, k, 5.0 * k, [1e-5, 1e-5])))
        bare.write(to_dds(*contract.encode(contract.FLOWS, 7, 35.0, [1e-4, 1e-4])))
        _spin(executor, 0.1)
        assert probe.accepted == [] and probe.rejected_total == 0  # both wait for their ROS node
        ros_graph().update(announcement, namespace, "controller_node", [], [late])  # the entry arrives
        _spin(executor, 0.1)
        assert probe.accepted == [0, 1] and probe.rejected_total == 0  # in order, and accepted
        _spin(executor, GRAPH_GRACE + 0.2)
        assert probe.rejected["intruder"] == 1 and probe.accepted == [0, 1]  # the bare writer's, refused
        assert probe.rejected_counts()[-1] == 1.0  # and reported as an unexpected writer
    finally:
        ros_graph().remove(announcement)
        executor.shutdown()
