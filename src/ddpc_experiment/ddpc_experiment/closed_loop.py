"""The closed loop of plant, estimator and controller, in process.

It reads like the block diagram: at every sample k (t_k = k Ts)

    y_k    = plant levels
    X_k    = estimator.make_step(y_k, u_{k-1})
    u_k    = controller.make_step(t_k, y_k, X_k)
    plant.make_step(u_k)

The node stack runs the same blocks over DDS; this loop is its reference.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ddpc_controller.controller import AdaptiveController
from ddpc_controller.references import PiecewiseConstant
from ddpc_estimator.estimator import NetworkEstimator
from ddpc_plant.three_tank import ThreeTankPlant

from .metrics import Metrics, compute_metrics
from .scenario import Scenario


@dataclass
class Trajectory:
    """Sampled signals of one run; row k belongs to t_k."""

    times: np.ndarray  # (N,), s
    levels: np.ndarray  # (N, 3), m: y_k
    flows: np.ndarray  # (N, 2), m^3/s: u_k applied over [t_k, t_k+1)
    references: np.ndarray  # (N, l), m: z_ref(t_k)
    training: np.ndarray  # (N,), bool
    laws: list[str] = field(default_factory=list)
    statuses: list[str] = field(default_factory=list)
    slacks: np.ndarray | None = None  # (N,), m
    final_levels: np.ndarray | None = None  # y_N, m


def controller_settings_for(scenario: Scenario):
    """The controller settings with the reference clock shifted when training runs first."""
    settings = scenario.controller
    offset = scenario.time_offset
    if offset == 0.0:
        return settings
    shifted = tuple(PiecewiseConstant(tuple(e + offset for e in ref.ends), ref.values) for ref in settings.references)
    return dataclasses.replace(settings, references=shifted)


def build_blocks(scenario: Scenario):
    """(plant, estimator, controller) for ``scenario``."""
    plant = ThreeTankPlant(scenario.plant, scenario.initial_levels)
    estimator = NetworkEstimator(scenario.dims, scenario.estimator, scenario.filter_implementation)
    controller = AdaptiveController(scenario.dims, controller_settings_for(scenario), scenario.sample_time)
    return plant, estimator, controller


def simulate(scenario: Scenario) -> tuple[Trajectory, Metrics]:
    plant, estimator, controller = build_blocks(scenario)
    count = scenario.samples
    times = np.arange(count) * scenario.sample_time
    levels = np.zeros((count, 3))
    flows = np.zeros((count, 2))
    references = np.zeros((count, len(scenario.controller.selection)))
    training = np.zeros(count, dtype=bool)
    slacks = np.zeros(count)
    laws, statuses = [], []
    previous = None
    for k, time in enumerate(times):
        measured = plant.levels.copy()
        weights = estimator.make_step(measured, previous).weights
        result = controller.make_step(time, measured, weights)
        plant.make_step(result.flows)
        previous = result.flows
        levels[k], flows[k], references[k] = measured, result.flows, controller.reference(time)
        training[k] = result.law == "training"
        slacks[k] = result.slack
        laws.append(result.law)
        statuses.append(result.status)
    trajectory = Trajectory(times, levels, flows, references, training, laws, statuses, slacks, plant.levels.copy())
    return trajectory, compute_metrics(trajectory, scenario)
