"""Scenario files (YAML) to and from :class:`Scenario`.

The paper's scenario is ``scenarios/paper.yaml`` (documented field by field
there). Unknown keys and bad values are rejected with a message naming the
field, the value and what is valid.
"""

from __future__ import annotations

import dataclasses
import math

import yaml

from ddpc_controller.controller import ControllerSettings
from ddpc_controller.excitation import SIGNALS, Dither, TrainingExcitation
from ddpc_controller.references import PiecewiseConstant
from ddpc_controller.tracking_qp import SoftOutputBound
from ddpc_estimator.kalman import FilterSettings
from ddpc_experiment.errors import ScenarioError
from ddpc_experiment.loop.node_parameters import PLANT_NODES, node_parameter_specs
from ddpc_experiment.loop.scenario import PLANT_MODELS, Scenario, plant_model
from ddpc_experiment.loop.scenario_fields import check_fields
from ddpc_plant.events import event_to_dict, events_from_dicts

PLANT_KEYS = {name: {f.name for f in dataclasses.fields(kind)} | {"model"}
              for name, (kind, _, _) in PLANT_MODELS.items()}
SECTIONS = {
    "plant": set().union(*PLANT_KEYS.values()),
    "initial_levels": None,
    "duration": None,
    "network": {"output_lags", "input_lags"},
    "estimator": {"alpha", "beta", "initial_covariance", "initial_weights", "filter"},
    "training": {"duration", "amplitude", "offset", "period", "inside_duration", "signal", "phases", "seed", "hold",
                 "harmonics"},
    "references": {"profiles", "timing", "preview"},
    "controller": {"law", "horizon", "control_horizon", "qp_backend", "rank_tolerance", "flow_min", "flow_max",
                   "soft_bounds", "selection", "output_weights", "input_weights", "dither",
                   "move_weights", "steady_state_weight"},
    "metrics": {"samples", "error_alignment"},
    "events": None,  # a list of events (ddpc_plant/events.py; README, "Scenario events")
}
SOFT_BOUND_KEYS = {"output", "upper", "lower", "quadratic_weight", "linear_weight", "slack", "scale",
                   "relative_degree", "margin"}
REFERENCE_KEYS = {"ends", "values"}
DITHER_KEYS = {"amplitude", "hold", "seed"}


def _check_keys(where: str, mapping, allowed: set[str]) -> dict:
    if not isinstance(mapping, dict):
        raise ScenarioError(f"scenario field '{where}' must be a mapping, got {mapping!r}")
    unknown = set(mapping) - allowed
    if unknown:
        raise ScenarioError(f"unknown scenario field(s) {sorted(f'{where}.{k}' for k in unknown)}: "
                            f"valid fields of '{where}' are {sorted(allowed)}")
    return mapping


def _number(where: str, value, integer: bool = False):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"scenario field '{where}' = {value!r} is invalid: expected a number")
    if integer and not float(value).is_integer():
        raise ScenarioError(f"scenario field '{where}' = {value!r} is invalid: expected an integer")
    return int(value) if integer else float(value)


def _numbers(where: str, value, length: int | None = None) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or (length is not None and len(value) != length):
        what = f"a list of {length} numbers" if length else "a list of numbers"
        raise ScenarioError(f"scenario field '{where}' = {value!r} is invalid: expected {what}")
    return tuple(_number(f"{where}[{i}]", v) for i, v in enumerate(value))


def _estimator(est: dict, base: FilterSettings) -> FilterSettings:
    return FilterSettings(
        alpha=_number("estimator.alpha", est.get("alpha", base.alpha)),
        beta=_number("estimator.beta", est.get("beta", base.beta)),
        initial_covariance=_number("estimator.initial_covariance", est.get("initial_covariance",
                                                                          base.initial_covariance)),
        initial_weights=est.get("initial_weights", base.initial_weights),
    )


def _signals(value) -> tuple[str, ...]:
    """training.signal: one name for every input, or a list of one per input."""
    names = [value] if isinstance(value, str) else value
    if not isinstance(names, (list, tuple)) or not all(isinstance(n, str) for n in names):
        raise ScenarioError(f"scenario field 'training.signal' = {value!r} is invalid: expected one of "
                            f"{list(SIGNALS)} or a list of them, one per input")
    return () if tuple(names) == ("cosine",) else tuple(names)  # (): the paper's cosine on every input


def _training(train: dict, base: TrainingExcitation, inputs: int) -> TrainingExcitation:
    numbers = {name: _number(f"training.{name}", train.get(name, getattr(base, name)))
               for name in ("duration", "amplitude", "offset", "period", "hold")}
    return TrainingExcitation(**numbers, inputs=inputs,
                              phases=_numbers("training.phases", train.get("phases", base.phases)),
                              signals=_signals(train.get("signal", list(base.signals) or "cosine")),
                              seed=_number("training.seed", train.get("seed", base.seed), integer=True),
                              harmonics=_number("training.harmonics", train.get("harmonics", base.harmonics),
                                                integer=True))


def _dither(section, inputs: int) -> Dither:
    section = _check_keys("controller.dither", section or {}, DITHER_KEYS)
    amplitude = section.get("amplitude", [])
    amplitudes = _numbers("controller.dither.amplitude", [amplitude] if isinstance(amplitude, (int, float)) else
                          amplitude)
    return Dither(amplitudes * inputs if len(amplitudes) == 1 else amplitudes,
                  _number("controller.dither.hold", section.get("hold", 10.0)),
                  _number("controller.dither.seed", section.get("seed", 0), integer=True))


def _references(refs: dict, base: tuple[PiecewiseConstant, ...]) -> tuple[PiecewiseConstant, ...]:
    """references.profiles: one {ends, values} per controlled output, in the selection's order."""
    profiles = refs.get("profiles")
    if profiles is None:
        return base
    if not isinstance(profiles, (list, tuple)) or not profiles:
        raise ScenarioError(f"scenario field 'references.profiles' = {profiles!r} is invalid: expected a list of "
                            "{ends, values}, one per controlled output")
    references = []
    for i, profile in enumerate(profiles):
        where = f"references.profiles[{i}]"
        profile = _check_keys(where, profile, REFERENCE_KEYS)
        references.append(PiecewiseConstant(_numbers(f"{where}.ends", profile.get("ends")),
                                             _numbers(f"{where}.values", profile.get("values"))))
    return tuple(references)


def _controller(ctl: dict, refs: dict, training: TrainingExcitation, base: ControllerSettings) -> ControllerSettings:
    soft = []
    for i, bound in enumerate(ctl.get("soft_bounds", []) or []):
        soft.append(SoftOutputBound(**_check_keys(f"controller.soft_bounds[{i}]", bound, SOFT_BOUND_KEYS)))
    control_horizon = ctl.get("control_horizon")
    selection = ctl.get("selection", base.selection)
    if not isinstance(selection, (list, tuple)) or not selection:
        raise ScenarioError(f"scenario field 'controller.selection' = {selection!r} is invalid: expected l rows of r "
                            "numbers (L of eq. 22)")
    return ControllerSettings(
        law=ctl.get("law", base.law),
        selection=tuple(_numbers(f"controller.selection[{i}]", row) for i, row in enumerate(selection)),
        horizon=_number("controller.horizon", ctl.get("horizon", base.horizon), integer=True),
        control_horizon=None if control_horizon is None else _number("controller.control_horizon", control_horizon,
                                                                     integer=True),
        lower=_numbers("controller.flow_min", ctl.get("flow_min", base.lower), training.inputs),
        upper=_numbers("controller.flow_max", ctl.get("flow_max", base.upper), training.inputs),
        output_weights=_numbers("controller.output_weights", ctl.get("output_weights", base.output_weights)),
        input_weights=_numbers("controller.input_weights", ctl.get("input_weights", base.input_weights)),
        dither=_dither(ctl.get("dither"), training.inputs),
        soft_bounds=tuple(soft), references=_references(refs, base.references), training=training,
        reference_timing=refs.get("timing", base.reference_timing),
        preview=refs.get("preview", base.preview),
        rank_tolerance=_number("controller.rank_tolerance", ctl.get("rank_tolerance", base.rank_tolerance)),
        qp_backend=ctl.get("qp_backend", base.qp_backend),
        move_weights=_numbers("controller.move_weights", ctl.get("move_weights", base.move_weights)),
        steady_state_weight=_number("controller.steady_state_weight",
                                    ctl.get("steady_state_weight", base.steady_state_weight)),
    )


def _plant(section: dict):
    """The plant's parameters: ``model`` picks the plant (three_tank, the paper's, by default)."""
    section = dict(section)
    model = section.pop("model", "three_tank")
    if model not in PLANT_MODELS:
        raise ScenarioError(f"scenario field 'plant.model' = {model!r} is invalid: valid values are "
                            f"{sorted(PLANT_MODELS)}")
    unknown = set(section) - PLANT_KEYS[model]
    if unknown:
        raise ScenarioError(f"unknown scenario field(s) {sorted(f'plant.{k}' for k in unknown)} for plant.model "
                            f"{model}: valid fields are {sorted(PLANT_KEYS[model])}")
    return PLANT_MODELS[model][0](**section)


def _scenario(data: dict, base: Scenario) -> Scenario:
    network, est, train, metrics = (data.get(key, {}) for key in ("network", "estimator", "training", "metrics"))
    plant = _plant(data.get("plant", {}))
    _, outputs, inputs = PLANT_MODELS[plant_model(plant)]
    default_levels = tuple(getattr(plant, "operating_levels", (0.0,) * outputs))  # the tanks start empty (paper)
    return Scenario(
        plant=plant,
        initial_levels=_numbers("initial_levels", data.get("initial_levels", default_levels), outputs),
        output_lags=_number("network.output_lags", network.get("output_lags", base.output_lags), integer=True),
        input_lags=_number("network.input_lags", network.get("input_lags", base.input_lags), integer=True),
        estimator=_estimator(est, base.estimator), filter_implementation=est.get("filter", base.filter_implementation),
        controller=_controller(data.get("controller", {}), data.get("references", {}),
                               _training(train, base.controller.training, inputs), base.controller),
        duration=_number("duration", data.get("duration", base.duration)),
        training_inside=bool(train.get("inside_duration", base.training_inside)),
        metric_samples=metrics.get("samples", base.metric_samples),
        error_alignment=metrics.get("error_alignment", base.error_alignment),
        events=events_from_dicts(data.get("events") or ()),
    )


def scenario_from_dict(data: dict) -> Scenario:
    """Build and validate a :class:`Scenario`; every error names its field."""
    data = _check_keys("scenario", data or {}, set(SECTIONS))
    for section, allowed in SECTIONS.items():
        if allowed is not None and section in data:
            _check_keys(section, data[section], allowed)
    plant = data.get("plant") or {}
    model = plant.get("model", "three_tank") if isinstance(plant, dict) else None
    if model in PLANT_NODES:
        check_fields(data, PLANT_NODES[model][1], node_parameter_specs())  # the nodes' own types and ranges
    try:
        scenario = _scenario(data, Scenario())
    except ScenarioError:
        raise
    except (ValueError, TypeError) as error:
        raise ScenarioError(f"invalid scenario: {error}") from None
    plant, levels = scenario.plant, scenario.initial_levels
    for index, event in enumerate(scenario.events):
        try:
            event.check(scenario.dims.outputs, scenario.dims.inputs, plant)
        except ValueError as error:
            raise ScenarioError(f"scenario field 'events[{index}]' is invalid: {error}") from None
    if scenario.filter_implementation not in ("fast", "full"):
        raise ScenarioError(f"scenario field 'estimator.filter' = {scenario.filter_implementation!r} is invalid: "
                            "valid values are ['fast', 'full']")
    if any(not (0 <= h <= plant.max_level) for h in levels):
        raise ScenarioError(f"scenario field 'initial_levels' = {list(levels)} is invalid: "
                            f"each in [0, {plant.max_level}] m")
    return scenario


def load_scenario(path: str) -> Scenario:
    with open(path, encoding="utf-8") as handle:
        try:
            data = yaml.safe_load(handle)
        except yaml.YAMLError as error:
            raise ScenarioError(f"scenario file {path} is not valid YAML: {error}") from None
    return scenario_from_dict(data)


def scenario_to_dict(scenario: Scenario) -> dict:
    """The inverse of :func:`scenario_from_dict` (every field written out)."""
    ctl = scenario.controller
    plant = {"model": plant_model(scenario.plant), **dataclasses.asdict(scenario.plant)}
    return {
        "plant": plant,
        "initial_levels": list(scenario.initial_levels),
        "duration": scenario.duration,
        "network": {"output_lags": scenario.output_lags, "input_lags": scenario.input_lags},
        "estimator": {**{k: getattr(scenario.estimator, k) for k in ("alpha", "beta", "initial_covariance",
                                                                     "initial_weights")},
                      "filter": scenario.filter_implementation},
        "training": {"duration": ctl.training.duration, "amplitude": ctl.training.amplitude,
                     "offset": ctl.training.offset, "period": ctl.training.period,
                     "inside_duration": scenario.training_inside,
                     "signal": list(ctl.training.signals) or "cosine", "phases": list(ctl.training.phases),
                     "seed": ctl.training.seed, "hold": ctl.training.hold, "harmonics": ctl.training.harmonics},
        "references": {"profiles": [{"ends": list(ref.ends), "values": list(ref.values)} for ref in ctl.references],
                       "timing": ctl.reference_timing, "preview": ctl.preview},
        "controller": {"law": ctl.law, "horizon": ctl.horizon, "control_horizon": ctl.control_horizon,
                       "qp_backend": ctl.qp_backend, "rank_tolerance": ctl.rank_tolerance,
                       "flow_min": list(ctl.lower), "flow_max": list(ctl.upper),
                       "selection": [list(row) for row in ctl.selection],
                       "output_weights": list(ctl.output_weights), "input_weights": list(ctl.input_weights),
                       "move_weights": list(ctl.move_weights), "steady_state_weight": ctl.steady_state_weight,
                       "dither": {"amplitude": list(ctl.dither.amplitudes), "hold": ctl.dither.hold,
                                  "seed": ctl.dither.seed},
                       "soft_bounds": [dataclasses.asdict(b) for b in ctl.soft_bounds]},
        "metrics": {"samples": scenario.metric_samples, "error_alignment": scenario.error_alignment},
        "events": [event_to_dict(event) for event in scenario.events],
    }


def scenario_to_yaml(scenario: Scenario) -> str:
    def clean(value):
        if isinstance(value, float) and math.isinf(value):
            return None
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [clean(v) for v in value]
        return value

    return yaml.safe_dump(clean(scenario_to_dict(scenario)), sort_keys=False)
