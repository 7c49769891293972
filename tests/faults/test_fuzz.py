"""Random messages into every callback of every node: nothing escapes, bad input is counted, never used."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ddpc_common import contract
from ddpc_controller.controller_node import ControllerNode
from ddpc_estimator.estimator_node import EstimatorNode
from ddpc_plant.plant_node import PlantNode
from tests.nodes.fake_context import NODES, probe

LABELS = st.sampled_from(["tank", "pump", "output", "regressor", "field", "controlled_output", "", "x" * 50])
FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1, 1), st.floats(0, 0.6))
DIMS = st.lists(st.tuples(LABELS, st.integers(0, 30), st.integers(0, 100)), max_size=3)
MESSAGE = st.tuples(DIMS, st.integers(0, 5), st.lists(FLOATS, max_size=90))


def _nodes():
    """Fresh nodes for one example (those of the example before are destroyed first: hypothesis runs hundreds)."""
    while NODES:
        NODES.pop().destroy_node()
    plant, plant_ctx = probe(PlantNode, wait_for_subscribers=0, start_delay=0.0)
    plant_ctx.timers[0][1]()  # start: levels_0 out, waiting for flows_0
    estimator, est_ctx = probe(EstimatorNode)
    controller, ctl_ctx = probe(ControllerNode)
    return [(plant_ctx, plant), (est_ctx, estimator), (ctl_ctx, controller)]


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(messages=st.lists(st.tuples(st.integers(0, 2), st.integers(0, 9), MESSAGE), min_size=1, max_size=20))
def test_random_messages_never_raise_and_are_counted(messages):
    nodes = _nodes()
    for which, topic_index, (dims, offset, data) in messages:
        ctx, node = nodes[which]
        topics = sorted(ctx.callbacks)
        topic = topics[topic_index % len(topics)]
        spec = next(s for s in contract.ALL_TOPICS if s.name == topic)
        before = node.rejected_total
        sent_before = {name: len(v) for name, v in ctx.sent.items()}
        try:
            contract.decode(spec, dims, offset, data)
            valid = True
        except contract.ContractError:
            valid = False
        ctx.deliver_raw(topic, dims, offset, data)  # must not raise
        if not valid:
            assert node.rejected_total == before + 1  # counted ...
            assert {name: len(v) for name, v in ctx.sent.items()} == sent_before  # ... and nothing went out
    for ctx, _ in nodes:
        for sent in ctx.sent.values():
            for dims, offset, data in sent:
                assert np.all(np.isfinite(data))  # nothing downstream ever sees a bad value


@settings(max_examples=100, deadline=None)
@given(sample=st.integers(0, 2**60), values=st.lists(st.floats(0, 0.6), min_size=3, max_size=3))
def test_valid_but_unexpected_samples_are_rejected_or_buffered(sample, values):
    (_, _), (ctx, node), _ = _nodes()
    ctx.deliver(contract.LEVELS, sample, 5.0 * sample, values)
    if sample == 0:
        assert len(ctx.sent["weights"]) == 1
    elif sample > 1000:
        assert node.rejected["sample"] == 1 and ctx.sent["weights"] == []
    elif sample >= node.parameters["resync_after"]:  # the loop went on without it: re-synchronize there
        assert ctx.last("weights").sample == sample and node.rejected_total == 0
    else:
        assert ctx.sent["weights"] == [] and node.rejected_total == 0  # waits for the samples before it
