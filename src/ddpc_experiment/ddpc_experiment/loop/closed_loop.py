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

import numpy as np
from ddpc_quadruple_tank.quadruple_tank import QuadrupleTankPlant

from ddpc_controller.controller import AdaptiveController
from ddpc_controller.references import PiecewiseConstant
from ddpc_estimator.estimator import NetworkEstimator
from ddpc_experiment.loop.metrics import Metrics, compute_metrics
from ddpc_experiment.loop.operations import InProcessOperations
from ddpc_experiment.loop.scenario import Scenario, plant_model
from ddpc_experiment.loop.trajectory import Trajectory
from ddpc_plant.events import PlantEvents
from ddpc_plant.three_tank import ThreeTankPlant


def controller_settings_for(scenario: Scenario):
    """The controller settings with the reference clock shifted when training runs first."""
    settings = scenario.controller
    offset = scenario.time_offset
    if offset == 0.0:
        return settings
    shifted = tuple(PiecewiseConstant(tuple(e + offset for e in ref.ends), ref.values) for ref in settings.references)
    return dataclasses.replace(settings, references=shifted)


def build_plant(scenario: Scenario):
    """The scenario's plant model at its initial levels (without the scenario's events)."""
    plant_class = {"three_tank": ThreeTankPlant, "quadruple_tank": QuadrupleTankPlant}[plant_model(scenario.plant)]
    return plant_class(scenario.plant, scenario.initial_levels)


def build_blocks(scenario: Scenario):
    """(plant, estimator, controller) for ``scenario``; the plant goes through the scenario's events
    (``plant.make_step(time, flows)``, ``plant.measure(time)``), as the plant node does."""
    plant = PlantEvents(build_plant(scenario), scenario.events, scenario.dims.inputs)
    estimator = NetworkEstimator(scenario.dims, scenario.estimator, scenario.filter)
    controller = AdaptiveController(scenario.dims, controller_settings_for(scenario), scenario.sample_time)
    return plant, estimator, controller


def simulate(scenario: Scenario, observe=None, wrap_law=None) -> tuple[Trajectory, Metrics]:
    """Run ``scenario``; ``observe(k, controller, result)``, if given, sees every control step;
    ``wrap_law(law)``, if given, returns the law that acts after the training in place of the scenario's
    (``ddpc.py compare``: a peer's, or the scenario's own with its steps timed)."""
    plant, estimator, controller = build_blocks(scenario)
    if wrap_law is not None:
        controller.law = wrap_law(controller.law)
    operations = InProcessOperations(scenario.operations)
    count = scenario.samples
    times = np.arange(count) * scenario.sample_time
    levels = np.zeros((count, scenario.dims.outputs))
    flows = np.zeros((count, scenario.dims.inputs))
    references = np.zeros((count, len(scenario.controller.selection)))
    training = np.zeros(count, dtype=bool)
    true_levels = np.zeros((count + 1, levels.shape[1]))
    previous = None
    for k, time in enumerate(times):
        measured = plant.measure(time)
        true_levels[k] = plant.plant.levels
        operations.apply(time, estimator, controller)  # before both steps, as the nodes apply them
        weights = estimator.make_step(measured, previous, adapt=estimator.adapt).weights
        result = controller.make_step(time, measured, weights)
        if observe is not None:
            observe(k, controller, result)
        plant.make_step(time, result.flows)
        previous = result.flows
        levels[k], flows[k], references[k] = measured, result.flows, controller.reference(time)
        training[k] = result.law == "training"
    true_levels[-1] = plant.plant.levels
    trajectory = Trajectory(times, levels, flows, references, training, plant.measure(times[-1] + scenario.sample_time),
                            true_levels if scenario.events else None)
    return trajectory, compute_metrics(trajectory, scenario)
