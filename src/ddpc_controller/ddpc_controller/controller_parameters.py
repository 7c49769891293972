"""The controller node's parameters (declared with type, range, unit and meaning) and the controller settings
they build (:func:`settings_from_parameters`): no middleware, so a scenario file can be checked against them
without loading the node."""

from __future__ import annotations

import math

from ddpc_common.errors import ParameterError
from ddpc_common.parameters import ParameterSpec
from ddpc_common.shared_parameters import (
    CLOCK_TOLERANCE,
    HEALTH_PERIOD,
    MAX_AHEAD,
    NETWORK,
    SAMPLE_TIME,
    SAMPLES,
    SIGNALS,
)
from ddpc_common.writers import ROLE_WRITERS, writers_parameter

from .controller import ControllerSettings
from .excitation import Dither, TrainingExcitation
from .references import PiecewiseConstant, schedule
from .tracking_qp import SoftOutputBound

PARAMETERS = [
    ParameterSpec("law", "mpc", "Control law after training: minls (eq. 28) or mpc (eq. 32)", choices=("minls", "mpc")),
    ParameterSpec("horizon", 20, "n_p, prediction horizon (samples)", 2, 500),
    ParameterSpec("control_horizon", 0, "n_c, free moves (0: n_p - 1)", 0, 499),
    ParameterSpec("qp_backend", "daqp", "QP solver: daqp (exact, the default) or osqp", choices=("daqp", "osqp")),
    ParameterSpec("rank_tolerance", 1e-9, "min-LS: singular values below this times sigma_max count as 0", 0.0, 0.999),
    *NETWORK,
    ParameterSpec("selection", [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
                  "L (eq. 22), l x r row-major: which outputs are controlled (paper: h1, h2)", -1e6, 1e6),
    ParameterSpec("output_weights", [1.0], "Diagonal of Q^PC (eq. 32): one per controlled output, or one for all",
                  0.0, 1e12),
    ParameterSpec("input_weights", [1.0], "Diagonal of R^PC (eq. 32) on the absolute input: one per input, or one "
                  "for all (1: the paper; lower it for inputs of order 1)", 0.0, 1e12),
    SAMPLE_TIME,
    ParameterSpec("flow_min", [0.0, 0.0], "Lower bound of each input (eq. 40)", -1e12, 1e12, unit="input unit"),
    ParameterSpec("flow_max", [1e-4, 1e-4], "Upper bound of each input (eq. 40)", -1e12, 1e12, unit="input unit"),
    ParameterSpec("training_duration", 100.0, "Training phase 0 <= t <= this (eq. 41)", 0.0, 1e9, unit="s"),
    ParameterSpec("training_signal", "cosine", "Training excitation: cosine (eq. 41), prbs or multisine; one for "
                  "all inputs or one per input, comma-separated"),
    ParameterSpec("training_amplitude", 2e-5, "Excitation amplitude (eq. 41)", 0.0, 1e12, unit="input unit"),
    ParameterSpec("training_offset", 8e-5, "Excitation offset (eq. 41)", -1e12, 1e12, unit="input unit"),
    ParameterSpec("training_period", 100.0, "Cosine period (eq. 41), multisine fundamental period", 1e-3, 1e9,
                  unit="s"),
    ParameterSpec("training_phases", [0.0], "Phase of each input's cosine, or one for all (0: Q1 = Q2 as in eq. 41)",
                  -1e3, 1e3, unit="rad"),
    ParameterSpec("training_seed", 0, "Seed of the PRBS levels and the multisine phases", 0, 2**31),
    ParameterSpec("training_hold", 10.0, "PRBS: each level holds this long", 1e-3, 1e9, unit="s"),
    ParameterSpec("training_harmonics", 3, "Multisine: sines per input (input i takes harmonics i+1, i+1+m, ...)",
                  1, 1000),
    ParameterSpec("dither_amplitude", [0.0], "During control, add a PRBS of +- this to each input (0: none; one "
                  "value for all inputs or one per input)", 0.0, 1e12, unit="input unit"),
    ParameterSpec("dither_hold", 10.0, "Dither: each level holds this long", 1e-3, 1e9, unit="s"),
    ParameterSpec("dither_seed", 0, "Seed of the dither", 0, 2**31),
    ParameterSpec("reference_delay", -1.0, "The schedule's times count from here (-1: training_duration + "
                  "sample_time, the paper's start after training)", -1.0, 1e9, unit="s"),
    ParameterSpec("reference_timing", "next", "Aim at z_ref(t_k+1) (next, eq. 23) or z_ref(t_k)", choices=("next", "current")),
    ParameterSpec("reference_preview", False, "MPC: use the schedule (and setpoints announced ahead) at every "
                  "predicted sample instead of holding the target over the horizon (eq. 30)"),
    ParameterSpec("reference_ends", [400.0, 700.0, 1000.0, 1500.0],
                  "Schedule: row i of reference_values holds for ends[i-1] < t <= ends[i] (eqs. 42-43)", 0.0, 1e9,
                  unit="s"),
    ParameterSpec("reference_values", [0.15, 0.2, 0.3, 0.4, 0.15, 0.2, 0.15, 0.05],
                  "Schedule: one row of l references per end time, row-major (eqs. 42-43: h1, h2)", -1e12, 1e12,
                  unit="output unit"),
    ParameterSpec("reference_initial", [], "l constant references instead of the schedule ([]: the "
                  "schedule); the setpoint topic changes them at run time", -1e12, 1e12, unit="output unit"),
    ParameterSpec("setpoint_min", -math.inf, "Setpoints below this are rejected (range); an output that L takes "
                  "alone is also held to output_range", -math.inf, math.inf, unit="output unit"),
    ParameterSpec("setpoint_max", math.inf, "Setpoints above this are rejected (range); an output that L takes "
                  "alone is also held to output_range", -math.inf, math.inf, unit="output unit"),
    ParameterSpec("soft_bound_output", -1, "Output index (0..r-1) with a soft bound, -1: none (eq. 44: 2)", -1, 999),
    ParameterSpec("soft_bound_upper", math.inf, "Soft upper bound (inf: none)", -1e12, math.inf, unit="output unit"),
    ParameterSpec("soft_bound_lower", -math.inf, "Soft lower bound (-inf: none)", -math.inf, 1e12, unit="output unit"),
    ParameterSpec("soft_bound_weights", [1e4, 1e2], "Slack penalty [w2 per output unit^2, w1 per output unit]",
                  0.0, 1e12),
    ParameterSpec("soft_bound_slack", "per_sample", "One slack per predicted sample (per_sample) or one for the "
                  "horizon (shared)", choices=("per_sample", "shared")),
    ParameterSpec("soft_bound_relative_degree", 1, "The bound applies from y_k+d on: d = samples before the inputs "
                  "reach the output (three tanks, h3: 2)", 1, 10**6),
    ParameterSpec("soft_bound_margin", 0.0, "Back-off: the QP keeps the prediction this far inside the bound", 0.0,
                  1e12, unit="output unit"),
    ParameterSpec("soft_bound_scale", 0.1, "Slack unit of the scaled QP (eps = scale s)", 1e-12, 1e12,
                  unit="output unit"),
    SAMPLES,
    ParameterSpec("watchdog_samples", 3, "Safe action when the weights are this many samples behind the levels", 1, 10**6),
    ParameterSpec("pumps_off_level", 0.55, "Watchdog: inputs to flow_min when an output is at or above this", -1e12,
                  1e12, unit="output unit"),
    MAX_AHEAD,
    *SIGNALS,
    writers_parameter("levels", ROLE_WRITERS["levels"], "the plant; also plant/diagnostics"),
    writers_parameter("weights", ROLE_WRITERS["weights"], "the estimator"),
    writers_parameter("setpoint", ROLE_WRITERS["setpoint"], "operators and tools"),
    CLOCK_TOLERANCE,
    HEALTH_PERIOD,
    # issue 23: the MPC's move penalty and steady-state error weight (ControllerSettings.move_weights,
    # .steady_state_weight; 0: off, the paper's QP)
    ParameterSpec("move_weights", [0.0], "MPC: penalty on each input's moves (u_k+i - u_k+i-1) / (flow_max - "
                  "flow_min), squared: one per input, or one for all (0: none, the paper)", 0.0, 1e12,
                  unit="output unit^2"),
    ParameterSpec("steady_state_weight", 0.0, "MPC: weight of the steady-state error the last move would leave, "
                  "in predicted samples of Q^PC (0: none, the paper)", 0.0, 1e12),
]


def _selection(p: dict) -> tuple[tuple[float, ...], ...]:
    """L (l x r) from its row-major parameter."""
    flat, outputs = p["selection"], p["outputs"]
    if not flat or len(flat) % outputs:
        raise ParameterError(f"parameter 'selection' = {flat} is invalid: valid is l x r = l x {outputs} values, "
                             "row-major, l >= 1")
    return tuple(tuple(flat[i:i + outputs]) for i in range(0, len(flat), outputs))


def reference_delay(p: dict) -> float:
    """Where the schedule's clock starts, s (the default: one sample after training)."""
    delay = p["reference_delay"]
    return p["training_duration"] + p["sample_time"] if delay < 0 else delay


def _references(p: dict, controlled: int) -> tuple[PiecewiseConstant, ...]:
    """The references in force before any setpoint: constant ones, or the schedule (42-43)."""
    if p["reference_initial"]:
        if len(p["reference_initial"]) != controlled:
            raise ParameterError(f"parameter 'reference_initial' = {p['reference_initial']} is invalid: valid is "
                                 f"l = {controlled} values, one per controlled output")
        return tuple(PiecewiseConstant((0.0,), (value,)) for value in p["reference_initial"])
    ends, values = p["reference_ends"], p["reference_values"]
    if len(values) != controlled * len(ends):
        raise ParameterError(f"parameter 'reference_values' has {len(values)} values: valid is l x "
                             f"len(reference_ends) = {controlled} x {len(ends)}, one row of l references per end "
                             "time (or set 'reference_initial')")
    delay = reference_delay(p)
    return schedule([end + delay for end in ends], values)


def _per_input(p: dict, name: str) -> tuple[float, ...]:
    """A per-input list parameter: [] (none), one value for all inputs, or m values."""
    values, inputs = p[name], p["inputs"]
    if len(values) not in (0, 1, inputs):
        raise ParameterError(f"parameter '{name}' = {values} is invalid: valid is [], one value, or m = {inputs} "
                             "values, one per input")
    return tuple(values) * inputs if len(values) == 1 else tuple(values)


def _weights(p: dict, name: str, size: int, what: str) -> tuple[float, ...]:
    """A weight diagonal: [] or one value (the same for all), or ``size`` values."""
    values = p[name]
    if len(values) not in (0, 1, size):
        raise ParameterError(f"parameter '{name}' = {values} is invalid: valid is one value (for all) or {size} "
                             f"values, one per {what}")
    return tuple(values) * size if len(values) == 1 else tuple(values)


def _phases(p: dict) -> tuple[float, ...]:
    """The cosine phases: () for all 0 (the paper's eq. 41), else one per input (one value: for all)."""
    phases = p["training_phases"]
    if all(phase == 0.0 for phase in phases):
        return ()
    return tuple(phases) * p["inputs"] if len(phases) == 1 else tuple(phases)


def settings_from_parameters(p: dict) -> ControllerSettings:
    selection = _selection(p)
    references = _references(p, len(selection))
    soft = ()
    if p["soft_bound_output"] >= 0:
        upper = p["soft_bound_upper"] if math.isfinite(p["soft_bound_upper"]) else None
        lower = p["soft_bound_lower"] if math.isfinite(p["soft_bound_lower"]) else None
        if len(p["soft_bound_weights"]) != 2:
            raise ParameterError("parameter 'soft_bound_weights' is invalid: valid is [w2, w1]")
        soft = (SoftOutputBound(p["soft_bound_output"], upper, lower, *p["soft_bound_weights"],
                                slack=p["soft_bound_slack"], scale=p["soft_bound_scale"],
                                relative_degree=p["soft_bound_relative_degree"], margin=p["soft_bound_margin"]),)
    for name in ("flow_min", "flow_max"):
        if len(p[name]) != p["inputs"]:
            raise ParameterError(f"parameter '{name}' = {p[name]} is invalid: valid is m = {p['inputs']} values, "
                                 "one bound per input")
    signals = tuple(s.strip() for s in p["training_signal"].split(",")) if p["training_signal"] else ()
    if signals == ("cosine",):
        signals = ()  # the same cosine (eq. 41) on every input: TrainingExcitation's default
    return ControllerSettings(
        law=p["law"], selection=selection, horizon=p["horizon"], control_horizon=p["control_horizon"] or None,
        lower=tuple(p["flow_min"]), upper=tuple(p["flow_max"]), soft_bounds=soft, references=references,
        training=TrainingExcitation(p["training_duration"], p["training_amplitude"], p["training_offset"],
                                    p["training_period"], p["inputs"], _phases(p), signals,
                                    p["training_seed"], p["training_hold"], p["training_harmonics"]),
        dither=Dither(_per_input(p, "dither_amplitude"), p["dither_hold"], p["dither_seed"]),
        output_weights=_weights(p, "output_weights", len(selection), "controlled output"),
        input_weights=_weights(p, "input_weights", p["inputs"], "input"),
        reference_timing=p["reference_timing"], rank_tolerance=p["rank_tolerance"], qp_backend=p["qp_backend"],
        preview=p["reference_preview"],
        move_weights=_weights(p, "move_weights", p["inputs"], "input"),  # issue 23
        steady_state_weight=p["steady_state_weight"],  # issue 23
    )
