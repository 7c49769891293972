"""What the tests/ros2 suite needs: rclpy (skips the module with a reason when it is missing) and helpers."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REASON = ("ROS 2 (rclpy) does not import here: `make test` runs these on PyPI's ROS 2 wheels (.venv-ros2); "
          "or source a ROS 2 Jazzy and the ros2_ws overlay, then run `make test-ros2` (README, 'Tests on ROS 2')")
ROOT = Path(__file__).resolve().parents[2]
CLI = [sys.executable, str(ROOT / "scripts" / "ddpc.py")]


def require_rclpy():
    return pytest.importorskip("rclpy", reason=REASON)


def require_ros2_cli():
    if not shutil.which("ros2"):
        pytest.skip("the ros2 command line (ros2cli, rosbag2) is not on PATH: source a full ROS 2 install")


def require_rmw_cyclonedds():
    """Cyclone-runtime nodes and rclpy nodes in one graph need rclpy on Cyclone DDS too (rmw_cyclonedds_cpp);
    across DDS vendors the two do not match types here."""
    rclpy = require_rclpy()
    from rclpy.utilities import get_rmw_implementation_identifier

    if get_rmw_implementation_identifier() != "rmw_cyclonedds_cpp":
        pytest.skip(f"rclpy runs on {get_rmw_implementation_identifier()}, not rmw_cyclonedds_cpp: "
                    "set RMW_IMPLEMENTATION=rmw_cyclonedds_cpp")
    pytest.importorskip("cyclonedds", reason="PyPI cyclonedds is not installed (the Cyclone runtime)")
    return rclpy


def env(runtime: str, **extra) -> dict:
    """The environment of a node or tool process on ``runtime``, on this run's domain and host."""
    result = dict(os.environ, DDPC_RUNTIME=runtime, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    result.update(extra)
    return result


def run(args, runtime="rclpy", timeout=300, **kwargs):
    return subprocess.run(args, env=env(runtime), capture_output=True, text=True, timeout=timeout, **kwargs)
