"""The controller node's parameters (declared with type, range, unit and meaning) and the controller settings
they build (:func:`settings_from_parameters`): no middleware, so a scenario file can be checked against them
without loading the node."""

from __future__ import annotations

import dataclasses
import math

from ddpc_common.errors import ParameterError
from ddpc_common.parameters import ParameterGroup, ParameterSpec, Renamed, documented
from ddpc_common.settings import from_parameters, parameter_specs, setting_names
from ddpc_common.shared_parameters import (
    CLOCK_TOLERANCE,
    HEALTH_PERIOD,
    LIVE,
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

_SOFT_BOUND = "soft_bounds"  # the groups' prefix: soft_bounds.<name>.upper
SOFT_BOUND_NAMES = "soft_bound_names"
# the flat names of the release before the dotted ones: still taken, with a warning, for one release
_TRAINING_FLAT = ("duration", "amplitude", "offset", "period", "phases", "seed", "hold", "harmonics")
_DITHER_FLAT = {"dither_amplitude": "dither.amplitudes", "dither_hold": "dither.hold", "dither_seed": "dither.seed"}
_BOUND_FLAT = ("upper", "lower", "slack", "relative_degree", "margin", "scale")
LEGACY_BOUND = "legacy"  # the group name of the one soft bound the flat soft_bound_* names set


def _renamed(old: str, spec: ParameterSpec, new: str) -> Renamed:
    """``old``, declared as ``spec`` was, now ``new``."""
    return Renamed(dataclasses.replace(spec, name=old), lambda value: {new: value}, f"'{new}'")


def _deprecated() -> list[Renamed]:
    """The flat parameters of the previous release, each mapped onto its dotted successor."""
    training = {spec.name: spec for spec in parameter_specs(TrainingExcitation, "training.")}
    bound = {spec.name: spec for spec in parameter_specs(SoftOutputBound)}
    dither = {spec.name: spec for spec in parameter_specs(Dither, "dither.")}
    group = f"{_SOFT_BOUND}.{LEGACY_BOUND}"
    items = [_renamed(f"training_{name}", training[f"training.{name}"], f"training.{name}") for name in _TRAINING_FLAT]
    items.append(Renamed(ParameterSpec("training_signal", "cosine", "Training excitation, comma-separated"),
                         lambda text: {"training.signals": [s.strip() for s in text.split(",") if s.strip()]},
                         "'training.signals' (a list of names)"))
    items += [_renamed(old, dither[new], new) for old, new in _DITHER_FLAT.items()]
    items.append(Renamed(ParameterSpec("soft_bound_output", -1, "Output index with a soft bound, -1: none", -1, 999),
                         lambda output: {SOFT_BOUND_NAMES: [LEGACY_BOUND], f"{group}.output": output} if output >= 0
                         else {}, f"'{SOFT_BOUND_NAMES}: [<name>]' and '{_SOFT_BOUND}.<name>.output'"))
    items += [_renamed(f"soft_bound_{name}", bound[name], f"{group}.{name}") for name in _BOUND_FLAT]
    items.append(Renamed(ParameterSpec("soft_bound_weights", [1e4, 1e2], "[w2, w1]", 0.0, 1e12),
                         lambda w: {f"{group}.quadratic_weight": w[0], f"{group}.linear_weight": w[1]} if len(w) == 2
                         else {}, f"'{group}.quadratic_weight' and '.linear_weight'"))
    return items


PARAMETERS = [
    *parameter_specs(ControllerSettings, exclude=("reference_timing", "reference_preview")),
    *NETWORK,
    ParameterSpec("selection", [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
                  "L (eq. 22), l x r row-major: which outputs are controlled (paper: h1, h2)", -1e6, 1e6),
    SAMPLE_TIME,
    *parameter_specs(TrainingExcitation, "training."),
    *parameter_specs(Dither, "dither."),
    ParameterSpec("reference_delay", -1.0, "The schedule's times count from here (-1: training.duration + "
                  "sample_time, the paper's start after training)", -1.0, 1e9, unit="s"),
    *parameter_specs(ControllerSettings, include=("reference_timing", "reference_preview")),
    ParameterSpec("reference_ends", [400.0, 700.0, 1000.0, 1500.0],
                  "Schedule: row i of reference_values holds for ends[i-1] < t <= ends[i] (eqs. 42-43)", 0.0, 1e9,
                  unit="s"),
    ParameterSpec("reference_values", [0.15, 0.2, 0.3, 0.4, 0.15, 0.2, 0.15, 0.05],
                  "Schedule: one row of l references per end time, row-major (eqs. 42-43: h1, h2)", -1e12, 1e12,
                  unit="output unit"),
    ParameterSpec("reference_initial", [], "l constant references instead of the schedule ([]: the "
                  "schedule); the setpoint topic changes them at run time", -1e12, 1e12, unit="output unit"),
    ParameterSpec("setpoint_min", -math.inf, "Setpoints below this are rejected (range); an output that L takes "
                  "alone is also held to output_range", -math.inf, math.inf, unit="output unit", live=True),
    ParameterSpec("setpoint_max", math.inf, "Setpoints above this are rejected (range); an output that L takes "
                  "alone is also held to output_range", -math.inf, math.inf, unit="output unit", live=True),
    ParameterSpec(SOFT_BOUND_NAMES, [], "Names of the soft output bounds (eq. 44), each set by soft_bounds.<name>.*",
                  element=str),
    ParameterGroup(SOFT_BOUND_NAMES, _SOFT_BOUND, tuple(parameter_specs(SoftOutputBound))),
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
    *LIVE,
    *_deprecated(),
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
    return p["training.duration"] + p["sample_time"] if delay < 0 else delay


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


def soft_bounds(p: dict) -> tuple[SoftOutputBound, ...]:
    """The soft bounds from their parameter groups, ``soft_bounds.<name>.<field>``."""
    return tuple(from_parameters(SoftOutputBound, p, f"{_SOFT_BOUND}.{name}.", name=name) for name in p[SOFT_BOUND_NAMES])


def settings_from_parameters(p: dict) -> ControllerSettings:
    for name in ("flow_min", "flow_max"):
        if len(p[name]) != p["inputs"]:
            raise ParameterError(f"parameter '{name}' = {p[name]} is invalid: valid is m = {p['inputs']} values, "
                                 "one bound per input")
    selection = _selection(p)
    training = from_parameters(TrainingExcitation, p, "training.", inputs=p["inputs"])
    return from_parameters(ControllerSettings, p, selection=selection, soft_bounds=soft_bounds(p),
                           references=_references(p, len(selection)), training=training,
                           dither=from_parameters(Dither, p, "dither."))


def live_specs() -> dict[str, ParameterSpec]:
    """The controller's live parameters by name (a soft bound group's as ``soft_bounds.<name>.<field>``)."""
    return {spec.name: spec for spec in documented(PARAMETERS) if spec.live}


def apply_parameter_changes(settings: ControllerSettings, changes: dict) -> ControllerSettings:
    """``settings`` with live parameter ``changes`` (node parameter names, values already checked against their
    specs) applied: the one function the controller node and the in-process loop both change settings with, so
    an operation gives the same controller either way. Raises ParameterError for a name that is not a live
    setting, ControllerParameterError for an inconsistent result."""
    fields, training, dither, bounds = {}, {}, {}, {b.name: {} for b in settings.soft_bounds}
    own = set(setting_names(ControllerSettings))
    for name, value in changes.items():
        value = tuple(value) if isinstance(value, list) else value
        parts = name.split(".")
        if name in own:
            fields[name] = value
        elif parts[0] == "training" and len(parts) == 2:
            training[parts[1]] = value
        elif parts[0] == "dither" and len(parts) == 2:
            dither[parts[1]] = value
        elif parts[0] == _SOFT_BOUND and len(parts) == 3 and parts[1] in bounds:
            bounds[parts[1]][parts[2]] = value
        elif name not in ("setpoint_min", "setpoint_max"):  # the node's own, not the controller's settings
            raise ParameterError(f"parameter '{name}' is not a live controller setting: valid are "
                                 f"{sorted(live_specs())}")
    if training:
        fields["training"] = dataclasses.replace(settings.training, **training)
    if dither:
        fields["dither"] = dataclasses.replace(settings.dither, **dither)
    if any(bounds.values()):
        fields["soft_bounds"] = tuple(dataclasses.replace(b, **bounds[b.name]) for b in settings.soft_bounds)
    return dataclasses.replace(settings, **fields)
