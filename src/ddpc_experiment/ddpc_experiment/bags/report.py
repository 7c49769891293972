"""Metrics and trajectories recomputed from a recorded bag alone.

A bag written by ``ddpc.py run`` or ``ddpc.py record --config`` carries its
scenario; any other rosbag2 bag of the ddpc topics (``ros2 bag record``,
Foxglove, ...) is scored with the scenario of ``--config``, or the paper's by
default. Either way the references come from the bag's ``reference`` topic
and the laws from ``controller/diagnostics``: the scenario only supplies the
run length and the metric conventions.
"""

from __future__ import annotations

from dataclasses import dataclass

import yaml

from ddpc_experiment.bags.bag import read_bag
from ddpc_experiment.bags.samples import SampleStore
from ddpc_experiment.errors import ScenarioError
from ddpc_experiment.loop.metrics import Metrics, compute_metrics
from ddpc_experiment.loop.node_parameters import topic_shapes
from ddpc_experiment.loop.scenario import Scenario
from ddpc_experiment.loop.scenario_file import load_scenario, scenario_from_dict


@dataclass
class LoadedRun:
    scenario: Scenario
    scenario_source: str  # where the scenario came from: "bag", a file name, or "paper (default)"
    trajectory: object
    metrics: Metrics
    store: SampleStore
    rejected: int  # messages in the bag that break the topic contract (left out)


def load_run(bag, config: str | None = None, namespace: str | None = None) -> LoadedRun:
    """Score one bag; ``config`` (always checked) is used only when the bag has no ddpc scenario record."""
    configured = load_scenario(config) if config else None
    contents = read_bag(bag, namespace)
    if contents.scenario_yaml:
        scenario, source = scenario_from_dict(yaml.safe_load(contents.scenario_yaml)), "bag"
    elif configured is not None:
        scenario, source = configured, config
    else:
        scenario, source = Scenario(), "paper (default)"
    store = SampleStore(scenario.samples)
    shapes = topic_shapes(scenario)
    rejected = contents.rejected
    for topic, message, _ in contents.messages:
        if message.values.shape != shapes[topic]:
            rejected += 1  # not of this run's sizes (another loop, or a rogue writer)
            continue
        store.add(topic, message)
    if not store.plant_complete() or not store.count("flows"):
        where = f" in namespace {contents.namespace}" if contents.namespace else ""
        raise ScenarioError(f"{bag}: the bag is incomplete for a {scenario.samples}-sample run (scenario: {source})"
                            f"{where}, missing {store.missing()}")
    trajectory = store.trajectory()
    return LoadedRun(scenario, source, trajectory, compute_metrics(trajectory, scenario), store, rejected)


def describe(scenario) -> str:
    ctl = scenario.controller
    name = "min-LS" if ctl.law == "minls" else f"MPC n_p={ctl.horizon}"
    bounds = [f"h{b.output + 1} <= {b.upper:g} m" for b in ctl.soft_bounds if b.upper is not None]
    return name + (f", {', '.join(bounds)}" if bounds else "")
