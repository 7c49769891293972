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

    default_name = "boom_node"
    specs = [ParameterSpec("gain", 1.0, "a gain", 0.0, 2.0)]

    def __init__(self, node_name=None, **options):
        super().__init__(node_name, **options)
        self.create_timer(0.01, self.tick)

    def tick(self):
        raise ValueError("a bug while running")


def test_a_value_error_while_spinning_is_a_crash_not_an_invalid_parameter(capsys):
    with pytest.raises(ValueError, match="a bug while running"):
        run_node(_Boom, ["--ros-args", "-p", "gain:=1.5"])
    assert "invalid parameter" not in capsys.readouterr().err


def test_a_bad_value_exits_2_before_anything_runs(capsys):
    code = run_node(_Boom, ["--ros-args", "-p", "gain:=3.0"])
    assert code == 2
    err = capsys.readouterr().err
    assert "[boom_node] invalid parameter" in err and "gain out of range" in err and "3.0" in err, err


@pytest.mark.parametrize("module, args, words", [
    ("ddpc_controller.controller_node", ["-p", "flow_min:=[1e-4,1e-4]", "-p", "flow_max:=[0.0,0.0]"],
     "flow_min < flow_max"),  # the settings' own check (ControllerParameterError)
    ("ddpc_plant.plant_node", ["-p", "initial_levels:=[0.7,0.0,0.0]"], "initial levels"),  # PlantParameterError
    ("ddpc_estimator.estimator_node", ["-p", "alpha:=-1.0"], "alpha"),  # outside its declared range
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
    assert lines[0].startswith("[INFO]") and ("started on rclpy (rmw_fastrtps_cpp) in namespace /probe_main: three tanks (euler), "
                                              "realtime at 100x, Ts = 5 s, 3 samples") in lines[0]
    assert lines[-1].startswith("[INFO]") and "finished: 3 samples; rejected 0 message(s)" in lines[-1]


def test_enforced_ros_security_without_its_keystore_exits_2_with_the_reason(tmp_path):
    """ROS_SECURITY_ENABLE=true with Enforce never runs unsecured: rcl refuses, the node says why, exit 2."""
    import os
    from pathlib import Path

    env = dict(os.environ, ROS_SECURITY_ENABLE="true", ROS_SECURITY_STRATEGY="Enforce",
               ROS_SECURITY_KEYSTORE=str(tmp_path / "no_keystore"))
    run = subprocess.run([str(Path(sys.executable).parent / "plant_node"), "--ros-args", "--enclave", "/ddpc/plant_node"],
                         env=env, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2, run.stdout + run.stderr
    assert "[plant_node]" in run.stderr and "Traceback" not in run.stderr


@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM])
def test_a_node_stopped_by_its_operator_exits_0_and_says_stopped(number):
    from .stopping import assert_stopped_quietly, stop_a_running_plant

    code, err = stop_a_running_plant(f"/probe_stop{number}", number)
    assert_stopped_quietly(code, err, number)
