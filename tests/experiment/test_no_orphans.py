"""A failed ``ddpc.py run`` on the Cyclone runtime leaves no node process behind (tests/experiment/orphans.py)."""

import psutil
import pytest

from tests.experiment.orphans import failed_run_leaves_nothing


@pytest.mark.slow
def test_a_failed_run_under_ros2_run_leaves_no_node_behind(tmp_path):
    failed_run_leaves_nothing(tmp_path, "cyclonedds")


@pytest.mark.parametrize("child_ignores_sigint", [False, True])
def test_stopping_a_wrapper_stops_the_child_it_started(tmp_path, child_ignores_sigint):
    """processes.stop signals the process group: a wrapper that exits at SIGINT leaves no child (which
    here has no parent-death signal), and a child that ignores SIGINT is killed after the grace."""
    import os
    import sys
    import time

    from ddpc_experiment.stack import processes

    child = ("import signal, sys, time; "
             + ("signal.signal(signal.SIGINT, signal.SIG_IGN); " if child_ignores_sigint else "")
             + "print('child', flush=True); time.sleep(300)")
    wrapper = ("import os, signal, subprocess, sys; signal.signal(signal.SIGINT, lambda *_: os._exit(130)); "
               f"p = subprocess.Popen([sys.executable, '-c', {child!r}]); print(p.pid, flush=True); p.wait()")
    with open(tmp_path / "log", "w") as log:
        proc = processes.start([sys.executable, "-c", wrapper], log, dict(os.environ))
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and (tmp_path / "log").read_text().count("\n") < 2:
        time.sleep(0.05)
    child_pid = int((tmp_path / "log").read_text().split()[0])
    started = time.monotonic()
    processes.stop({"wrapper": proc}, grace=1.0)
    assert proc.returncode == 130
    assert not processes.group_alive(proc.pid)
    try:
        assert psutil.Process(child_pid).status() == psutil.STATUS_ZOMBIE  # dead, init has not reaped it yet
    except psutil.NoSuchProcess:
        pass
    assert (time.monotonic() - started >= 1.0) == child_ignores_sigint  # SIGKILL only after the grace
