"""The rclpy path on a ROS 2 machine without PyPI cyclonedds (issue: every node crashed at import).

A fresh interpreter with cyclonedds blocked and only the rclpy modules
themselves stubbed (tests/nodes/rclpy_stub) imports every module the nodes,
the orchestrator and the bag tools need on rclpy, picks the rclpy runtime,
declares read-only parameters, and reports on a bag.
"""

import os
import subprocess
import sys
from pathlib import Path

STUB = Path(__file__).parent / "rclpy_stub"
ROOT = Path(__file__).resolve().parents[2]

PROBE = r"""
import importlib, sys
for name in ("ddpc_common.runtime.rclpy_runtime", "ddpc_common.node_main", "ddpc_plant.plant_node",
             "ddpc_estimator.estimator_node", "ddpc_controller.controller_node", "ddpc_experiment.stack.orchestrator",
             "ddpc_experiment.bags.recorder", "ddpc_experiment.bags.report", "ddpc_experiment.bags.bag", "ddpc_experiment.stack.in_process"):
    importlib.import_module(name)
from ddpc_common import runtime
from ddpc_common.runtime.rclpy_runtime import descriptor
from ddpc_controller.controller_parameters import PARAMETERS
assert runtime.runtime_name() == "rclpy", runtime.runtime_name()
assert runtime.module().NAME == "rclpy"
horizon = descriptor(next(s for s in PARAMETERS if s.name == "horizon"))
assert horizon.read_only is False and horizon.dynamic_typing is False, vars(horizon)  # live (issue 17)
assert horizon.integer_range[0].from_value == 2 and horizon.integer_range[0].to_value == 500
rate = descriptor(next(s for s in PARAMETERS if s.name == "sample_time"))
assert rate.read_only is True and rate.dynamic_typing is True, vars(rate)
try:
    import cyclonedds  # noqa: F401
except ImportError:
    pass
else:
    raise SystemExit("cyclonedds imported although blocked")
assert not any(m == "cyclonedds" or m.startswith("cyclonedds.") for m in sys.modules)
print("rclpy path imports without cyclonedds")
"""


def _env():
    env = dict(os.environ)
    env.pop("DDPC_RUNTIME", None)  # tests/conftest.py forces cyclonedds; here the default choice is under test
    env["PYTHONPATH"] = os.pathsep.join([str(STUB), env.get("PYTHONPATH", "")])
    return env


def test_rclpy_runtime_and_every_tool_import_without_cyclonedds():
    run = subprocess.run([sys.executable, "-c", PROBE], env=_env(), capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "rclpy path imports without cyclonedds" in run.stdout


def test_the_stub_really_blocks_cyclonedds():
    """The check above would pass vacuously if the block did not work: show that it does."""
    run = subprocess.run([sys.executable, "-c", "import ddpc_common.runtime.cyclone_runtime"], env=_env(),
                         capture_output=True, text=True, timeout=60)
    assert run.returncode != 0
    assert "blocked: a ROS 2 machine without PyPI cyclonedds" in run.stderr


def test_report_runs_on_a_bag_without_cyclonedds(paper_bag, in_process_e2):
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "ddpc.py"), "report", str(paper_bag)], env=_env(),
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert f"Σe²/N = {in_process_e2('mpc', 20)}" in run.stdout
