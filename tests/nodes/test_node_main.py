"""The executables' main: exit statuses, what counts as a parameter error, the start and end log lines."""

import signal
import subprocess
import sys

import pytest

from ddpc_common.node_base import DdpcNode
from ddpc_common.node_main import run_node
from ddpc_common.parameters import ParameterSpec


class _Boom(DdpcNode):
    """A node whose first timer tick raises a ValueError: a crash, not a bad parameter."""

    def __init__(self, context):
        super().__init__(context)
        context.timer(0.01, self.tick)

    def tick(self):
        raise ValueError("a bug while running")


def test_a_value_error_while_spinning_is_a_crash_not_an_invalid_parameter(capsys):
    with pytest.raises(ValueError, match="a bug while running"):
        run_node(_Boom, "boom_node", [ParameterSpec("gain", 1.0, "a gain", 0.0, 2.0)], ["--ros-args", "-p",
                                                                                        "gain:=1.5"])
    assert "invalid parameter" not in capsys.readouterr().err


def test_a_bad_value_exits_2_before_anything_runs(capsys):
    code = run_node(_Boom, "boom_node", [ParameterSpec("gain", 1.0, "a gain", 0.0, 2.0)],
                    ["--ros-args", "-p", "gain:=3.0"])
    assert code == 2
    assert "[boom_node] invalid parameter: parameter 'gain' = 3.0 is invalid" in capsys.readouterr().err


@pytest.mark.parametrize("module, args, words", [
    ("ddpc_controller.controller_node", ["-p", "flow_min:=[1e-4,1e-4]", "-p", "flow_max:=[0.0,0.0]"],
     "flow_min < flow_max"),  # the settings' own check (ControllerParameterError)
    ("ddpc_plant.plant_node", ["-p", "initial_levels:=[0.7,0.0,0.0]"], "initial levels"),  # PlantParameterError
    ("ddpc_estimator.estimator_node", ["-p", "horizon:=3"], "unknown parameter 'horizon'"),
])
def test_inconsistent_settings_found_by_the_blocks_exit_2(module, args, words):
    run = subprocess.run([sys.executable, "-m", module, "--ros-args", *args], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 2, run.stdout + run.stderr
    assert "invalid parameter" in run.stderr and words in run.stderr and "Traceback" not in run.stderr


def test_a_node_logs_what_it_runs_at_start_and_a_summary_at_the_end():
    run = subprocess.run([sys.executable, "-m", "ddpc_plant.plant_node", "--ros-args", "-p", "mode:=realtime",
                          "-p", "rate:=100.0", "-p", "samples:=3", "-p", "wait_for_subscribers:=0",
                          "-p", "start_delay:=0.0", "-r", "__ns:=/probe_main"], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 0, run.stderr
    lines = [line for line in run.stderr.splitlines() if "[probe_main.plant_node]" in line]
    assert lines[0].startswith("[INFO]") and ("started on cyclonedds in namespace /probe_main: three tanks (euler), "
                                              "realtime at 100x, Ts = 5 s, 3 samples") in lines[0]
    assert lines[-1].startswith("[INFO]") and "finished: 3 samples; rejected 0 message(s)" in lines[-1]


def test_every_context_provides_what_a_node_needs():
    """The Cyclone, rclpy and test contexts all implement ddpc_common.context.NodeContext."""
    import ast
    import inspect
    from pathlib import Path

    from ddpc_common import context
    from ddpc_common.runtime.cyclone_runtime import CycloneNodeContext
    from ddpc_plant.plant_parameters import PARAMETERS


    methods = {name for name, value in vars(context.NodeContext).items()
               if callable(value) and not name.startswith("_")}
    attributes = set(context.NodeContext.__annotations__)
    assert methods == {"publisher", "health_publisher", "subscription", "timer", "subscriber_count", "publisher_count",
                       "writers", "serve_parameters", "set_parameters", "shutdown", "acknowledged", "close"}
    for instance in (CycloneNodeContext("probe", "/ctx", {}), FakeContext(PARAMETERS)):
        for name in methods:
            assert callable(getattr(instance, name)), (type(instance).__name__, name)
        for name in attributes:
            assert hasattr(instance, name), (type(instance).__name__, name)
    # rclpy does not import here: read the rclpy context's class from its source
    source = (Path(inspect.getfile(context)).parent / "runtime" / "rclpy_runtime.py").read_text(encoding="utf-8")
    (rclpy_context,) = [n for n in ast.parse(source).body if isinstance(n, ast.ClassDef) and n.name == "RclpyNodeContext"]
    defined = {f.name for f in rclpy_context.body if isinstance(f, ast.FunctionDef)}
    assigned = {t.attr for f in rclpy_context.body if isinstance(f, ast.FunctionDef) and f.name == "__init__"
                for node in ast.walk(f) if isinstance(node, ast.Assign) for t in node.targets
                if isinstance(t, ast.Attribute)}
    assert methods <= defined and attributes <= assigned, (methods - defined, attributes - assigned)


def test_the_cyclone_runtime_refuses_enforced_ros_security_it_cannot_give():
    """PyPI cyclonedds has no DDS Security: Enforce must not silently run unsecured (docs/security.md)."""
    import os
    from pathlib import Path

    from ddpc_common.parameters import parse_ros_arguments
    from ddpc_common.runtime.cyclone_runtime import check_security

    assert check_security({}) is None
    assert "running unsecured" in check_security({"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_STRATEGY": "Permissive"})
    env = dict(os.environ, ROS_SECURITY_ENABLE="true", ROS_SECURITY_STRATEGY="Enforce", DDPC_RUNTIME="cyclonedds")
    run = subprocess.run([str(Path(sys.executable).parent / "plant_node"), "--ros-args", "--enclave", "/ddpc/plant_node"],
                         env=env,
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and "cannot authenticate, encrypt or enforce permissions" in run.stderr
    assert "Traceback" not in run.stderr
    assert parse_ros_arguments(["--ros-args", "--enclave", "/ddpc/plant_node"]).enclave == "/ddpc/plant_node"


@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM])
def test_a_node_stopped_by_its_operator_exits_0_and_says_stopped(number):
    from .stopping import assert_stopped_quietly, stop_a_running_plant

    code, err = stop_a_running_plant(f"/probe_stop{number}", number, "cyclonedds")
    assert_stopped_quietly(code, err, number)
