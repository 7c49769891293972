"""tests/ros2 run where rclpy imports (`make test-ros2`); everything here is on the rclpy runtime."""

import pytest


@pytest.fixture(autouse=True)
def rclpy_runtime(monkeypatch):
    """In-process nodes and tools of these tests on rclpy (tests/conftest.py forces Cyclone for the rest)."""
    monkeypatch.setenv("DDPC_RUNTIME", "rclpy")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
