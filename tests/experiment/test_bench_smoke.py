"""The benchmark runs and reports every figure (no timing is asserted: see make bench)."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_bench_quick_writes_every_figure(tmp_path):
    out = tmp_path / "bench.json"
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "ddpc.py"), "bench", "--quick", "--out", str(out),
                          "--soak-samples", "300"], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    result = json.loads(out.read_text())
    assert result["machine"]["cpus"] >= 1 and result["machine"]["python"].count(".") == 2
    paper = result["estimator"][0]
    assert (paper["r"], paper["n_y"], paper["n"]) == (3, 5, 26) and paper["fast"]["median_us"] > 0
    assert paper["speedup"] > 1.0  # the O(n^2) filter is faster than the O((nr)^3) one at any load
    laws = {(row["law"], row["np"]) for row in result["control_cycle"]}
    assert ("minls", None) in laws and ("mpc", 20) in laws
    pc20 = next(row for row in result["control_cycle"] if row["np"] == 20)
    for key in ("realization", "build", "solve", "total", "osqp_update", "osqp_from_scratch", "daqp"):
        assert pc20[key]["median_us"] > 0 and pc20[key]["p99_us"] >= pc20[key]["median_us"]
    assert pc20["first_move_gap_vs_daqp"]["max"] < 0.05  # the backends agree on the move (fraction of Q_max)
    stack = result["stack"]
    assert stack["samples"] == 321 and stack["three_processes"]["wall_s"] > stack["plain_loop"]["wall_s"]
    assert set(stack["peak_rss_mb"]) == {"orchestrator", "plant_node", "estimator_node", "controller_node"}
    assert result["messaging"]["dds"]["median_us"] > 0 and result["messaging"]["udp"]["median_us"] > 0
    assert set(result["memory_soak"]["nodes"]) >= {"plant_node", "estimator_node", "controller_node"}
    for heading in ("1. Estimator update", "2. Control cycle", "3. Whole stack", "4. Memory", "5. Messaging"):
        assert heading in run.stdout
