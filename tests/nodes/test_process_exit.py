"""A Cyclone-runtime process ends: no Cyclone thread is left when the interpreter starts finalizing.

A node process that had finished its run could hang at exit for ever (seen under load in ``ddpc.py run`` and
the fleet: "controller_node still running 30 s after the last sample", "plant_node ..."). The interpreter's
finalization deleted the DDS entities still referenced (the process's /diagnostics writer, ros_discovery_info's
endpoints, the participant); each deletion waits for Cyclone's gc thread, and finalization had ended that
thread when it took the GIL in cyclonedds-python's sertype_free (PyGILState_Ensure -> take_gil ->
PyThread_exit_thread). The runtime now deletes its participant and domain at exit, before finalization: their
threads are joined, so there is none left for finalization to end and nothing left to wait for.
"""

import subprocess
import sys
from pathlib import Path

import pytest

CYCLONE_THREADS = ("gc", "tev", "lease", "sendq")  # and dq.*, recv*, xmit.* (Cyclone DDS 11's thread names)

PROBE = """
import atexit, os, sys

def thread_names():
    return sorted(open(f"/proc/self/task/{tid}/comm").read().strip() for tid in os.listdir("/proc/self/task"))

# registered before the runtime's own exit handler, so it runs after it: what the finalization will find
atexit.register(lambda: print("at finalization:", ",".join(thread_names()), flush=True))

from ddpc_common.runtime.cyclone_runtime import CycloneNodeContext
from ddpc_common.runtime.parameter_services import DictParameterStore
from ddpc_common.parameters import ParameterSpec
from ddpc_plant.plant_node import main

# a node serving parameters (the process's /parameter_events writer), then a plant that runs and finishes
server = CycloneNodeContext("exit_probe", "/exit_probe", {"gain": 1.0})
server.serve_parameters(DictParameterStore([ParameterSpec("gain", 1.0, "a gain", live=True)], {"gain": 1.0}))
code = main(["--ros-args", "-p", "mode:=realtime", "-p", "rate:=100.0", "-p", "samples:=3",
             "-p", "wait_for_subscribers:=0", "-p", "start_delay:=0.0", "-r", "__ns:=/exit_probe"])
print("after the run:", ",".join(thread_names()), flush=True)
sys.exit(code)
"""


def _cyclone(names: list[str]) -> list[str]:
    return [name for name in names if name in CYCLONE_THREADS or name.startswith(("dq.", "recv", "xmit."))]


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads the process's threads from /proc")
def test_no_cyclone_thread_is_left_when_the_interpreter_finalizes():
    run = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    lines = dict(line.split(": ", 1) for line in run.stdout.splitlines() if ": " in line)
    during = lines["after the run"].split(",")
    assert "gc" in _cyclone(during), during  # the probe sees Cyclone's threads while the participant exists
    assert _cyclone(lines["at finalization"].split(",")) == [], run.stdout
    assert "finished: 3 samples" in run.stderr
