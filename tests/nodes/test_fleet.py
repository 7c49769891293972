"""ddpc.py fleet: namespaced loops in container processes, their diagnostics, and a worker restarted."""

import os
import signal
import threading
import time

import psutil
import pytest

from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.stack.fleet import format_result, loop_scenarios, run_fleet, worker_pool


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
    # every plant stepped every sample
    assert [s.samples for s in result.stats] == [result.samples] * 4, [(s.namespace, s.unseen) for s in result.stats]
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


def test_workers_host_one_kind_or_whole_loops_and_a_wrong_group_is_named(tmp_path):
    names = {kind: [f"/f/loop{i}/{kind}_node" for i in range(3)] for kind in ("plant", "estimator", "controller")}
    by_kind = worker_pool(names, 2, "kind", tmp_path / "p.yaml", {}, tmp_path)
    assert [(w.kind, w.loops) for w in by_kind] == [(k, loops) for k in ("plant", "estimator", "controller")
                                                    for loops in ([0, 1], [2])]
    by_loop = worker_pool(names, 2, "loop", tmp_path / "p.yaml", {}, tmp_path)
    assert [(w.kind, w.loops) for w in by_loop] == [("loop", [0, 1]), ("loop", [2])]
    assert by_loop[1].names == ["/f/loop2/plant_node", "/f/loop2/estimator_node", "/f/loop2/controller_node"]
    with pytest.raises(ValueError, match="'node' is invalid: valid is one of kind, loop"):
        worker_pool(names, 2, "node", tmp_path / "p.yaml", {}, tmp_path)
    with pytest.raises(ValueError, match="prefixes per node kind are invalid with group 'loop'"):
        worker_pool(names, 2, "loop", tmp_path / "p.yaml", {"plant": ["ssh", "host"]}, tmp_path)


@pytest.mark.slow
def test_workers_of_whole_loops_run_them_and_a_dead_one_stops_its_loops_only(tmp_path):
    fleet = f"fleetloops{os.getpid()}"
    killer, killed = _kill_worker_later(fleet, "plant_node", 6.0)  # the worker of loops 0 and 1
    lines = []
    result = run_fleet(scenario_for("minls"), 4, str(tmp_path), workers=2, rate=5.0, duration=20.0, record=(3,),
                       fleet=fleet, report=lines.append, report_every=2.0, group="loop")
    killer.join(timeout=1)
    assert killed, "the worker of loop 0 was not found"
    assert [w.kind for w in result.workers] == ["loop", "loop"] and sum(w.restarts for w in result.workers) == 0
    assert [s.failed for s in result.stats] == ["loop worker exited with -9"] * 2 + [""] * 2
    assert [s.samples for s in result.stats[2:]] == [result.samples] * 2, [s.unseen for s in result.stats[2:]]
    assert result.stats[3].e2 is not None and 0 < result.stats[3].e2 < 0.1  # the recorded loop
    assert "[ddpc_container] 6 nodes on rclpy" in result.workers[1].log.read_text()
    assert not _fleet_workers(fleet)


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
    assert [s.samples for s in result.stats[2:]] == [result.samples] * 2, [s.unseen for s in result.stats[2:]]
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


@pytest.mark.slow
def test_a_worker_stalled_at_the_end_of_the_run_gets_the_last_messages_and_the_fleet_finishes(tmp_path):
    """Issue 31, item 5: a fleet that did not finish within duration + grace, now and then, on a loaded machine.
    A worker starved of CPU at the end of the run (here: SIGSTOP for 5 s, then SIGCONT) did not acknowledge the
    other workers' last messages; their finished nodes gave up waiting after 1 s and their processes exited
    with those messages, and the stalled controllers waited for the last weights for ever. A finished node now
    waits for its readers as long as DDS takes to tell a dead reader from a slow one (ros.NodeExecutor.LINGER).
    With 1 s this ran into the fleet's time-out in 3 runs of 3 here; with the change it finished in 3 of 3."""
    fleet = f"fleetstall{os.getpid()}"
    duration, stall = 20.0, 5.0
    stopped = []

    def stop_then_continue():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not stopped:
            for proc in _fleet_workers(fleet):
                if f"/{fleet}/loop0000/controller_node" in " ".join(proc.cmdline()):
                    time.sleep(duration + 2.5)  # start-up, then the last samples of the run
                    proc.send_signal(signal.SIGSTOP)
                    time.sleep(stall)
                    proc.send_signal(signal.SIGCONT)
                    stopped.append(proc.pid)
                    break
            time.sleep(0.1)

    staller = threading.Thread(target=stop_then_continue, daemon=True)
    staller.start()
    result = run_fleet(scenario_for("minls"), 4, str(tmp_path), rate=5.0, duration=duration, fleet=fleet)
    staller.join(timeout=1)
    assert stopped, "the controller worker was not found"
    assert not any(s.failed for s in result.stats) and all(w.code == 0 for w in result.workers)
    assert result.wall < duration + 60.0  # every controller got its last weights, and every worker ended
