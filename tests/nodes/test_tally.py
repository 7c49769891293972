"""A fleet's tally (stack/tally.py): what a container counts of its nodes' diagnostics, and how the fleet adds it up."""

import subprocess
import sys

import numpy as np
import pytest

from ddpc_common import contract
from ddpc_experiment.stack import tally
from ddpc_experiment.stack.tally import CONTROLLER, ESTIMATOR, PLANT, LoopStats, Tally


def _payload(fields, **values):
    out = np.zeros(len(fields))
    for name, value in values.items():
        out[fields.index(name)] = value
    return out


def test_a_record_takes_each_kinds_figures_whatever_the_sizes_of_the_loop():
    counted = Tally()
    for outputs, inputs in ((3, 2), (4, 4)):  # the three tanks, the quadruple tank
        plant = counted.recorder(0, PLANT)
        plant(7, 35.0, _payload(contract.plant_fields(outputs, inputs), flows_age=2, latency=0.004,
                                applied_1=9.0, unexpected_writers=5.0))
    estimator = counted.recorder(1, ESTIMATOR)
    estimator(7, 35.0, _payload(contract.estimator_fields(3), resets=3, changes=8, innovation_1=1.0))
    controller = counted.recorder(2, CONTROLLER)
    controller(7, 35.0, _payload(contract.CONTROLLER_FIELDS, fallback=1, watchdog=0, changes=4))
    rows = tally.records(counted.take(), 3, 10)
    assert rows.tolist() == [[0, PLANT, 7, 2, 0.004], [0, PLANT, 7, 2, 0.004], [1, ESTIMATOR, 7, 3, 0],
                             [2, CONTROLLER, 7, 1, 0]]
    assert len(counted.take()) == 0  # taken once


def test_loop_stats_count_late_samples_latencies_gaps_fallbacks_watchdog_and_resets():
    stats = LoopStats("/f/loop0000")
    for kind, sample, first, second in ((PLANT, 0, -1, -1), (PLANT, 1, 0, 0.01), (PLANT, 4, 1, 0.5),
                                        (ESTIMATOR, 4, 2, 0), (CONTROLLER, 3, 1, 0), (CONTROLLER, 4, 0, 1),
                                        (ESTIMATOR, 5, 1, 0)):
        stats.count(kind, sample, first, second)
    assert (stats.samples, stats.unseen, stats.late, stats.late_samples) == (3, [2, 3], 1, [4])
    assert stats.latencies == [0.01, 0.5]  # none yet (-1) is not a latency
    assert (stats.fallbacks, stats.watchdog, stats.watchdog_samples, stats.resets) == (1, 1, [4], 1)
    # a tally sent again once its link came back: the gap filled, what was counted already not counted twice
    for kind, sample, first, second in ((PLANT, 3, 1, 0.2), (PLANT, 4, 1, 0.5), (PLANT, 1, 0, 0.01),
                                        (CONTROLLER, 4, 0, 1), (CONTROLLER, 5, 1, 0)):
        stats.count(kind, sample, first, second)
    assert (stats.samples, stats.unseen, stats.late, stats.late_samples) == (4, [2], 2, [4, 3])
    assert (stats.fallbacks, stats.watchdog, stats.repeated) == (2, 1, 3)
    with pytest.raises(ValueError, match="tally kind 7 is invalid: valid is one of"):
        stats.count(7, 0, 0, 0)


@pytest.mark.parametrize(("data", "message"), [
    ([0, 0, 1, 0], "tally of 4 values is invalid: valid is a multiple of 5"),
    ([3, 0, 1, 0, 0], r"tally position 3..3 is invalid: valid is a node index 0..2"),
    ([0.5, 0, 1, 0, 0], "tally position 0.5..0.5 is invalid"),
    ([0, 4, 1, 0, 0], r"tally kinds \[4.0\] are invalid"),
    ([0, 0, 1, float("nan"), 0], "not finite is invalid"),
    ([0, 0, 1e15, 0, 0], "tally sample 1e[+]15..1e[+]15 is invalid: valid is a sample 0..10"),
    ([0, 0, -1, 0, 0], "tally sample -1..-1 is invalid"),
])
def test_a_tally_that_is_not_whole_records_of_the_workers_nodes_is_refused_by_name(data, message):
    with pytest.raises(ValueError, match=message):
        tally.records(data, 3, 10)


def test_the_container_refuses_a_tally_topic_that_is_not_absolute():
    run = subprocess.run([sys.executable, "-m", "ddpc_experiment.stack.container", "--tally=loops", "/f/loop0/plant_node"],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and "tally 'loops' is invalid: valid is one --tally=/absolute/topic" in run.stderr


def test_the_fleets_reader_adds_records_to_their_loops_and_rejects_a_bad_tally_and_reads_on(tmp_path):
    from std_msgs.msg import Float64MultiArray

    from ddpc_experiment.stack.fleet import TallyReader, Worker
    from tests.nodes.stack import fresh_namespace

    worker = Worker("loop", [], [0, 1], [], tmp_path / "loop0.log", "/f/tally/loop0")
    assert worker.node_loops == [0, 0, 0, 1, 1, 1]  # a worker of whole loops hosts three nodes a loop
    stats = [LoopStats("/f/loop0000"), LoopStats("/f/loop0001")]
    reader = TallyReader(fresh_namespace().lstrip("/"), [worker], stats, 10)
    try:
        reader.on_tally(worker, Float64MultiArray(data=[3, PLANT, 0, 0, 0.01, 5, CONTROLLER, 0, 1, 0]))
        reader.on_tally(worker, Float64MultiArray(data=[6, PLANT, 1, 0, 0.01]))  # no seventh node there
        reader.on_tally(worker, Float64MultiArray(data=[0, PLANT, 2**40, 0, 0.01]))  # far beyond the run
        reader.on_tally(worker, Float64MultiArray(data=[3, PLANT, 1, 1, 0.02, 0, PLANT, 0, 0, 0.03]))
        assert reader.rejected == 2
        assert (stats[1].samples, stats[1].late, stats[1].latencies, stats[1].fallbacks) == (2, 1, [0.01, 0.02], 1)
        assert (stats[0].samples, stats[0].latencies) == (1, [0.03])
    finally:
        reader.destroy_node()
