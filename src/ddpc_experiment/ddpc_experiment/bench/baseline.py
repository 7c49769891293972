"""The benchmark's key figures beside those of the baseline: the last ``make bench`` on the project's own
Cyclone DDS runtime before rclpy became the one runtime (``baseline_cyclone.json``, written from that run's
``out/bench.json`` by :func:`key_figures`)."""

from __future__ import annotations

import json
from pathlib import Path

BASELINE = Path(__file__).with_name("baseline_cyclone.json")


def key_figures(result: dict) -> dict[str, float]:
    """{what: value} of a ``ddpc bench`` result: the figures the runtime moves."""
    out: dict[str, float] = {}
    stack = result.get("stack") or {}
    for name in ("one_process", "three_processes"):
        if name in stack:
            out[f"paper run, {name.replace('_', ' ')}: wall (s)"] = stack[name]["wall_s"]
    for name, peak in (stack.get("peak_rss_mb") or {}).items():
        out[f"peak memory, {name} (MB)"] = peak
    messaging = result.get("messaging") or {}
    if "dds" in messaging:
        out["round trip between two processes, median (µs)"] = messaging["dds"]["median_us"]
        out["round trip between two processes, p99 (µs)"] = messaging["dds"]["p99_us"]
    if "pinger_cpu_us" in messaging:
        out["round trip, CPU of the pinging process (µs)"] = messaging["pinger_cpu_us"]
    for row in result.get("fleet") or []:
        where = f"fleet {row['law']} × {row['loops']}"
        if row.get("cpu_us_per_loop_sample") is not None:
            out[f"{where}: CPU per loop-sample (µs)"] = row["cpu_us_per_loop_sample"]
        out[f"{where}: p99 latency after the first sample (ms)"] = 1e3 * row["p99_latency_s"]
        out[f"{where}: memory per loop (MB)"] = row["memory_mb_per_loop"]
        out[f"{where}: late samples"] = row["late"]
    soak = result.get("fleet_soak") or {}
    if soak.get("windows"):
        out[f"fleet soak {soak['law']} × {soak['loops']}: CPU per loop-sample, last tenth (µs)"] = \
            soak["cpu_us_per_loop_sample"]["end"]
        out[f"fleet soak {soak['law']} × {soak['loops']}: memory per loop, last tenth (MB)"] = \
            soak["memory_mb_per_loop"]["end"]
    return out


def load_baseline(path: Path = BASELINE) -> dict:
    """{"figures": {what: value}, "about": text} of the baseline run, or {} where there is none."""
    return json.loads(path.read_text(encoding="utf-8")) if path.exists() else {}


def beside_baseline(result: dict, baseline: dict) -> list[str]:
    """A table of this run's key figures beside the baseline's, where both have one."""
    if not baseline:
        return []
    ours, theirs = key_figures(result), baseline["figures"]
    lines = ["", f"7. Beside the baseline: {baseline['about']}", "",
             "| figure | this run (rclpy) | baseline (Cyclone runtime) |", "|---|---|---|"]
    for name, value in ours.items():
        lines.append(f"| {name} | {value:.4g} | {theirs[name]:.4g} |" if name in theirs else
                     f"| {name} | {value:.4g} | – |")
    return lines
