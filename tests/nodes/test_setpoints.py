"""An operator's setpoints on the controller node (issue 19): the newest wins, limits by default."""

import logging

import numpy as np

from ddpc_common import contract
from ddpc_controller.controller_node import ControllerNode

from .fake_context import probe

LEVELS = np.array([0.1, 0.2, 0.15])
TS = 5.0


def _run_to(ctx, node, sample):
    """Levels and (zero) weights for every sample up to ``sample`` - 1: the node is then at ``sample``."""
    while node.next_sample < sample:
        k = node.next_sample
        ctx.deliver(contract.WEIGHTS, k, k * TS, np.zeros((3, 26)))
        ctx.deliver(contract.LEVELS, k, k * TS, LEVELS)


def _reference_at(node, sample):
    return node.controller.reference(sample * TS).tolist()


def test_the_newest_setpoint_wins_over_one_announced_for_later(caplog):
    """Issue 19, item 3: after [60, 0, 0.3, 0.6], [0, 0, 0.2, 0.2] was logged but ignored (the largest
    from-sample won). The newest wins from the sample it names, or at once if that is past."""
    node, ctx = probe(ControllerNode, training_duration=0.0, reference_initial=[0.1, 0.1])
    _run_to(ctx, node, 3)
    with caplog.at_level(logging.INFO, logger="fake"):
        ctx.deliver(contract.SETPOINT, 60, 300.0, [0.3, 0.6])
        assert _reference_at(node, 60) == [0.3, 0.6] and _reference_at(node, 59) == [0.1, 0.1]
        ctx.deliver(contract.SETPOINT, 0, 0.0, [0.2, 0.2])
    assert _reference_at(node, 3) == [0.2, 0.2] and _reference_at(node, 60) == [0.2, 0.2]
    assert _reference_at(node, 2) == [0.1, 0.1]  # what was in force before stays history
    assert "setpoint [0.3, 0.6] in force from sample 60" in caplog.text
    assert "setpoint [0.2, 0.2] in force from sample 3 (asked from sample 0, already past: at once)" in caplog.text
    _run_to(ctx, node, 4)
    np.testing.assert_allclose(ctx.last("reference").values, [0.2, 0.2])


def test_a_later_setpoint_announced_after_an_earlier_one_keeps_both():
    node, ctx = probe(ControllerNode, training_duration=0.0, reference_initial=[0.1, 0.1])
    ctx.deliver(contract.SETPOINT, 10, 50.0, [0.2, 0.2])
    ctx.deliver(contract.SETPOINT, 20, 100.0, [0.3, 0.3])
    assert [_reference_at(node, k) for k in (9, 10, 19, 20)] == [[0.1, 0.1], [0.2, 0.2], [0.2, 0.2], [0.3, 0.3]]


def test_setpoints_outside_the_outputs_range_are_refused_by_default():
    """Issue 19, item 4: [20.0, -1.0] was accepted by default. Now output_range bounds an output that L takes
    alone; setpoint_min and setpoint_max narrow it."""
    node, ctx = probe(ControllerNode)
    ctx.deliver(contract.SETPOINT, 0, 0.0, [20.0, -1.0])
    assert node.rejected["range"] == 1 and node.controller.setpoints == []
    node, narrow = probe(ControllerNode, setpoint_max=0.55)
    ctx_low, ctx_high = node.setpoint_limits()
    assert ctx_low.tolist() == [0.0, 0.0] and ctx_high.tolist() == [0.55, 0.55]
    narrow.deliver(contract.SETPOINT, 0, 0.0, [0.9, 0.35])
    assert node.rejected["range"] == 1
    narrow.deliver(contract.SETPOINT, 0, 0.0, [0.5, 0.35])
    assert node.rejected["range"] == 1 and len(node.controller.setpoints) == 1


def test_a_mixed_controlled_output_is_held_only_to_the_setpoint_limits():
    node, ctx = probe(ControllerNode, selection=[1.0, 0.0, 0.0, 0.5, 0.5, 0.0])
    low, high = node.setpoint_limits()
    assert low.tolist() == [0.0, -np.inf] and high.tolist() == [10.0, np.inf]


def test_a_wrong_size_setpoint_is_refused_in_the_operators_terms(caplog):
    node, ctx = probe(ControllerNode)
    spec = contract.SETPOINT
    with caplog.at_level(logging.WARNING, logger="fake"):
        ctx.deliver_raw(spec.name, [("controlled_output", 3, 1)], contract.HEADER, [0.0, 0.0, 0.1, 0.2, 0.3])
    assert node.rejected["shape"] == 1
    assert "setpoint: 2 values expected (one per controlled output)" in caplog.text
