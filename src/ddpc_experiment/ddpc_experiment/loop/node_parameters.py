"""A :class:`Scenario` as the parameters of the three nodes, so the node stack runs what the in-process
loop (closed_loop.py) runs: tests/experiment/test_scenario_parity.py checks it field by field, and the
node-stack tests equal the in-process figures to 1e-12."""

from __future__ import annotations

import json
import math

from ddpc_common import contract
from ddpc_common.settings import parameter_values
from ddpc_controller import controller_parameters
from ddpc_controller.references import schedule_table
from ddpc_estimator import estimator_parameters
from ddpc_experiment.loop.scenario import Scenario
from ddpc_plant import plant_parameters
from ddpc_plant.events import event_to_dict
from ddpc_quadruple_tank import quadruple_tank_parameters

# plant model -> (package, executable) of its node
PLANT_NODES = {"three_tank": ("ddpc_plant", "plant_node"), "quadruple_tank": ("ddpc_quadruple_tank",
                                                                              "quadruple_tank_node")}


def node_parameter_specs() -> dict[str, list]:
    """Every node executable's ParameterSpec list, by executable name (docs/parameters.md is made of these);
    from the packages' parameter modules, which import no node and no middleware."""
    return {"plant_node": plant_parameters.PARAMETERS, "quadruple_tank_node": quadruple_tank_parameters.PARAMETERS,
            "estimator_node": estimator_parameters.PARAMETERS, "controller_node": controller_parameters.PARAMETERS}


def node_parameters(scenario: Scenario, mode: str = "lockstep", rate: float = 1.0) -> dict[str, dict]:
    """{"plant": {...}, "estimator": {...}, "controller": {...}} for ``scenario``."""
    plant = scenario.plant
    ctl = scenario.controller
    samples = scenario.samples
    if len(ctl.soft_bounds) > 1:
        raise ValueError("the controller node takes at most one soft output bound")
    soft = ctl.soft_bounds[0] if ctl.soft_bounds else None
    ends, rows = schedule_table(ctl.references)
    timing = {"sample_time": plant.sample_time, "mode": mode, "rate": rate, "samples": samples,
              "initial_levels": list(scenario.initial_levels),
              "events": json.dumps([event_to_dict(event) for event in scenario.events]) if scenario.events else ""}
    model = parameter_values(plant)  # the plant parameters class declares its node parameters (ddpc_common.settings)
    return {
        "plant": {**timing, **model},
        "estimator": {
            "outputs": scenario.dims.outputs, "inputs": scenario.dims.inputs,
            "output_lags": scenario.output_lags, "input_lags": scenario.input_lags,
            **parameter_values(scenario.estimator), "filter": scenario.filter_implementation,
            "mode": mode, "samples": samples,
        },
        "controller": {
            "law": ctl.law, "horizon": ctl.horizon, "control_horizon": ctl.control_horizon or 0,
            "qp_backend": ctl.qp_backend, "rank_tolerance": ctl.rank_tolerance,
            "outputs": scenario.dims.outputs, "inputs": scenario.dims.inputs,
            "selection": [float(v) for row in ctl.selection for v in row],
            "output_lags": scenario.output_lags, "input_lags": scenario.input_lags,
            "sample_time": plant.sample_time, "flow_min": list(ctl.lower), "flow_max": list(ctl.upper),
            "output_weights": list(ctl.output_weights), "input_weights": list(ctl.input_weights),
            "training_duration": ctl.training.duration, "training_amplitude": ctl.training.amplitude,
            "training_offset": ctl.training.offset, "training_period": ctl.training.period,
            "training_phases": list(ctl.training.phases),
            "training_signal": ",".join(ctl.training.signals) or "cosine", "training_seed": ctl.training.seed,
            "training_hold": ctl.training.hold, "training_harmonics": ctl.training.harmonics,
            "dither_amplitude": list(ctl.dither.amplitudes), "dither_hold": ctl.dither.hold,
            "dither_seed": ctl.dither.seed,
            "reference_delay": scenario.time_offset, "reference_timing": ctl.reference_timing,
            "reference_preview": ctl.preview,
            "move_weights": list(ctl.move_weights), "steady_state_weight": ctl.steady_state_weight,
            "reference_ends": list(ends), "reference_values": [value for row in rows for value in row],
            "setpoint_min": 0.0, "setpoint_max": plant.max_level,  # an operator's setpoint within the tanks
            "soft_bound_output": soft.output if soft else -1,
            "soft_bound_upper": soft.upper if soft and soft.upper is not None else math.inf,
            "soft_bound_lower": soft.lower if soft and soft.lower is not None else -math.inf,
            "soft_bound_weights": [soft.quadratic_weight, soft.linear_weight] if soft else [1e4, 1e2],
            "soft_bound_slack": soft.slack if soft else "per_sample",
            "soft_bound_relative_degree": soft.relative_degree if soft else 1,
            "soft_bound_margin": soft.margin if soft else 0.0,
            "soft_bound_scale": soft.scale if soft else 0.1,
            "samples": samples,
        },
    }


def topic_shapes(scenario: Scenario) -> dict[str, tuple[int, ...]]:
    """The payload shape of every topic in a run of ``scenario`` (what its recorder accepts)."""
    dims = scenario.dims
    r, m, controlled = dims.outputs, dims.inputs, len(scenario.controller.selection)
    return {"levels": (r,), "flows": (m,), "weights": (r, dims.regressor_size), "reference": (controlled,),
            "setpoint": (controlled,), "plant/diagnostics": (len(contract.plant_fields(r, m)),),
            "estimator/diagnostics": (len(contract.estimator_fields(r)),),
            "controller/diagnostics": (len(contract.CONTROLLER_FIELDS),)}
