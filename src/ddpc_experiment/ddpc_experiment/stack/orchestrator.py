"""``ddpc.py run``: the paper experiment through the node stack.

Starts plant, estimator and controller as separate processes (``ros2 run`` when
ROS 2 is sourced, otherwise the same executables as modules of this
interpreter), records every topic into a bag from this process, waits for the
scenario to finish, stops every process, and returns the live metrics.

The nodes inherit ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless the user
set a range (ddpc_common.dds: Jazzy's own default, SUBNET, multicasts on every
interface).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field

from ddpc_common.dds import apply_loopback_defaults
from ddpc_common.parameters import ros_arguments
from ddpc_common.ros import NodeExecutor, stop_requests
from ddpc_experiment.bags.bag import BagWriter
from ddpc_experiment.bags.incidents import guard_report
from ddpc_experiment.bags.recorder import RecorderNode
from ddpc_experiment.errors import RunError
from ddpc_experiment.loop.metrics import Metrics, compute_metrics
from ddpc_experiment.loop.node_parameters import PLANT_NODES, node_parameters, topic_shapes
from ddpc_experiment.loop.scenario import Scenario, plant_model
from ddpc_experiment.loop.scenario_file import scenario_to_yaml
from ddpc_experiment.stack import processes

NODES = (("ddpc_estimator", "estimator_node", "estimator"), ("ddpc_controller", "controller_node", "controller"))


@dataclass
class RunResult:
    metrics: Metrics
    bag: str
    wall_time: float
    exit_codes: dict[str, int] = field(default_factory=dict)
    late_samples: int = 0  # realtime: samples the controller missed (the plant held the flows)
    incidents: list[str] = field(default_factory=list)  # intruders and conflicts the nodes reported
    failed: bool = False  # an intruder or a conflict was seen: the run's command exits non-zero


def node_command(package: str, executable: str, arguments: list[str]) -> list[str]:
    """``ros2 run`` with ROS 2 sourced, else the module on this interpreter."""
    if shutil.which("ros2") and os.environ.get("ROS_DISTRO"):
        return ["ros2", "run", package, executable, *arguments]
    return [sys.executable, "-m", f"{package}.{executable}", *arguments]


def security_enabled(environ=None) -> bool:
    return (os.environ if environ is None else environ).get("ROS_SECURITY_ENABLE", "").lower() == "true"


def enclave(executable: str, environ=None) -> str:
    """The SROS2 enclave of a run's node: ``$DDPC_ENCLAVE_ROOT/<executable>`` (``/ddpc/...``, security/ddpc.policy.xml)."""
    root = (os.environ if environ is None else environ).get("DDPC_ENCLAVE_ROOT", "/ddpc").rstrip("/")
    return f"{root}/{executable}"


def node_environment(environ=None) -> dict[str, str]:
    """The nodes' environment: discovery on this host unless the user chose otherwise."""
    return apply_loopback_defaults(dict(os.environ if environ is None else environ))


def _wait(procs: dict[str, subprocess.Popen], logs: dict, timeout: float, waiting_for: str, spin) -> dict[str, int]:
    """Exit statuses of every process, or RunError naming those still running after ``timeout`` s, stopped,
    with the last lines of their logs; ``spin()`` meanwhile, so this process's readers take (and acknowledge)
    the nodes' last messages."""
    deadline = time.monotonic() + timeout
    while any(proc.poll() is None for proc in procs.values()):
        if time.monotonic() > deadline:
            running = {name: proc for name, proc in procs.items() if proc.poll() is None}
            processes.stop(running)  # a node stopped while it waits logs what it waited for
            said = "\n".join(f"--- {name} ({logs[name].name}):\n{_tail(logs[name].name)}" for name in running)
            raise RunError(f"{', '.join(running)} still running {timeout:.0f} s after {waiting_for}; the end of "
                           f"their logs once stopped:\n{said}")
        spin()
    return {name: proc.returncode for name, proc in procs.items()}


def _tail(path: str, lines: int = 6) -> str:
    with open(path, encoding="utf-8", errors="replace") as handle:
        return "\n".join(line.rstrip()[:300] for line in handle.readlines()[-lines:])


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
    # by name: another reader of levels (an intruder's) must not start the plant before the recorder reads
    params["plant"]["wait_for_readers"] = f"estimator_node,controller_node,{RecorderNode.default_name}"
    if timeout is None:
        timeout = 300.0 if mode == "lockstep" else scenario.samples * scenario.sample_time / rate + 120.0
    bag = BagWriter(bag_dir, namespace, scenario_to_yaml(scenario))
    params["estimator"]["checkpoint"] = os.path.join(bag_dir, "estimator_checkpoint.npz")  # a restart resumes
    if security_enabled():
        os.environ.setdefault("DDPC_ENCLAVE", enclave("recorder"))  # this process's enclave
    executor = NodeExecutor()
    # the plant waits for the recorder's levels reader, which waits until every node's writers were found
    recorder = RecorderNode(None, namespace, scenario.samples, bag, hold_plant=True, shapes=topic_shapes(scenario))
    executor.add_node(recorder)
    log_dir = log_dir or bag_dir
    procs: dict[str, subprocess.Popen] = {}
    logs = {}
    start = time.monotonic()
    progress = Progress(scenario.samples, label)
    # Ctrl-C is looked at between two spins: rclpy's handler would shut the context down under one
    with stop_requests() as interrupts:

        def spin() -> None:
            executor.spin_once(0.05)
            if interrupts:
                raise KeyboardInterrupt

        try:
            _start_nodes(scenario, params, namespace, log_dir, procs, logs)

            def finished() -> bool:
                if mode == "lockstep":
                    return recorder.complete()
                # realtime: the plant's clock rules; a sample the controller missed was held by the plant
                plant = procs[PLANT_NODES[plant_model(scenario.plant)][1]]
                return recorder.store.plant_complete() and plant.poll() is not None

            while not finished():
                spin()
                progress.update(max(recorder.store.measured - 1, 0))
                for name, proc in procs.items():
                    code = proc.poll()
                    if code is not None and code != 0:
                        raise RunError(f"{name} exited with status {code} at sample {recorder.store.measured}; "
                                       f"its log: {logs[name].name}")
                if all(proc.poll() is not None for proc in procs.values()):
                    recorder.drain(executor)
                    if not finished():
                        _recorder_fell_behind(recorder, scenario)
                if time.monotonic() - start > timeout:
                    if not recorder.levels_subscribed:
                        raise RunError(f"the recorder found no publisher of {recorder.without_publisher()} within "
                                       f"{timeout:.0f} s, so the plant never started: are all nodes on one domain and "
                                       "discovery range (ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE)?")
                    raise RunError(f"scenario not finished after {timeout:.0f} s; missing {recorder.store.missing()}")
            progress.update(scenario.samples)
            # a finished node leaves once its readers acknowledged its last messages, after LINGER s at the latest
            codes = _wait(procs, logs, NodeExecutor.LINGER + 15.0, "the last sample was recorded", spin)
            recorder.drain(executor)  # what is still in the readers (late re-sends, other writers) goes into the bag
            failed = {name: code for name, code in codes.items() if code != 0}
            if failed:
                raise RunError(f"node(s) exited with errors: {failed}")
        finally:
            progress.close()
            processes.stop(procs)  # each node and what it started (ros2 run's node)
            for handle in logs.values():
                handle.close()
            bag.close()
            executor.shutdown()  # the recorder's store keeps what it received
    wall = time.monotonic() - start
    incidents, failed = guard_report(recorder.store, scenario.dims.outputs, scenario.dims.inputs, recorder.foreign)
    return RunResult(compute_metrics(recorder.trajectory(), scenario), bag_dir, wall, codes,
                     recorder.store.late_samples(), incidents, failed)


def _recorder_fell_behind(recorder, scenario) -> None:
    """Every node finished but the recorder misses samples: say so now, with what the nodes reported."""
    incidents, _ = guard_report(recorder.store, scenario.dims.outputs, scenario.dims.inputs, recorder.foreign)
    reported = f"; the nodes reported: {'; '.join(incidents)}" if incidents else ""
    raise RunError(f"every node finished, but the recorder is missing {recorder.store.missing()} (it fell behind "
                   f"and the writers' history dropped them){reported}")


def _start_nodes(scenario, params: dict, namespace: str, log_dir: str, procs: dict, logs: dict) -> None:
    """Start the three node processes (into ``procs``, their logs into ``logs``)."""
    env = node_environment()
    for package, executable, key in (*NODES, (*PLANT_NODES[plant_model(scenario.plant)], "plant")):
        args = ros_arguments(params[key])
        if namespace:
            args += ["-r", f"__ns:={namespace}"]
        if security_enabled(env):
            args += ["--enclave", enclave(executable, env)]
        logs[executable] = open(os.path.join(log_dir, f"{executable}.log"), "w", encoding="utf-8")
        procs[executable] = processes.start(node_command(package, executable, args),
                                            logs[executable], env)
