"""The benchmark runs and reports every figure: each exists and is a finite number. No timing is
asserted here (timings belong to `make bench`, not to tests that flake on a loaded machine)."""

import json
import math
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
STATS = ("median_us", "p99_us")


def _numbers(value, where=""):
    """Every number in a nested JSON value, with where it sits."""
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _numbers(item, f"{where}.{key}")
    elif isinstance(value, list):
        for index, item in enumerate(value):
            yield from _numbers(item, f"{where}[{index}]")
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        yield where, value


def test_bench_quick_writes_every_figure(tmp_path):
    out = tmp_path / "bench.json"
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "ddpc.py"), "bench", "--quick", "--out", str(out),
                          "--soak-samples", "300"], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    result = json.loads(out.read_text())
    bad = [(where, value) for where, value in _numbers(result) if not math.isfinite(value)]
    assert not bad, bad
    assert result["machine"]["cpus"] >= 1 and result["machine"]["python"].count(".") == 2
    assert [(row["r"], row["n_y"], row["n"]) for row in result["estimator"]][0] == (3, 5, 26)
    for row in result["estimator"]:
        assert all(key in row[name] for name in ("fast", "full") for key in STATS) and "speedup" in row
    assert [(row["law"], row["np"]) for row in result["control_cycle"]] == [("minls", None), ("mpc", 5), ("mpc", 20)]
    for row in result["control_cycle"][1:]:
        for key in ("realization", "build", "solve", "total", "osqp_update", "osqp_from_scratch", "daqp"):
            assert all(stat in row[key] for stat in STATS), (row["np"], key)
        assert set(row["first_move_gap_vs_daqp"]) == {"median", "max"}
        assert set(row["solver_failures"]) == {"product", "osqp_update", "osqp_from_scratch", "daqp"}
    assert [(row["backend"], row["preview"]) for row in result["constrained_cycle"]] == [
        ("osqp", False), ("daqp", False), ("osqp", True), ("daqp", True)]
    for row in result["constrained_cycle"]:
        assert all(stat in row[key] for key in ("total", "solve") for stat in STATS)
        assert row["h3_max"] <= 0.302 and sum(row["statuses"].values()) == 300
    stack = result["stack"]
    assert stack["samples"] == 321
    for key in ("plain_loop", "one_process", "three_processes"):
        assert {"wall_s", "samples_per_s", "faster_than_real_time"} <= set(stack[key])
    assert set(stack["peak_rss_mb"]) == {"orchestrator", "plant_node", "estimator_node", "controller_node"}
    assert all(key in result["messaging"][path] for path in ("dds", "udp") for key in STATS)
    soak = result["memory_soak"]
    assert soak["samples"] == 300 and set(soak["nodes"]) >= {"plant_node", "estimator_node", "controller_node"}
    fleet = result["fleet"]
    assert [(row["law"], row["loops"]) for row in fleet] == [("mpc", 4)] and fleet[0]["late"] == 0
    assert fleet[0]["samples_per_loop"] == 4 and fleet[0]["memory_mb_per_loop"] > 0
    fleet_soak = result["fleet_soak"]
    assert fleet_soak["loops"] == 4 and fleet_soak["late"] == 0 and fleet_soak["failed"] == 0
    assert fleet_soak["loop_samples"] == 4 * 8 and len(fleet_soak["windows"]) >= 2  # 40 s: 8 samples per loop
    assert fleet_soak["memory_mb_per_loop"]["end"] > 0 and fleet_soak["cpu_us_per_loop_sample"]["end"] > 0
    assert "soak: 4 mpc loops for 40 s" in run.stdout
    floor = result["rclpy_floor"]  # 4 bare loops, 12 s after an 8 s warm-up: 2 or 3 samples each
    assert floor["loops"] == 4 and 8 <= floor["loop_samples"] <= 12, floor
    assert floor["cpu_us_per_loop_sample"] > 0 and floor["memory_mb_per_loop"] > 0
    for key, monitor in (("rclpy_floor_contract", False), ("rclpy_floor_monitored", True)):
        floor = result[key]  # the same with the fleet's seven messages, and with its monitors
        assert floor["messages"] == 7 and floor["monitor"] == monitor and 8 <= floor["loop_samples"] <= 12, floor
    assert "rclpy floor (bench/floor.py), three messages a loop-sample: 4 loops" in run.stdout
    assert "rclpy floor (bench/floor.py), the fleet's seven messages a loop-sample: 4 loops" in run.stdout
    assert ("rclpy floor (bench/floor.py), the fleet's seven messages a loop-sample, read by monitors in another "
            "process: 4 loops") in run.stdout
    assert run.stdout.count("the fleet's 4 MPC loops:") == 3
    console = result["console"]  # 20 loops' traffic for 30 s: a few samples drawn in each of two faceplates
    assert console["loops"] == 20 and console["listed_all_after_s"] is not None
    assert console["samples_drawn"] >= 4 and 0 < console["latency_s"]["median"] <= console["latency_s"]["max"]
    assert console["filter_s"]["max"] > 0 and console["console_cpu_fraction"] > 0
    for heading in ("1. Estimator update", "2. Control cycle", "2b. MPC n_p = 20 with h3", "3. Whole stack", "4. Memory",
                    "5. Messaging", "6. Fleet", "8. Console beside 20 loops"):
        assert heading in run.stdout
