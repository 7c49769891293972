"""ddpc bags and topics with the ROS 2 command line: ros2 bag info, ros2 bag play, ros2 topic echo."""

import subprocess
import sys
import time

from .ros2_env import CLI, env, require_ros2_cli, run


def test_ros2_bag_info_opens_a_ddpc_bag(paper_bag):
    require_ros2_cli()
    result = run(["ros2", "bag", "info", str(paper_bag)], timeout=60)
    assert result.returncode == 0, result.stderr
    from mcap.reader import make_reader

    from ddpc_experiment.bags.bag import find_mcap

    with open(find_mcap(paper_bag), "rb") as handle:
        total = make_reader(handle).get_summary().statistics.message_count  # 2248 of the loop + /parameter_events
    assert total > 2248 and "Messages:" in result.stdout and str(total) in result.stdout
    assert "mcap" in result.stdout and "/levels" in result.stdout
    assert "/parameter_events" in result.stdout and "rcl_interfaces/msg/ParameterEvent" in result.stdout


def test_ros2_bag_play_reaches_ddpc_echo(paper_bag):
    require_ros2_cli()
    echo = subprocess.Popen([*CLI, "echo", "levels", "--count", "5"], env=env(), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    time.sleep(2.0)  # let the echo node join the graph before play starts (play does not wait for readers)
    play = subprocess.Popen(["ros2", "bag", "play", str(paper_bag), "--rate", "200"], env=env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    try:
        output, _ = echo.communicate(timeout=120)
    finally:
        play.terminate()
        play.wait(timeout=30)
    assert echo.returncode == 0, output
    assert output.count("sample ") == 5 and "[tank:3]" in output


def test_ros2_topic_echo_sees_a_plant_node(tmp_path):
    require_ros2_cli()
    plant = subprocess.Popen([sys.executable, "-m", "ddpc_plant.plant_node", "--ros-args", "-p", "mode:=realtime",
                              "-p", "rate:=50.0", "-p", "wait_for_subscribers:=1", "-p", "samples:=200"],
                             env=env())
    try:
        result = run(["ros2", "topic", "echo", "/levels", "--once"], timeout=60)
    finally:
        plant.terminate()
        plant.wait(timeout=30)
    assert result.returncode == 0, result.stderr
    assert "label: tank" in result.stdout and "data_offset: 2" in result.stdout


def test_ros2_bag_record_of_a_run_is_reported_with_its_own_law_and_settings(tmp_path):
    """Issue 19, item 1: what `ros2 bag record -a` holds of a min-LS run (its /parameter_events included)
    is reported as min-LS with the live figure, the settings taken from the bag."""
    import re

    require_ros2_cli()
    bag = tmp_path / "recorded"
    recorder = subprocess.Popen(["ros2", "bag", "record", "-s", "mcap", "-o", str(bag), "-a"], env=env(),
                                stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    try:
        time.sleep(3.0)  # the recorder subscribes to every topic as it appears
        live = run([*CLI, "run", "--controller", "minls", "--mode", "realtime", "--rate", "50", "--bag",
                    str(tmp_path / "ddpc")], timeout=300)
        assert live.returncode == 0, live.stderr
        time.sleep(1.0)
    finally:
        recorder.send_signal(2)
        recorder.wait(timeout=30)
    report = run([*CLI, "report", str(bag)], timeout=120)
    assert report.returncode == 0, report.stderr
    e2 = re.search(r"Σe²/N = ([0-9.e+-]+)", live.stdout).group(1)
    assert "[min-LS]: Σu²/N" in report.stdout and f"Σe²/N = {e2}" in report.stdout
    assert "controller settings (law, horizon, soft bounds, weights) from the controller's /parameter_events" \
        in report.stdout


def test_ros2_param_dump_of_a_controller_loads_back(tmp_path):
    """Issue 19, item 5: `ros2 param dump` then `--params-file` stopped the controller (output_weights = None)."""
    require_ros2_cli()
    first = subprocess.Popen([sys.executable, "-m", "ddpc_controller.controller_node", "--ros-args", "-r",
                              "__ns:=/dump_probe", "-p", "horizon:=12"], env=env(),
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(3.0)
        dump = run(["ros2", "param", "dump", "/dump_probe/controller_node", "--no-daemon"], timeout=60)
        assert dump.returncode == 0, dump.stderr
        described = run(["ros2", "param", "describe", "/dump_probe/controller_node", "output_weights",
                         "reference_initial", "--no-daemon"], timeout=60)
    finally:
        first.terminate()
        first.wait(timeout=30)
    assert described.stdout.count("Type: double array") == 2, described.stdout
    path = tmp_path / "dump.yaml"
    path.write_text(dump.stdout, encoding="utf-8")
    second = subprocess.Popen([sys.executable, "-m", "ddpc_controller.controller_node", "--ros-args", "-r",
                               "__ns:=/dump_probe", "--params-file", str(path)], env=env(),
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    time.sleep(3.0)
    still_running = second.poll() is None
    second.terminate()
    output, _ = second.communicate(timeout=30)
    assert still_running and "invalid parameter" not in output, output
    assert "MPC (eq. 32), n_p = 12" in output  # the dumped horizon is the one in force
