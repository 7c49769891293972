"""ddpc.py run end to end: the bag read back by independent readers, report, plots."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from PIL import Image
from rosbags.highlevel import AnyReader

from ddpc_experiment.bags.report import load_run
from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.paper import scenario_for

ROOT = Path(__file__).resolve().parents[2]
CLI = [sys.executable, str(ROOT / "scripts" / "ddpc.py")]
TOPICS = {"/levels": 322, "/flows": 321, "/weights": 321, "/reference": 321, "/plant/diagnostics": 321,
          "/estimator/diagnostics": 321, "/controller/diagnostics": 321, "/setpoint": 0}
NUMBER = r"([0-9.]+e[-+][0-9]+)"


@pytest.fixture(scope="module")
def runs(tmp_path_factory, paper_run):
    base = tmp_path_factory.mktemp("runs")
    out = {"pc20": paper_run}
    for name, extra in (("pc20_h3", ["--controller", "mpc", "--np", "20", "--h3-max", "0.3"]),):
        bag = base / name
        run = subprocess.run([*CLI, "run", *extra, "--bag", str(bag)], capture_output=True, text=True, timeout=600)
        assert run.returncode == 0, run.stdout + run.stderr
        out[name] = (bag, run.stdout, run.stderr)
    return out


def test_live_metrics_equal_the_core(runs):
    _, stdout, stderr = runs["pc20"]
    u2, e2 = map(float, re.search(rf"Σu²/N = {NUMBER} .* Σe²/N = {NUMBER}", stdout).groups())
    _, core = simulate(scenario_for("mpc", 20))
    assert u2 == pytest.approx(core.u2, rel=1e-6) and e2 == pytest.approx(core.e2, rel=1e-6)
    assert "100 % (321/321 samples)" in stderr  # plain progress lines when not on a terminal


def test_bag_reads_back_with_rosbags(runs):
    bag, _, _ = runs["pc20"]
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert set(counts) == set(TOPICS) | {"/parameter_events"}  # the audit trail (issue 17)
        assert {c.msgtype for c in reader.connections} == {"std_msgs/msg/Float64MultiArray",
                                                           "rcl_interfaces/msg/ParameterEvent"}
        events = [c for c in reader.connections if c.topic == "/parameter_events"]
        declared = {p.name: p.value for _, _, raw in reader.messages(connections=events)
                    for event in [reader.deserialize(raw, "rcl_interfaces/msg/ParameterEvent")]
                    if event.node.endswith("/controller_node") for p in event.new_parameters}
        assert declared["horizon"].integer_value == 20 and declared["control_mode"].string_value == "auto"
        start = None
        seen = 0
        samples = {topic: set() for topic in TOPICS}
        arrays = [c for c in reader.connections if c.topic != "/parameter_events"]
        for connection, timestamp, raw in reader.messages(connections=arrays):
            msg = reader.deserialize(raw, connection.msgtype)
            sample, time_s = msg.data[0], msg.data[1]
            assert msg.layout.data_offset == 2
            start = timestamp - int(round(time_s * 1e9)) if start is None else start
            assert timestamp == start + int(round(time_s * 1e9))  # log time = start + t_k
            if connection.topic == "/weights":
                assert [d.label for d in msg.layout.dim] == ["output", "regressor"]
                assert len(msg.data) == 2 + 3 * 26
            samples[connection.topic].add(int(sample))
            seen += 1
        # every sample once; a lockstep re-send (logged by the nodes) would add a repeat, never lose one
        assert {topic: len(s) for topic, s in samples.items()} == TOPICS
        assert all(s == set(range(n)) for (topic, s), n in zip(samples.items(), TOPICS.values()))
        assert seen == sum(counts.values()) - counts["/parameter_events"] >= sum(TOPICS.values())


def test_bag_reads_back_with_mcap_and_the_ros2_decoder(runs):
    bag, _, _ = runs["pc20"]
    (mcap_file,) = bag.glob("*.mcap")
    with open(mcap_file, "rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary.statistics.message_count >= sum(TOPICS.values())
        assert {s.name for s in summary.schemas.values()} == {"std_msgs/msg/Float64MultiArray",
                                                              "rcl_interfaces/msg/ParameterEvent"}
        assert all(c.message_encoding == "cdr" and "offered_qos_profiles" in c.metadata
                   for c in summary.channels.values())
        assert reader.get_header().profile == "ros2"
        levels = [m for _, c, _, m in reader.iter_decoded_messages(topics=["/levels"])]
    np.testing.assert_allclose(levels[0].data[2:], [0.0, 0.0, 0.0])
    assert sorted(set(int(m.data[0]) for m in levels)) == list(range(322))
    assert [m.data[0] for m in levels] == sorted(m.data[0] for m in levels)  # in sample order


def test_report_recomputes_the_live_metrics_from_the_bag(runs):
    bag, stdout, _ = runs["pc20"]
    report = subprocess.run([*CLI, "report", str(bag)], capture_output=True, text=True, timeout=120, check=True)
    live = re.search(rf"Σu²/N = {NUMBER} m⁶/s², Σe²/N = {NUMBER}", stdout).groups()
    replay = re.search(rf"Σu²/N = {NUMBER} m⁶/s², Σe²/N = {NUMBER}", report.stdout).groups()
    assert live == replay
    metrics = load_run(bag).metrics
    _, core = simulate(scenario_for("mpc", 20))
    assert metrics.e2 == pytest.approx(core.e2, rel=1e-12)


def test_constrained_run_keeps_h3_under_its_bound(runs):
    metrics = load_run(runs["pc20_h3"][0]).metrics
    assert metrics.h3_max <= 0.305


def test_plot_draws_every_output_and_input_of_the_bags(runs, tmp_path):
    bags = [str(runs["pc20"][0]), str(runs["pc20_h3"][0])]
    run = subprocess.run([*CLI, "plot", *bags, "--out", str(tmp_path)], capture_output=True, text=True,
                         timeout=120, check=True)
    assert "runs.png" in run.stdout
    image = Image.open(tmp_path / "runs.png")
    assert image.size == (1100, 1100)  # 3 levels + 2 flows, 2.2 in each, 100 dpi
    assert image.info["Title"] == "pc20: MPC n_p=20 | pc20_h3: MPC n_p=20, h3 <= 0.3 m  (321, 321 samples, Ts = 5 s)"


def test_demo_figures_are_the_papers(runs, tmp_path):
    from ddpc_experiment.cli.runs import _paper_figures

    written = _paper_figures([load_run(runs[name][0]) for name in ("pc20", "pc20_h3")], tmp_path)
    assert [Path(path).name for path in written] == ["figure2.png", "figure3.png"]
    assert Image.open(tmp_path / "figure2.png").size == (1320, 770)
    assert Image.open(tmp_path / "figure3.png").size == (1320, 495)


def test_existing_bag_directory_is_refused(runs):
    bag, _, _ = runs["pc20"]
    run = subprocess.run([*CLI, "run", "--bag", str(bag)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 1 and "exists and is not empty" in run.stderr
