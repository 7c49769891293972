"""Any plant: a plant node written here (not from the project's packages) closes the loop with the
unchanged estimator_node and controller_node executables, on its own topic names, and follows a
setpoint change published on the setpoint topic."""

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ddpc_common import contract
from ddpc_common.node_base import DdpcNode
from ddpc_common.ros import NodeExecutor
from ddpc_experiment.bags.collector import CollectorNode

from .stack import BIN, fresh_namespace, listener

ROOT = Path(__file__).resolve().parents[2]

SAMPLE_TIME = 2.0  # s, not the paper's 5 s
SAMPLES = 120
FIRST, SECOND, CHANGE = [0.5, 0.4], [0.3, 0.6], 60  # setpoints, and the sample the second holds from
LATER = 80  # a setpoint announced for this sample before SECOND, so SECOND (the newest) replaces it


class LinearPlant(DdpcNode):
    """x_k+1 = A x_k + B u_k, y_k = x_k: two outputs, two coupled inputs in [0, 1], lockstep."""

    A = np.diag([0.8, 0.7])
    B = np.array([[0.2, 0.05], [0.05, 0.3]])

    def __init__(self, namespace: str, remaps: list[str], readers: int):
        super().__init__("linear_plant", namespace=namespace, cli_args=["--ros-args", *remaps])
        self.x, self.k, self.readers, self.started, self.sent = np.zeros(2), 0, readers, False, 0.0
        self.held = lambda: False  # True while something else must happen before sample 0
        self.publish = self.array_publisher(contract.LEVELS)
        self.array_subscription(contract.FLOWS, self.on_inputs)
        self.create_timer(0.02, self.on_timer)

    def send(self):
        self.publish(self.k, self.k * SAMPLE_TIME, self.x)
        self.sent = time.monotonic()

    def on_timer(self):
        """Start once the readers matched; re-send y_k when no input came within 1 s (the lockstep contract:
        a node that matched late answers a re-sent sample)."""
        if not self.started and self.subscriber_count(contract.LEVELS) >= self.readers and not self.held():
            self.started = True
            self.send()
        elif self.started and time.monotonic() - self.sent > 1.0:
            self.send()

    def on_inputs(self, dims, offset, data):
        message = self.receive(contract.FLOWS, dims, offset, data, (2,))
        if message is None or message.sample != self.k:
            return
        self.x = self.A @ self.x + self.B @ message.values
        self.k += 1
        self.send()
        if self.k >= SAMPLES:
            self.finish()


def _node(executable, namespace, remaps, *parameters):
    args = ["--ros-args", "-r", f"__ns:={namespace}", *[a for r in remaps for a in ("-r", r)],
            *[a for p in parameters for a in ("-p", p)]]
    return subprocess.Popen([str(BIN / executable), *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def test_a_users_plant_closes_the_loop_and_follows_a_setpoint_topic():
    namespace = fresh_namespace()
    own = {"levels": f"/lin{namespace}/y", "flows": f"/lin{namespace}/u"}  # the plant's own topic names
    remaps = [f"{name}:={target}" for name, target in own.items()]
    sizes = ["outputs:=2", "inputs:=2", "output_lags:=2", "input_lags:=2", f"samples:={SAMPLES}",
             "levels_writers:=linear_plant"]  # the user's plant node, by its name
    estimator = _node("estimator_node", namespace, remaps, *sizes, "alpha:=0.001", "beta:=0.001")
    controller = _node("controller_node", namespace, remaps, *sizes, "law:=minls",
                       "selection:=[1.0,0.0,0.0,1.0]", f"sample_time:={SAMPLE_TIME}", "flow_min:=[0.0,0.0]",
                       "flow_max:=[1.0,1.0]", "training_duration:=20.0", "training_amplitude:=0.2",
                       "training_offset:=0.4", "training_period:=20.0", "training_phases:=[0.0,1.5708]", f"reference_initial:={FIRST}",
                       "setpoint_min:=0.0", "setpoint_max:=1.0")
    ros_remaps = [a for r in remaps for a in ("-r", r)]
    plant = LinearPlant(namespace, ros_remaps, readers=3)
    collector = CollectorNode("collector", namespace, SAMPLES, writers={"levels": "linear_plant"},
                              cli_args=["--ros-args", *ros_remaps])
    # sample 0 once the collector found the writers of every topic (a user's plant publishes no diagnostics)
    plant.held = lambda: bool(set(collector.without_publisher()) - {contract.PLANT_DIAGNOSTICS.name})
    operator = DdpcNode("operator", namespace=namespace)
    send_setpoint = operator.array_publisher(contract.SETPOINT)
    executor = NodeExecutor(plant, collector, operator)
    deadline = time.monotonic() + 120
    try:
        while operator.subscriber_count(contract.SETPOINT) < 2 and time.monotonic() < deadline:
            executor.spin_once(0.05)  # the controller's and the collector's readers
        send_setpoint(CHANGE, CHANGE * SAMPLE_TIME, [2.0, 0.5])  # out of [setpoint_min, setpoint_max]: rejected
        send_setpoint(CHANGE, CHANGE * SAMPLE_TIME, [0.1])  # wrong size: rejected
        send_setpoint(LATER, LATER * SAMPLE_TIME, [0.45, 0.45])  # announced for later, then replaced:
        send_setpoint(CHANGE, CHANGE * SAMPLE_TIME, SECOND)  # the newest setpoint wins from its sample on
        while not collector.complete() and time.monotonic() < deadline:  # levels 0..N, the rest 0..N-1
            executor.spin_once(0.05)
        codes = [process.wait(timeout=60) for process in (estimator, controller)]
    finally:
        executor.shutdown()
        for process in (estimator, controller):
            if process.poll() is None:
                process.kill()
    outputs = [process.stdout.read() for process in (estimator, controller)]
    assert codes == [0, 0], outputs
    assert "started on rclpy" in outputs[1] and "r = 2, m = 2" in outputs[0]
    levels, references = collector.store.levels, collector.store.references
    assert levels.shape == (SAMPLES + 1, 2) and references.shape == (SAMPLES, 2)
    np.testing.assert_array_equal(references[CHANGE - 1], FIRST)
    np.testing.assert_array_equal(references[CHANGE], SECOND)  # the setpoint holds from its sample on
    np.testing.assert_array_equal(references[LATER:], [SECOND] * (SAMPLES - LATER))  # the newer one won
    np.testing.assert_allclose(levels[CHANGE - 5: CHANGE].mean(axis=0), FIRST, atol=0.03)
    np.testing.assert_allclose(levels[SAMPLES - 5:].mean(axis=0), SECOND, atol=0.03)
    diagnostics = dict(zip(contract.CONTROLLER_FIELDS, collector.store.last["controller/diagnostics"].values))
    assert diagnostics["rejected_range"] == 1 and diagnostics["rejected_shape"] == 1
    assert diagnostics["rejected_intruder"] == 0 and diagnostics["unexpected_writers"] == 0
    assert diagnostics["law"] == contract.LAW_CODES["minls"] and diagnostics["fallback"] == 0.0


@pytest.mark.parametrize("parameters, words", [
    (["outputs:=2", "selection:=[1.0,0.0,0.0]"], "l x r = l x 2"),
    (["inputs:=3"], "valid is m = 3 values"),
    (["outputs:=2", "selection:=[1.0,0.0]"], "reference_initial"),
    (["reference_initial:=[0.1]"], "l = 2 values"),
])
def test_inconsistent_sizes_are_refused_at_start_up(parameters, words):
    run = subprocess.run([str(BIN / "controller_node"), "--ros-args", *[a for p in parameters for a in ("-p", p)]],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2, run.stdout + run.stderr
    assert words in run.stderr and "Traceback" not in run.stderr


def test_ddpc_setpoint_publishes_on_the_setpoint_topic():
    node, received, executor = listener(contract.SETPOINT)
    namespace = node.get_namespace()
    tool = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "ddpc.py"), "setpoint", "0.3", "0.2",
                             "--from-sample", "42", "--namespace", namespace], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    try:
        while (not received or tool.poll() is None) and time.monotonic() < deadline:
            executor.spin_once(0.05)
        out, err = tool.communicate(timeout=30)
    finally:
        executor.shutdown()
    assert tool.returncode == 0, err
    assert received == [[42.0, 0.0, 0.3, 0.2]]
    assert "setpoint [0.3, 0.2] from sample 42 sent" in out
