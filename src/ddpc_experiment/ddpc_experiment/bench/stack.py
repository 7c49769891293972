"""Benchmarks of the whole stack: wall time against the in-process loop, memory, DDS latency."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np
import psutil

from ddpc_common import contract
from ddpc_common.node_base import DdpcNode
from ddpc_common.ros import NodeExecutor
from ddpc_experiment.bags.bag import serialize
from ddpc_experiment.errors import RunError
from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.stack.in_process import run_stack_in_process
from ddpc_experiment.stack.orchestrator import run_scenario

SCENARIO = scenario_for("mpc", 20)


def _in_one_process(scenario) -> float:
    """Wall time of the three nodes and a collector in this process, over DDS (lockstep)."""
    start = time.perf_counter()
    collector = run_stack_in_process(scenario, f"/bench{os.getpid()}_{time.monotonic_ns()}")
    if not collector.complete():
        raise RuntimeError(f"in-process run did not finish: missing {collector.store.missing()}")
    return time.perf_counter() - start


def whole_stack(repetitions: int = 3) -> dict:
    """The 1500 s paper scenario (MPC n_p = 20, lockstep): processes, one process, plain loop."""
    plain, single, processes = [], [], []
    peaks: dict[str, list[float]] = {}
    for _ in range(repetitions):
        start = time.perf_counter()
        simulate(SCENARIO)
        plain.append(time.perf_counter() - start)
        single.append(_in_one_process(SCENARIO))
        directory = tempfile.mkdtemp(prefix="ddpc-bench-")
        try:
            sampler = _PeakMemory()
            sampler.start()
            start = time.perf_counter()
            run_scenario(SCENARIO, os.path.join(directory, "bag"), namespace=f"/stack{os.getpid()}_{len(processes)}",
                         label="bench")
            processes.append(time.perf_counter() - start)
            sampler.stop()
            for name, peak in sampler.peaks.items():
                peaks.setdefault(name, []).append(peak)
        finally:
            shutil.rmtree(directory, ignore_errors=True)
    samples = SCENARIO.samples
    out = {"samples": samples}
    for name, values in (("plain_loop", plain), ("one_process", single), ("three_processes", processes)):
        wall = float(np.median(values))
        out[name] = {"wall_s": wall, "samples_per_s": samples / wall,
                     "faster_than_real_time": samples * SCENARIO.sample_time / wall}
    out["overhead_one_process"] = out["one_process"]["wall_s"] / out["plain_loop"]["wall_s"]
    out["overhead_three_processes"] = out["three_processes"]["wall_s"] / out["plain_loop"]["wall_s"]
    out["peak_rss_mb"] = {name: float(max(values)) for name, values in peaks.items()}
    return out


class _PeakMemory(threading.Thread):
    """Samples the resident memory of this process and its children every 50 ms."""

    def __init__(self):
        super().__init__(daemon=True)
        self.peaks: dict[str, float] = {}
        self.series: dict[str, list[float]] = {}
        self._halt = threading.Event()

    def run(self) -> None:
        me = psutil.Process()
        while not self._halt.is_set():
            for process in [me, *me.children()]:
                try:
                    command = " ".join(process.cmdline())
                    rss = process.memory_info().rss / 2**20
                except psutil.Error:
                    continue
                name = "orchestrator" if process.pid == me.pid else next(
                    (n for n in ("plant_node", "estimator_node", "controller_node") if n in command), None)
                if name:
                    self.peaks[name] = max(self.peaks.get(name, 0.0), rss)
                    self.series.setdefault(name, []).append(rss)
            self._halt.wait(0.05)

    def stop(self) -> None:
        self._halt.set()
        self.join()


def memory_soak(samples: int, rate: float) -> dict:
    """A realtime run of ``samples`` samples: RSS of each node early (20-30 % of the run, past
    start-up) against the end (last 10 %), medians of 50 ms readings."""
    duration = samples * SCENARIO.sample_time - SCENARIO.time_offset
    scenario = dataclasses.replace(SCENARIO, duration=duration)
    directory = tempfile.mkdtemp(prefix="ddpc-soak-")
    sampler = _PeakMemory()
    sampler.start()
    try:
        result = run_scenario(scenario, os.path.join(directory, "bag"), namespace=f"/soak{os.getpid()}",
                              mode="realtime", rate=rate, label="soak")
    finally:
        sampler.stop()
        shutil.rmtree(directory, ignore_errors=True)
    out = {"samples": scenario.samples, "rate": rate, "wall_s": result.wall_time, "nodes": {}}
    for name, series in sampler.series.items():
        count = len(series)
        early = float(np.median(series[count // 5 : max(count // 5 + 1, 3 * count // 10)]))  # 20-30 %: past start-up
        late = float(np.median(series[max(0, count - count // 10 - 1):]))  # the last 10 %
        out["nodes"][name] = {"rss_early_mb": early, "rss_end_mb": late, "peak_mb": max(series),
                              "growth_mb": late - early}
    return out


ECHO = r"""
import sys
from ddpc_common import contract
from ddpc_common.node_base import DdpcNode
from ddpc_common.ros import NodeExecutor
ping = contract.TopicSpec("bench_ping", ("x",), "1")
pong = contract.TopicSpec("bench_pong", ("x",), "1")
node = DdpcNode("echo", namespace=sys.argv[1])
send = node.array_publisher(pong)
node.array_subscription(ping, lambda dims, off, data: send(int(data[0]), data[1], data[off:]))
print("ready", flush=True)
NodeExecutor(node).spin()
"""

UDP_ECHO = r"""
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 0))
print(s.getsockname()[1], flush=True)
while True:
    data, peer = s.recvfrom(65536)
    if data == b"stop":
        break
    s.sendto(data, peer)
"""


def messaging(round_trips: int = 2000, payload=3 * 26) -> dict:
    """Round trip of one weights-sized sample between two rclpy nodes in two processes (EventsExecutor, the
    nodes' own publish and attributed take) on loopback, against raw UDP, both in Python; and the CPU time
    of the pinging process per round trip."""
    namespace = f"/lat{os.getpid()}"
    ping = contract.TopicSpec("bench_ping", ("x",), "1")
    pong = contract.TopicSpec("bench_pong", ("x",), "1")
    echo = subprocess.Popen([sys.executable, "-c", ECHO, namespace], stdout=subprocess.PIPE, text=True)
    try:
        assert echo.stdout.readline().strip() == "ready"
        node = DdpcNode("pinger", namespace=namespace)
        send = node.array_publisher(ping)
        got = []
        node.array_subscription(pong, lambda dims, off, data: got.append(int(data[0])))
        executor = NodeExecutor(node)
        values = np.zeros(payload)
        deadline = time.monotonic() + 30
        while node.subscriber_count(ping) < 1 and time.monotonic() < deadline:
            executor.spin_once(0.05)
        warm = 0
        while not got and time.monotonic() < deadline:  # the echo's writer must match us too
            send(warm, 0.0, values)
            warm += 1
            executor.spin_once(0.05)
        dds = []
        cpu = time.process_time()
        for k in range(round_trips):
            index = 10**6 + k
            start = time.perf_counter()
            send(index, 0.0, values)
            while not got or got[-1] != index:
                executor.spin_once(0.01)
            dds.append(time.perf_counter() - start)
        cpu = (time.process_time() - cpu) / round_trips
    finally:
        echo.kill()
        echo.wait()
    executor.shutdown()
    size = len(serialize(*contract.encode(ping, 0, 0.0, values)))
    udp_echo = subprocess.Popen([sys.executable, "-c", UDP_ECHO], stdout=subprocess.PIPE, text=True)
    try:
        port = int(udp_echo.stdout.readline())
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.settimeout(5.0)
        message = bytes(size)
        udp = []
        for _ in range(round_trips):
            start = time.perf_counter()
            sock.sendto(message, ("127.0.0.1", port))
            sock.recvfrom(65536)
            udp.append(time.perf_counter() - start)
        sock.sendto(b"stop", ("127.0.0.1", port))
    finally:
        udp_echo.wait(timeout=5)
    from ddpc_experiment.bench.core import stats

    dds_stats, udp_stats = stats(dds), stats(udp)
    return {"payload_bytes": size, "dds": dds_stats, "udp": udp_stats, "pinger_cpu_us": 1e6 * cpu,
            "ratio_median": dds_stats["median_us"] / udp_stats["median_us"]}


def fleet_options(loops: int) -> dict:
    """How the benchmarks run a fleet: whole loops in a process per hundred, lean nodes (README, "Fleet": with
    a process per node kind and parameter services a thousand rclpy loops do not start within minutes)."""
    return {"group": "loop", "lean": True, "workers": max(1, loops // 100)}


def fleet_capacity(loop_counts=(250, 500, 1000), laws=("minls", "mpc"), duration: float = 90.0,
                   latency_limit: float = 0.5) -> list[dict]:
    """``ddpc.py fleet`` in realtime (Ts = 5 s) for each law and N: late samples, latency, CPU and memory per loop.

    A point meets the target when no sample is late and the p99 of levels -> flows after the first sample
    is <= ``latency_limit`` s; ``capacity`` is the largest N that met it (of those tried).
    """
    from ddpc_experiment.loop.paper import scenario_for
    from ddpc_experiment.stack.fleet import run_fleet

    rows = []
    for law in laws:
        for loops in loop_counts:
            with tempfile.TemporaryDirectory(prefix="ddpc-fleet-") as out:
                result = run_fleet(scenario_for(law, 20), loops, out, duration=duration, **fleet_options(loops))
            meets = result.late == 0 and result.steady_p99_latency <= latency_limit and \
                not any(s.failed for s in result.stats)
            rows.append({"law": law, "loops": loops, "samples_per_loop": result.samples, "late": result.late,
                         "p99_latency_s": result.steady_p99_latency, "p99_latency_first_s": result.p99_latency,
                         "cpu_us_per_loop_sample": result.steady_cpu_us,
                         "memory_mb_per_loop": result.peak_rss_mb / loops, "meets": meets})
    for law in laws:
        met = [row["loops"] for row in rows if row["law"] == law and row["meets"]]
        for row in rows:
            if row["law"] == law:
                row["capacity"] = max(met) if met else 0
    return rows


def fleet_soak(loops: int = 1000, duration: float = 600.0, law: str = "mpc") -> dict:
    """``loops`` loops for ``duration`` s in realtime (Ts = 5 s): at 1000 loops and 600 s, 1.2e5 loop-samples.

    The workers' memory per loop and CPU per loop-sample in each window between the fleet's reports
    (every 10 s), from the first report by which the fleet had taken as many samples as it has loops (its
    start-up over), summarized by :func:`soak_summary`.
    """
    from ddpc_experiment.loop.paper import scenario_for
    from ddpc_experiment.stack.fleet import run_fleet

    with tempfile.TemporaryDirectory(prefix="ddpc-fleet-soak-") as out:
        result = run_fleet(scenario_for(law, 20), loops, out, duration=duration, **fleet_options(loops))
    first = next((i for i, point in enumerate(result.trace) if point[1] >= loops), None)
    steady = result.trace[first:] if first is not None else []
    windows = [{"wall_s": b[0], "loop_samples": b[1], "memory_mb_per_loop": b[3] / loops,
                "cpu_us_per_loop_sample": 1e6 * (b[2] - a[2]) / (b[1] - a[1])}
               for a, b in zip(steady, steady[1:]) if b[1] > a[1]]
    return {"law": law, "loops": loops, "duration_s": duration, "loop_samples": sum(s.samples for s in result.stats),
            "late": result.late, "p99_latency_s": result.steady_p99_latency,
            "failed": sum(1 for s in result.stats if s.failed), "windows": windows, **soak_summary(windows)}


def soak_summary(windows: list[dict]) -> dict:
    """Memory per loop (MB) and CPU per loop-sample (µs) over the first, middle and last tenth of the
    windows. The first tenth is the loops' training phase (cheap control, no QP yet), so the growth that
    tells a leak is the second half's, middle to end."""
    tenth = max(1, len(windows) // 10)
    middle = max(0, len(windows) // 2 - tenth // 2)
    parts = {"early": windows[:tenth], "middle": windows[middle:middle + tenth], "end": windows[-tenth:]}

    def mean(key, part):
        return float(np.mean([w[key] for w in part])) if part else float("nan")

    return {key: {name: mean(key, part) for name, part in parts.items()}
            for key in ("memory_mb_per_loop", "cpu_us_per_loop_sample")}


def rclpy_floor(loops: int = 1000, duration: float = 150.0, warmup: float = 60.0,
                contract_messages: bool = False, monitor: bool = False) -> dict:
    """Loops of bare rclpy nodes (bench/floor.py), placed as :func:`fleet_options` places a fleet's: CPU per
    loop-sample and memory per loop of rclpy and Fast DDS alone, what no work in the project can go below.
    ``contract_messages``: the fleet's seven messages a loop-sample; ``monitor``: and, in another process (its
    CPU not counted), the fleet's monitors' readers of each loop's levels and diagnostics."""
    workers = fleet_options(loops)["workers"]
    per_worker = [loops // workers + (1 if index < loops % workers else 0) for index in range(workers)]
    firsts = [sum(per_worker[:index]) for index in range(workers)]
    floor = [sys.executable, "-m", "ddpc_experiment.bench.floor"]
    monitors = None
    if monitor:  # its readers first, as the fleet's plants wait for their monitors
        monitors = subprocess.Popen([*floor, "monitor", str(loops), str(duration + 600)], stdout=subprocess.PIPE,
                                    text=True)
        if monitors.stdout.readline().strip() != "monitor ready":
            monitors.kill()
            raise RunError(f"the rclpy floor's monitor failed (exit status {monitors.wait()})")
    try:
        procs = [subprocess.Popen([*floor, str(count), str(first), str(loops), str(duration), str(warmup),
                                   *(["contract"] if contract_messages else [])], stdout=subprocess.PIPE, text=True)
                 for count, first in zip(per_worker, firsts)]
        results = []
        for proc in procs:
            out, _ = proc.communicate(timeout=duration + 600)
            if proc.returncode != 0 or not out.strip():
                raise RunError(f"a worker of the rclpy floor failed (exit status {proc.returncode})")
            results.append(json.loads(out.strip().splitlines()[-1]))
    finally:
        if monitors is not None:
            monitors.kill()
            monitors.wait()
    samples = sum(r["loop_samples"] for r in results)
    return {"loops": loops, "workers": workers, "messages": 7 if contract_messages else 3, "monitor": monitor,
            "loop_samples": samples,
            "cpu_us_per_loop_sample": 1e6 * sum(r["cpu_s"] for r in results) / max(samples, 1),
            "memory_mb_per_loop": sum(r["rss_mb"] for r in results) / loops}
