"""Node logic, the callbacks driven by hand (fake_context.py): ordering, duplicates, lockstep re-sends, shutdown."""

import dataclasses
import types

import numpy as np
import pytest

from ddpc_common import contract
from ddpc_common.errors import ParameterError
from ddpc_controller.controller_node import ControllerNode
from ddpc_estimator.estimator_node import EstimatorNode
from ddpc_plant.plant_node import PlantNode

from .fake_context import probe

LEVELS = np.array([0.1, 0.2, 0.15])


def test_estimator_waits_for_previous_flows_in_lockstep():
    _, ctx = probe(EstimatorNode)
    ctx.deliver(contract.LEVELS, 0, 0.0, LEVELS)
    assert len(ctx.sent["weights"]) == 1
    ctx.deliver(contract.LEVELS, 1, 5.0, LEVELS)  # flows_0 not there yet
    assert len(ctx.sent["weights"]) == 1
    ctx.deliver(contract.FLOWS, 0, 0.0, [1e-5, 2e-5])
    assert len(ctx.sent["weights"]) == 2 and ctx.last("weights").sample == 1


def test_estimator_answers_a_lockstep_resend_and_counts_it():
    node, ctx = probe(EstimatorNode)
    ctx.deliver(contract.LEVELS, 0, 0.0, LEVELS)
    ctx.deliver(contract.LEVELS, 0, 0.0, LEVELS)
    assert [m[2][0] for m in ctx.sent["weights"]] == [0.0, 0.0]  # weights_0 published again
    assert node.rejected["duplicate"] == 1


def test_controller_computes_once_both_inputs_are_in_and_resends_on_duplicates():
    node, ctx = probe(ControllerNode)
    weights = np.zeros((3, 26))
    ctx.deliver(contract.WEIGHTS, 0, 0.0, weights)
    assert ctx.sent["flows"] == []
    ctx.deliver(contract.LEVELS, 0, 0.0, LEVELS)
    first = ctx.last("flows")
    assert first.sample == 0
    np.testing.assert_allclose(first.values, [1e-4, 1e-4])  # training (41) at t = 0: 2e-5 cos 0 + 8e-5
    ctx.deliver(contract.LEVELS, 0, 0.0, LEVELS)
    assert len(ctx.sent["flows"]) == 2 and node.rejected["duplicate"] == 1
    assert ctx.last("reference").values.shape == (2,)


def test_controller_rejects_weights_of_the_wrong_size():
    node, ctx = probe(ControllerNode)
    ctx.deliver(contract.WEIGHTS, 0, 0.0, np.zeros((3, 25)))
    assert node.rejected["shape"] == 1


def test_plant_lockstep_steps_on_flows_and_stops_after_the_last_sample():
    node, ctx = probe(PlantNode, samples=2, wait_for_subscribers=1, start_delay=0.0)
    _, tick = ctx.timers[0]
    tick()
    assert ctx.sent["levels"] == []  # nobody listening yet
    ctx.readers = 1
    tick()
    assert ctx.last("levels").sample == 0
    ctx.deliver(contract.FLOWS, 1, 5.0, [1e-4, 1e-4])  # not the sample the plant waits for
    assert node.rejected["sample"] == 1 and ctx.last("levels").sample == 0
    ctx.deliver(contract.FLOWS, 0, 0.0, [1e-4, 1e-4])
    ctx.deliver(contract.FLOWS, 1, 5.0, [1e-4, 1e-4])
    assert [m[2][0] for m in ctx.sent["levels"]] == [0.0, 1.0, 2.0]
    assert ctx.done
    diag = ctx.last("plant/diagnostics")
    np.testing.assert_allclose(diag.values[:2], [1e-4, 1e-4])


def test_plant_waits_start_delay_after_its_readers_matched(monkeypatch):
    from ddpc_plant import plant_node

    clock = [100.0]
    monkeypatch.setattr(plant_node.time, "monotonic", lambda: clock[0])
    _, ctx = probe(PlantNode, wait_for_subscribers=1, start_delay=0.2)
    _, tick = ctx.timers[0]
    tick()
    assert ctx.sent["levels"] == []  # no reader yet
    ctx.readers = 1
    tick()
    clock[0] += 0.19
    tick()
    assert ctx.sent["levels"] == []  # matched, but the others may not have matched each other yet
    clock[0] += 0.02
    tick()
    assert ctx.last("levels").sample == 0


def test_plant_waits_for_the_readers_it_names_not_for_any_reader():
    """wait_for_readers: a reader of another node (an intruder's, before ``ddpc run``'s recorder) does not
    start the plant; the named node's reader does."""
    import time

    from ddpc_common.node_base import DdpcNode
    from tests.nodes.fake_context import NODES

    node, ctx = probe(PlantNode, wait_for_subscribers=1, start_delay=0.0, wait_for_readers="ddpc_recorder")
    _, tick = ctx.timers[0]
    ctx.readers = 1  # enough readers by count

    def reader(name):
        other = DdpcNode(name)
        NODES.append(other)
        other.array_subscription(contract.LEVELS, lambda *_: None)

    def graph_shows(count):
        deadline = time.monotonic() + 10.0
        while len(node.get_subscriptions_info_by_topic("/levels")) < count and time.monotonic() < deadline:
            time.sleep(0.01)
        return len(node.get_subscriptions_info_by_topic("/levels")) >= count

    reader("intruder")
    assert graph_shows(1)
    tick()
    assert ctx.sent["levels"] == []  # a reader, but not the one named
    reader("ddpc_recorder")
    assert graph_shows(2)
    tick()
    assert ctx.last("levels").sample == 0


def test_realtime_plant_steps_one_sample_per_tick_of_a_ts_over_rate_timer():
    node, ctx = probe(PlantNode, mode="realtime", rate=100.0, wait_for_subscribers=0, start_delay=0.0)
    period, tick = ctx.timers[0]
    assert period == pytest.approx(5.0 / 100.0)  # the realtime pace: Ts / rate
    tick()  # starts: levels 0
    for k in range(1, 4):
        tick()
        assert node.sample == k and ctx.last("levels").sample == k


def test_a_collector_holding_the_plant_reads_levels_only_settle_s_after_every_node_was_found(monkeypatch):
    from ddpc_experiment.bags import collector as collector_module

    clock = [100.0]
    monkeypatch.setattr(collector_module, "time", types.SimpleNamespace(monotonic=lambda: clock[0]))
    collector, ctx = probe(collector_module.CollectorNode, 10, hold_plant=True)
    assert "levels" not in ctx.callbacks and "flows" in ctx.callbacks  # the plant waits for this reader
    (_, release), = ctx.timers
    release()
    assert "levels" not in ctx.callbacks and "controller/diagnostics" in collector.without_publisher()
    ctx.writer_count = 1  # every other topic now has a publisher: the writers may not send to us yet
    release()
    clock[0] += 0.9 * collector.SETTLE
    release()
    assert "levels" not in ctx.callbacks and collector.without_publisher() == []
    clock[0] += 0.2 * collector.SETTLE
    release()
    assert "levels" in ctx.callbacks and collector.levels_subscribed


def test_a_collector_with_the_runs_sizes_is_not_sized_by_a_rogue_writer():
    from ddpc_experiment.bags.collector import CollectorNode
    from ddpc_experiment.loop.node_parameters import topic_shapes
    from ddpc_experiment.loop.paper import scenario_for

    collector, ctx = probe(CollectorNode, 10, shapes=topic_shapes(scenario_for("minls")))
    ctx.deliver(contract.LEVELS, 0, 0.0, [0.1, 0.2])  # two values first: not the run's three
    ctx.deliver(contract.LEVELS, 0, 0.0, [0.1, 0.2, 0.3])
    assert collector.rejected["shape"] == 1
    np.testing.assert_array_equal(collector.store.levels[0], [0.1, 0.2, 0.3])


def test_a_plant_in_other_units_passes_with_its_labels_and_ranges_configured():
    """A driver node publishing temperatures (K) labelled "sensor": the range and label are parameters."""
    node, ctx = probe(EstimatorNode, outputs=2, output_label="sensor", output_unit="K", output_range=[250.0, 400.0],
                      input_label="heater", input_unit="W", input_range=[0.0, 2000.0])
    levels = dataclasses.replace(contract.LEVELS, labels=("sensor",))
    ctx.deliver(levels, 0, 0.0, [300.0, 310.0])
    assert len(ctx.sent["weights"]) == 1
    ctx.deliver(levels, 1, 5.0, [500.0, 310.0])  # above output_range
    ctx.deliver(contract.LEVELS, 1, 5.0, [300.0, 310.0])  # labelled "tank": not this plant's layout
    assert node.rejected["range"] == 1 and node.rejected["layout"] == 1
    ctx.deliver(dataclasses.replace(contract.FLOWS, labels=("heater",)), 0, 0.0, [1500.0, 800.0])
    ctx.deliver(levels, 1, 5.0, [301.0, 311.0])
    assert len(ctx.sent["weights"]) == 2


@pytest.mark.parametrize("parameters, words", [
    ({"output_range": [1.0, 1.0]}, ["output_range", "min < max"]),
    ({"reference_values": [0.1, 0.2, 0.3]}, ["reference_values", "2 x 4"]),
    ({"dither.amplitudes": [1e-6, 1e-6, 1e-6]}, ["dither.amplitudes", "m = 2"]),
    ({"input_weights": [1.0, 1.0, 1.0]}, ["input_weights", "2 values"]),
    ({"training.signals": ["chirp"]}, ["training signals", "prbs"]),
])
def test_controller_configuration_errors_name_the_parameter_and_what_is_valid(parameters, words):
    with pytest.raises(ParameterError) as caught:
        probe(ControllerNode, **parameters)
    for word in words:
        assert word in str(caught.value)
