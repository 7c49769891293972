"""The quadruple-tank node's parameters (declared in QuadrupleTankParameters) and the plant they build: no
middleware."""

from __future__ import annotations

from ddpc_common.parameters import ParameterSpec
from ddpc_common.settings import from_parameters, parameter_specs
from ddpc_plant.plant_parameters import TIMING_PARAMETERS

from .quadruple_tank import QuadrupleTankParameters, QuadrupleTankPlant

PARAMETERS = TIMING_PARAMETERS + [
    ParameterSpec("initial_levels", [], "h1..h4 at t = 0 ([]: the operating point's levels)", 0.0, 10.0, unit="m"),
    *parameter_specs(QuadrupleTankParameters),
]


def plant_from_parameters(values: dict) -> QuadrupleTankPlant:
    params = from_parameters(QuadrupleTankParameters, values, sample_time=values["sample_time"])
    return QuadrupleTankPlant(params, values["initial_levels"] or None)
