"""Any rosbag2 bag of the ddpc topics is a first-class input of report and plot.

The bags here are written by rosbags' own rosbag2 writer (MCAP storage), as
``ros2 bag record`` writes them: no ddpc scenario record, log times = receive
times, other topics beside ours, and optionally a namespace.
"""

import re
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from ddpc_experiment.bags.bag import find_mcap
from ddpc_experiment.stack.orchestrator import node_environment

ROOT = Path(__file__).resolve().parents[2]
CLI = [sys.executable, str(ROOT / "scripts" / "ddpc.py")]
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def _rewrite(source: Path, target: Path, namespace: str = "") -> None:
    """The messages of ``source`` re-recorded into a plain rosbag2 bag, plus an unrelated /rosout."""
    writer = Writer(target, version=9, storage_plugin=StoragePlugin.MCAP)
    connections = {}
    with writer, open(find_mcap(source), "rb") as handle:
        rosout = writer.add_connection("/rosout", "rcl_interfaces/msg/Log", typestore=TYPESTORE)
        log = TYPESTORE.types["rcl_interfaces/msg/Log"]
        stamp = TYPESTORE.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0)
        for index, (_, channel, message) in enumerate(make_reader(handle).iter_messages(log_time_order=True)):
            topic = namespace + channel.topic
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, "std_msgs/msg/Float64MultiArray",
                                                           typestore=TYPESTORE)
            receive_time = 1_800_000_000_000_000_000 + index * 1_000_000  # 1 ms apart, not sample times
            writer.write(connections[topic], receive_time, message.data)
            if index % 500 == 0:
                entry = log(stamp=stamp, level=20, name="x", msg="hello", file="f", function="g", line=1)
                writer.write(rosout, receive_time, TYPESTORE.serialize_cdr(entry, "rcl_interfaces/msg/Log"))


def _report(*args):
    return subprocess.run([*CLI, "report", *map(str, args)], capture_output=True, text=True, timeout=120)


def _e2(stdout: str) -> str:
    return re.search(r"Σe²/N = ([0-9.e+-]+)", stdout).group(1)


def test_a_bag_recorded_by_another_tool_gives_the_same_metrics(paper_bag, tmp_path):
    _rewrite(paper_bag, tmp_path / "recorded")
    ours, theirs = _report(paper_bag), _report(tmp_path / "recorded")
    assert ours.returncode == 0 and theirs.returncode == 0, theirs.stderr
    assert _e2(theirs.stdout) == _e2(ours.stdout) == "3.796414e-03"
    assert "no ddpc scenario in the bag: scenario paper (default), references from its reference topic" in theirs.stderr
    assert "no ddpc scenario" not in ours.stderr


def test_the_namespace_is_found_and_a_config_is_used(paper_bag, tmp_path):
    _rewrite(paper_bag, tmp_path / "recorded", namespace="/tank7")
    config = ROOT / "scenarios" / "paper.yaml"
    run = _report(tmp_path / "recorded", "--config", config)
    assert run.returncode == 0, run.stderr
    assert _e2(run.stdout) == "3.796414e-03"
    assert f"scenario {config}" in run.stderr


def test_a_config_longer_than_the_bag_is_a_one_line_error(paper_bag, tmp_path):
    _rewrite(paper_bag, tmp_path / "recorded")
    longer = tmp_path / "longer.yaml"
    longer.write_text("duration: 3000.0\n", encoding="utf-8")
    run = _report(tmp_path / "recorded", "--config", longer)
    assert run.returncode == 2
    assert run.stderr.count("\n") <= 2 and "Traceback" not in run.stderr  # the note line and the error line
    assert "incomplete for a 621-sample run" in run.stderr


@pytest.mark.parametrize("args, words", [
    (["/nonexistent/bag"], "no bag at /nonexistent/bag"),
    (["BAG", "--config", "/nonexistent.yaml"], "No such file"),
])
def test_report_and_plot_errors_are_one_line_with_status_2(paper_bag, tmp_path, args, words):
    args = [str(paper_bag) if a == "BAG" else a for a in args]
    for command in ("report", "plot"):
        run = subprocess.run([*CLI, command, *args, *(["--out", str(tmp_path)] if command == "plot" else [])],
                             capture_output=True, text=True, timeout=120)
        assert run.returncode == 2, run.stderr
        assert "Traceback" not in run.stderr and words in run.stderr
        assert run.stderr.strip().count("\n") == 0


def test_an_empty_directory_is_not_a_bag(tmp_path):
    (tmp_path / "empty").mkdir()
    run = _report(tmp_path / "empty")
    assert run.returncode == 2
    assert run.stderr.strip() == f"ddpc.py report: no .mcap file in {tmp_path / 'empty'}: is it a rosbag2 bag in MCAP storage?"


def test_nodes_stay_on_this_host_unless_the_user_chose_otherwise():
    assert node_environment("rclpy", {})["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert node_environment("rclpy", {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})[
        "ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert node_environment("cyclonedds", {})["DDPC_RUNTIME"] == "cyclonedds"
