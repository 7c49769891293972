"""tests/ros2 run where rclpy imports: `make test` (PyPI's ROS 2 wheels, tests/ros2/isolated.sh) and
`make test-ros2` (a sourced ROS 2); everything here is on the rclpy runtime."""

import os

import pytest


def pytest_collection_modifyitems(config, items):
    """tests/ros2/isolated.sh could not isolate the network: skip, with its reason."""
    reason = os.environ.get("DDPC_ROS2_SKIP")
    if reason:
        for item in items:
            if "tests/ros2/" in item.nodeid or item.nodeid.startswith("ros2/"):
                item.add_marker(pytest.mark.skip(reason=reason))


@pytest.fixture(autouse=True)
def rclpy_runtime(monkeypatch):
    """In-process nodes and tools of these tests on rclpy (tests/conftest.py forces Cyclone for the rest)."""
    monkeypatch.setenv("DDPC_RUNTIME", "rclpy")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
