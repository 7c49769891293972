"""controller_node: training excitation (41), then min-LS (28) or MPC (32).

Subscribes to ``levels`` and ``weights``; once both are in for sample k it
publishes ``flows`` (m^3/s), ``reference`` (m) and ``controller/diagnostics``.
"""

from __future__ import annotations

import math

import numpy as np

from ddpc_common import contract
from ddpc_common.errors import ParameterError
from ddpc_common.node_base import DdpcNode, configuration
from ddpc_common.node_main import run_node
from ddpc_common.parameters import ParameterSpec
from ddpc_estimator.errors import NetworkShapeError
from ddpc_estimator.network import NetworkDimensions

from .controller import AdaptiveController, ControllerSettings
from .errors import ControllerParameterError
from .predictive import SoftOutputBound
from .references import PiecewiseConstant, TrainingExcitation

PARAMETERS = [
    ParameterSpec("law", "mpc", "Control law after training: minls (eq. 28) or mpc (eq. 32)", choices=("minls", "mpc")),
    ParameterSpec("horizon", 20, "n_p, prediction horizon (samples)", 2, 500),
    ParameterSpec("control_horizon", 0, "n_c, free moves (0: n_p - 1)", 0, 499),
    ParameterSpec("qp_backend", "osqp", "QP solver: osqp or daqp", choices=("osqp", "daqp")),
    ParameterSpec("rank_tolerance", 1e-9, "min-LS: singular values below this times sigma_max count as 0", 0.0, 0.999),
    ParameterSpec("outputs", 3, "r, measured outputs on the levels topic (must match the estimator)", 1, 1000),
    ParameterSpec("inputs", 2, "m, inputs on the flows topic (must match the estimator)", 1, 1000),
    ParameterSpec("selection", [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
                  "L (eq. 22), l x r row-major: which outputs are controlled (paper: h1, h2)", -1e6, 1e6),
    ParameterSpec("output_lags", 5, "n_y, must match the estimator", 1, 100),
    ParameterSpec("input_lags", 5, "n_u, must match the estimator", 1, 100),
    ParameterSpec("sample_time", 5.0, "Ts, s", 1e-3, 3600.0),
    ParameterSpec("flow_min", [0.0, 0.0], "Lower bound of each input (eq. 40), m^3/s for the pumps", 0.0, 1.0),
    ParameterSpec("flow_max", [1e-4, 1e-4], "Upper bound of each input (eq. 40), m^3/s for the pumps", 0.0, 1.0),
    ParameterSpec("training_duration", 100.0, "Training phase 0 <= t <= this, s (eq. 41)", 0.0, 1e9),
    ParameterSpec("training_amplitude", 2e-5, "u_t amplitude, m^3/s (eq. 41)", 0.0, 1.0),
    ParameterSpec("training_offset", 8e-5, "u_t offset, m^3/s (eq. 41)", 0.0, 1.0),
    ParameterSpec("training_period", 100.0, "u_t period, s (eq. 41)", 1e-3, 1e9),
    ParameterSpec("training_phases", [], "Phase of each input's cosine, rad ([]: all 0, Q1 = Q2 as in eq. 41)",
                  -1e3, 1e3),
    ParameterSpec("reference_delay", 105.0, "References (42-43) start at this time, s (after training)", 0.0, 1e9),
    ParameterSpec("reference_timing", "next", "Aim at z_ref(t_k+1) (next, eq. 23) or z_ref(t_k)", choices=("next", "current")),
    ParameterSpec("reference_h1_ends", [400.0, 700.0, 1500.0], "h1_ref segment end times, s (eq. 42)", 0.0, 1e9),
    ParameterSpec("reference_h1_values", [0.15, 0.3, 0.15], "h1_ref values, m (eq. 42)", 0.0, 10.0),
    ParameterSpec("reference_h2_ends", [400.0, 700.0, 1000.0, 1500.0], "h2_ref segment end times, s (eq. 43)", 0.0, 1e9),
    ParameterSpec("reference_h2_values", [0.2, 0.4, 0.2, 0.05], "h2_ref values, m (eq. 43)", 0.0, 10.0),
    ParameterSpec("reference_initial", [], "l constant references instead of the h1/h2 schedule ([]: the "
                  "schedule); the setpoint topic changes them at run time", -1e9, 1e9),
    ParameterSpec("setpoint_min", -math.inf, "Setpoints below this are rejected (range)", -math.inf, math.inf),
    ParameterSpec("setpoint_max", math.inf, "Setpoints above this are rejected (range)", -math.inf, math.inf),
    ParameterSpec("soft_bound_output", -1, "Output index (0..r-1) with a soft bound, -1: none (eq. 44: 2)", -1, 999),
    ParameterSpec("soft_bound_upper", math.inf, "Soft upper bound, m (inf: none)", -1e9, math.inf),
    ParameterSpec("soft_bound_lower", -math.inf, "Soft lower bound, m (-inf: none)", -math.inf, 1e9),
    ParameterSpec("soft_bound_weights", [1e4, 1e2], "Slack penalty [w2 per m^2, w1 per m]", 0.0, 1e12),
    ParameterSpec("samples", 0, "Stop after this many samples (0: never)", 0, 2**31),
    ParameterSpec("watchdog_samples", 3, "Safe action when the weights are this many samples behind the levels", 1, 10**6),
    ParameterSpec("pumps_off_level", 0.55, "Watchdog: pumps off when a level is at or above this, m", 0.0, 10.0),
    ParameterSpec("max_ahead", 1000, "Reject samples more than this ahead of the one expected", 1, 10**9),
]

def _selection(p: dict) -> tuple[tuple[float, ...], ...]:
    """L (l x r) from its row-major parameter."""
    flat, outputs = p["selection"], p["outputs"]
    if not flat or len(flat) % outputs:
        raise ParameterError(f"parameter 'selection' = {flat} is invalid: valid is l x r = l x {outputs} values, "
                             "row-major, l >= 1")
    return tuple(tuple(flat[i:i + outputs]) for i in range(0, len(flat), outputs))


def _references(p: dict, controlled: int) -> tuple[PiecewiseConstant, ...]:
    """The references in force before any setpoint: constant ones, or the paper's schedule (42-43)."""
    if p["reference_initial"]:
        if len(p["reference_initial"]) != controlled:
            raise ParameterError(f"parameter 'reference_initial' = {p['reference_initial']} is invalid: valid is "
                                 f"l = {controlled} values, one per controlled output")
        return tuple(PiecewiseConstant((0.0,), (value,)) for value in p["reference_initial"])
    if controlled != 2:
        raise ParameterError(f"the h1/h2 reference schedule has 2 profiles but the selection controls {controlled} "
                             "outputs: set 'reference_initial' (and publish setpoints)")
    delay = p["reference_delay"]
    return tuple(
        PiecewiseConstant(tuple(end + delay for end in p[f"reference_{name}_ends"]), tuple(p[f"reference_{name}_values"]))
        for name in ("h1", "h2")
    )


def settings_from_parameters(p: dict) -> ControllerSettings:
    selection = _selection(p)
    references = _references(p, len(selection))
    soft = ()
    if p["soft_bound_output"] >= 0:
        upper = p["soft_bound_upper"] if math.isfinite(p["soft_bound_upper"]) else None
        lower = p["soft_bound_lower"] if math.isfinite(p["soft_bound_lower"]) else None
        if len(p["soft_bound_weights"]) != 2:
            raise ParameterError("parameter 'soft_bound_weights' is invalid: valid is [w2, w1]")
        soft = (SoftOutputBound(p["soft_bound_output"], upper, lower, *p["soft_bound_weights"]),)
    for name in ("flow_min", "flow_max"):
        if len(p[name]) != p["inputs"]:
            raise ParameterError(f"parameter '{name}' = {p[name]} is invalid: valid is m = {p['inputs']} values, "
                                 "one bound per input")
    return ControllerSettings(
        law=p["law"], selection=selection, horizon=p["horizon"], control_horizon=p["control_horizon"] or None,
        lower=tuple(p["flow_min"]), upper=tuple(p["flow_max"]), soft_bounds=soft, references=references,
        training=TrainingExcitation(p["training_duration"], p["training_amplitude"], p["training_offset"],
                                    p["training_period"], p["inputs"], tuple(p["training_phases"])),
        reference_timing=p["reference_timing"], rank_tolerance=p["rank_tolerance"], qp_backend=p["qp_backend"],
    )


class ControllerNode(DdpcNode):
    """Runs the control law once levels_k and weights_k are in.

    Watchdog: if the weights fall ``watchdog_samples`` samples behind the levels
    (estimator down or late), the controller stops waiting and takes the safe
    action for every sample until fresh weights return: hold the last flows, or
    shut both pumps off when a level is at or above ``pumps_off_level``.
    Warm-up: after a gap in the levels (or a start in the middle of a run) the
    regressor history is not consecutive, so for max(n_y, n_u) samples the
    controller holds the flows the plant last applied, then resumes the law.
    """

    def __init__(self, context):
        super().__init__(context)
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
        self.publish_flows = context.publisher(contract.FLOWS)
        self.publish_reference = context.publisher(contract.REFERENCE)
        self.publish_diagnostics = context.publisher(contract.CONTROLLER_DIAGNOSTICS)
        context.subscription(contract.LEVELS, self.on_levels)
        context.subscription(contract.WEIGHTS, self.on_weights)
        context.subscription(contract.PLANT_DIAGNOSTICS, self.on_plant_diagnostics)
        context.subscription(contract.SETPOINT, self.on_setpoint)

    def describe(self) -> str:
        p = self.parameters
        law = "min-LS (eq. 28)" if p["law"] == "minls" else (
            f"MPC (eq. 32), n_p = {p['horizon']}, n_c = {p['control_horizon'] or p['horizon'] - 1}, "
            f"QP {p['qp_backend']}")
        bound = (f", soft bound on output {p['soft_bound_output']}" if p["soft_bound_output"] >= 0 else "")
        return f"law {law}{bound}, training {p['training_duration']:g} s"

    def summary(self) -> str:
        return f"{self.next_sample} samples; {super().summary()}"

    def _accept(self, store: dict, message, what: str) -> bool:
        if message is None:
            return False
        samples = self.parameters["samples"]
        if samples and message.sample >= samples:
            return False
        if message.sample < self.next_sample or message.sample in store:
            if what == "weights" and self.stale:
                return True  # the estimator is back: leave the watchdog state, nothing to compute
            self.reject("duplicate", f"{what} for sample {message.sample} already received")
            if message.sample == self.next_sample - 1 and self.last_output is not None:
                self._publish(*self.last_output)  # lockstep re-send: the plant may have missed our flows
            return False
        if message.sample > self.next_sample + self.parameters["max_ahead"]:
            self.reject("sample", f"{what} for sample {message.sample}, far ahead of {self.next_sample}")
            return False
        store[message.sample] = message
        return True

    def on_levels(self, dims, data_offset, data) -> None:
        if self._accept(self.levels, self.receive(contract.LEVELS, dims, data_offset, data, (self.dims.outputs,)), "levels"):
            self._process()

    def on_weights(self, dims, data_offset, data) -> None:
        shape = (self.dims.outputs, self.dims.regressor_size)
        if self._accept(self.weights, self.receive(contract.WEIGHTS, dims, data_offset, data, shape), "weights"):
            if self.stale:
                self.stale = False
                self.context.logger.info("weights are back: watchdog released")
            self._process()

    def on_setpoint(self, dims, data_offset, data) -> None:
        """New references, in force from sample data[0] on (l values, within [setpoint_min, setpoint_max])."""
        controlled = len(self.controller.settings.selection)
        message = self.receive(contract.SETPOINT, dims, data_offset, data, (controlled,))
        if message is None:
            return
        low, high = self.parameters["setpoint_min"], self.parameters["setpoint_max"]
        if np.any(message.values < low) or np.any(message.values > high):
            self.reject("range", f"setpoint {message.values.tolist()} outside [{low:g}, {high:g}]")
            return
        self.controller.set_reference(message.sample * self.parameters["sample_time"], message.values)
        self.context.logger.info(f"setpoint {message.values.tolist()} from sample {message.sample} on")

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
            if k in self.weights:
                self._step(k, self.levels.pop(k), self.weights.pop(k))
            elif self.stale or max(self.levels) - k >= self.parameters["watchdog_samples"]:
                self._watchdog(k)
            else:
                return
            if self._finished():
                return

    def _step(self, k: int, levels, weights) -> None:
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
            self.context.logger.warning(f"sample {k}: no weights for {self.parameters['watchdog_samples']} samples: "
                                        "watchdog engaged (hold, or pumps off near H_max)")
        levels = self.levels.pop(k)
        high = bool(np.any(levels.values >= self.parameters["pumps_off_level"]))
        if high:
            result = self.controller.hold_step(levels.values, np.zeros(self.dims.inputs), law="pumps_off", status="watchdog",
                                               reason="weights stale and a level near H_max")
        else:
            result = self.controller.hold_step(levels.values, self.controller.last_flows, status="watchdog",
                                               reason="weights stale")
        self.weights.pop(k, None)
        self.consecutive += 1
        self._emit(k, levels.time, result)

    def _emit(self, k: int, time_s: float, result) -> None:
        self.last_output = (k, time_s, result)
        self._publish(k, time_s, result)
        self.next_sample = k + 1
        self.weights = {s: w for s, w in self.weights.items() if s > k}

    def _finished(self) -> bool:
        samples = self.parameters["samples"]
        if samples and self.next_sample >= samples:
            self.context.shutdown()
            return True
        return False

    def _publish(self, sample: int, time_s: float, result) -> None:
        self.publish_flows(sample, time_s, result.flows)
        self.publish_reference(sample, time_s, self.controller.reference(time_s))
        self.publish_diagnostics(sample, time_s, [
            contract.LAW_CODES[result.law], contract.STATUS_CODES.get(result.status, -1),
            -1 if result.rank is None else result.rank, result.iterations, result.solve_time, result.slack,
            float(result.saturated), float(bool(result.fallback_reason)), float(self.stale),
            *self.rejected_counts(),
        ])


def main(args=None):
    return run_node(ControllerNode, "controller_node", PARAMETERS, args)


if __name__ == "__main__":
    raise SystemExit(main())
