"""The Cyclone executor with many nodes in one process (issue 12): timers keep their phase through a
stall, the ROS graph goes out once per wait for all the nodes created, and a node that finished does
not hold up the others while it waits for its readers' acknowledgements."""

import time

import pytest

from ddpc_common import contract
from ddpc_common.node_base import ContextNode
from ddpc_common.runtime.cyclone_participant import RosGraph
from ddpc_common.runtime.cyclone_runtime import CycloneExecutor, CycloneNodeContext, next_due

from .stack import fresh_namespace


@pytest.mark.parametrize(("now", "expected"), [
    (11.0, 15.0),  # on time: one period on
    (14.999, 15.0),  # late by almost a period: the next tick is still ahead
    (15.0, 15.0),  # the next tick is due now: not skipped
    (16.0, 20.0),  # more than a period late: tick 15 skipped
    (43.7, 45.0),  # a long stall: ticks 15 ... 40 skipped, still on the grid 10 + 5 j
])
def test_next_due_skips_missed_ticks_and_stays_on_the_grid(now, expected):
    assert next_due(10.0, 5.0, now) == pytest.approx(expected, abs=1e-12)


def test_timers_keep_their_phase_after_the_executor_stalled():
    """Two timers half a period apart are still half a period apart after a stall of several periods
    (before: each was set to fire at the end of the stall, and from then on they fired together)."""
    period, fired = 0.2, {0: [], 1: []}
    nodes = []
    for index, phase in enumerate((0.0, 0.1)):
        context = CycloneNodeContext(f"ticker{index}", fresh_namespace(), {})
        context.timer(period, lambda index=index: fired[index].append(time.monotonic()), phase=phase)
        nodes.append(ContextNode(context))
    executor = CycloneExecutor(*nodes)
    try:
        time.sleep(3.5 * period)  # the stall: building hundreds of nodes takes seconds
        end = time.monotonic() + 8 * period
        while time.monotonic() < end:
            executor.spin_once(0.01)
    finally:
        executor.shutdown()
    assert len(fired[0]) >= 6 and len(fired[1]) >= 6
    offsets = [(b - a) % period for a, b in zip(fired[0][1:], fired[1][1:])]  # the first ones fire late
    assert all(0.06 < offset < 0.14 for offset in offsets), offsets


def test_the_graph_is_published_once_for_all_nodes_created_before_a_wait(monkeypatch):
    published, publish = [], RosGraph.publish

    def counted(graph):
        published.append(len(graph.message().node_entities_info_seq))
        publish(graph)

    monkeypatch.setattr(RosGraph, "publish", counted)
    namespace = fresh_namespace()
    nodes = []
    for index in range(20):
        context = CycloneNodeContext(f"node{index}", namespace, {})
        context.publisher(contract.LEVELS)
        context.publisher(contract.PLANT_DIAGNOSTICS)
        context.subscription(contract.FLOWS, lambda *message: None)
        nodes.append(ContextNode(context))
    assert published == []  # 20 nodes and 60 endpoints created: nothing sent yet
    executor = CycloneExecutor(*nodes)
    try:
        deadline = time.monotonic() + 1.0  # within PUBLISH_INTERVAL of an earlier test's publish it waits
        while not published and time.monotonic() < deadline:
            executor.spin_once(0.01)
        assert len(published) == 1 and published[0] >= 20  # one list with every node
        for _ in range(30):
            executor.spin_once(0.01)
        assert len(published) == 1  # nothing changed: nothing sent
        for context in [node.context for node in nodes[:10]]:
            context.shutdown()  # ten nodes finish: the executor closes them
        spun = time.monotonic()
        while time.monotonic() < spun + 3 * RosGraph.PUBLISH_INTERVAL:
            executor.spin_once(0.01)
        assert len(published) == 2 and published[1] == published[0] - 10  # their departures went out together
    finally:
        executor.shutdown()
    assert len(published) == 3  # the rest are gone: the list without them


def test_a_finished_node_waiting_for_acknowledgements_does_not_hold_up_the_others(monkeypatch):
    """A node that shut down while a reader has not acknowledged its last samples leaves the executor after
    LINGER, meanwhile its neighbour's timer fires on time (before: the process blocked for 1 s); its entities
    are deleted once the neighbour is done too."""
    ticks = []
    ticker = CycloneNodeContext("ticker", fresh_namespace(), {})
    ticker.timer(0.02, lambda: ticks.append(time.monotonic()))
    finishing = CycloneNodeContext("finishing", fresh_namespace(), {})
    finishing.publisher(contract.LEVELS)
    monkeypatch.setattr(finishing, "acknowledged", lambda timeout=0.0: False)  # a reader that never acknowledges
    closed = []
    monkeypatch.setattr(finishing, "close", lambda: closed.append(time.monotonic()))
    executor = CycloneExecutor(ContextNode(ticker), ContextNode(finishing))
    try:
        for _ in range(5):
            executor.spin_once(0.01)
        finishing.shutdown()
        stopped = time.monotonic()
        while len(executor.nodes) == 2 and time.monotonic() < stopped + 3.0:
            executor.spin_once(0.01)
        left = time.monotonic()
        for _ in range(10):
            executor.spin_once(0.01)
        assert closed == []  # off the executor, its entities kept while the ticker runs
        ticker.shutdown()
        while executor.nodes and time.monotonic() < left + 3.0:
            executor.spin_once(0.01)
        assert executor.nodes == [] and len(closed) == 1  # the last node gone: both closed
    finally:
        executor.shutdown()
    assert executor.LINGER - 0.05 <= left - stopped <= executor.LINGER + 0.5
    during = [t for t in ticks if stopped <= t <= left]
    gaps = [b - a for a, b in zip(during, during[1:])]
    assert len(during) >= 20 and max(gaps) < 0.2, (len(during), max(gaps, default=None))


def test_a_finished_recorder_is_closed_at_once_while_others_run():
    """A node with a keep-all reader is deleted when it finishes, not at the end: its reader would fill up."""
    other = CycloneNodeContext("other", fresh_namespace(), {})
    other.timer(0.05, lambda: None)
    recorder = CycloneNodeContext("recorder", fresh_namespace(), {})
    recorder.subscription(contract.LEVELS, lambda *message: None, keep_all=True)
    executor = CycloneExecutor(ContextNode(other), ContextNode(recorder))
    try:
        executor.spin_once(0.01)
        recorder.shutdown()
        deadline = time.monotonic() + 2.0
        while len(executor.nodes) == 2 and time.monotonic() < deadline:
            executor.spin_once(0.01)
        assert len(executor.nodes) == 1 and recorder.readers == []  # closed: its reader deleted
    finally:
        executor.shutdown()
