"""What a bag says about its own run, whoever recorded it (``ddpc.py run``, ``ros2 bag record``, Foxglove).

``report`` and ``plot`` describe a bag by what it holds, not by a scenario it may not match (issue 19):

* the samples it holds: levels 0..N (cut at the first missing levels sample), flows held over gaps;
* the sample time, from the levels' own time field;
* the law in force, from ``controller/diagnostics``;
* the controller's whole configuration (horizon, soft bounds, weights, selection, references, ...), from the
  ``/parameter_events`` the controller published when it declared its parameters (rclpy does; recorded by
  ``ros2 bag record -a`` or with that topic named).

What the bag cannot say comes from the scenario record, ``--config`` or the paper's default; :class:`BagFacts`
keeps where each setting came from, and ``report`` prints it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ddpc_common import contract
from ddpc_common.contract import full_topic
from ddpc_common.parameters import declared as declared_specs
from ddpc_common.parameters import renamed_overrides
from ddpc_controller.controller_parameters import PARAMETERS, settings_from_parameters
from ddpc_experiment.bags.bag import TYPESTORE, BagContents
from ddpc_experiment.errors import ScenarioError
from ddpc_experiment.loop.scenario import Scenario

PARAMETER_EVENT = "rcl_interfaces/msg/ParameterEvent"
VALUE_FIELDS = {1: "bool_value", 2: "integer_value", 3: "double_value", 4: "string_value", 5: "byte_array_value",
                6: "bool_array_value", 7: "integer_array_value", 8: "double_array_value", 9: "string_array_value"}
LAWS = {code: name for name, code in contract.LAW_CODES.items() if name in ("minls", "mpc")}


def _value(parameter):
    kind = parameter.value.type
    if kind not in VALUE_FIELDS:
        return None
    value = getattr(parameter.value, VALUE_FIELDS[kind])
    return value.tolist() if isinstance(value, np.ndarray) else value


def parameter_events(contents: BagContents, node: str) -> dict:
    """The parameters node ``node`` (fully qualified) declared, from the bag's /parameter_events (the values it
    started with; later changes are :func:`parameter_changes`); {} when the bag has none of that node's."""
    values: dict = {}
    for data, _ in contents.parameter_events:
        event = TYPESTORE.deserialize_cdr(data, PARAMETER_EVENT)
        if event.node == node:
            values.update({p.name: _value(p) for p in event.new_parameters if _value(p) is not None})
    return values


@dataclass(frozen=True)
class ParameterChange:
    """One accepted change on /parameter_events: when the recorder saw it (ns, the bag's clock), whose, what."""

    log_time: int
    node: str
    name: str
    value: object


def parameter_changes(contents: BagContents, namespace: str = "") -> list[ParameterChange]:
    """Every changed parameter of the loop's nodes (``namespace``), in order: the audit trail a run's recorder
    keeps (issue 17), whoever changed it (ros2 param set, ddpc param, the scenario's operations)."""
    prefix = full_topic(namespace, "")
    changes = []
    for data, log_time in contents.parameter_events:
        event = TYPESTORE.deserialize_cdr(data, PARAMETER_EVENT)
        if event.node.startswith(prefix):
            changes += [ParameterChange(log_time, event.node, p.name, _value(p)) for p in event.changed_parameters]
    return changes


@dataclass
class BagFacts:
    samples: int  # N: levels 0..N held, so N control samples
    planned: int | None  # the scenario record's samples, None for a bag with no record
    sample_time: float | None  # s, from the levels' time field (None: one sample only)
    law: str | None  # "minls" or "mpc" from controller/diagnostics
    controller_parameters: dict  # from /parameter_events, {} if the bag has none
    cut_at: int | None  # first missing levels sample before the last one held (the bag is reported up to it)
    held: list[int] = field(default_factory=list)  # samples with no flows (the plant held the previous)
    sources: dict[str, str] = field(default_factory=dict)  # setting -> where it came from

    def notes(self) -> list[str]:
        lines = [f"{name} from {where}" for name, where in self.sources.items()]
        if self.cut_at is not None:
            lines.append(f"levels missing from sample {self.cut_at}: reported up to there")
        if self.held:
            lines.append(f"{len(self.held)} sample(s) with no flows, held by the plant (first {self.held[:5]})")
        if self.planned is not None and self.samples < self.planned:
            lines.append(f"the run was planned for {self.planned} samples; the bag holds {self.samples}")
        return lines


def bag_facts(contents: BagContents, planned: int | None) -> BagFacts:
    """What ``contents`` (a bag's) says about its run."""
    levels = {m.sample: m.time for topic, m, _ in contents.messages if topic == "levels"}
    flows = {m.sample for topic, m, _ in contents.messages if topic == "flows"}
    laws = [int(m.values[contract.CONTROLLER_FIELDS.index("law")]) for topic, m, _ in contents.messages
            if topic == "controller/diagnostics"]
    last = max(levels) if levels else -1
    missing = [k for k in range(last + 1) if k not in levels]
    cut_at = missing[0] if missing else None
    samples = cut_at - 1 if cut_at is not None else last  # levels 0..N
    if planned is not None:
        samples = min(samples, planned)
    times = np.array([levels[k] for k in range(samples + 1)]) if samples >= 0 else np.zeros(0)
    steps = np.diff(times)
    sample_time = float(np.median(steps)) if steps.size else None
    counted = [code for code in laws if code in LAWS]
    law = LAWS[max(set(counted), key=counted.count)] if counted else None
    node = full_topic(contents.namespace, "controller_node")
    parameters = parameter_events(contents, node)
    facts = BagFacts(max(samples, 0), planned, sample_time, law, parameters, cut_at,
                     [k for k in range(max(samples, 0)) if k not in flows])
    return facts


def scenario_for_bag(base: Scenario, facts: BagFacts, base_source: str, recorded: bool) -> Scenario:
    """``base`` (the bag's record, --config or the default) made to say what the bag holds; fills
    ``facts.sources``."""
    scenario = base
    if not recorded:
        if facts.sample_time and not np.isclose(facts.sample_time, base.sample_time):
            scenario = dataclasses.replace(scenario, plant=dataclasses.replace(scenario.plant,
                                                                               sample_time=facts.sample_time))
        facts.sources["sample time"] = "the levels' times" if facts.sample_time else base_source
        if facts.controller_parameters:
            recorded = dict(facts.controller_parameters)
            recorded.update(renamed_overrides(PARAMETERS, recorded))  # a bag of the release before
            declared: dict = {}
            for spec in declared_specs(PARAMETERS, declared):
                declared[spec.name] = spec.coerce(recorded.get(spec.name, spec.default))
            scenario = dataclasses.replace(scenario, controller=settings_from_parameters(declared))
            facts.sources["controller settings (law, horizon, soft bounds, weights)"] = \
                "the controller's /parameter_events"
        elif facts.law:
            scenario = dataclasses.replace(scenario, controller=dataclasses.replace(scenario.controller, law=facts.law))
            facts.sources["law"] = "controller/diagnostics"
            facts.sources["horizon and soft bounds"] = f"{base_source} (the bag has no /parameter_events)"
    facts.sources["samples"] = f"the bag ({facts.samples})"
    facts.sources["metric conventions"] = base_source
    return with_samples(scenario, facts.samples)


def with_samples(scenario: Scenario, samples: int) -> Scenario:
    """``scenario`` cut (or stretched) to ``samples`` control samples."""
    if samples < 1:
        raise ScenarioError("the bag holds no complete sample (levels 0 and 1 and the flows between)")
    if samples == scenario.samples:
        return scenario
    total = samples * scenario.sample_time
    if not scenario.training_inside_duration and total > scenario.time_offset:
        return dataclasses.replace(scenario, duration=total - scenario.time_offset)
    return dataclasses.replace(scenario, duration=total, training_inside_duration=True)
