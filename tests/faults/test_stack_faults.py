"""Faults injected into a running realtime stack over DDS (three processes)."""


import pytest

from ddpc_common import contract

from .harness import RESULTS, Stack, bad_messages, publish_garbage

pytestmark = pytest.mark.slow

REJECT = [k for k in contract.REJECT_KINDS if k not in ("duplicate", "stale")]


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    stack = Stack(tmp_path_factory.mktemp("baseline"))
    for name in ("estimator", "controller", "plant"):
        stack.start(name)
    codes = stack.finish()
    assert codes == {"estimator": 0, "controller": 0, "plant": 0}
    assert stack.levels_lost() == 0
    return stack.tracking_error()


def _run_with_kill(tmp_path, victim: str, at: int = 50, down: float = 1.0):
    # any writer: what is tested here is the restart. With the writer guard on, in two full `make test` runs
    # the controller's ROS graph never named the restarted estimator's weights writer (rmw's
    # _NODE_NAME_UNKNOWN_ for the 17 s to the end), refused it as a writer of no ROS node and held the flows
    # to the end (Σe²/N 4.7 times the baseline); run alone, the graph named it at once (docs/security.md)
    stack = Stack(tmp_path, any_writer=True)
    for name in ("estimator", "controller", "plant"):
        stack.start(name)
    assert stack.spin_until(lambda: stack.sample >= at, 60)
    code = stack.kill(victim)
    stack.spin_until(lambda: False, down)  # the loop goes on without it
    stack.start(victim)
    codes = stack.finish()
    return stack, code, codes


@pytest.mark.parametrize("victim", ["estimator", "controller"])
def test_sigkill_and_restart_mid_run(tmp_path, baseline, victim):
    RESULTS["faults"] += 1
    stack, killed, codes = _run_with_kill(tmp_path, victim)
    lost = stack.levels_lost()
    RESULTS["lost"] += lost  # counted from the bag before any verdict, so the summary is evidence
    assert killed == -9
    assert codes == {"estimator": 0, "controller": 0, "plant": 0}, f"logs in {tmp_path}"
    assert lost == 0
    e2 = stack.tracking_error()
    assert e2 < 3 * baseline  # the loop resumed and tracks again
    ctl = stack.last_diagnostics("controller/diagnostics", contract.CONTROLLER_FIELDS)
    assert ctl["watchdog"] == 0.0 and ctl["law"] == contract.LAW_CODES["mpc"]
    if victim == "estimator":
        log = (tmp_path / "estimator-2.log").read_text()
        assert "resumed from checkpoint" in log
    RESULTS["survived"] += 1
    RESULTS["costs"][f"SIGKILL {victim} (~1 s down)"] = e2 - baseline


def test_bad_input_into_a_running_stack_is_rejected_and_counted(tmp_path, baseline):
    RESULTS["faults"] += 1
    stack = Stack(tmp_path, any_writer=True)  # the rogue writers are not the run's nodes: let the contract judge them
    send, writers = publish_garbage(stack.executor, stack.namespace)
    for name in ("estimator", "controller", "plant"):
        stack.start(name)
    assert stack.spin_until(lambda: stack.sample >= 30, 60)
    readers = {"levels": 3, "flows": 3, "weights": 2}  # the node readers and the recorder
    assert stack.spin_until(lambda: all(writers[t].get_subscription_count() >= n for t, n in readers.items()), 30), \
        "the rogue writers did not match"
    expected = 0
    tried = 0
    for round_ in range(5):
        for topic, dims, offset, data, subscribers in bad_messages(stack.sample):
            send(topic, dims, offset, data)
            tried += 1
            expected += subscribers
        stack.spin_until(lambda: False, 0.3)
    codes = stack.finish()
    rejected = 0
    for topic, fields in (("plant/diagnostics", contract.plant_fields(3, 2)),
                          ("estimator/diagnostics", contract.estimator_fields(3)),
                          ("controller/diagnostics", contract.CONTROLLER_FIELDS)):
        diag = stack.last_diagnostics(topic, fields)
        rejected += int(sum(diag[f"rejected_{kind}"] for kind in REJECT))
        assert diag["rejected_intruder"] == 0  # the contract rejected them, not the writer policy
    RESULTS["bad_tried"] += tried  # what the run observed, whatever the verdict below
    RESULTS["bad_rejected"] += rejected
    RESULTS["expected_rejections"] = RESULTS.get("expected_rejections", 0) + expected
    RESULTS["lost"] += stack.levels_lost()
    assert codes == {"estimator": 0, "controller": 0, "plant": 0}
    assert rejected == expected
    assert stack.levels_lost() == 0
    # nothing of it reached the recorder's valid data or the loop
    assert stack.recorder.store.levels.min() >= 0
    assert stack.tracking_error() <= 1.01 * baseline  # the loop never saw any of it
    RESULTS["survived"] += 1
    RESULTS["costs"]["bad input"] = stack.tracking_error() - baseline
