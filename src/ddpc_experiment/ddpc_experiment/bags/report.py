"""Metrics and trajectories recomputed from a recorded bag alone.

A bag is described by what it holds (:mod:`ddpc_experiment.bags.bag_facts`): its samples, sample time,
the law from ``controller/diagnostics`` and, where recorded, the controller's own configuration from
``/parameter_events``. What it cannot say comes from its ddpc scenario record (``ddpc.py run``,
``ddpc.py record --config``), else ``--config``, else the paper's scenario; the references always come
from the bag's ``reference`` topic. ``LoadedRun.facts.notes()`` says which setting came from where.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import yaml

from ddpc_common import contract
from ddpc_experiment.bags.bag import read_bag
from ddpc_experiment.bags.bag_facts import BagFacts, bag_facts, parameter_changes, scenario_for_bag
from ddpc_experiment.bags.samples import SampleStore
from ddpc_experiment.errors import ScenarioError
from ddpc_experiment.loop.metrics import Metrics, compute_metrics
from ddpc_experiment.loop.node_parameters import topic_shapes
from ddpc_experiment.loop.scenario import Scenario
from ddpc_experiment.loop.scenario_file import load_scenario, scenario_from_dict


@dataclass
class LoadedRun:
    scenario: Scenario  # what the bag holds: its samples, and the settings it says (facts.sources)
    scenario_source: str  # where the rest came from: "bag", a file name, or "paper (default)"
    trajectory: object
    metrics: Metrics
    store: SampleStore
    rejected: int  # messages in the bag that break the topic contract (left out)
    facts: BagFacts
    changes: list = field(default_factory=list)  # [(t s, sample, node, {name: value})]: the bag's audit trail

    def change_lines(self) -> list[str]:
        return [f"t = {t:g} s (sample {k}): {node} set " + ", ".join(f"{n} = {v!r}" for n, v in values.items())
                for t, k, node, values in self.changes]


def load_run(bag, config: str | None = None, namespace: str | None = None) -> LoadedRun:
    """Score one bag over every complete sample it holds; ``config`` (always checked) fills in what a bag
    with no ddpc scenario record cannot say."""
    configured = load_scenario(config) if config else None
    contents = read_bag(bag, namespace)
    recorded = bool(contents.scenario_yaml)
    if recorded:
        base, source = scenario_from_dict(yaml.safe_load(contents.scenario_yaml)), "bag"
    elif configured is not None:
        base, source = configured, config
    else:
        base, source = Scenario(), "paper (default)"
    facts = bag_facts(contents, base.samples if recorded else None)
    where = f" in namespace {contents.namespace}" if contents.namespace else ""
    if facts.samples < 1:
        raise ScenarioError(f"{bag}: the bag holds no complete sample of a ddpc loop{where} (levels 0 and 1 "
                            "and the flows between)")
    scenario = scenario_for_bag(base, facts, "the bag's scenario record" if recorded else source, recorded)
    store = SampleStore(scenario.samples)
    shapes = topic_shapes(scenario)
    rejected = contents.rejected
    # every topic of the run's sizes; a bag with no record cannot say the lags, so its weights' width is open
    checked = set(shapes) if recorded else set(shapes) - {"weights"}
    for topic, message, _ in contents.messages:
        if topic in checked and message.values.shape != shapes[topic]:
            rejected += 1  # not of this run's sizes (another loop, or a rogue writer)
            continue
        store.add(topic, message)
    if not store.count("flows") or not store.count("reference") or not store.count("controller/diagnostics"):
        raise ScenarioError(f"{bag}: the bag has no flows, reference or controller/diagnostics{where}: missing "
                            f"{store.missing()}")
    trajectory = store.trajectory()
    return LoadedRun(scenario, source, trajectory, compute_metrics(trajectory, scenario), store, rejected, facts,
                     _changes(contents, scenario.sample_time))


DIAGNOSTICS = {"controller_node": ("controller/diagnostics", contract.CONTROLLER_FIELDS),
               "estimator_node": ("estimator/diagnostics", None)}


def _effective_samples(contents, node: str) -> list[tuple[int, float]]:
    """(sample, time) at which each live change of ``node`` took effect: where its diagnostics' ``changes``
    count steps (one step per change applied)."""
    topic, fields = DIAGNOSTICS.get(node.rsplit("/", 1)[-1], (None, None))
    steps, count = [], 0.0
    for name, message, _ in sorted((m for m in contents.messages if m[0] == topic), key=lambda m: m[1].sample):
        names = fields or contract.estimator_fields(len(message.values) - 5 - len(contract.REJECT_FIELDS))
        value = float(message.values[names.index("changes")])
        steps += [(message.sample, message.time)] * int(value - count)
        count = max(count, value)
    return steps


def _changes(contents, sample_time: float) -> list:
    """The audit trail, grouped by event, each at the sample it took effect: the k-th change event of a node
    at the k-th step of its diagnostics' ``changes`` count. A bag without those (another recorder's, an older
    one) places a change after the newest levels the recorder had seen."""
    levels = [(m.time, log_time) for topic, m, log_time in contents.messages if topic == "levels"]
    if not levels:
        return []
    start = levels[0][1] - int(round(levels[0][0] * 1e9))  # the bag's clock at t = 0
    events: dict = {}
    for change in parameter_changes(contents, contents.namespace):
        events.setdefault((change.log_time, change.node), {})[change.name] = change.value
    effective = {node: _effective_samples(contents, node) for _, node in events}
    seen: dict = {}
    result = []
    for (log_time, node), values in events.items():
        index = seen[node] = seen.get(node, -1) + 1
        if index < len(effective[node]):
            sample, time_s = effective[node][index]
        else:
            sample = int(round((log_time - start) / 1e9 / sample_time))
            time_s = sample * sample_time
        result.append((time_s, sample, node, values))
    return sorted(result, key=lambda change: change[1])


def describe(scenario) -> str:
    ctl = scenario.controller
    name = "min-LS" if ctl.law == "minls" else f"MPC n_p={ctl.horizon}"
    bounds = [f"h{b.output + 1} <= {b.upper:g} m" for b in ctl.soft_bounds if b.has_upper]
    return name + (f", {', '.join(bounds)}" if bounds else "")
