"""plant_node: the simulated three-tank plant on the ddpc topics.

Publishes ``levels`` (m) and ``plant/diagnostics`` every sample; applies the
latest ``flows`` (m^3/s) with a zero-order hold.

* lockstep: publishes levels_k, waits for flows_k, steps, publishes levels_k+1
  (re-sending levels_k if nothing arrives within ``resend_timeout``);
* realtime: steps on a timer of sample_time / rate with whatever flows arrived last.
"""

from __future__ import annotations

import time

import numpy as np

from ddpc_common import contract, health
from ddpc_common.node_base import DdpcNode, RecentValues, configuration
from ddpc_common.node_main import run_node
from ddpc_common.shared_parameters import signal_topics

from .errors import PlantParameterError
from .events import PlantEvents, events_from_json
from .plant_parameters import PARAMETERS, plant_from_parameters


class SimulatedPlantNode(DdpcNode):
    """A simulated plant on the ddpc topics. A subclass names its ``default_name`` and parameter ``specs``, and
    ``make_plant(parameters)``, which builds
    the pure model (``levels``, and ``make_step(flows)`` returning a
    :class:`~ddpc_plant.three_tank.PlantStep`), the model's own validation ``errors`` (exit status 2),
    ``inputs`` (m) and a ``label`` for the log."""

    inputs = 2
    errors: tuple[type[Exception], ...] = ()
    make_plant = None  # staticmethod(parameters dict -> model)

    def label(self) -> str:
        return "plant"

    health_kind = "plant"

    def __init__(self, node_name: str | None = None, **options):
        super().__init__(node_name, **options)
        p = self.parameters
        with configuration(*self.errors, PlantParameterError):
            self.plant = self.make_plant(p)
            self.events = PlantEvents(self.plant, events_from_json(p["events"]), self.inputs)
        self.outputs = len(self.plant.levels)
        self.sample = 0
        self.started = False
        self.flows = np.zeros(self.inputs)  # zero-order hold
        self.flows_sample = -1  # sample index of the flows held (realtime)
        self.received = RecentValues()  # the flows acted on, by sample
        self.applied = np.zeros(self.inputs)  # what the pumps did last
        self.sent_at: dict[int, float] = {}  # sample -> wall-clock time its levels were first written, s
        self.latency = -1.0  # s from levels_k to flows_k of the current sample (-1: not yet)
        self.last_sent = 0.0
        self.measured = self.events.measure(0.0)  # what the sensors report for the current sample (once each)
        self._matched_at: float | None = None
        self.levels_topic, self.flows_topic = signal_topics(p)
        self.publish_levels = self.array_publisher(self.levels_topic)
        self.publish_diagnostics = self.array_publisher(contract.PLANT_DIAGNOSTICS)
        self.array_subscription(self.flows_topic, self.on_flows)
        if p["mode"] == "lockstep":
            self.sample_timer(0.02, self.on_lockstep_timer)
        else:
            period = p["sample_time"] / p["rate"]
            self.sample_timer(period, self.on_realtime_timer, phase=p["phase"] * period)
        self.guard_writers({self.flows_topic: p["flows_writers"]})
        self.start_health_timer()

    def awaited(self) -> str:
        """Its readers before the start; then, in lockstep, the flows of the sample."""
        return "flows" if self.started else "readers of levels"

    def describe(self) -> str:
        p = self.parameters
        pace = "lockstep" if p["mode"] == "lockstep" else f"realtime at {p['rate']:g}x"
        return f"{self.label()}, {pace}, Ts = {p['sample_time']:g} s, {p['samples'] or 'unlimited'} samples"

    def summary(self) -> str:
        return f"{self.sample} samples; {super().summary()}"

    @property
    def time(self) -> float:
        return self.sample * self.parameters["sample_time"]

    def _ready(self) -> bool:
        """True once enough readers, and the named ones, matched and start_delay has passed since (checked on
        the timer)."""
        if self.subscriber_count(self.levels_topic) < self.parameters["wait_for_subscribers"] or \
                not self._named_readers_matched():
            self._matched_at = None
            return False
        if self._matched_at is None:
            self._matched_at = time.monotonic()
        return time.monotonic() - self._matched_at >= self.parameters["start_delay"]

    def _named_readers_matched(self) -> bool:
        """True when every node of ``wait_for_readers`` has a reader on the levels topic (the ROS graph)."""
        names = [name.strip() for name in self.parameters["wait_for_readers"].split(",") if name.strip()]
        if not names:
            return True
        prefix = self.get_namespace().rstrip("/")
        wanted = {name if name.startswith("/") else f"{prefix}/{name}" for name in names}
        topic = self._publishers_by_topic[self.levels_topic.name].topic_name
        found = {f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                 for info in self.get_subscriptions_info_by_topic(topic)}
        return wanted <= found

    def _send(self) -> None:
        if self.sample not in self.sent_at:
            self.sent_at = {self.sample: time.time()}  # before the write: the message's source time is later
        self.publish_levels(self.sample, self.time, self.measured)
        self.last_sent = time.monotonic()

    def _acausal(self, sample: int) -> bool:
        """True (and counted) if flows for ``sample`` were written before its levels were."""
        return self.written_before_levels("flows", sample, self.source.stamp, self.sent_at.get(sample))

    def _safe_flows(self) -> np.ndarray:
        """Conflict on flows: hold what the pumps did before, or stop them when a tank is near its top."""
        threshold = self.parameters["pumps_off_level"]
        if threshold < 0:
            threshold = 0.9 * self.plant.parameters.max_level
        if np.any(self.measured >= threshold):
            return np.zeros(self.inputs)
        return self.applied

    def _step(self, flows) -> None:
        age = float(self.sample - self.flows_sample) if self.flows_sample >= 0 else -1.0
        timing = [age, self.latency]
        self.latency = -1.0
        if self.safe_mode:
            flows = self._safe_flows()
        step = self.events.make_step(self.time, flows)
        self.applied = np.asarray(step.applied_flows, dtype=float)
        overflow = [1.0 if i in step.overflow else 0.0 for i in range(self.outputs)]
        empty = [1.0 if i in step.empty else 0.0 for i in range(self.outputs)]
        if step.overflow:
            self.warn_limited("overflow", f"sample {self.sample}: tank(s) {[i + 1 for i in step.overflow]} overflow "
                                          f"at H_max = {self.plant.parameters.max_level} m (level clipped)")
        if step.empty:
            self.warn_limited("empty", f"sample {self.sample}: tank(s) {[i + 1 for i in step.empty]} ran empty")
        values = [*step.applied_flows, float(step.flows_saturated), *overflow, *empty, *timing, *self.rejected_counts()]
        self.publish_diagnostics(self.sample, self.time, values)
        problems = [(health.WARN, f"tank(s) {[i + 1 for i in step.overflow]} overflow")] if step.overflow else []
        if step.empty:
            problems.append((health.WARN, f"tank(s) {[i + 1 for i in step.empty]} empty"))
        if timing[0] > 0:
            problems.append((health.WARN, f"flows {timing[0]:g} sample(s) late: the last ones held"))
        self.report_health("plant", contract.plant_fields(self.outputs, self.inputs), values, problems)
        self.sample += 1
        self.measured = self.events.measure(self.time)
        samples = self.parameters["samples"]
        self._send()  # the measurement of the new sample (the last one closes the run)
        if samples and self.sample >= samples:
            self.finish()

    def on_flows(self, dims, data_offset, data) -> None:
        message = self.receive(self.flows_topic, dims, data_offset, data, (self.inputs,))
        if message is None:
            return
        k = message.sample
        if self.parameters["mode"] == "lockstep":
            if self._again(k, message.values):
                return
            if not self.started or k != self.sample:
                kind = "duplicate" if k < self.sample else "sample"
                self.reject(kind, f"flows for sample {k}, waiting for {self.sample}")
                return
            if self._acausal(k):
                return
            self.received.add(k, message.values)
            self.flows_sample, self.latency = k, self._latency(k)
            self._step(message.values)
        else:
            if k > self.sample:
                self.reject("sample", f"flows for future sample {k} (now {self.sample})")
                return
            if self._again(k, message.values):
                return
            if k < self.flows_sample:
                self.reject("stale", f"flows for sample {k}, already holding those of {self.flows_sample}")
                return
            if self._acausal(k):
                return
            self.flows, self.flows_sample = message.values, k
            if k == self.sample:
                self.latency = self._latency(k)
            self.received.add(k, message.values)

    def _latency(self, sample: int) -> float:
        sent = self.sent_at.get(sample)
        return time.time() - sent if sent is not None else -1.0

    def _again(self, sample: int, values) -> bool:
        """True (and counted) for a second flows message of a sample already acted on: a re-send, or a
        conflict."""
        differs = self.received.differs(sample, values)
        if differs is None:
            return False
        if differs:
            self.conflict(f"flows for sample {sample}: {np.asarray(values).tolist()} after "
                          f"{self.received.values[sample].tolist()} (two writers?)")
        else:
            self.reject("duplicate", f"flows for sample {sample} again")
        return True

    def on_lockstep_timer(self) -> None:
        if not self.started:
            if self._ready():
                self.started = True
                self._send()
        elif time.monotonic() - self.last_sent > self.parameters["resend_timeout"]:
            self._send()

    def on_realtime_timer(self) -> None:
        if not self.started:
            if self._ready():
                self.started = True
                self._send()
            return
        self._step(self.flows)


class PlantNode(SimulatedPlantNode):
    """The three tanks of section 4 (eqs. 33-39)."""

    default_name = "plant_node"
    specs = PARAMETERS
    errors = (PlantParameterError,)
    make_plant = staticmethod(plant_from_parameters)

    def label(self) -> str:
        return f"three tanks ({self.parameters['integrator']})"


def main(args=None):
    return run_node(PlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
