"""ddpc.py fleet: namespaced loops in container processes, their diagnostics, and a worker restarted."""

import os
import signal
import threading
import time

import psutil
import pytest

from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.stack.fleet import format_result, loop_scenarios, run_fleet


def _kill_worker_later(fleet: str, kind: str, delay: float):
    """(thread, pids killed): SIGKILL the container worker of loop 0's ``kind`` ``delay`` s after it appears."""
    killed = []

    def kill():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not killed:
            for proc in _fleet_workers(fleet):
                if f"/{fleet}/loop0000/{kind}" in " ".join(proc.cmdline()):
                    time.sleep(delay)
                    os.kill(proc.pid, signal.SIGKILL)
                    killed.append(proc.pid)
                    break
            time.sleep(0.2)

    killer = threading.Thread(target=kill, daemon=True)
    killer.start()
    return killer, killed


def _fleet_workers(fleet: str) -> list[psutil.Process]:
    found = []
    for proc in psutil.process_iter(["cmdline"]):
        cmdline = " ".join(proc.info["cmdline"] or [])
        if f"/{fleet}/" in cmdline and "ddpc_experiment.stack.container" in cmdline:
            found.append(proc)
    return found


def test_loops_start_from_different_seeded_levels():
    scenarios = loop_scenarios(scenario_for("minls"), 3, spread=0.05, seed=1)
    levels = [s.initial_levels for s in scenarios]
    assert len(set(levels)) == 3 and all(0 <= h <= 0.05 for row in levels for h in row)
    assert loop_scenarios(scenario_for("minls"), 3, spread=0.05, seed=1)[2].initial_levels == levels[2]


@pytest.mark.slow
def test_a_fleet_runs_every_loop_and_restarts_a_killed_controller_worker(tmp_path):
    fleet = f"fleettest{os.getpid()}"
    killer, killed = _kill_worker_later(fleet, "controller_node", 8.0)  # into the run (a sample every 1 s)
    lines = []
    result = run_fleet(scenario_for("minls"), 4, str(tmp_path), workers=2, rate=5.0, duration=30.0, record=(3,),
                       fleet=fleet, report=lines.append, report_every=2.0)
    killer.join(timeout=1)
    assert killed, "the controller worker was not found"
    assert sum(w.restarts for w in result.workers if w.kind == "controller") == 1
    assert any("controller worker (2 loops) exited with -9: restarted" in line for line in lines)
    assert [s.samples for s in result.stats] == [result.samples] * 4  # every plant stepped every sample
    assert not any(s.failed for s in result.stats)
    # loops 0, 1 share the killed worker; 2, 3 are the other worker's and go on untouched
    assert result.stats[3].e2 is not None and 0 < result.stats[3].e2 < 0.1  # the recorded loop
    assert result.stats[2].late == 0 and result.stats[3].late == 0
    restarted = next(w for w in result.workers if w.kind == "controller" and w.restarts)
    assert restarted.loops == [0, 1] and restarted.log.read_text().count("[ddpc_container] 2 nodes") == 2
    samples_seen = [point[1] for point in result.trace]  # the reports' trace: loop-samples, CPU, memory
    assert len(result.trace) >= 10 and samples_seen == sorted(samples_seen) and samples_seen[-1] > 0
    assert all(point[2] > 0 and point[3] > 0 for point in result.trace[1:]), result.trace
    table = format_result(result)
    assert f"/{fleet}/loop0000" in table and "restarts 1" in table


@pytest.mark.slow
def test_a_dead_plant_worker_stops_its_loops_and_the_fleet_ends_without_waiting(tmp_path):
    """Issue 15: the estimators and controllers of a dead plant worker's loops waited for levels until the
    fleet's time-out (duration + 120 s). Now they are stopped at once, and the fleet ends with the others."""
    fleet = f"fleetplant{os.getpid()}"
    killer, killed = _kill_worker_later(fleet, "plant_node", 4.0)
    lines = []
    duration = 20.0
    result = run_fleet(scenario_for("minls"), 4, str(tmp_path), workers=2, rate=5.0, duration=duration,
                       fleet=fleet, report=lines.append, report_every=2.0)
    killer.join(timeout=1)
    assert killed, "the plant worker was not found"
    assert [bool(s.failed) for s in result.stats] == [True, True, False, False]
    assert result.stats[0].failed == "plant worker exited with -9"
    stopped = sorted(w.kind for w in result.workers if w.stopped)
    assert stopped == ["controller", "estimator"] and all(w.loops == [0, 1] for w in result.workers if w.stopped)
    assert sum("stopped: none of its loops can finish" in line for line in lines) == 2
    assert sum(w.restarts for w in result.workers) == 0
    assert [s.samples for s in result.stats[2:]] == [result.samples] * 2
    assert result.wall < duration + 30.0  # ended with the healthy loops, not at duration + 120 s
    assert not _fleet_workers(fleet)


@pytest.mark.slow
def test_a_killed_fleet_leaves_no_container_behind(tmp_path):
    """The fleet's parent dies by SIGKILL (no chance to stop anything): its containers follow it
    (DDPC_EXIT_WITH_PARENT, the parent-death signal)."""
    import subprocess
    import sys

    fleet = f"fleetkill{os.getpid()}"
    code = ("import sys; from ddpc_experiment.loop.paper import scenario_for; "
            "from ddpc_experiment.stack.fleet import run_fleet; "
            f"run_fleet(scenario_for('minls'), 2, sys.argv[1], rate=5.0, duration=60.0, fleet={fleet!r})")
    parent = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)])
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(_fleet_workers(fleet)) < 3:
        time.sleep(0.2)
    workers = _fleet_workers(fleet)
    assert len(workers) == 3, "the fleet's three workers did not start"
    parent.kill()
    parent.wait()
    gone, alive = psutil.wait_procs(workers, timeout=30)
    assert not alive, [p.cmdline() for p in alive]
