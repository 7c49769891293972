"""A node process that finished its run ends at once, and ends the same way every time.

On the Cyclone runtime a finished node process could hang at exit for ever ("plant_node still running 30 s
after the last sample", issue 31): the interpreter's finalization deleted DDS entities whose threads it had
already ended. On rclpy the context is shut down at exit (rclpy.try_shutdown, registered by ros.init) before
finalization. Twenty short runs in a row, each must have exited within 10 s of logging that it finished.
A node that still does not exit is named by its run, stopped, and its last lines quoted; started by a run,
it writes its threads' stacks to its log when its exit hangs.
"""

import os
import subprocess
import sys
import time

import pytest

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


WAITER = """
import signal, sys, time
def stop(*_):
    print("[INFO] [waiter]: stopped (SIGINT): 12 samples, waiting for flows 11", flush=True)
    sys.exit(0)
signal.signal(signal.SIGINT, stop)
print("[INFO] [waiter]: started", flush=True)
time.sleep(60)
"""


def test_a_run_names_the_nodes_that_did_not_exit_stops_them_and_quotes_what_they_logged(tmp_path):
    from ddpc_experiment.errors import RunError
    from ddpc_experiment.stack import orchestrator, processes

    logs = {name: open(tmp_path / f"{name}.log", "w", encoding="utf-8") for name in ("done", "waiter")}
    procs = {"done": processes.start([sys.executable, "-c", "pass"], logs["done"], {}),
             "waiter": processes.start([sys.executable, "-c", WAITER], logs["waiter"], {})}
    try:
        with pytest.raises(RunError) as raised:
            orchestrator._wait(procs, logs, 2.0, "the last sample was recorded", lambda: time.sleep(0.05))
    finally:
        processes.stop(procs)
        for handle in logs.values():
            handle.close()
    text = str(raised.value)
    assert text.startswith("waiter still running 2 s after the last sample was recorded"), text
    assert "stopped (SIGINT): 12 samples, waiting for flows 11" in text and "done" not in text.split(";")[0]
    assert procs["waiter"].poll() == 0  # stopped in order by the SIGINT


HANGING_EXIT = """
import sys, time
from ddpc_common import node_main, ros
from ddpc_plant.plant_node import PlantNode
node_main.EXIT_REPORT = 0.2
ros.NodeExecutor.shutdown = lambda self: time.sleep(2.0)  # an exit that hangs
sys.exit(node_main.run_node(PlantNode, sys.argv[1:]))
"""


def test_a_node_started_by_a_run_whose_exit_hangs_writes_its_threads_stacks_to_its_log():
    node = subprocess.run([sys.executable, "-c", HANGING_EXIT, *ARGS], capture_output=True, text=True, timeout=60,
                          env={**os.environ, "DDPC_EXIT_WITH_PARENT": str(os.getpid())})
    assert node.returncode == 0 and "finished: 3 samples" in node.stderr, node.stderr
    assert "Timeout (0:00:00.200000)!" in node.stderr and "in <lambda>" in node.stderr, node.stderr
    alone = subprocess.run([sys.executable, "-c", HANGING_EXIT, *ARGS], capture_output=True, text=True, timeout=60,
                           env={k: v for k, v in os.environ.items() if k != "DDPC_EXIT_WITH_PARENT"})
    assert alone.returncode == 0 and "Timeout" not in alone.stderr  # started by hand: nobody waits for it
