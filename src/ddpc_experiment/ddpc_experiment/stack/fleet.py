"""``ddpc.py fleet``: many namespaced loops in realtime, in a few container processes (issue 12).

Loop i runs in ``/<fleet>/loop<i>`` with its own plant, estimator and controller node.
The nodes of one kind are spread over ``workers`` container processes
(``ddpc_container``, many nodes on one executor), so a fleet is 3 W processes
whatever N is; with ``group="loop"`` each of W processes hosts whole loops.
Per loop the scenario differs by its initial levels (uniform in [0, ``spread``]
m per tank, seeded by the loop index). Each worker counts what its nodes publish on their diagnostics topics
and sends it on a tally topic of its own every second (stack/tally.py); this process reads those, one reader a
worker, not a reader per loop and topic, and hosts a recorder for the loops chosen with ``record``.

Late samples are the plant's: ``flows_age`` >= 1 means the plant applied
flows of an earlier sample over [t_k, t_k+1) (the controller's flows_k
came too late); ``latency`` is levels_k -> flows_k at the plant.
A worker that dies is restarted (an estimator resumes from its checkpoint);
a plant worker is not (a restarted simulated plant would start its tanks
again), nor a worker of whole loops, and its loops are reported failed.
Other workers are not touched.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from ddpc_common.parameters import nested
from ddpc_common.ros import NodeExecutor, init
from ddpc_experiment.bags.bag import BagWriter
from ddpc_experiment.bags.recorder import RecorderNode
from ddpc_experiment.loop.metrics import compute_metrics
from ddpc_experiment.loop.node_parameters import PLANT_NODES, node_parameters, topic_shapes
from ddpc_experiment.loop.scenario import Scenario, plant_model
from ddpc_experiment.loop.scenario_file import scenario_to_yaml
from ddpc_experiment.stack import processes, tally
from ddpc_experiment.stack.container import LEAN, TALLY, TALLY_QOS
from ddpc_experiment.stack.orchestrator import node_environment
from ddpc_experiment.stack.tally import LoopStats

KINDS = ("plant", "estimator", "controller")
# what a worker hosts: "kind", the nodes of one kind for a share of the loops (3 W processes); "loop", whole
# loops, their three nodes in one process, so a loop's messages stay in the process (Fast DDS delivers them
# without the shared-memory transport): less CPU per loop-sample (README "Fleet")
GROUPS = ("kind", "loop")
# the workers restarted when they die: a restarted plant would start its tanks again, so neither a plant
# worker nor a worker of whole loops is
RESTARTED = ("estimator", "controller")


class TallyReader(Node):
    """The fleet's reader of its workers' tallies (stack/tally.py), one subscription a worker, counted into
    each loop's :class:`LoopStats`. A tally that is not whole records of the worker's nodes is rejected,
    counted and logged; the others are counted as they come."""

    def __init__(self, fleet: str, pool: list, stats: list[LoopStats], samples: int):
        # the fleet's own reader: no settings to serve and nothing to log to /rosout
        init()
        super().__init__("ddpc_fleet_tally", namespace=f"/{fleet}", start_parameter_services=False,
                         enable_rosout=False)
        self.done = False  # ros.NodeExecutor: the fleet ends this reader itself
        self.stats = stats
        self.samples = samples  # per loop, planned
        self.rejected = 0
        for worker in pool:
            self.create_subscription(Float64MultiArray, worker.tally_topic,
                                     lambda message, worker=worker: self.on_tally(worker, message), TALLY_QOS)

    def on_tally(self, worker, message) -> None:
        node_loops = worker.node_loops
        try:
            rows = tally.records(message.data, len(node_loops), self.samples)
        except ValueError as error:
            self.rejected += 1
            self.get_logger().warning(f"{worker.tally_topic}: {error}; rejected ({self.rejected} so far)")
            return
        for position, kind, sample, first, second in rows:
            self.stats[node_loops[int(position)]].count(int(kind), int(sample), first, second)


BOOKKEEPING = 0.05  # s between two looks of the fleet at its workers and counts
FLEET_HEALTH_PERIOD = 10.0  # s, each node's /diagnostics status in a fleet (README, "Fleet")
FLEET_CHECKPOINT_EVERY = 12  # samples between two estimator checkpoints in a fleet (one a minute at Ts = 5 s)


def loop_scenarios(base: Scenario, loops: int, spread: float = 0.05, seed: int = 0) -> list[Scenario]:
    """The scenario of each loop: ``base`` with initial levels uniform in [0, spread] m, seeded per loop."""
    out = []
    for index in range(loops):
        rng = np.random.default_rng([seed, index])
        levels = tuple(float(v) for v in rng.uniform(0.0, spread, len(base.initial_levels)))
        out.append(dataclasses.replace(base, initial_levels=levels))
    return out


def startup_limit(loops: int) -> float:
    """s the workers get to build their nodes and every loop to take its first sample. rclpy builds a node in
    a time that grows with the endpoints already in the process: 100 controllers alone in one took 3.7 s, the
    fourth hundred 17.8 s; three workers building theirs at once on two cores take longer."""
    return 120.0 + 1.0 * loops


def namespaces(fleet: str, loops: int) -> list[str]:
    return [f"/{fleet}/loop{index:04d}" for index in range(loops)]


def params_sections(scenarios, spaces, rate: float, recorded: set[int], checkpoints: Path) -> dict:
    """The ROS params file of the fleet: one section per node (``/<fleet>/loop0001/plant_node:``)."""
    sections = {}
    for index, (scenario, namespace) in enumerate(zip(scenarios, spaces)):
        params = node_parameters(scenario, "realtime", rate)
        # estimator, controller (, recorder)
        params["plant"]["wait_for_subscribers"] = 2 + (index in recorded)
        params["plant"]["start_delay"] = 1.0
        params["plant"]["phase"] = index / len(scenarios)  # spread the loops' samples over the period
        params["estimator"]["checkpoint"] = str(checkpoints / f"loop{index:04d}.npz")
        # a checkpoint a minute: writing one every sample was a third of the estimators' CPU; a restarted
        # estimator resumes from it and re-synchronizes over the samples since
        params["estimator"]["checkpoint_every"] = FLEET_CHECKPOINT_EVERY
        for kind in params:  # a status every 10 s (and at once on a change): /diagnostics costs CPU per status
            params[kind]["health_period"] = FLEET_HEALTH_PERIOD
        plant_executable = PLANT_NODES[plant_model(scenario.plant)][1]
        for kind, executable in (("plant", plant_executable), ("estimator", "estimator_node"),
                                 ("controller", "controller_node")):
            sections[f"{namespace}/{executable}"] = {"ros__parameters": nested(params[kind])}
    return sections


@dataclass
class Worker:
    kind: str
    names: list[str]
    loops: list[int]
    command: list[str]
    log: Path
    tally_topic: str
    process: subprocess.Popen | None = None
    restarts: int = 0
    code: int | None = None
    stopped: bool = False  # stopped by the fleet: none of its loops can finish (their plant worker died)
    cpu: float = 0.0  # s, user + system, as last read

    @property
    def node_loops(self) -> list[int]:
        """The loop of each node hosted, in ``names``' order (a tally record's position)."""
        return self.loops if self.kind != "loop" else [i for i in self.loops for _ in KINDS]


@dataclass
class FleetResult:
    stats: list[LoopStats]
    wall: float
    workers: list[Worker]
    cpu_seconds: float  # of every worker process, user + system, start-up included
    peak_rss_mb: float  # sum over the workers, sampled
    samples: int  # per loop, planned
    steady_cpu_us: float | None = None  # CPU per loop-sample while every loop runs (from the last loop's first
    # sample to the first loop's last: start-up and teardown excluded), µs; None: the run was too short to tell
    trace: list = field(default_factory=list)  # (wall s, loop-samples, worker CPU s, worker RSS MB), each report

    @property
    def late(self) -> int:
        return sum(s.late for s in self.stats)

    @property
    def p99_latency(self) -> float:
        values = [v for s in self.stats for v in s.latencies]
        return float(np.percentile(values, 99)) if values else float("nan")

    @property
    def steady_p99_latency(self) -> float:
        """p99 of levels -> flows after each loop's first sample (that one waits for discovery to settle)."""
        values = [v for s in self.stats for v in s.latencies[1:]]
        return float(np.percentile(values, 99)) if values else float("nan")


def check_group(group: str, prefixes: dict) -> None:
    """ValueError unless ``group`` is one of GROUPS, and whole loops come without start prefixes per kind."""
    if group not in GROUPS:
        raise ValueError(f"fleet group {group!r} is invalid: valid is one of {', '.join(GROUPS)}")
    if group == "loop" and any(prefixes.values()):
        raise ValueError("start prefixes per node kind are invalid with group 'loop' (a worker of whole loops "
                         "hosts every kind): valid with group 'kind'")


def worker_pool(names: dict[str, list[str]], workers: int, group: str, params_file: Path, prefixes: dict,
                out: Path, lean: bool = False, fleet: str = "fleet") -> list[Worker]:
    """The fleet's workers: ``names`` are the nodes' full names by kind (KINDS), one per loop in loop order.
    ``workers`` per kind for ``group`` "kind", in all for "loop"; ``lean``: container.py's ``--lean``. Each
    sends its tally on ``/<fleet>/tally/<kind><number>``."""
    check_group(group, prefixes)
    loops = len(names[KINDS[0]])
    chunks = np.array_split(np.arange(loops), min(workers, loops))
    pool = []
    for kind in (KINDS if group == "kind" else ("loop",)):
        for number, chunk in enumerate(chunks):
            hosted = [names[kind][i] for i in chunk] if group == "kind" else \
                [names[each][i] for i in chunk for each in KINDS]
            topic = f"/{fleet}/tally/{kind}{number}"
            command = [*prefixes.get(kind, ()), sys.executable, "-m", "ddpc_experiment.stack.container",
                       *([LEAN] if lean else []), f"{TALLY}{topic}", *hosted, "--ros-args", "--params-file",
                       str(params_file)]
            pool.append(Worker(kind, hosted, [int(i) for i in chunk], command, out / f"{kind}{number}.log", topic))
    return pool


def _cpu_seconds(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as handle:
            parts = handle.read().rsplit(")", 1)[1].split()
        return (int(parts[11]) + int(parts[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


def _rss_mb(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as handle:
            return next(int(line.split()[1]) for line in handle if line.startswith("VmRSS")) / 1024.0
    except (OSError, StopIteration, ValueError):
        return 0.0


def run_fleet(base: Scenario, loops: int, out_dir: str, workers: int = 1, rate: float = 1.0,
              duration: float = 60.0, record=(), fleet: str | None = None, seed: int = 0,
              report=None, report_every: float = 10.0, prefixes: dict | None = None,
              group: str = "kind", lean: bool = False) -> FleetResult:
    """Run ``loops`` loops for ``duration`` s of wall time; ``report(line)`` gets the live summary.

    ``prefixes``: by node kind, a command its workers are started under (``ip netns exec plants``, ``ssh host``).
    ``group`` (GROUPS): what a worker hosts. ``lean``: the workers build their nodes without parameter
    services and ``/rosout`` (container.py, ``--lean``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fleet = fleet or f"fleet{os.getpid()}"
    samples = max(2, int(round(duration * rate / base.sample_time)))
    base = dataclasses.replace(base, duration=samples * base.sample_time, training_inside_duration=True)
    scenarios = loop_scenarios(base, loops, seed=seed)
    spaces = namespaces(fleet, loops)
    recorded = set(record)
    checkpoints = out / "checkpoints"
    checkpoints.mkdir(exist_ok=True)
    params_file = out / "fleet_params.yaml"
    params_file.write_text(yaml.safe_dump(params_sections(scenarios, spaces, rate, recorded, checkpoints)),
                           encoding="utf-8")
    plant_executable = PLANT_NODES[plant_model(base.plant)][1]
    executables = {"plant": plant_executable, "estimator": "estimator_node", "controller": "controller_node"}
    names = {kind: [f"{namespace}/{executables[kind]}" for namespace in spaces] for kind in KINDS}
    pool = worker_pool(names, workers, group, params_file, prefixes or {}, out, lean, fleet)
    env = node_environment()
    stats = [LoopStats(namespace) for namespace in spaces]
    reader = TallyReader(fleet, pool, stats, samples)
    recorders = {}
    for index in sorted(recorded):
        bag = BagWriter(out / f"bag_loop{index:04d}", spaces[index], scenario_to_yaml(scenarios[index]))
        recorders[index] = RecorderNode(None, spaces[index], samples, bag, hold_plant=True,
                                        shapes=topic_shapes(scenarios[index]), attributed=False)
    executor = NodeExecutor(reader, *recorders.values(), events=True)
    start = time.monotonic()
    cpu_done, peak = 0.0, 0.0
    steady = None  # (cpu s, loop-samples) when the last loop took its first sample
    started_at = None  # monotonic s, then
    steady_cpu_us = None
    trace = []
    try:
        for worker in pool:
            _launch(worker, env)
        next_report = start + report_every
        while True:
            # the tallies' and recorders' messages for BOOKKEEPING s, then one look at the workers and the counts,
            # not one after every message: a look sums a thousand loops' counts
            until = time.monotonic() + BOOKKEEPING
            while time.monotonic() < until:
                executor.spin_once(max(0.0, until - time.monotonic()))
            running = 0
            for worker in pool:
                code = worker.process.poll()
                if code is None:
                    running += 1
                    continue
                if worker.code is None:
                    cpu_done += worker.cpu
                worker.code = code
                if code != 0 and worker.kind in RESTARTED and worker.restarts < 3 and not worker.stopped:
                    worker.restarts += 1
                    worker.code = None
                    _launch(worker, env)
                    running += 1
                    if report:
                        report(f"{worker.kind} worker ({len(worker.loops)} loops) exited with {code}: restarted "
                               f"({worker.restarts})")
                elif code != 0 and not worker.stopped:
                    for index in worker.loops:
                        stats[index].failed = stats[index].failed or f"{worker.kind} worker exited with {code}"
                    _stop_stranded(pool, stats, report)
            now = time.monotonic()
            for worker in pool:
                if worker.process.poll() is None:
                    worker.cpu = _cpu_seconds(worker.process.pid)
            total_cpu = cpu_done + sum(w.cpu for w in pool if w.code is None)
            loop_samples = sum(s.samples for s in stats)
            if steady is None and all(s.samples >= 1 for s in stats):
                steady = (total_cpu, loop_samples)
                started_at = now
            elif steady is not None and running == len(pool) and loop_samples > steady[1] and \
                    max(s.samples for s in stats) < samples:  # not once loops finish: their nodes' teardown
                steady_cpu_us = 1e6 * (total_cpu - steady[0]) / (loop_samples - steady[1])
            if now >= next_report:
                rss = sum(_rss_mb(w.process.pid) for w in pool if w.process.poll() is None)
                peak = max(peak, rss)
                if rss > 0:  # not when the last workers are exiting (a zombie has no VmRSS): nothing to measure
                    trace.append((now - start, loop_samples, total_cpu, rss))
                if report:
                    report(summary_line(stats, samples, now - start))
                next_report = now + report_every
            if running == 0:
                break
            if started_at is None and now - start > startup_limit(loops):
                raise TimeoutError(f"not every loop of the fleet took its first sample within "
                                   f"{startup_limit(loops):.0f} s; see {out}/*.log")
            if started_at is not None and now - started_at > duration + 120.0 + 0.05 * loops:
                raise TimeoutError(f"the fleet did not finish {duration:.0f} s + grace after its start; see "
                                   f"{out}/*.log")
        _drain(executor, stats, recorders.values())
    finally:
        processes.stop({str(i): w.process for i, w in enumerate(pool) if w.process is not None})
        for recorder in recorders.values():
            recorder.bag.close()
        executor.shutdown()
    for index, recorder in recorders.items():
        try:
            stats[index].e2 = compute_metrics(recorder.trajectory(), scenarios[index]).e2
        except (ValueError, IndexError):
            stats[index].e2 = None
    return FleetResult(stats, time.monotonic() - start, pool, cpu_done, peak, samples, steady_cpu_us, trace)


def _drain(executor, stats: list[LoopStats], recorders, quiet: float = 0.2) -> None:
    """Take what the tally's and recorders' readers still hold once every worker exited: a worker's last
    messages were acknowledged (received) before it exited, not yet taken (tests/nodes/test_fleet.py)."""
    def seen():
        return sum(s.samples for s in stats) + sum(r.received for r in recorders)

    before, still_since = seen(), time.monotonic()
    while time.monotonic() - still_since < quiet:
        executor.spin_once(0.02)
        if seen() != before:
            before, still_since = seen(), time.monotonic()


def _stop_stranded(pool: list[Worker], stats: list[LoopStats], report) -> None:
    """Stop every running worker all of whose loops failed (a dead plant worker's estimators and controllers
    would wait for levels until the fleet's time-out)."""
    stranded = [w for w in pool if not w.stopped and w.process.poll() is None and all(stats[i].failed for i in w.loops)]
    for worker in stranded:
        worker.stopped = True
        if report:
            report(f"{worker.kind} worker ({len(worker.loops)} loops) stopped: none of its loops can finish")
    processes.stop({str(i): w.process for i, w in enumerate(stranded)})


def _launch(worker: Worker, env: dict) -> None:
    handle = open(worker.log, "a", encoding="utf-8")
    worker.process = processes.start(worker.command, handle, env)
    worker.cpu = 0.0
    handle.close()


def summary_line(stats: list[LoopStats], samples: int, elapsed: float) -> str:
    on_time = sum(1 for s in stats if s.late == 0 and not s.failed)
    late = sum(s.late for s in stats)
    worst = max(stats, key=lambda s: (bool(s.failed), s.late, s.p99_latency if s.latencies else 0.0))
    done = min(s.samples for s in stats) if stats else 0
    return (f"t = {elapsed:6.0f} s: loops on time {on_time}/{len(stats)}, samples late {late}, slowest loop at "
            f"{done}/{samples}; worst {worst.namespace} (late {worst.late}, p99 latency "
            f"{worst.p99_latency * 1e3:.0f} ms{', ' + worst.failed if worst.failed else ''})")


def format_result(result: FleetResult, rows: int = 10) -> str:
    """The per-loop table (the worst ``rows`` loops, then the totals)."""
    lines = ["| loop | samples | late | p99 latency (ms) | fallbacks | watchdog | resets | Σe²/N | state |",
             "|---|---|---|---|---|---|---|---|---|"]
    ranked = sorted(result.stats, key=lambda s: (bool(s.failed), s.late, s.p99_latency if s.latencies else 0),
                    reverse=True)
    for s in ranked[:rows]:
        e2 = f"{s.e2:.4e}" if s.e2 is not None else "–"
        lines.append(f"| {s.namespace} | {s.samples} | {s.late} | {s.p99_latency * 1e3:.0f} | {s.fallbacks} | "
                     f"{s.watchdog} | {s.resets} | {e2} | {s.failed or 'ok'} |")
    loop_samples = sum(s.samples for s in result.stats)
    lines += ["", f"{len(result.stats)} loops, {loop_samples} loop-samples in {result.wall:.0f} s: late "
                  f"{result.late}, p99 latency {result.p99_latency * 1e3:.0f} ms ({result.steady_p99_latency * 1e3:.0f} "
                  f"after the first sample), CPU "
                  f"{'–' if result.steady_cpu_us is None else f'{result.steady_cpu_us:.0f}'} µs per loop-sample while "
                  "every loop runs "
                  f"({1e6 * result.cpu_seconds / max(loop_samples, 1):.0f} with start-up), memory "
                  f"{result.peak_rss_mb / max(len(result.stats), 1):.2f} MB per loop ({result.peak_rss_mb:.0f} MB "
                  f"in {len(result.workers)} workers); restarts {sum(w.restarts for w in result.workers)}"]
    return "\n".join(lines)
