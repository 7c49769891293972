"""estimator_node: adapts the network weights (eqs. 9-15) from ``levels`` and ``flows``
and publishes X_hat_k on ``weights`` plus ``estimator/diagnostics`` every sample.

Sample k is processed once levels_k and, for k > 0, flows_k-1 are in (lockstep);
in realtime mode a missing flows_k-1 is replaced by the last flows received,
as the plant's zero-order hold does, and a jump in the sample index (samples
missed while this node was down) re-synchronizes the history before updates
resume. With ``checkpoint`` set, the filter state is saved every
``checkpoint_every`` samples and restored at start-up.
"""

from __future__ import annotations

import os
import zipfile

import numpy as np

from ddpc_common import contract, health
from ddpc_common.node_base import DdpcNode, RecentValues, configuration
from ddpc_common.node_main import run_node
from ddpc_common.settings import from_parameters
from ddpc_common.shared_parameters import (
    signal_topics,
)
from ddpc_common.writers import later

from .errors import EstimatorParameterError, NetworkShapeError
from .estimator import EstimatorStep, NetworkEstimator
from .estimator_parameters import PARAMETERS
from .kalman import FilterSettings
from .network import NetworkDimensions


class EstimatorNode(DdpcNode):
    default_name = "estimator_node"
    specs = PARAMETERS
    health_kind = "estimator"

    def __init__(self, node_name: str | None = None, **options):
        super().__init__(node_name, **options)
        p = self.parameters
        with configuration(EstimatorParameterError, NetworkShapeError):
            self.dims = NetworkDimensions(p["outputs"], p["inputs"], p["output_lags"], p["input_lags"])
            settings = from_parameters(FilterSettings, p)
            self.estimator = NetworkEstimator(self.dims, settings, p["filter"], p["max_covariance_trace"])
        self.next_sample = 0
        self.resync_needed = False
        self.levels: dict[int, contract.ArrayMessage] = {}
        self.flows: dict[int, list] = {}  # sample -> [(values, source time or None)], first first
        self.levels_stamps: dict[int, float | None] = {}  # sample -> when its levels were written, s
        self.last_flows: np.ndarray | None = None
        self.used_flows = RecentValues()  # the flows put into the regressor, by sample
        self.used_levels = RecentValues()  # the levels processed, by sample
        self.last_output = None  # (sample, time, EstimatorStep) last published
        self.publish_weights = self.array_publisher(contract.WEIGHTS)
        self.publish_diagnostics = self.array_publisher(contract.ESTIMATOR_DIAGNOSTICS)
        if p["checkpoint"] and os.path.exists(p["checkpoint"]):
            with configuration(EstimatorParameterError, NetworkShapeError):
                self._restore(p["checkpoint"])
        self.levels_topic, self.flows_topic = signal_topics(p)
        self.array_subscription(self.levels_topic, self.on_levels)
        self.array_subscription(self.flows_topic, self.on_flows)
        self.guard_writers({self.levels_topic: p["levels_writers"], self.flows_topic: p["flows_writers"]})
        self.serve_live_parameters(PARAMETERS, self._check_change, (EstimatorParameterError,))
        self.start_health_timer()

    def awaited(self) -> str:
        """The levels of the next sample, or, once they are in, the flows of the one before."""
        return "flows" if self.next_sample in self.levels else "levels"

    def _check_change(self, changes: dict) -> None:
        """A live change as a whole (alpha, beta, adapt): the filter settings it gives must be valid."""
        from_parameters(FilterSettings, {**self.parameters, **changes})

    def _apply_changes(self, k: int, time_s: float) -> None:
        for changes, _, _ in self.due_changes(k, time_s):
            if self.estimator.apply_changes(changes):
                self.get_logger().info(f"sample {k}: the model restarts from x_0 and P_0 (reset_model)")
                self.set_live_parameters({"reset_model": False}, "the estimator, after the reset")

    def describe(self) -> str:
        p = self.parameters
        return (f"r = {p['outputs']}, m = {p['inputs']}, n_y = {p['output_lags']}, n_u = {p['input_lags']}, "
                f"{p['filter']} filter, "
                f"alpha = {p['alpha']:g}, beta = {p['beta']:g}, {p['mode']}")

    def summary(self) -> str:
        k = self.next_sample
        waiting = ""
        if not self._done(k):
            missing = [f"levels {k}"] if k not in self.levels else []
            missing += [f"flows {k - 1}"] if k > 0 and k - 1 not in self.flows else []
            waiting = f", waiting for {' and '.join(missing) or 'nothing'} (held: levels {sorted(self.levels)[:3]}" \
                      f", flows {sorted(self.flows)[:3]})"
        return f"{k} samples{waiting}, {self.estimator.resets} filter reset(s); {super().summary()}"

    def _restore(self, path: str) -> None:
        try:
            with np.load(path) as data:
                state = {name: data[name] for name in data.files}
        except (OSError, ValueError, zipfile.BadZipFile) as error:
            raise EstimatorParameterError(f"checkpoint {path} cannot be read ({error}): delete it to start afresh")
        self.estimator.restore(state)
        self.next_sample = int(state["next_sample"][0])
        self.last_flows = state["last_flows"] if state["last_flows"].size else None
        self.resync_needed = True  # samples were probably missed while we were down
        self.get_logger().info(f"resumed from checkpoint {path} at sample {self.next_sample}")

    def _save(self, path: str) -> None:
        state = self.estimator.state()
        state["next_sample"] = np.array([self.next_sample])
        state["last_flows"] = np.zeros(0) if self.last_flows is None else self.last_flows
        temporary = path + ".tmp.npz"
        np.savez(temporary, **state)
        os.replace(temporary, path)  # atomic: a crash leaves the old or the new checkpoint

    def _done(self, sample: int) -> bool:
        samples = self.parameters["samples"]
        return bool(samples) and sample >= samples

    def on_levels(self, dims, data_offset, data) -> None:
        message = self.receive(self.levels_topic, dims, data_offset, data, (self.dims.outputs,))
        if message is None or self._done(message.sample):
            return
        if message.sample < self.next_sample or message.sample in self.levels:
            if self.used_levels.differs(message.sample, message.values, self.levels):
                self.conflict(f"levels for sample {message.sample}: {message.values.tolist()} differ from the "
                              "first received (two plants?)")
                return
            self.reject("duplicate", f"levels for sample {message.sample} already received")
            if message.sample == self.next_sample - 1 and self.last_output is not None:
                self._publish(*self.last_output)  # lockstep re-send: a reader may have missed our answer
            return
        if message.sample > self.next_sample + self.parameters["max_ahead"]:
            self.reject("sample", f"levels for sample {message.sample}, far ahead of {self.next_sample}")
            return
        self.levels[message.sample] = message
        self.levels_stamps[message.sample] = self.source.stamp
        self._process()

    def on_flows(self, dims, data_offset, data) -> None:
        message = self.receive(self.flows_topic, dims, data_offset, data, (self.dims.inputs,))
        if message is None:
            return
        differs = self.used_flows.differs(message.sample, message.values)
        if differs is not None:
            if differs:
                self.conflict(f"flows for sample {message.sample}: {message.values.tolist()} after "
                              f"{self.used_flows.values[message.sample].tolist()} were used (two writers?)")
            else:
                self.reject("duplicate", f"flows for sample {message.sample} already used")
            return
        if message.sample < self.next_sample - 1:
            self.reject("stale", f"flows for sample {message.sample}, already at {self.next_sample}")
            return
        if message.sample > self.next_sample + self.parameters["max_ahead"]:
            self.reject("sample", f"flows for sample {message.sample}, far ahead of {self.next_sample}")
            return
        candidates = self.flows.setdefault(message.sample, [])
        for i, (values, stamp) in enumerate(candidates):
            if np.array_equal(values, message.values):
                # the same value written again: keep the later writing, or a copy written ahead of its levels
                # (an intruder's, before its writer was named) hides the controller's causal one for ever
                candidates[i] = (values, later(stamp, self.source.stamp))
                self.reject("duplicate", f"flows for sample {message.sample} already received")
                return
        candidates.append((message.values, self.source.stamp))
        self._process()

    def _flows_for(self, sample: int):
        """The flows of ``sample`` that may be used: written after its levels, and only one value.

        Returns the values, or None if none is in yet; flows written before the
        levels of their sample are refused (causality); two different causal
        values are a conflict (the first is kept, adaptation stops).
        """
        levels_time = self.levels_stamps.get(sample)
        causal = [values for values, stamp in self.flows.pop(sample, [])
                  if not self.written_before_levels("flows", sample, stamp, levels_time)]
        if any(not np.array_equal(values, causal[0]) for values in causal[1:]):
            self.conflict(f"flows for sample {sample}: {len(causal)} different values (two writers?)")
        if causal:
            self.last_flows = causal[0]
            self.used_flows.add(sample, causal[0])
            return causal[0]
        return None

    def _process(self) -> None:
        realtime = self.parameters["mode"] == "realtime"
        while self.levels:
            newest = max(self.levels)
            if self.resync_needed or (realtime and self.next_sample not in self.levels):
                self._resync(newest)
                continue
            k = self.next_sample
            if newest - k >= self.parameters["resync_after"] and (
                    k not in self.levels or (k > 0 and k - 1 not in self.flows)):
                # lockstep, but the loop went on without us (the controller's watchdog) and what we wait for
                # was lost: waiting would be forever
                self.warn_limited("behind", f"sample {k}: still waiting for {'levels' if k not in self.levels else 'flows'}"
                                            f" while the levels are at {newest}: re-synchronizing")
                self._resync(newest)
                continue
            if k not in self.levels:
                return
            previous = None
            if k > 0:
                previous = self._flows_for(k - 1) if k - 1 in self.flows else None
                if previous is None:
                    if not realtime:
                        return  # wait for flows_k-1
                    previous = self.last_flows if self.last_flows is not None else np.zeros(self.dims.inputs)
            message = self.levels.pop(k)
            self.used_levels.add(k, message.values)
            self._apply_changes(k, message.time)
            step = self.estimator.make_step(message.values, previous,
                                            adapt=self.estimator.adapt and not self.safe_mode)
            if step.reset_reason:
                self.warn_limited("reset", f"sample {k}: filter reset ({step.reset_reason}); "
                                           f"{self.estimator.resets} reset(s) so far")
            if self._finish(k, message.time, step):
                return

    def _resync(self, sample: int) -> None:
        """Jump to ``sample`` after a gap: refill the history, publish the weights we have."""
        message = self.levels.pop(sample)
        for old in [s for s in self.levels if s < sample]:
            del self.levels[old]
        previous = self._flows_for(sample - 1) if sample - 1 in self.flows else self.last_flows
        if self.next_sample > 0 or self.resync_needed:
            self.get_logger().warning(f"samples {self.next_sample}..{sample - 1} missed: re-synchronizing, "
                                        f"updates resume after {max(self.dims.output_lags, self.dims.input_lags)} samples")
        self.resync_needed = False
        self.estimator.resync(message.values, previous)
        self.next_sample = sample
        self._finish(sample, message.time, None)

    def _finish(self, sample: int, time_s: float, step) -> bool:
        """Publish sample's output, checkpoint, advance; True when the run is over."""
        if step is None:
            step = EstimatorStep(self.estimator.filter.weights, np.zeros(self.dims.outputs),
                                 self.estimator.filter.covariance_trace, False)
        self.last_output = (sample, time_s, step)
        self._publish(sample, time_s, step)
        self.next_sample = sample + 1
        self.flows = {s: f for s, f in self.flows.items() if s >= sample}
        self.levels_stamps = {s: t for s, t in self.levels_stamps.items() if s >= sample}
        path = self.parameters["checkpoint"]
        if path and self.next_sample % self.parameters["checkpoint_every"] == 0:
            self._save(path)
        if self._done(self.next_sample):
            self.finish()
            return True
        return False

    def _publish(self, sample: int, time_s: float, step) -> None:
        self.publish_weights(sample, time_s, step.weights)
        values = [*step.innovation, step.covariance_trace, float(step.updated), float(self.estimator.resets),
                  float(self.estimator.warmup), float(self.changes_applied), *self.rejected_counts()]
        self.publish_diagnostics(sample, time_s, values)
        problems = [(health.WARN, "warming up: the regressor refills after a gap")] if self.estimator.warmup else []
        self.report_health("estimator", contract.estimator_fields(self.dims.outputs), values, problems)


def main(args=None):
    return run_node(EstimatorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
