"""A node process that finished its run ends at once, and ends the same way every time.

On the Cyclone runtime a finished node process could hang at exit for ever ("plant_node still running 30 s
after the last sample", issue 31): the interpreter's finalization deleted DDS entities whose threads it had
already ended. On rclpy the context is shut down at exit (rclpy.try_shutdown, registered by ros.init) before
finalization. Twenty short runs in a row, each must have exited within 10 s of logging that it finished.
"""

import subprocess
import sys
import time

RUNS = 20
ARGS = ["--ros-args", "-p", "mode:=realtime", "-p", "rate:=100.0", "-p", "samples:=3", "-p",
        "wait_for_subscribers:=0", "-p", "start_delay:=0.0", "-r", "__ns:=/exit_probe"]


def test_a_finished_node_process_exits_within_seconds_every_time():
    waits = []
    for _ in range(RUNS):
        node = subprocess.Popen([sys.executable, "-m", "ddpc_plant.plant_node", *ARGS], stderr=subprocess.PIPE,
                                text=True)
        finished_at = None
        for line in node.stderr:
            if "finished: 3 samples" in line:
                finished_at = time.monotonic()
                break
        assert finished_at is not None, "the node never said it finished"
        code = node.wait(timeout=10.0)  # a hang at exit fails here
        node.stderr.close()
        waits.append(time.monotonic() - finished_at)
        assert code == 0
    assert max(waits) < 10.0, waits
