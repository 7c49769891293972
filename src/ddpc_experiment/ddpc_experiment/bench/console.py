"""``make bench``, section 8: the console beside a fleet's traffic. How long a sample takes from its
publication to its point in a faceplate's trend (in Debian's headless chromium), how quickly the fleet table
answers a filter, and what the console costs in CPU, with N loops on the domain.

The loops are :class:`LoopTraffic`: one process that sends exactly what N loops of a fleet send the console
(per loop ``levels``, ``reference`` and ``plant/diagnostics`` every Ts = 5 s, the loops spread evenly over the
period, and each of its three nodes' status on ``/diagnostics`` every 10 s, the fleet's health period), without
running their laws: a 1000-loop fleet of rclpy nodes takes minutes and both cores of a 2-core host to start
(README, "Fleet"), and what the console reads of it is its topics. ``python -m ddpc_experiment.bench.console LOOPS SECONDS OUT``
runs the traffic alone and writes when each sample of loop 0 was published.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SAMPLE_TIME = 5.0  # s, the paper's Ts
HEALTH_PERIOD = 10.0  # s, a fleet node's /diagnostics period
TICK = 0.05  # s between two looks of the traffic at which loops are due
PREFIX = "/bench"
WATCHED = (0, 1)  # loops whose faceplates are open during the measurement: their samples' latencies


def loop_name(index: int) -> str:
    return f"{PREFIX}/loop{index:04d}"


class LoopTraffic:
    """The node sending ``loops`` loops' topics (see the module); ``published[loop][k]`` is when (wall clock,
    s) sample k of a watched loop was published."""

    def __init__(self, loops: int):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node

        from ddpc_common import contract
        from ddpc_common.qos import QUEUE_DEPTH

        self.node = Node("ddpc_bench_traffic", start_parameter_services=False)
        self.loops = loops
        self.contract = contract
        self.plant_fields = contract.plant_fields(3, 2)
        self.estimator_fields = contract.estimator_fields(3)
        self.writers = [{spec.name: self.node.create_publisher(self._type(), f"{loop_name(i)}/{spec.name}",
                                                                QUEUE_DEPTH)
                         for spec in (contract.LEVELS, contract.REFERENCE, contract.PLANT_DIAGNOSTICS)}
                        for i in range(loops)]
        self.diagnostics = self.node.create_publisher(DiagnosticArray, "/diagnostics", QUEUE_DEPTH)
        self.published: dict[int, dict[int, float]] = {i: {} for i in WATCHED if i < loops}
        self.started = time.monotonic()
        self._sent_samples = [0] * loops  # the next sample of each loop
        self._sent_health = [0] * loops  # the next health period of each loop
        self.node.create_timer(TICK, self.tick)

    @staticmethod
    def _type():
        from std_msgs.msg import Float64MultiArray

        return Float64MultiArray

    def _array(self, spec, sample: int, values):
        from std_msgs.msg import Float64MultiArray, MultiArrayDimension

        dims, offset, data = self.contract.encode(spec, sample, sample * SAMPLE_TIME, values)
        msg = Float64MultiArray(data=data)
        msg.layout.dim = [MultiArrayDimension(label=label, size=size, stride=stride) for label, size, stride in dims]
        msg.layout.data_offset = offset
        return msg

    def tick(self) -> None:
        elapsed = time.monotonic() - self.started
        for i in range(self.loops):
            offset = SAMPLE_TIME * i / self.loops  # loop i's samples fall at offset + k Ts
            while self._sent_samples[i] * SAMPLE_TIME + offset <= elapsed:
                self._send_sample(i, self._sent_samples[i])
                self._sent_samples[i] += 1
            while self._sent_health[i] * HEALTH_PERIOD + 2 * offset <= elapsed:
                self._send_health(i, self._sent_samples[i] - 1)
                self._sent_health[i] += 1

    def _send_sample(self, i: int, k: int) -> None:
        levels = 0.2 + 0.05 * np.sin(0.05 * k + i) * np.ones(3)
        plant = np.zeros(len(self.plant_fields))
        plant[self.plant_fields.index("latency")] = 0.01
        self.writers[i]["reference"].publish(self._array(self.contract.REFERENCE, k, [0.2, 0.2]))
        self.writers[i]["plant/diagnostics"].publish(self._array(self.contract.PLANT_DIAGNOSTICS, k, plant))
        self.writers[i]["levels"].publish(self._array(self.contract.LEVELS, k, levels))
        if i in self.published:
            self.published[i][k] = time.time()

    def _send_health(self, i: int, sample: int) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        from ddpc_common import health

        for kind, fields, values in (("plant", ("sample",), (sample,)),
                                     ("estimator", ("sample", "resets"), (sample, 0)),
                                     ("controller", ("sample", "control_mode"), (sample, "auto"))):
            status = health.health(f"{loop_name(i)}/{kind}_node", kind, fields, values, [])
            msg = DiagnosticArray()
            msg.header.stamp = self.node.get_clock().now().to_msg()
            msg.status = [DiagnosticStatus(level=bytes([status.level]), name=status.name, message=status.message,
                                           hardware_id=status.hardware_id,
                                           values=[KeyValue(key=k, value=v) for k, v in status.values])]
            self.diagnostics.publish(msg)


def run_traffic(loops: int, seconds: float, out: Path) -> None:
    """The traffic for ``seconds`` s; the watched loops' publication times into ``out`` (JSON)."""
    from rclpy.experimental import EventsExecutor

    from ddpc_common.ros import init

    init()
    traffic = LoopTraffic(loops)
    executor = EventsExecutor()
    executor.add_node(traffic.node)
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    out.write_text(json.dumps({str(i): times for i, times in traffic.published.items()}), encoding="utf-8")


# records when (Date.now(), ms) a new last point of series "tank 1" appeared in the outputs' plot
DRAWS_JS = """() => { window.__draws = []; let last = null;
  setInterval(() => { const p = document.querySelector('[data-panel="outputs"].js-plotly-plot, '
      + '[data-panel="outputs"] .js-plotly-plot') || document.querySelector('.js-plotly-plot');
    const t = p && p.data && p.data.find(t => t.name === 'tank 1');
    if (t && t.x.length && t.x[t.x.length - 1] !== last) { last = t.x[t.x.length - 1];
      window.__draws.push([Date.now(), last]); } }, 5); }"""


def _cpu(process) -> float:
    times = process.cpu_times()
    return times.user + times.system


def console_beside_loops(loops: int = 1000, seconds: float = 120.0, port: int = 18765) -> dict:
    """Section 8 (see the module): N loops' traffic, a console, two faceplates and the fleet table open."""
    import psutil
    from playwright.sync_api import sync_playwright

    from ddpc_experiment.console import screenshot
    from ddpc_experiment.stack import processes

    out = Path(tempfile.mkdtemp(prefix="ddpc-bench-console-"))
    ddpc = [sys.executable, "-m", "ddpc_experiment"]
    settle = 30.0 + loops * 0.03  # s for the console to find every loop and subscribe to its topics
    commands = {"traffic": [sys.executable, "-m", "ddpc_experiment.bench.console", str(loops),
                            str(settle + seconds), str(out / "published.json")],
                "console": [*ddpc, "console", "--port", str(port), "--read-only"]}
    started = processes.start_logged(commands, out)
    try:
        screenshot.wait_for_page(f"http://127.0.0.1:{port}/")
        with sync_playwright() as playwright:
            browser = screenshot.launch(playwright)
            try:
                result = _measure(browser, port, loops, settle, seconds, started, psutil)
            finally:
                browser.close()
        started["traffic"].wait(timeout=60)
        published = json.loads((out / "published.json").read_text())
    finally:
        processes.stop(started)
    latencies = []
    before = result.pop("drawn_before")
    for loop, draws in result.pop("draws").items():
        sent = {round(int(k) * SAMPLE_TIME, 6): t for k, t in published[str(loop)].items()}
        latencies += [drawn / 1e3 - sent[x] for drawn, x in draws if x in sent and x > before[loop]]
    result["samples_drawn"] = len(latencies)
    result["latency_s"] = {"median": float(np.median(latencies)), "p99": float(np.percentile(latencies, 99)),
                           "max": float(np.max(latencies))} if latencies else None
    return result


def _measure(browser, port: int, loops: int, settle: float, seconds: float, started: dict, psutil) -> dict:
    """The measurement with the browser running: see :func:`console_beside_loops`."""
    from ddpc_experiment.console import screenshot

    overview = browser.new_page(viewport={"width": 1400, "height": 900})
    overview.goto(f"http://127.0.0.1:{port}/")
    begun = time.monotonic()
    count = overview.get_by_test_id("count")
    listed_after = None
    while time.monotonic() < begun + settle:
        if count.inner_text() == f"{loops} loops":
            listed_after = time.monotonic() - begun
            break
        time.sleep(0.5)
    faceplates = {}
    for loop in WATCHED[:loops]:
        page = browser.new_page(viewport=screenshot.VIEWPORT)
        page.goto(f"http://127.0.0.1:{port}/loop?ns={loop_name(loop)}")
        page.evaluate(DRAWS_JS)
        faceplates[loop] = page
    time.sleep(max(0.0, begun + settle - time.monotonic()))
    # samples drawn from here on count: a faceplate's first drawing of its window is not an update
    drawn_before = {loop: max((x for _, x in page.evaluate("window.__draws")), default=-1.0)
                    for loop, page in faceplates.items()}
    console = psutil.Process(started["console"].pid)
    cpu_before, wall_before = _cpu(console), time.monotonic()
    filters = []
    while time.monotonic() < wall_before + seconds - 5.0:
        target = loop_name(int(np.random.default_rng(len(filters)).integers(loops)))
        asked = time.monotonic()
        overview.get_by_test_id("filter").fill(target)
        overview.locator(".ag-row", has_text=target).first.wait_for(timeout=30_000)
        filters.append(time.monotonic() - asked)
        time.sleep(5.0)
    cpu = _cpu(console) - cpu_before
    wall = time.monotonic() - wall_before
    draws = {loop: page.evaluate("window.__draws") for loop, page in faceplates.items()}
    return {"loops": loops, "seconds": wall, "listed_all_after_s": listed_after,
            "console_cpu_fraction": cpu / wall, "console_memory_mb": console.memory_info().rss / 2**20,
            "filter_s": {"median": float(np.median(filters)), "max": float(np.max(filters))} if filters else None,
            "draws": draws, "drawn_before": drawn_before}


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 3:
        print("usage: python -m ddpc_experiment.bench.console LOOPS SECONDS OUT.json", file=sys.stderr)
        return 2
    run_traffic(int(args[0]), float(args[1]), Path(args[2]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
