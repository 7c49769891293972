"""Scenario files (YAML) to and from :class:`Scenario`.

The paper's scenario is ``scenarios/paper.yaml`` (documented field by field
there). Unknown keys and bad values are rejected with a message naming the
field, the value and what is valid.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import math

import yaml

from ddpc_common.errors import ParameterError
from ddpc_common.settings import from_parameters, parameter_specs, parameter_values, setting_names
from ddpc_controller.controller import ControllerSettings
from ddpc_controller.excitation import Dither, TrainingExcitation
from ddpc_controller.references import PiecewiseConstant
from ddpc_controller.tracking_qp import SoftOutputBound
from ddpc_estimator.kalman import FilterSettings
from ddpc_experiment.errors import ScenarioError
from ddpc_experiment.loop.node_parameters import PLANT_NODES, node_parameter_specs, node_parameters
from ddpc_experiment.loop.operations import check_consistent, operations_from_dicts
from ddpc_experiment.loop.scenario import PLANT_MODELS, Scenario, plant_model
from ddpc_experiment.loop.scenario_fields import check_fields
from ddpc_plant.events import event_to_dict, events_from_dicts

LOG = logging.getLogger("ddpc.scenario")
PLANT_KEYS = {name: {f.name for f in dataclasses.fields(kind)} | {"model"}
              for name, (kind, _, _) in PLANT_MODELS.items()}
SECTIONS = {
    "plant": set().union(*PLANT_KEYS.values()),
    "initial_levels": None,
    "duration": None,
    "network": {"output_lags", "input_lags"},
    "estimator": {"alpha", "beta", "initial_covariance", "initial_weights", "filter"},
    "training": {*setting_names(TrainingExcitation), "inside_duration"},
    "references": {"profiles"},
    "controller": {*setting_names(ControllerSettings), "soft_bounds", "selection", "dither"},
    "metrics": {"samples", "error_alignment"},
    "events": None,  # a list of events (ddpc_plant/events.py; README, "Scenario events")
    "operations": None,  # operator actions (loop/operations.py; docs/operations.md)
}
SOFT_BOUND_KEYS = set(setting_names(SoftOutputBound))
REFERENCE_KEYS = {"ends", "values"}
DITHER_KEYS = set(setting_names(Dither))
# the keys of the release before (one name per idea now): old path -> new path, taken with a warning
RENAMED_FIELDS = {"training.signal": "training.signals", "controller.dither.amplitude": "controller.dither.amplitudes",
                  "references.timing": "controller.reference_timing",
                  "references.preview": "controller.reference_preview"}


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


def _renamed(data: dict) -> dict:
    """``data`` with the previous release's keys moved to their new names (each warned about)."""
    data = copy.deepcopy(data)
    for old, new in RENAMED_FIELDS.items():
        section, key = old.rsplit(".", 1)
        parent = data
        for part in section.split("."):
            parent = parent.get(part) if isinstance(parent, dict) else None
        if not isinstance(parent, dict) or key not in parent:
            continue
        LOG.warning("scenario field '%s' is deprecated and will be removed in the next release: use '%s'", old, new)
        value = parent.pop(key)
        target = data
        for part in new.split(".")[:-1]:
            target = target.setdefault(part, {})
        target.setdefault(new.split(".")[-1], value)
    bounds = (data.get("controller") or {}).get("soft_bounds") if isinstance(data.get("controller"), dict) else None
    if isinstance(bounds, list):  # the list form of the release before: named by position
        LOG.warning("scenario field 'controller.soft_bounds' as a list is deprecated: write a mapping of named "
                    "bounds, e.g. {h3: {output: 2, upper: 0.3}}")
        data["controller"]["soft_bounds"] = {f"bound{i}" if len(bounds) > 1 else "bound": bound
                                             for i, bound in enumerate(bounds)}
    return data


def _settings(where: str, section: dict, base, **extra):
    """``base``'s settings class built from ``section`` over ``base``'s values, each key checked against the
    node parameter its field declares (one value stands for a list of one per input)."""
    specs = {spec.name: spec for spec in parameter_specs(type(base))}
    values = parameter_values(base)
    for key, value in section.items():
        spec = specs.get(key)
        if spec is None:
            continue  # a key of the section that is not a setting (selection, soft_bounds, dither)
        if value is None and spec.kind is float:
            value = spec.default  # null: none (an infinite bound)
        if spec.kind is list and isinstance(value, (int, float, str)) and not isinstance(value, bool):
            value = [value]
        try:
            values[key] = spec.coerce(value)
        except ParameterError:
            raise ScenarioError(f"scenario field '{where}.{key}' = {value!r} is invalid: valid is "
                                f"{spec.valid_range()}") from None
    try:
        return from_parameters(type(base), values, **extra)
    except ValueError as error:
        raise ScenarioError(f"scenario field '{where}' is invalid: {error}") from None


def _soft_bounds(section) -> tuple[SoftOutputBound, ...]:
    """controller.soft_bounds: {name: {output, upper, ...}}, the node's soft_bounds.<name>.* groups."""
    section = section or {}
    if not isinstance(section, dict):
        raise ScenarioError(f"scenario field 'controller.soft_bounds' = {section!r} is invalid: expected a mapping "
                            "of named bounds, e.g. {h3: {output: 2, upper: 0.3}}")
    return tuple(_settings(f"controller.soft_bounds.{name}",
                           _check_keys(f"controller.soft_bounds.{name}", bound, SOFT_BOUND_KEYS),
                           SoftOutputBound(), name=str(name)) for name, bound in section.items())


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
    selection = ctl.get("selection", base.selection)
    if not isinstance(selection, (list, tuple)) or not selection:
        raise ScenarioError(f"scenario field 'controller.selection' = {selection!r} is invalid: expected l rows of r "
                            "numbers (L of eq. 22)")
    if "control_horizon" in ctl and ctl["control_horizon"] is None:
        ctl = {**ctl, "control_horizon": 0}  # null: n_p - 1, as 0
    dither = _settings("controller.dither", _check_keys("controller.dither", ctl.get("dither") or {}, DITHER_KEYS),
                       base.dither)
    return _settings("controller", ctl, base,
                     selection=tuple(_numbers(f"controller.selection[{i}]", row) for i, row in enumerate(selection)),
                     soft_bounds=_soft_bounds(ctl.get("soft_bounds")), references=_references(refs, base.references),
                     training=training, dither=dither)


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
        estimator=_estimator(est, base.estimator), filter=est.get("filter", base.filter),
        controller=_controller(data.get("controller", {}), data.get("references", {}),
                               _settings("training", {k: v for k, v in train.items() if k != "inside_duration"},
                                         base.controller.training, inputs=inputs), base.controller),
        duration=_number("duration", data.get("duration", base.duration)),
        training_inside_duration=bool(train.get("inside_duration", base.training_inside_duration)),
        metric_samples=metrics.get("samples", base.metric_samples),
        error_alignment=metrics.get("error_alignment", base.error_alignment),
        events=events_from_dicts(data.get("events") or ()),
    )


def scenario_from_dict(data: dict) -> Scenario:
    """Build and validate a :class:`Scenario`; every error names its field."""
    data = _renamed(_check_keys("scenario", data or {}, set(SECTIONS)))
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
    if scenario.filter not in ("fast", "full"):
        raise ScenarioError(f"scenario field 'estimator.filter' = {scenario.filter!r} is invalid: "
                            "valid values are ['fast', 'full']")
    if any(not (0 <= h <= plant.max_level) for h in levels):
        raise ScenarioError(f"scenario field 'initial_levels' = {list(levels)} is invalid: "
                            f"each in [0, {plant.max_level}] m")
    if data.get("operations"):
        scenario = dataclasses.replace(scenario, operations=operations_from_dicts(data["operations"],
                                                                                  node_parameters(scenario)))
        check_consistent(scenario.operations, scenario.dims, scenario.controller, scenario.estimator)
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
                      "filter": scenario.filter},
        "training": {**parameter_values(ctl.training), "inside_duration": scenario.training_inside_duration},
        "references": {"profiles": [{"ends": list(ref.ends), "values": list(ref.values)} for ref in ctl.references]},
        "controller": {**parameter_values(ctl), "selection": [list(row) for row in ctl.selection],
                       "dither": parameter_values(ctl.dither),
                       "soft_bounds": {bound.name: parameter_values(bound) for bound in ctl.soft_bounds}},
        "metrics": {"samples": scenario.metric_samples, "error_alignment": scenario.error_alignment},
        "events": [event_to_dict(event) for event in scenario.events],
        "operations": [op.to_dict() for op in scenario.operations],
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
