"""A realtime plant's ``phase``: its samples fall at that fraction of each period of the clock, however long
after its construction its executor starts to spin (a container builds hundreds of nodes first)."""

import dataclasses
import time

import pytest

from ddpc_common import contract
from ddpc_common.node_base import DdpcNode, phase_instant
from ddpc_common.ros import NodeExecutor
from ddpc_experiment.loop.node_parameters import node_parameters
from ddpc_experiment.loop.paper import scenario_for
from ddpc_plant.plant_node import PlantNode

from .stack import fresh_namespace

RATE = 20.0  # Ts = 5 s -> a period of 0.25 s
PERIOD = 5.0 / RATE
PHASES = (0.2, 0.6)
SAMPLES = 6


@pytest.mark.parametrize("now, phase, expected", [(10.0, 1.0, 11.0), (11.0, 1.0, 11.0), (11.5, 1.0, 16.0),
                                                  (16.2, 0.25, 20.25)])
def test_a_phase_instant_is_the_next_one_that_phase_s_into_a_period_of_the_clock(now, phase, expected):
    assert phase_instant(now, 5.0, phase) == pytest.approx(expected)


def test_plants_built_long_before_the_spin_sample_at_their_phases_not_all_at_once():
    scenario = dataclasses.replace(scenario_for("minls"), duration=SAMPLES * 5.0)
    arrivals = {}
    nodes = []
    for phase in PHASES:
        namespace = fresh_namespace()
        params = node_parameters(scenario, "realtime", RATE)["plant"]
        params.update(wait_for_subscribers=1, start_delay=0.0, phase=phase, samples=SAMPLES)
        nodes.append(PlantNode(namespace=namespace, values=params, attributed=False))
        listener = DdpcNode("listener", namespace=namespace, attributed=False)
        times = arrivals[phase] = []
        listener.array_subscription(contract.LEVELS, lambda dims, offset, data, times=times: times.append(time.time()))
        nodes.append(listener)
    time.sleep(3 * PERIOD)  # what building the other nodes of a container takes: each phase's first instant passes
    executor = NodeExecutor(*nodes, events=True)
    deadline = time.monotonic() + 10.0
    try:
        while any(len(times) < SAMPLES for times in arrivals.values()) and time.monotonic() < deadline:
            executor.spin_once(0.02)
    finally:
        executor.shutdown()
    for phase, times in arrivals.items():
        assert len(times) >= SAMPLES, f"phase {phase}: {len(times)} levels received"
        # each message arrives a little after its instant: within 50 ms, a fifth of the period
        offsets = [(t - phase * PERIOD) % PERIOD for t in times]
        assert all(offset < 0.05 for offset in offsets), f"phase {phase}: offsets {offsets} s into the period"
    first = [times[0] for times in arrivals.values()]  # in the same period or not: apart by the phases' gap
    assert (first[1] - first[0]) % PERIOD == pytest.approx((PHASES[1] - PHASES[0]) * PERIOD, abs=0.03)


def _phased(delay: float):
    """A bare node with a phased sample timer whose first instant is ``delay`` s away: (node, calls, shot),
    ``shot`` the callback of the one-shot timer armed for that instant."""
    node = DdpcNode("phased", namespace=fresh_namespace(), attributed=False)
    calls = []
    clock_now = node.get_clock().now().nanoseconds * 1e-9
    node.sample_timer(PERIOD, lambda: calls.append(time.monotonic()), phase=(clock_now + delay) % PERIOD)
    (timer,) = node.timers
    return node, calls, timer.callback


def test_a_one_shot_that_fires_twice_starts_the_sampling_once():
    node, calls, shot = _phased(0.2)
    try:
        shot()
        shot()  # the same timer again, before its destruction took effect
        assert len(calls) == 1 and len(list(node.timers)) == 1  # one sample, one periodic timer
        assert next(iter(node.timers)).timer_period_ns == int(PERIOD * 1e9)
    finally:
        node.destroy_node()


def test_a_late_one_shot_that_fires_again_leaves_the_next_instant_armed():
    node, calls, shot = _phased(0.001)
    try:
        time.sleep(0.02)  # past the instant and its tolerance: the first firing arms the next instant
        shot()
        (armed,) = node.timers
        shot()  # the stale timer again: neither starts the sampling off its phase nor disarms the next instant
        assert calls == [] and list(node.timers) == [armed]
    finally:
        node.destroy_node()
