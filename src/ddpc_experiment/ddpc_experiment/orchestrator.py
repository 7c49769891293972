"""``ddpc.py run``: the paper experiment through the node stack.

Starts plant, estimator and controller as separate processes (``ros2 run`` when
ROS 2 is sourced, otherwise the same executables on the Cyclone DDS runtime),
records every topic into a bag from this process, waits for the scenario to
finish, stops every process, and returns the live metrics.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field

from ddpc_common.cyclone_runtime import CycloneExecutor, CycloneNodeContext

from .bag import BagWriter
from .metrics import Metrics, compute_metrics
from .node_parameters import node_parameters, ros_arguments
from .recorder import RecorderNode
from .scenario import Scenario
from .scenario_file import scenario_to_yaml

NODES = (("ddpc_estimator", "estimator_node", "estimator"), ("ddpc_controller", "controller_node", "controller"),
         ("ddpc_plant", "plant_node", "plant"))


class RunError(RuntimeError):
    """The run failed: a node died, or the scenario did not finish in time."""


@dataclass
class RunResult:
    metrics: Metrics
    bag: str
    wall_time: float
    exit_codes: dict[str, int] = field(default_factory=dict)
    late_samples: int = 0  # realtime: samples the controller missed (the plant held the flows)


def node_command(package: str, executable: str, arguments: list[str]) -> list[str]:
    """``ros2 run`` when ROS 2 is sourced, else the module on this interpreter (Cyclone runtime)."""
    if os.environ.get("DDPC_RUNTIME", "").lower() != "cyclonedds" and shutil.which("ros2") and os.environ.get("ROS_DISTRO"):
        return ["ros2", "run", package, executable, *arguments]
    return [sys.executable, "-m", f"{package}.{executable}", *arguments]


class Progress:
    """tqdm bar on a terminal; a plain line every 10 % otherwise (CI logs)."""

    def __init__(self, total: int, label: str):
        self.total, self.label, self.done, self._tenths = total, label, 0, 1
        self._bar = None
        if sys.stderr.isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=label, unit="sample")

    def update(self, done: int) -> None:
        done = min(done, self.total)
        if self._bar is not None:
            self._bar.update(done - self.done)
        else:
            while self._tenths <= 10 and done * 10 >= self._tenths * self.total:
                print(f"{self.label}: {self._tenths * 10} % ({done}/{self.total} samples)", file=sys.stderr, flush=True)
                self._tenths += 1
        self.done = done

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def run_scenario(scenario: Scenario, bag_dir: str, namespace: str = "", mode: str = "lockstep", rate: float = 1.0,
                 label: str = "run", timeout: float | None = None, log_dir: str | None = None) -> RunResult:
    """Run ``scenario`` through the three node processes, recording into ``bag_dir``."""
    params = node_parameters(scenario, mode, rate)
    params["plant"]["wait_for_subscribers"] = 3  # estimator, controller, recorder
    if timeout is None:
        timeout = 300.0 if mode == "lockstep" else scenario.samples * scenario.sample_time / rate + 120.0
    bag = BagWriter(bag_dir, namespace, scenario_to_yaml(scenario))
    params["estimator"]["checkpoint"] = os.path.join(bag_dir, "estimator_checkpoint.npz")  # a restart resumes
    executor = CycloneExecutor()
    recorder = RecorderNode(CycloneNodeContext("ddpc_recorder", namespace, {}), scenario.samples, bag)
    executor.add_node(recorder)
    log_dir = log_dir or bag_dir
    procs: dict[str, subprocess.Popen] = {}
    logs = {}
    start = time.monotonic()
    progress = Progress(scenario.samples, label)
    try:
        for package, executable, key in NODES:
            args = ros_arguments(params[key])
            if namespace:
                args += ["-r", f"__ns:={namespace}"]
            logs[executable] = open(os.path.join(log_dir, f"{executable}.log"), "w", encoding="utf-8")
            # own session: a terminal's Ctrl-C reaches only this process, which then stops the nodes in order
            procs[executable] = subprocess.Popen(node_command(package, executable, args), stdout=logs[executable],
                                                 stderr=subprocess.STDOUT, start_new_session=True)
        def finished() -> bool:
            if mode == "lockstep":
                return recorder.complete()
            # realtime: the plant's clock rules; a sample the controller missed was held by the plant
            return recorder.store.plant_complete() and procs["plant_node"].poll() is not None

        while not finished():
            executor.spin_once(0.05)
            progress.update(max(recorder.store.measured - 1, 0))
            for name, proc in procs.items():
                code = proc.poll()
                if code is not None and code != 0:
                    raise RunError(f"{name} exited with status {code} at sample {recorder.store.measured}; "
                                   f"its log: {logs[name].name}")
            if time.monotonic() - start > timeout:
                raise RunError(f"scenario not finished after {timeout:.0f} s; missing {recorder.store.missing()}")
        progress.update(scenario.samples)
        codes = {name: proc.wait(timeout=30) for name, proc in procs.items()}
        failed = {name: code for name, code in codes.items() if code != 0}
        if failed:
            raise RunError(f"node(s) exited with errors: {failed}")
    finally:
        progress.close()
        stop_processes(procs)
        for handle in logs.values():
            handle.close()
        bag.close()
        executor.shutdown()  # the recorder's store keeps what it received
    wall = time.monotonic() - start
    return RunResult(compute_metrics(recorder.trajectory(), scenario), bag_dir, wall, codes,
                     recorder.store.late_samples())


def stop_processes(procs: dict[str, subprocess.Popen], grace: float = 5.0) -> None:
    """SIGINT, then SIGKILL after ``grace`` s, for every process still running."""
    for proc in procs.values():
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    deadline = time.monotonic() + grace
    for proc in procs.values():
        try:
            proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
