"""A node stopped by its operator (Ctrl-C, SIGTERM) exits 0 and says "stopped" (issue 19, item 7), its last line
also on /rosout."""

import os
import signal
import subprocess
import sys
import time


def stop_a_running_plant(namespace: str, number: int, ready=None) -> tuple[int, str]:
    """(exit status, stderr) of a realtime plant node stopped with signal ``number`` after it started (and
    once ``ready()`` is true, if given: a listener matched it, within 30 s)."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    node = subprocess.Popen([sys.executable, "-m", "ddpc_plant.plant_node", "--ros-args", "-p", "mode:=realtime",
                             "-p", "rate:=50.0", "-p", "samples:=0", "-p", "wait_for_subscribers:=0",
                             "-p", "start_delay:=0.0", "-r", f"__ns:={namespace}"], env=env,
                            stderr=subprocess.PIPE, text=True)
    started = time.monotonic()
    while ready is not None and not ready() and time.monotonic() - started < 30.0:
        time.sleep(0.05)
    time.sleep(max(0.0, started + 3.0 - time.monotonic()))  # started, and some samples in
    node.send_signal(number)
    _, err = node.communicate(timeout=30)
    return node.returncode, err


def assert_stopped_quietly(code: int, err: str, number: int) -> None:
    name = signal.Signals(number).name
    assert code == 0, err
    last = [line for line in err.splitlines() if "plant_node" in line][-1]
    assert f"stopped ({name}):" in last and "samples" in last, last
    assert "finished" not in err and "Traceback" not in err and "Failed to publish log message" not in err, err
