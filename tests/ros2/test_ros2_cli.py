"""ddpc bags and topics with the ROS 2 command line: ros2 bag info, ros2 bag play, ros2 topic echo."""

import subprocess
import sys
import time

from .ros2_env import CLI, env, require_rclpy, require_ros2_cli, run

rclpy = require_rclpy()


def test_ros2_bag_info_opens_a_ddpc_bag(paper_bag):
    require_ros2_cli()
    result = run(["ros2", "bag", "info", str(paper_bag)], timeout=60)
    assert result.returncode == 0, result.stderr
    assert "Messages:" in result.stdout and "2248" in result.stdout
    assert "mcap" in result.stdout and "/levels" in result.stdout


def test_ros2_bag_play_reaches_ddpc_echo(paper_bag):
    require_ros2_cli()
    echo = subprocess.Popen([*CLI, "echo", "levels", "--count", "5"], env=env("rclpy"), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    time.sleep(2.0)  # let the echo node join the graph before play starts (play does not wait for readers)
    play = subprocess.Popen(["ros2", "bag", "play", str(paper_bag), "--rate", "200"], env=env("rclpy"),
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
                             env=env("rclpy"))
    try:
        result = run(["ros2", "topic", "echo", "/levels", "--once"], timeout=60)
    finally:
        plant.terminate()
        plant.wait(timeout=30)
    assert result.returncode == 0, result.stderr
    assert "label: tank" in result.stdout and "data_offset: 2" in result.stdout
