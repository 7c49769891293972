"""Metrics and trajectories recomputed from a recorded bag alone."""

from __future__ import annotations

import yaml

from .bag import read_bag
from .metrics import compute_metrics
from .samples import SampleStore
from .scenario import ScenarioError
from .scenario_file import scenario_from_dict


def load_run(bag):
    """(scenario, trajectory, metrics, store) of a ddpc bag."""
    scenario_yaml, _, messages = read_bag(bag)
    if not scenario_yaml:
        raise ScenarioError(f"{bag}: no ddpc scenario in the bag's metadata (was it recorded by ddpc.py run?)")
    scenario = scenario_from_dict(yaml.safe_load(scenario_yaml))
    store = SampleStore(scenario.samples)
    for topic, message, _ in messages:
        store.add(topic, message)
    if not store.plant_complete() or not store.count("flows"):
        raise ScenarioError(f"{bag}: the bag is incomplete, missing {store.missing()}")
    trajectory = store.trajectory()
    return scenario, trajectory, compute_metrics(trajectory, scenario), store


def describe(scenario) -> str:
    ctl = scenario.controller
    name = "min-LS" if ctl.law == "minls" else f"PC n_p={ctl.horizon}"
    bounds = [f"h{b.output + 1} <= {b.upper:g} m" for b in ctl.soft_bounds if b.upper is not None]
    return name + (f", {', '.join(bounds)}" if bounds else "")
