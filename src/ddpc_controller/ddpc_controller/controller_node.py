"""controller_node: training excitation (41), then min-LS (28) or MPC (32).

Subscribes to ``levels`` and ``weights``; once both are in for sample k it
publishes ``flows`` (m^3/s), ``reference`` (m) and ``controller/diagnostics``.
"""

from __future__ import annotations

import numpy as np

from ddpc_common import contract, health
from ddpc_common.node_base import DdpcNode, RecentValues, configuration
from ddpc_common.node_main import run_node
from ddpc_common.shared_parameters import (
    signal_topics,
)
from ddpc_common.writers import later
from ddpc_estimator.errors import NetworkShapeError
from ddpc_estimator.network import NetworkDimensions

from .controller import AdaptiveController
from .controller_parameters import PARAMETERS, apply_parameter_changes, settings_from_parameters
from .errors import ControllerParameterError


class ControllerNode(DdpcNode):
    """Runs the control law once levels_k and weights_k are in.

    Watchdog: if the weights fall ``watchdog_samples`` samples behind the levels
    (estimator down or late), the controller stops waiting and takes the safe
    action for every sample until fresh weights return: hold the last flows, or
    set every input to its ``flow_min`` (pumps off) when a level is at or above ``pumps_off_level``.
    Warm-up: after a gap in the levels (or a start in the middle of a run) the
    regressor history is not consecutive, so for max(n_y, n_u) samples the
    controller holds the flows the plant last applied, then resumes the law.
    """

    default_name = "controller_node"
    specs = PARAMETERS
    health_kind = "controller"

    def __init__(self, node_name: str | None = None, **options):
        super().__init__(node_name, **options)
        p = self.parameters
        with configuration(ControllerParameterError, NetworkShapeError):
            self.dims = NetworkDimensions(p["outputs"], p["inputs"], p["output_lags"], p["input_lags"])
            self.controller = AdaptiveController(self.dims, settings_from_parameters(p), p["sample_time"])
        self.warmup_length = max(p["output_lags"], p["input_lags"])
        self.next_sample = 0
        self.consecutive = self.warmup_length  # a run that starts at sample 0 starts from rest: history is right
        self.stale = False  # watchdog engaged
        self.applied = None  # flows the plant last reported applying
        self.levels: dict[int, contract.ArrayMessage] = {}
        self.weights: dict[int, contract.ArrayMessage] = {}
        self.last_output = None  # (sample, time, ControlResult) last published
        self.levels_topic, self.flows_topic = signal_topics(p)
        self.publish_flows = self.array_publisher(self.flows_topic)
        self.publish_reference = self.array_publisher(contract.REFERENCE)
        self.publish_diagnostics = self.array_publisher(contract.CONTROLLER_DIAGNOSTICS)
        self.array_subscription(self.levels_topic, self.on_levels)
        self.array_subscription(contract.WEIGHTS, self.on_weights)
        self.array_subscription(contract.PLANT_DIAGNOSTICS, self.on_plant_diagnostics)
        self.array_subscription(contract.SETPOINT, self.on_setpoint)
        self.guard_writers({self.levels_topic: p["levels_writers"], contract.PLANT_DIAGNOSTICS: p["levels_writers"],
                            contract.WEIGHTS: p["weights_writers"], contract.SETPOINT: p["setpoint_writers"]})
        self.stamps: dict[tuple[str, int], float | None] = {}  # (topic, sample) -> when it was written, s
        self.processed = {"levels": RecentValues(), "weights": RecentValues()}  # what was acted on, by sample
        self.serve_live_parameters(PARAMETERS, self._check_change, (ControllerParameterError,))
        self.start_health_timer()

    def awaited(self) -> str:
        """The levels of the next sample, or, once they are in, its weights."""
        return "weights" if self.next_sample in self.levels else "levels"

    def _check_change(self, changes: dict) -> None:
        """A live change as a whole: the settings it gives and the law built from them must be valid, and the
        setpoint limits ordered (raises with the reason; nothing is applied)."""
        settings = apply_parameter_changes(self.controller.settings, changes)
        AdaptiveController.build_law(self.dims, settings)
        low = changes.get("setpoint_min", self.parameters["setpoint_min"])
        high = changes.get("setpoint_max", self.parameters["setpoint_max"])
        if low > high:
            raise ControllerParameterError(f"setpoint_min={low} is above setpoint_max={high}")

    def _apply_changes(self, k: int, time_s: float) -> None:
        """The operations due and the accepted changes, in force from sample k."""
        for changes, _, _ in self.due_changes(k, time_s):
            self.controller.retune(apply_parameter_changes(self.controller.settings, changes))

    def describe(self) -> str:
        p = self.parameters
        law = "min-LS (eq. 28)" if p["law"] == "minls" else (
            f"MPC (eq. 32), n_p = {p['horizon']}, n_c = {p['control_horizon'] or p['horizon'] - 1}, "
            f"QP {p['qp_backend']}")
        bounds = "".join(f", soft bound {b.name} on output {b.output}" for b in self.controller.settings.soft_bounds)
        return f"law {law}{bounds}, training {p['training.duration']:g} s"

    def summary(self) -> str:
        return f"{self.next_sample} samples; {super().summary()}"

    def _accept(self, store: dict, message, what: str) -> bool:
        if message is None:
            return False
        samples = self.parameters["samples"]
        if samples and message.sample >= samples:
            return False
        if message.sample < self.next_sample or message.sample in store:
            if self.processed[what].differs(message.sample, message.values, store):
                self.conflict(f"{what} for sample {message.sample} differ from the first received (two writers?)")
                return False
            if what == "weights" and self.stale:
                return True  # the estimator is back: leave the watchdog state, nothing to compute
            if what == "weights" and message.sample in store:  # the later writing is judged (estimator_node)
                key = ("weights", message.sample)
                self.stamps[key] = later(self.stamps.get(key), self.source.stamp)
            self.reject("duplicate", f"{what} for sample {message.sample} already received")
            if message.sample == self.next_sample - 1 and self.last_output is not None:
                self._publish(*self.last_output)  # lockstep re-send: the plant may have missed our flows
            return False
        if message.sample > self.next_sample + self.parameters["max_ahead"]:
            self.reject("sample", f"{what} for sample {message.sample}, far ahead of {self.next_sample}")
            return False
        store[message.sample] = message
        self.stamps[(what, message.sample)] = self.source.stamp
        return True

    def _acausal_weights(self, k: int) -> bool:
        """True (and counted) if the weights of sample k were written before its levels were."""
        if not self.written_before_levels("weights", k, self.stamps.get(("weights", k)),
                                          self.stamps.get(("levels", k))):
            return False
        del self.weights[k]
        return True

    def on_levels(self, dims, data_offset, data) -> None:
        if self._accept(self.levels, self.receive(self.levels_topic, dims, data_offset, data, (self.dims.outputs,)), "levels"):
            self._process()

    def on_weights(self, dims, data_offset, data) -> None:
        shape = (self.dims.outputs, self.dims.regressor_size)
        if self._accept(self.weights, self.receive(contract.WEIGHTS, dims, data_offset, data, shape), "weights"):
            if self.stale:
                self.stale = False
                self.get_logger().info("weights are back: watchdog released")
            self._process()

    def setpoint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) per controlled output: [setpoint_min, setpoint_max], within output_range for an
        output that a row of L selects alone (a unit row), output units."""
        p, selection = self.parameters, np.asarray(self.controller.settings.selection)
        low = np.full(len(selection), p["setpoint_min"])
        high = np.full(len(selection), p["setpoint_max"])
        alone = (np.count_nonzero(selection, axis=1) == 1) & np.isclose(selection.max(axis=1), 1.0)
        low[alone] = np.maximum(low[alone], p["output_range"][0])
        high[alone] = np.minimum(high[alone], p["output_range"][1])
        return low, high

    def on_setpoint(self, dims, data_offset, data) -> None:
        """New references, in force from sample data[0] on, or at once if that is past (l values, within
        :meth:`setpoint_limits`). The newest message wins (Controller.set_reference)."""
        controlled = len(self.controller.settings.selection)
        message = self.receive(contract.SETPOINT, dims, data_offset, data, (controlled,),
                               expected=f"{controlled} values expected (one per controlled output)")
        if message is None:
            return
        low, high = self.setpoint_limits()
        values = message.values.tolist()
        if np.any(message.values < low) or np.any(message.values > high):
            limits = ", ".join(f"[{a:g}, {b:g}]" for a, b in zip(low, high))
            self.reject("range", f"setpoint {values} outside {limits} (setpoint_min, setpoint_max, output_range)")
            return
        effective = max(message.sample, self.next_sample)
        self.controller.set_reference(effective * self.parameters["sample_time"], message.values)
        late = f" (asked from sample {message.sample}, already past: at once)" if effective > message.sample else ""
        self.get_logger().info(f"setpoint {values} in force from sample {effective}{late}")

    def on_plant_diagnostics(self, dims, data_offset, data) -> None:
        fields = len(contract.plant_fields(self.dims.outputs, self.dims.inputs))
        message = self.receive(contract.PLANT_DIAGNOSTICS, dims, data_offset, data, (fields,))
        if message is not None:
            self.applied = message.values[: self.dims.inputs].copy()

    def _hold_flows(self):
        if self.applied is not None:
            return self.applied
        return self.controller.last_flows

    def _process(self) -> None:
        while self.levels:
            k = self.next_sample
            if k not in self.levels:  # samples missed: continue from the oldest one we have
                k = min(self.levels)
                if k > self.next_sample:
                    self.consecutive = 0
            self._apply_changes(k, self.levels[k].time)
            if self.safe_mode:
                self._safe_action(k, "conflict", self.safe_mode)
            elif k in self.weights and not self._acausal_weights(k):
                self._step(k, self.levels.pop(k), self.weights.pop(k))
            elif self.stale or max(self.levels) - k >= self.parameters["watchdog_samples"]:
                self._watchdog(k)
            else:
                return
            if self._finished():
                return

    def _step(self, k: int, levels, weights) -> None:
        self.processed["levels"].add(k, levels.values)
        self.processed["weights"].add(k, weights.values)
        if self.consecutive < self.warmup_length and not self.controller.settings.training.active(levels.time):
            result = self.controller.hold_step(levels.values, self._hold_flows(), status="warming_up",
                                               reason="history re-filling after a gap")
        else:
            result = self.controller.make_step(levels.time, levels.values, weights.values)
            if result.fallback_reason:
                self.warn_limited("fallback", f"sample {k}: {result.law} because {result.fallback_reason}")
        self.consecutive += 1
        self._emit(k, levels.time, result)

    def _watchdog(self, k: int) -> None:
        """Safe action for sample k (weights too old)."""
        if not self.stale:
            self.stale = True
            self.get_logger().warning(f"sample {k}: no weights for {self.parameters['watchdog_samples']} samples: "
                                        "watchdog engaged (hold, or pumps off near H_max)")
        self._safe_action(k, "watchdog", "weights stale")

    def _safe_action(self, k: int, status: str, reason: str) -> None:
        """Sample k without the law: hold the last flows, or every input to flow_min near H_max."""
        levels = self.levels.pop(k)
        self.processed["levels"].add(k, levels.values)
        high = bool(np.any(levels.values >= self.parameters["pumps_off_level"]))
        if high:
            result = self.controller.hold_step(levels.values, self.controller.settings.flow_min, law="pumps_off",
                                               status=status, reason=f"{reason} and a level near H_max")
        else:
            result = self.controller.hold_step(levels.values, self.controller.last_flows, status=status,
                                               reason=reason)
        self.weights.pop(k, None)
        self.consecutive += 1
        self._emit(k, levels.time, result)

    def _emit(self, k: int, time_s: float, result) -> None:
        self.last_output = (k, time_s, result)
        self._publish(k, time_s, result)
        self.next_sample = k + 1
        self.weights = {s: w for s, w in self.weights.items() if s > k}
        self.stamps = {key: t for key, t in self.stamps.items() if key[1] > k}

    def _finished(self) -> bool:
        samples = self.parameters["samples"]
        if samples and self.next_sample >= samples:
            self.finish()
            return True
        return False

    def _publish(self, sample: int, time_s: float, result) -> None:
        self.publish_flows(sample, time_s, result.flows)
        self.publish_reference(sample, time_s, self.controller.reference(time_s))
        values = [
            contract.LAW_CODES[result.law], contract.STATUS_CODES.get(result.status, -1),
            -1 if result.rank is None else result.rank, result.iterations, result.solve_time, result.slack,
            float(result.saturated), float(bool(result.fallback_reason)), float(self.stale),
            float(self.changes_applied), *self.rejected_counts(),
        ]
        self.publish_diagnostics(sample, time_s, values)
        problems = [(health.WARN, f"fallback: {result.fallback_reason}")] if result.fallback_reason else []
        if self.stale:
            problems.append((health.WARN, "watchdog: the weights are late, the safe action holds"))
        mode = self.controller.settings.control_mode
        if mode != "auto":  # a loop out of auto is what an operator's overview shows first
            problems.append((health.WARN, f"control_mode {mode}: " + ("the operator's flows" if mode == "manual"
                                                                      else "the last flows frozen")))
        self.report_health("controller", (*contract.CONTROLLER_FIELDS, "control_mode"), (*values, mode),
                            problems)


def main(args=None):
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
