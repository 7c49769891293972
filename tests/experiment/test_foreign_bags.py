"""Any rosbag2 bag of the ddpc topics is a first-class input of report and plot.

The bags here are written by rosbags' own rosbag2 writer (MCAP storage), as
``ros2 bag record`` writes them: no ddpc scenario record, log times = receive
times, other topics beside ours, and optionally a namespace.
"""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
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
            if channel.topic == "/parameter_events":
                continue  # a recorder that took only the ddpc topics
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


def test_a_bag_recorded_by_another_tool_gives_the_same_metrics(paper_bag, in_process_e2, tmp_path):
    _rewrite(paper_bag, tmp_path / "recorded")
    ours, theirs = _report(paper_bag), _report(tmp_path / "recorded")
    assert ours.returncode == 0 and theirs.returncode == 0, theirs.stderr
    assert _e2(theirs.stdout) == _e2(ours.stdout) == in_process_e2("mpc", 20)
    assert "no ddpc scenario in the bag: scenario paper (default), references from its reference topic" in theirs.stderr
    assert "no ddpc scenario" not in ours.stderr


def test_the_namespace_is_found_and_a_config_is_used(paper_bag, in_process_e2, tmp_path):
    _rewrite(paper_bag, tmp_path / "recorded", namespace="/tank7")
    config = ROOT / "scenarios" / "paper.yaml"
    run = _report(tmp_path / "recorded", "--config", config)
    assert run.returncode == 0, run.stderr
    assert _e2(run.stdout) == in_process_e2("mpc", 20)
    assert f"scenario {config}" in run.stderr


def test_a_config_longer_than_the_bag_reports_what_the_bag_holds(paper_bag, in_process_e2, tmp_path):
    """Issue 19, item 2: a bag is what it is; the config only fills in what the bag cannot say."""
    _rewrite(paper_bag, tmp_path / "recorded")
    longer = tmp_path / "longer.yaml"
    longer.write_text("duration: 3000.0\n", encoding="utf-8")
    run = _report(tmp_path / "recorded", "--config", longer)
    assert run.returncode == 0, run.stderr
    assert _e2(run.stdout) == in_process_e2("mpc", 20) and "N = 321" in run.stdout
    assert "321 samples (1605 s)" in run.stdout and "samples from the bag (321)" in run.stdout


def _cut(source: Path, target: Path, last_sample: int, drop_levels: int | None = None) -> None:
    """``source`` re-recorded up to ``last_sample`` (a run stopped there), optionally without one levels sample."""
    from ddpc_experiment.bags.bag import deserialize

    writer = Writer(target, version=9, storage_plugin=StoragePlugin.MCAP)
    connections = {}
    with writer, open(find_mcap(source), "rb") as handle:
        for _, channel, message in make_reader(handle).iter_messages(log_time_order=True):
            if channel.topic == "/parameter_events":
                continue  # not a Float64MultiArray (the run's audit trail)
            _, _, data = deserialize(message.data)
            sample = int(data[0])
            if sample > last_sample or (channel.topic == "/levels" and sample == drop_levels):
                continue
            if channel.topic not in connections:
                connections[channel.topic] = writer.add_connection(channel.topic, "std_msgs/msg/Float64MultiArray",
                                                                   typestore=TYPESTORE)
            writer.write(connections[channel.topic], message.log_time, message.data)


def test_a_run_stopped_early_is_reported_over_the_samples_it_holds(paper_bag, tmp_path):
    _cut(paper_bag, tmp_path / "stopped", 200)
    run = _report(tmp_path / "stopped")
    assert run.returncode == 0, run.stderr
    assert "N = 200" in run.stdout and "200 samples (1000 s)" in run.stdout
    _cut(paper_bag, tmp_path / "gap", 250, drop_levels=150)
    run = _report(tmp_path / "gap")
    assert run.returncode == 0, run.stderr
    assert "N = 149" in run.stdout and "levels missing from sample 150: reported up to there" in run.stdout


def test_the_law_of_a_recorded_bag_comes_from_its_diagnostics(in_process_e2, tmp_path):
    """Issue 19, item 1: a min-LS run recorded by another tool was labelled MPC n_p=20."""
    ours = tmp_path / "minls"
    run = subprocess.run([*CLI, "run", "--controller", "minls", "--bag", str(ours)], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stderr
    _rewrite(ours, tmp_path / "recorded")
    report = _report(tmp_path / "recorded")
    assert report.returncode == 0, report.stderr
    assert "[min-LS]" in report.stdout and _e2(report.stdout) == in_process_e2("minls", None)
    assert "law from controller/diagnostics" in report.stdout
    assert "horizon and soft bounds from paper (default) (the bag has no /parameter_events)" in report.stdout
    plot = subprocess.run([*CLI, "plot", str(tmp_path / "recorded"), "--out", str(tmp_path / "fig")],
                          capture_output=True, text=True, timeout=120)
    assert plot.returncode == 0, plot.stderr
    assert "recorded: min-LS" in _figure_title(tmp_path / "fig") and "321 samples, Ts = 5 s" in _figure_title(
        tmp_path / "fig")


def _figure_title(directory: Path) -> str:
    from PIL import Image

    return Image.open(directory / "runs.png").info["Title"]  # the figure's title, as PNG metadata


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
    assert node_environment({})["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert node_environment({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"


def _parameter_event(node: str, parameters: dict) -> bytes:
    """A /parameter_events message as rclpy publishes it when a node declares its parameters."""
    t = TYPESTORE.types
    kinds = {bool: (1, "bool_value"), int: (2, "integer_value"), float: (3, "double_value"), str: (4, "string_value")}
    entries = []
    for name, value in parameters.items():
        fields = dict(type=0, bool_value=False, integer_value=0, double_value=0.0, string_value="",
                      byte_array_value=np.zeros(0, np.uint8), bool_array_value=np.zeros(0, bool),
                      integer_array_value=np.zeros(0, np.int64), double_array_value=np.zeros(0),
                      string_array_value=[])
        if isinstance(value, (list, tuple)) and value and all(isinstance(v, str) for v in value):
            fields.update(type=9, string_array_value=list(value))
        elif isinstance(value, (list, tuple)):
            fields.update(type=8, double_array_value=np.asarray(value, dtype=float))
        else:
            kind, key = kinds[type(value)]
            fields.update(type=kind, **{key: value})
        entries.append(t["rcl_interfaces/msg/Parameter"](name=name, value=t["rcl_interfaces/msg/ParameterValue"](
            **fields)))
    stamp = t["builtin_interfaces/msg/Time"](sec=0, nanosec=0)
    event = t["rcl_interfaces/msg/ParameterEvent"](stamp=stamp, node=node, new_parameters=entries,
                                                   changed_parameters=[], deleted_parameters=[])
    return bytes(TYPESTORE.serialize_cdr(event, "rcl_interfaces/msg/ParameterEvent"))


def test_a_recorded_soft_bound_comes_from_the_controllers_parameter_events(tmp_path):
    """Issue 19, item 1: a run with an h3 soft bound (soft_bounds.h3.upper:=0.3) recorded with
    `ros2 bag record -a` was reported with h3 violation 0 (the default scenario has no bound)."""
    from ddpc_experiment.loop.node_parameters import node_parameters
    from ddpc_experiment.loop.paper import scenario_for

    ours = tmp_path / "bounded"
    run = subprocess.run([*CLI, "run", "--controller", "mpc", "--h3-max", "0.3", "--bag", str(ours)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    live = _e2(run.stdout)
    _rewrite(ours, tmp_path / "recorded")
    controller = node_parameters(scenario_for("mpc", 20, True))["controller"]
    writer_bag = tmp_path / "recorded_with_events"
    writer = Writer(writer_bag, version=9, storage_plugin=StoragePlugin.MCAP)
    with writer, open(find_mcap(tmp_path / "recorded"), "rb") as handle:
        events = writer.add_connection("/parameter_events", "rcl_interfaces/msg/ParameterEvent", typestore=TYPESTORE)
        writer.write(events, 1, _parameter_event("/controller_node", controller))
        connections = {}
        for _, channel, message in make_reader(handle).iter_messages(log_time_order=True):
            if channel.topic not in connections:
                kind = "rcl_interfaces/msg/Log" if channel.topic == "/rosout" else "std_msgs/msg/Float64MultiArray"
                connections[channel.topic] = writer.add_connection(channel.topic, kind, typestore=TYPESTORE)
            writer.write(connections[channel.topic], message.log_time, message.data)
    report = _report(writer_bag)
    assert report.returncode == 0, report.stderr
    assert "[MPC n_p=20, h3 <= 0.3 m]" in report.stdout and _e2(report.stdout) == live
    assert "controller settings (law, horizon, soft bounds, weights) from the controller's /parameter_events" \
        in report.stdout
    assert re.search(r"max h3 = 0\.30\d\d m, h3 violation = 0\.000\d m", report.stdout), report.stdout
