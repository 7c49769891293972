"""ddpc.py run when a node dies or the user presses Ctrl-C: reported, and nothing left running."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
from rosbags.highlevel import AnyReader

ROOT = Path(__file__).resolve().parents[2]
CLI = [sys.executable, str(ROOT / "scripts" / "ddpc.py")]


def _start(bag: Path) -> tuple[subprocess.Popen, dict]:
    run = subprocess.Popen([*CLI, "run", "--mode", "realtime", "--rate", "20", "--bag", str(bag)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    parent = psutil.Process(run.pid)
    deadline = time.monotonic() + 60
    nodes = {}
    while time.monotonic() < deadline and len(nodes) < 3:
        for child in parent.children():
            command = child.cmdline()  # the executable or module before the ROS arguments, which name nodes too
            program = command[:command.index("--ros-args")] if "--ros-args" in command else command
            for name in ("estimator_node", "controller_node", "plant_node"):
                if any(Path(part).name == name or part.endswith(f".{name}") for part in program):
                    nodes[name] = child
        time.sleep(0.2)
    assert len(nodes) == 3
    line = run.stderr.readline()  # a progress line per 10 %: the loop is running
    assert "10 %" in line, line
    return run, nodes


def test_a_node_that_dies_fails_the_run_and_everything_is_cleaned_up(tmp_path):
    run, nodes = _start(tmp_path / "bag")
    nodes["estimator_node"].send_signal(signal.SIGKILL)
    out, err = run.communicate(timeout=60)
    assert run.returncode == 1
    assert "estimator_node exited with status -9" in err
    assert not any(p.is_running() and p.status() != psutil.STATUS_ZOMBIE for p in nodes.values())
    with AnyReader([tmp_path / "bag"]) as reader:  # the bag of the run so far is closed and readable
        assert sum(c.msgcount for c in reader.connections) > 0


def test_ctrl_c_stops_every_node_closes_the_bag_and_exits_130(tmp_path):
    run, nodes = _start(tmp_path / "bag")
    run.send_signal(signal.SIGINT)
    out, err = run.communicate(timeout=60)
    assert run.returncode == 130, err
    assert "interrupted" in err
    for process in nodes.values():
        try:
            process.wait(timeout=10)
        except psutil.NoSuchProcess:
            pass
        assert not process.is_running() or process.status() == psutil.STATUS_ZOMBIE
    with AnyReader([tmp_path / "bag"]) as reader:
        assert sum(c.msgcount for c in reader.connections) > 0
