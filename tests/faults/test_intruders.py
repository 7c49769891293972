"""Well-formed messages from the wrong writer, early, or in conflict: refused, or the safe action (issue 14).

Node logic, the callbacks driven by hand: each message carries its writer and source time, as an attributed
subscription gives them (ddpc_common/attributed.py).
"""

import time

import numpy as np

from ddpc_common import contract, health
from ddpc_common.writers import MessageSource, Writer, WriterPolicy
from ddpc_controller.controller_node import ControllerNode
from ddpc_estimator.estimator_node import EstimatorNode
from ddpc_plant.plant_node import PlantNode
from tests.nodes.fake_context import probe

CONTROLLER = Writer("c0", "/controller_node")
ESTIMATOR = Writer("e0", "/estimator_node")
PLANT = Writer("p0", "/plant_node")
INTRUDER = Writer("ff", "/intruder")
BARE = Writer("fe")  # a DDS writer of no ROS node
LEVELS = np.array([0.1, 0.2, 0.15])


def _lockstep_plant():
    node, ctx = probe(PlantNode, wait_for_subscribers=0, start_delay=0.0)
    tick = ctx.timers[0][1]
    tick()  # levels_0
    return ctx, node


def _sent_at(node, sample):
    return node.sent_at[sample]


def test_the_policy_names_nodes_relative_to_the_namespace_and_reads_patterns():
    policy = WriterPolicy("/tank1", {"flows": "controller_node", "levels": "plant_node,/lab/*", "setpoint": "*"})
    assert policy.permits("flows", Writer("1", "/tank1/controller_node"))
    assert not policy.permits("flows", Writer("2", "/tank2/controller_node"))
    assert not policy.permits("flows", Writer("3"))  # no ROS node
    # exact names, not prefixes (issue 16: a pattern matched as a prefix let these pass)
    assert not policy.permits("flows", Writer("6", "/tank1/controller_node_x"))
    assert not policy.permits("flows", Writer("7", "/tank1/controller_node/x"))
    assert not policy.permits("flows", Writer("8", "/tank1/controller"))
    assert not policy.permits("levels", Writer("9", "/lab"))  # /lab/* needs a node under /lab
    assert policy.permits("levels", Writer("4", "/lab/driver")) and policy.permits("setpoint", Writer("5"))
    assert policy.permits("flows", None)  # not known (yet): the graph check's job, and SROS2's
    assert policy.new_unexpected("flows", [Writer("1", "/tank1/controller_node"), Writer("3")]) == [Writer("3")]
    assert policy.new_unexpected("flows", [Writer("3")]) == []  # reported once


def test_the_plant_refuses_flows_from_another_writer_and_reports_it_at_discovery():
    ctx, node = _lockstep_plant()
    ctx.discovered["flows"] = [CONTROLLER, INTRUDER]
    ctx.run_timers()  # the writer check: the intruder is reported before it sends anything
    assert node.rejected_counts()[-1] == 1.0 and node.rejected_total == 0
    ctx.deliver(contract.FLOWS, 0, 0.0, [1e-4, 1e-4], MessageSource(INTRUDER, _sent_at(node, 0) + 1e-3))
    ctx.deliver(contract.FLOWS, 0, 0.0, [1e-4, 1e-4], MessageSource(BARE, _sent_at(node, 0) + 1e-3))
    assert node.sample == 0 and node.rejected["intruder"] == 2
    ctx.deliver(contract.FLOWS, 0, 0.0, [2e-5, 3e-5], MessageSource(CONTROLLER, _sent_at(node, 0) + 2e-3))
    assert node.sample == 1 and not node.safe_mode
    np.testing.assert_array_equal(node.applied, [2e-5, 3e-5])


def test_the_plant_refuses_flows_written_before_the_levels_of_their_sample():
    """Flows for k+1 sent ahead and queued behind the controller's flows k: they come after levels k+1 was
    published, but were written before it."""
    ctx, node = _lockstep_plant()
    ctx.deliver(contract.FLOWS, 0, 0.0, [2e-5, 3e-5], MessageSource(CONTROLLER, _sent_at(node, 0) + 1e-5))
    early = _sent_at(node, 1) - 1e-3  # written before levels 1
    ctx.deliver(contract.FLOWS, 1, 5.0, [1e-4, 1e-4], MessageSource(CONTROLLER, early))
    assert node.sample == 1 and node.rejected["causality"] == 1
    ctx.deliver(contract.FLOWS, 1, 5.0, [1e-4, 1e-4], MessageSource(CONTROLLER, _sent_at(node, 1) + 1e-3))
    assert node.sample == 2  # the causal one is taken


def test_two_different_flows_for_one_sample_are_a_conflict_and_the_plant_holds():
    ctx, node = _lockstep_plant()
    after = _sent_at(node, 0) + 1e-3
    ctx.deliver(contract.FLOWS, 0, 0.0, [2e-5, 3e-5], MessageSource(CONTROLLER, after))
    ctx.deliver(contract.FLOWS, 0, 0.0, [2e-5, 3e-5], MessageSource(CONTROLLER, after))  # a re-send: duplicate
    assert node.rejected["duplicate"] == 1 and not node.safe_mode
    ctx.deliver(contract.FLOWS, 0, 0.0, [1e-4, 1e-4], MessageSource(CONTROLLER, after))  # an impersonator
    assert node.rejected["conflict"] == 1 and "flows for sample 0" in node.safe_mode
    ctx.deliver(contract.FLOWS, 1, 5.0, [1e-4, 1e-4], MessageSource(CONTROLLER, _sent_at(node, 1) + 1e-3))
    np.testing.assert_array_equal(node.applied, [2e-5, 3e-5])  # held: not what came second, nor the new value


def test_the_estimator_uses_only_causal_flows_and_stops_adapting_on_a_conflict():
    node, ctx = probe(EstimatorNode)
    ctx.deliver(contract.LEVELS, 0, 0.0, LEVELS, MessageSource(PLANT, 100.0))
    ctx.deliver(contract.FLOWS, 0, 0.0, [1e-4, 1e-4], MessageSource(CONTROLLER, 99.0))  # before levels 0
    ctx.deliver(contract.LEVELS, 1, 5.0, LEVELS, MessageSource(PLANT, 101.0))
    assert len(ctx.sent["weights"]) == 1 and node.rejected["causality"] == 1  # waits for causal flows 0
    ctx.deliver(contract.FLOWS, 0, 0.0, [2e-5, 3e-5], MessageSource(CONTROLLER, 100.5))
    assert len(ctx.sent["weights"]) == 2
    ctx.deliver(contract.FLOWS, 0, 0.0, [9e-5, 9e-5], MessageSource(CONTROLLER, 100.6))  # differs from the used
    assert node.rejected["conflict"] == 1 and node.safe_mode
    weights = ctx.last("weights").values
    for k in range(2, 12):
        ctx.deliver(contract.FLOWS, k - 1, 5.0 * (k - 1), [5e-5, 5e-5], MessageSource(CONTROLLER, 100.0 + k))
        ctx.deliver(contract.LEVELS, k, 5.0 * k, LEVELS * (1 + 0.1 * k), MessageSource(PLANT, 100.0 + k + 0.5))
    np.testing.assert_array_equal(ctx.last("weights").values, weights)  # frozen: no update after the conflict


def test_the_estimator_takes_the_controllers_flows_when_an_unnamed_intruder_wrote_the_same_values_ahead():
    """An intruder whose writer the graph does not name yet (writer unknown) writes flows ahead, before their
    levels; the controller then writes the same (saturated) values after them. Before, the controller's copy
    was refused as a duplicate of the acausal one, and a lockstep loop waited for ever."""
    node, ctx = probe(EstimatorNode)
    ctx.deliver(contract.LEVELS, 0, 0.0, LEVELS, MessageSource(PLANT, 100.0))
    ctx.deliver(contract.FLOWS, 1, 5.0, [1e-4, 1e-4], MessageSource(None, 100.1))  # ahead, unnamed
    ctx.deliver(contract.FLOWS, 0, 0.0, [2e-5, 3e-5], MessageSource(CONTROLLER, 100.2))
    ctx.deliver(contract.LEVELS, 1, 5.0, LEVELS, MessageSource(PLANT, 101.0))
    ctx.deliver(contract.FLOWS, 1, 5.0, [1e-4, 1e-4], MessageSource(CONTROLLER, 101.1))  # the same values
    assert node.rejected["duplicate"] == 1 and len(ctx.sent["weights"]) == 2
    ctx.deliver(contract.LEVELS, 2, 10.0, LEVELS, MessageSource(PLANT, 102.0))
    assert node.rejected["causality"] == 0 and len(ctx.sent["weights"]) == 3  # sample 2 did not wait
    assert node.next_sample == 3 and not node.safe_mode


def test_the_estimator_refuses_levels_of_a_second_plant():
    node, ctx = probe(EstimatorNode)
    ctx.deliver(contract.LEVELS, 0, 0.0, LEVELS, MessageSource(Writer("p1", "/other_plant"), 1.0))
    assert node.rejected["intruder"] == 1 and "weights" not in [t for t, v in ctx.sent.items() if v]
    ctx.deliver(contract.LEVELS, 0, 0.0, LEVELS, MessageSource(PLANT, 1.0))
    ctx.deliver(contract.LEVELS, 0, 0.0, LEVELS + 0.01, MessageSource(Writer("p2", "/quadruple_tank_node"), 1.0))
    assert node.rejected["conflict"] == 1  # an allowed name, a different value: two plants in one namespace


def test_the_controller_refuses_a_second_estimator_and_holds_on_a_conflict():
    node, ctx = probe(ControllerNode)
    weights = np.zeros((3, 26))
    ctx.deliver(contract.WEIGHTS, 0, 0.0, weights + 1.0, MessageSource(Writer("e9", "/estimator_2"), 1.0))
    assert node.rejected["intruder"] == 1
    ctx.deliver(contract.LEVELS, 0, 0.0, LEVELS, MessageSource(PLANT, 1.0))
    ctx.deliver(contract.WEIGHTS, 0, 0.0, weights, MessageSource(ESTIMATOR, 0.5))  # before levels 0: refused
    assert node.rejected["causality"] == 1 and ctx.sent["flows"] == []
    ctx.deliver(contract.WEIGHTS, 0, 0.0, weights, MessageSource(ESTIMATOR, 1.1))
    np.testing.assert_allclose(ctx.last("flows").values, [1e-4, 1e-4])  # training (41) at t = 0
    ctx.deliver(contract.WEIGHTS, 0, 0.0, weights + 2.0, MessageSource(ESTIMATOR, 1.2))  # impersonated
    assert node.rejected["conflict"] == 1 and node.safe_mode
    ctx.deliver(contract.LEVELS, 1, 5.0, LEVELS, MessageSource(PLANT, 6.0))
    diagnostics = dict(zip(contract.CONTROLLER_FIELDS, ctx.last("controller/diagnostics").values))
    assert diagnostics["status"] == contract.STATUS_CODES["conflict"] and diagnostics["rejected_conflict"] == 1
    np.testing.assert_allclose(ctx.last("flows").values, [1e-4, 1e-4])  # held, without waiting for weights
    status = node.status()  # /diagnostics: the safe action on a conflict is an ERROR
    assert status.level == health.ERROR and "safe mode" in status.message and status.hardware_id == "controller"
    assert {key for key, _ in status.values} == {*contract.CONTROLLER_FIELDS, "control_mode"}


def test_the_controller_takes_weights_written_after_their_levels_when_a_copy_came_ahead_of_them():
    node, ctx = probe(ControllerNode)
    weights = np.zeros((3, 26))
    ctx.deliver(contract.WEIGHTS, 0, 0.0, weights, MessageSource(None, 0.5))  # before levels 0, writer unnamed
    ctx.deliver(contract.WEIGHTS, 0, 0.0, weights, MessageSource(ESTIMATOR, 1.1))  # the same, after them
    assert node.rejected["duplicate"] == 1 and ctx.sent["flows"] == []
    ctx.deliver(contract.LEVELS, 0, 0.0, LEVELS, MessageSource(PLANT, 1.0))
    assert node.rejected["causality"] == 0
    np.testing.assert_allclose(ctx.last("flows").values, [1e-4, 1e-4])  # training (41) at t = 0


def test_a_node_whose_messages_come_without_their_writer_takes_the_safe_action_on_an_unexpected_one():
    node, ctx = probe(ControllerNode, attributed=False)  # as in a container, on the EventsExecutor
    ctx.discovered["weights"] = [ESTIMATOR]
    ctx.run_timers()
    assert not node.safe_mode
    ctx.discovered["weights"] = [ESTIMATOR, Writer("aa", "/_ros2cli_1234")]  # `ros2 topic pub /weights ...`
    ctx.run_timers()
    assert not node.safe_mode  # its writers are listed again only once rmw says they changed
    node.writers_matched("weights")
    ctx.run_timers()
    assert "unexpected writer" in node.safe_mode and node.rejected_counts()[-1] == 1.0


def test_an_executor_runs_the_writer_check_of_its_nodes_when_due_instead_of_on_their_timers():
    from ddpc_common.ros import NodeExecutor

    ctx, node = _lockstep_plant()
    executor = NodeExecutor(node)  # adopts the node's duties: their timers go
    try:
        assert node.check_writers not in [callback for _, callback in ctx.timers]
        ctx.discovered["flows"] = [CONTROLLER, INTRUDER]
        now = time.monotonic()
        node.run_due_duties(now)
        assert not node.policy.reported  # not due yet
        node.run_due_duties(now + 1.5)
        assert node.rejected_counts()[-1] == 1.0  # reported at the check, before the intruder sends anything
    finally:
        executor.shutdown()
