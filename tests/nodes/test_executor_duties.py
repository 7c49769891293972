"""NodeExecutor runs its nodes' periodic duties (``DdpcNode.every``) at their due times, each node's own,
and none of a node that finished."""

import time

import numpy as np

from ddpc_common.node_base import DdpcNode
from ddpc_common.ros import NodeExecutor

from .stack import fresh_namespace

SPIN = 1.3  # s


def test_each_duty_runs_at_its_own_period_and_a_finished_node_s_no_more():
    namespace = fresh_namespace()
    calls = {"fast": [], "slow": [], "finishing": []}
    nodes = {name: DdpcNode(f"duty_{name}", namespace=namespace, attributed=False) for name in calls}
    periods = {"fast": 0.2, "slow": 0.5, "finishing": 0.2}
    for name, node in nodes.items():
        node.every(periods[name], lambda name=name: calls[name].append(time.monotonic()))
    executor = NodeExecutor(*nodes.values(), events=True)
    assert not any(list(node.timers) for node in nodes.values())  # adopted: no timer per duty
    start = time.monotonic()
    try:
        while time.monotonic() - start < SPIN:
            executor.spin_once(0.02)
            if calls["finishing"]:
                nodes["finishing"].finish()
    finally:
        executor.shutdown()
    assert 4 <= len(calls["fast"]) <= 6, calls["fast"]
    assert len(calls["slow"]) == 2, calls["slow"]
    assert len(calls["finishing"]) == 1
    for name in ("fast", "slow"):  # never early: at least a period apart (less the executor's grace)
        gaps = np.diff([start, *calls[name]]) if name == "slow" else np.diff(calls[name])
        assert min(gaps) >= periods[name] - NodeExecutor.DUTY_GRACE - 1e-3, (name, gaps)
