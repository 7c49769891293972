"""package.xml run dependencies are exactly what `rosdep install` can resolve on a ROS 2 machine."""

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = sorted(p.parent.name for p in (ROOT / "src").glob("*/package.xml"))
# ROS 2 packages a Jazzy install provides, and the ddpc packages themselves
ROS_PACKAGES = {"rclpy", "std_msgs", "rcl_interfaces", "diagnostic_msgs", *PACKAGES}
# Keys of ros/rosdistro rosdep/python.yaml (read 2026-12-14) that the packages use; python3-osqp,
# python3-daqp and python3-mcap do not exist there (requirements-ros.txt has them).
ROSDEP_KEYS = {"python3-numpy", "python3-scipy", "python3-yaml", "python3-matplotlib", "python3-psutil",
               "python3-tqdm", "python3-pytest", "python3-rosbags-pip", "mcap-ros2-support"}


def _depends(package: str) -> dict[str, list[str]]:
    root = ET.parse(ROOT / "src" / package / "package.xml").getroot()
    assert root.get("format") == "3"
    return {kind: [e.text for e in root.findall(kind)] for kind in ("exec_depend", "test_depend", "depend")}


@pytest.mark.parametrize("package", PACKAGES)
def test_every_dependency_is_a_ros_package_or_a_rosdep_key(package):
    depends = _depends(package)
    for key in depends["exec_depend"] + depends["test_depend"] + depends["depend"]:
        assert key in ROS_PACKAGES or key in ROSDEP_KEYS, f"{package}: {key} is no rosdep key"


def test_pypi_only_packages_are_named_for_ros_users():
    text = (ROOT / "requirements-ros.txt").read_text(encoding="utf-8")
    for name in ("osqp", "daqp", "mcap", "rosbags"):
        assert f"\n{name}==" in text
    pinned = {line.split("==")[0]: line for name in ("requirements.txt", "requirements-console.txt")
              for line in (ROOT / name).read_text().splitlines() if "==" in line}
    for line in text.splitlines():
        if "==" in line:
            assert pinned.get(line.split("==")[0]) == line, \
                f"requirements-ros.txt {line} differs from requirements.txt and requirements-console.txt"
