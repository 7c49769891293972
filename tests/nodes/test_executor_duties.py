"""NodeExecutor runs its nodes' periodic duties (``DdpcNode.every``) at their due times, each node's own,
and none of a node that finished."""

import time

import numpy as np

from ddpc_common import contract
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



def _spin_until(executor, condition, timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while not condition() and time.monotonic() < end:
        executor.spin_once(0.05)
    return condition()


def test_a_writer_that_comes_later_is_reported_through_rmw_s_matched_event():
    """A container's node lists a guarded topic's writers when rmw's matched event says they changed, not
    by counting them every second: nothing is counted while the writers stay, and an intruder that comes
    later is reported (the estimator that was there before is not)."""
    namespace = fresh_namespace()
    guarded = DdpcNode("guarded", namespace=namespace, attributed=False)
    guarded.array_subscription(contract.WEIGHTS, lambda *message: None)
    guarded.guard_writers({contract.WEIGHTS: "estimator_node"})
    estimator = DdpcNode("estimator_node", namespace=namespace, attributed=False)
    estimator.array_publisher(contract.WEIGHTS)
    counted = []
    count = guarded.publisher_count
    guarded.publisher_count = lambda spec: counted.append(spec.name) or count(spec)
    executor = NodeExecutor(guarded, estimator, events=True)
    intruder = None
    try:
        assert _spin_until(executor, lambda: guarded._writer_counts.get("weights") == 1)
        counted.clear()
        assert not _spin_until(executor, lambda: counted, timeout=2.5)  # two check periods: no counting
        assert not guarded.policy.reported and not guarded.safe_mode
        intruder = DdpcNode("intruder", namespace=namespace, attributed=False)
        intruder.array_publisher(contract.WEIGHTS)
        assert _spin_until(executor, lambda: guarded.policy.reported)
        assert [writer.node for writer in guarded.policy.reported.values()] == [f"{namespace}/intruder"]
        assert "unexpected writer" in guarded.safe_mode and counted == ["weights"] * len(counted)
    finally:
        executor.shutdown()
        if intruder is not None:
            intruder.destroy_node()


def test_a_status_is_built_and_published_only_while_diagnostics_has_a_reader():
    """/diagnostics is volatile: a status no reader takes is lost anyway, so a node builds none (a fleet's
    hundreds a second); once a reader matches (a console, ``ros2 topic echo``, a recorder) it gets them."""
    from diagnostic_msgs.msg import DiagnosticArray

    from ddpc_common import health
    from ddpc_common.ros import RECORDER_QOS

    node = DdpcNode("health_probe", namespace=fresh_namespace(), attributed=False)
    node.parameters["health_period"] = 0.1
    node.start_health_timer()
    attempts, sent, received = [], [], []
    publisher = node._health_publisher
    publish_status, publish = node._publish_status, publisher.publish
    node._publish_status = lambda status: attempts.append(publisher.get_subscription_count()) or publish_status(status)
    publisher.publish = lambda message: sent.append(message) or publish(message)
    executor = NodeExecutor(node, events=True)
    reader = None
    try:
        assert _spin_until(executor, lambda: len(attempts) >= 3)
        reader = DdpcNode("diagnostics_reader", namespace=fresh_namespace(), attributed=False)
        reader.create_subscription(DiagnosticArray, health.TOPIC, received.append, RECORDER_QOS)
        executor.add_node(reader)
        assert _spin_until(executor, lambda: any(s.name == node.full_name for m in received for s in m.status))
        assert len(sent) == sum(1 for readers in attempts if readers) >= 1
        assert attempts[0] == 0 and len(sent) < len(attempts)  # the first ones, before the reader, were not
    finally:
        executor.shutdown()
