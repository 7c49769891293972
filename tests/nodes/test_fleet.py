"""ddpc.py fleet: namespaced loops in container processes, their diagnostics, and a worker restarted."""

import os
import signal
import threading
import time

import psutil
import pytest

from ddpc_experiment.results.table2 import scenario_for
from ddpc_experiment.stack.fleet import format_result, loop_scenarios, run_fleet


def test_loops_start_from_different_seeded_levels():
    scenarios = loop_scenarios(scenario_for("minls"), 3, spread=0.05, seed=1)
    levels = [s.initial_levels for s in scenarios]
    assert len(set(levels)) == 3 and all(0 <= h <= 0.05 for row in levels for h in row)
    assert loop_scenarios(scenario_for("minls"), 3, spread=0.05, seed=1)[2].initial_levels == levels[2]


@pytest.mark.slow
def test_a_fleet_runs_every_loop_and_restarts_a_killed_controller_worker(tmp_path):
    fleet = f"fleettest{os.getpid()}"
    killed = []

    def kill_a_controller_worker():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not killed:
            for proc in psutil.process_iter(["cmdline"]):
                cmdline = " ".join(proc.info["cmdline"] or [])
                if f"/{fleet}/loop0000/controller_node" in cmdline and "ddpc_experiment.stack.container" in cmdline:
                    time.sleep(8.0)  # into the run (a sample every 1 s)
                    os.kill(proc.pid, signal.SIGKILL)
                    killed.append(proc.pid)
                    break
            time.sleep(0.2)

    killer = threading.Thread(target=kill_a_controller_worker, daemon=True)
    killer.start()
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
    assert all(point[2] > 0 and point[3] > 0 for point in result.trace[1:])
    table = format_result(result)
    assert f"/{fleet}/loop0000" in table and "restarts 1" in table
