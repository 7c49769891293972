"""A realtime stack of three node processes, recorded here, with faults injected from outside."""

from __future__ import annotations

import dataclasses
import signal
import subprocess
import sys
import time

import numpy as np

from ddpc_common import contract
from ddpc_common.node_base import DdpcNode
from ddpc_common.parameters import ros_arguments
from ddpc_common.ros import WRITER_QOS, NodeExecutor
from ddpc_experiment.bags.bag import BagWriter
from ddpc_experiment.bags.recorder import RecorderNode
from ddpc_experiment.loop.closed_loop import controller_settings_for
from ddpc_experiment.loop.node_parameters import node_parameters, topic_shapes
from ddpc_experiment.loop.paper import scenario_for
from tests.nodes.stack import fresh_namespace

RATE = 50.0  # the plant samples every 0.1 s
SCENARIO = dataclasses.replace(scenario_for("mpc", 10), duration=600.0)  # 141 samples: training + 600 s
MODULES = {"estimator": "ddpc_estimator.estimator_node", "controller": "ddpc_controller.controller_node",
           "plant": "ddpc_plant.plant_node"}
RESULTS: dict[str, object] = {"bad_tried": 0, "bad_rejected": 0, "crashes": 0, "lost": 0, "faults": 0,
                              "survived": 0, "costs": {}}


class Stack:
    def __init__(self, tmp_path, checkpoint: bool = True, any_writer: bool = False):
        """``any_writer``: the nodes accept messages from any writer, so the contract alone judges them."""
        self.namespace = fresh_namespace()
        self.params = node_parameters(SCENARIO, "realtime", RATE)
        if any_writer:
            for name, topics in (("plant", ("flows",)), ("estimator", ("levels", "flows")),
                                 ("controller", ("levels", "weights"))):
                self.params[name].update({f"{topic}_writers": "*" for topic in topics})
        self.params["plant"]["wait_for_subscribers"] = 3
        self.params["plant"]["wait_for_readers"] = "recorder"  # not an intruder's reader instead of it
        if checkpoint:
            self.params["estimator"]["checkpoint"] = str(tmp_path / "estimator.npz")
        self.bag = BagWriter(tmp_path / "bag", self.namespace)
        self.executor = NodeExecutor()
        self.recorder = RecorderNode("recorder", self.namespace, SCENARIO.samples, self.bag, hold_plant=True,
                                     shapes=topic_shapes(SCENARIO))
        self.executor.add_node(self.recorder)
        self.logs = tmp_path
        self.procs: dict[str, subprocess.Popen] = {}
        self.starts: dict[str, int] = {}

    def start(self, name: str) -> None:
        args = ros_arguments(self.params[name]) + ["-r", f"__ns:={self.namespace}"]
        self.starts[name] = self.starts.get(name, 0) + 1
        log = open(self.logs / f"{name}-{self.starts[name]}.log", "w")
        self.procs[name] = subprocess.Popen([sys.executable, "-m", MODULES[name], *args], stdout=log,
                                            stderr=subprocess.STDOUT)

    def spin_until(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.executor.spin_once(0.02)
            if predicate():
                return True
        return False

    @property
    def sample(self) -> int:
        return self.recorder.store.measured - 1

    def kill(self, name: str) -> int:
        self.procs[name].send_signal(signal.SIGKILL)
        return self.procs[name].wait(timeout=10)

    def finish(self, timeout: float = 120.0) -> dict[str, int]:
        done = self.spin_until(lambda: self.sample >= SCENARIO.samples, timeout)
        self.spin_until(lambda: all(p.poll() is not None for p in self.procs.values()), 30.0)
        codes = {}
        for name, proc in self.procs.items():
            if proc.poll() is None:
                proc.kill()
            codes[name] = proc.wait()
        RESULTS["crashes"] += sum(1 for code in codes.values() if code != 0)  # the SIGKILLs we sent are not here
        self.bag.close()
        self.executor.shutdown()
        if not done:
            raise AssertionError(f"run did not finish: at sample {self.sample}, logs in {self.logs}")
        return codes

    def levels_lost(self) -> int:
        return (SCENARIO.samples + 1) - self.recorder.store.count("levels")

    def tracking_error(self) -> float:
        """Sigma ||e||^2 / N over every sample, from the recorded levels and the scenario's references."""
        references = controller_settings_for(SCENARIO).references
        total = 0.0
        store = self.recorder.store
        for k in range(SCENARIO.samples):
            # e_k = z_k+1 - z_ref(t_k+1), the scenario's alignment
            target = np.array([ref(store.times[k + 1]) for ref in references])
            total += float(np.sum((store.levels[k + 1, :2] - target) ** 2))
        return total / SCENARIO.samples

    def last_diagnostics(self, topic: str, fields) -> dict:
        return dict(zip(fields, self.recorder.store.last[topic].values))


def publish_garbage(executor: NodeExecutor, namespace: str):
    """Raw writers for the three input topics, bypassing the contract's encoder: send(topic, dims, offset, data)
    and the publishers by topic (their ``get_subscription_count``), on a node of their own."""
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    node = DdpcNode("garbage", namespace=namespace)
    executor.add_node(node)
    writers = {spec.name: node.create_publisher(Float64MultiArray, spec.name, WRITER_QOS)
               for spec in (contract.LEVELS, contract.FLOWS, contract.WEIGHTS)}

    def send(topic, dims, offset, data):
        message = Float64MultiArray()
        message.layout.dim = [MultiArrayDimension(label=label, size=size, stride=stride) for label, size, stride in dims]
        message.layout.data_offset = offset
        message.data = [float(value) for value in data]
        writers[topic].publish(message)

    return send, writers


def bad_messages(sample: int):
    """(topic, dims, offset, data, node subscribers) that the contract must reject whatever the timing."""
    t = 5.0 * sample
    w = [0.0] * (3 * 26)
    return [
        ("levels", [("pump", 3, 3)], 2, [sample, t, 0.1, 0.1, 0.1], 2),  # layout
        ("levels", [("tank", 3, 3)], 2, [sample, t, 0.1, float("nan"), 0.1], 2),  # non_finite
        ("levels", [("tank", 3, 3)], 2, [sample, t, 0.1, -0.3, 0.1], 2),  # range
        ("levels", [("tank", 2, 2)], 2, [sample, t, 0.1, 0.1], 2),  # shape
        ("levels", [("tank", 3, 3)], 1, [sample, t, 0.1, 0.1, 0.1], 2),  # layout (data_offset)
        ("flows", [("pump", 2, 2)], 2, [sample + 10**6, t, 1e-5, 1e-5], 2),  # sample far ahead
        ("flows", [("pump", 2, 2)], 2, [sample, t, 2.0, 1e-5], 2),  # range (> 1 m^3/s)
        ("flows", [("pump", 2, 2)], 2, [sample + 0.5, t, 1e-5, 1e-5], 2),  # sample not whole
        ("weights", [("output", 3, 78), ("regressor", 26, 26)], 2, [sample, t, *w[:-1], float("inf")], 1),
        ("weights", [("output", 3, 75), ("regressor", 25, 25)], 2, [sample, t, *w[:75]], 1),  # shape
    ]
