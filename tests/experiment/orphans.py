"""A failed ``ddpc.py run`` leaves no node process behind (issue 15).

``ros2 run`` is a wrapper whose child is the node. Where no ROS 2 is sourced (PyPI's rclpy), a fake ``ros2`` on PATH starts the node the
same way (a child it waits for) and, like a wrapper that dies first, exits at once on SIGINT: stopping only
the process started left the node running. On a sourced ROS 2 the real ``ros2 run`` is used.
"""

import os
import shutil
import stat
import subprocess
import sys
import time
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parents[2]

FAKE_ROS2 = f"""#!{sys.executable}
import os, signal, subprocess, sys
# ros2 run PACKAGE EXECUTABLE ARGS...: the node as a child, as ros2run does; gone at the first SIGINT
_, verb, package, executable, *args = sys.argv
signal.signal(signal.SIGINT, lambda *_: os._exit(130))
sys.exit(subprocess.call([sys.executable, "-m", f"{{package}}.{{executable}}", *args]))
"""


def fake_ros2(directory: Path) -> Path:
    path = directory / "ros2"
    path.write_text(FAKE_ROS2, encoding="utf-8")
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return directory


def nodes_of(namespace: str) -> list[psutil.Process]:
    found = []
    for proc in psutil.process_iter(["cmdline"]):
        try:
            if f"__ns:={namespace}" in (proc.info["cmdline"] or []):
                found.append(proc)
        except psutil.Error:
            pass
    return found


def _wrapper(proc: psutil.Process) -> bool:
    """A ``ros2 run`` process (``python3 .../ros2 run ...``), not the node it started."""
    return os.path.basename((proc.cmdline() + ["", ""])[1]) == "ros2"


def failed_run_leaves_nothing(tmp_path: Path) -> None:
    """``ddpc.py run`` (on rclpy under ``ros2 run`` wrappers); the plant node SIGKILLed once the loop runs."""
    namespace = f"/orphans{os.getpid()}"
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    if not (shutil.which("ros2") and os.environ.get("ROS_DISTRO")):  # no ROS 2 sourced: the fake ros2 run
        env.update(PATH=f"{fake_ros2(tmp_path)}{os.pathsep}{os.environ['PATH']}", ROS_DISTRO="fake")
    run = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "ddpc.py"), "run", "--controller", "minls",
                            "--mode", "realtime", "--rate", "20", "--namespace", namespace,
                            "--bag", str(tmp_path / "bag")], env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    plant = None
    while time.monotonic() < deadline and plant is None:
        log = tmp_path / "bag" / "plant_node.log"
        started = [p for p in nodes_of(namespace) if not _wrapper(p) and any(
            part.endswith(("ddpc_plant.plant_node", "/plant_node")) for part in p.cmdline()[1:3])]
        if started and log.exists() and "started on" in log.read_text(encoding="utf-8"):
            plant = started[0]
        time.sleep(0.2)
    assert plant is not None, "the plant node did not start"
    wrappers = [p for p in nodes_of(namespace) if _wrapper(p)]
    # each node under its ros2 run wrapper (the fake one where no ROS 2 is sourced)
    assert len(wrappers) == 3
    time.sleep(2.0)  # the loop runs
    plant.kill()
    out, err = run.communicate(timeout=120)
    assert run.returncode == 1, out + err
    assert "plant_node exited with status" in err
    time.sleep(0.5)
    left = [" ".join(p.cmdline()) for p in nodes_of(namespace) if p.is_running() and p.status() != "zombie"]
    assert left == [], f"left running after the failed run: {left}"
