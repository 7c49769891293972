"""Node processes started by ``ddpc.py run`` and ``ddpc.py fleet``, and how they are stopped.

Each process starts in a session of its own, so a terminal's Ctrl-C reaches only the parent, which then
stops the nodes in order. Stopping signals the whole process group, not only the process started: under
``ros2 run`` that process is a wrapper and the node is its child, and a wrapper that exits leaves the node
running (issue 15). Each child also gets ``DDPC_EXIT_WITH_PARENT=<this process's PID>``, with which the
node and container executables stop when this process is gone (:func:`ddpc_common.node_main.exit_with_parent`),
so a parent killed with SIGKILL leaves nothing behind either.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time

import psutil

EXIT_WITH_PARENT = "DDPC_EXIT_WITH_PARENT"
KILL_WAIT = 5.0  # s for SIGKILLed processes to be gone


def start(command: list[str], log, env: dict) -> subprocess.Popen:
    """``command`` in a new session (its own process group), output into the open file ``log``."""
    return subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                            env={**env, EXIT_WITH_PARENT: str(os.getpid())})


def start_logged(commands: dict[str, list[str]], log_dir, env: dict | None = None) -> dict[str, subprocess.Popen]:
    """Each of ``commands`` (name -> command) as :func:`start` starts it, its output into ``log_dir/<name>.log``;
    ``env``: this process's environment by default."""
    started = {}
    for name, command in commands.items():
        with open(os.path.join(log_dir, f"{name}.log"), "w", encoding="utf-8") as log:
            started[name] = start(command, log, dict(os.environ if env is None else env))
    return started


def group_alive(pgid: int) -> bool:
    """True while a process of group ``pgid`` runs. Zombies do not count: an orphan's is reaped by init
    when init gets to it (seconds, on some hosts), long after it stopped running."""
    for proc in psutil.process_iter(["status"]):
        try:
            if proc.info["status"] != psutil.STATUS_ZOMBIE and os.getpgid(proc.pid) == pgid:
                return True
        except (ProcessLookupError, psutil.Error):
            continue
    return False


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def stop(procs: dict[str, subprocess.Popen], grace: float = 5.0) -> None:
    """SIGINT to every process group still alive, then SIGKILL to the groups alive after ``grace`` s.

    A group is the process started and everything it started (``ros2 run`` and its node). Returns once
    every process started has been waited for and every group is gone (or SIGKILLed)."""
    groups = {name: proc.pid for name, proc in procs.items()}  # start(): each process leads its own group
    for name, pgid in groups.items():
        if group_alive(pgid):
            _signal_group(pgid, signal.SIGINT)
    deadline = time.monotonic() + grace
    for name, proc in procs.items():
        try:
            proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
    while time.monotonic() < deadline and any(group_alive(pgid) for pgid in groups.values()):
        time.sleep(0.05)
    for pgid in groups.values():
        if group_alive(pgid):
            _signal_group(pgid, signal.SIGKILL)
    for proc in procs.values():
        if proc.poll() is None:
            proc.wait()
    deadline = time.monotonic() + KILL_WAIT  # SIGKILL is delivered asynchronously
    while time.monotonic() < deadline and any(group_alive(pgid) for pgid in groups.values()):
        time.sleep(0.02)
