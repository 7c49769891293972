"""What the tests of a real ROS 2's tools need: ros2cli on PATH (else a skip with the reason) and helpers."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CLI = [sys.executable, str(ROOT / "scripts" / "ddpc.py")]


def require_ros2_cli():
    if not shutil.which("ros2"):
        pytest.skip("the ros2 command line (ros2cli, rosbag2) is not on PATH: source a full ROS 2 install")


def env(**extra) -> dict:
    """The environment of a node or tool process, on this run's domain and host."""
    result = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    result.update(extra)
    return result


def run(args, timeout=300, **kwargs):
    return subprocess.run(args, env=env(), capture_output=True, text=True, timeout=timeout, **kwargs)
