"""The quadruple-tank node's parameters and the plant they build: no middleware."""

from __future__ import annotations

from ddpc_common.parameters import ParameterSpec
from ddpc_plant.plant_parameters import TIMING_PARAMETERS

from .quadruple_tank import GRAVITY, OPERATING_POINTS, QuadrupleTankParameters, QuadrupleTankPlant

PARAMETERS = TIMING_PARAMETERS + [
    ParameterSpec("operating_point", "minimum_phase", "Johansson's P- (minimum_phase) or P+ (non_minimum_phase)",
                  choices=tuple(OPERATING_POINTS)),
    ParameterSpec("initial_levels", [], "h1..h4 at t = 0 ([]: the operating point's levels)", 0.0, 10.0, unit="m"),
    ParameterSpec("max_level", 0.2, "Tank height (levels are clipped and flagged there)", 1e-6, 1e3, unit="m"),
    ParameterSpec("max_flow", 1e-4, "Largest pump flow", 1e-12, 1e3, unit="m^3/s"),
    ParameterSpec("substeps", 50, "Euler sub-steps per sample", 1, 100000),
    ParameterSpec("gravity", GRAVITY, "g, in the outflows a_i sqrt(2 g h_i)", 1e-6, 1e3, unit="m/s^2"),
]


def plant_from_parameters(values: dict) -> QuadrupleTankPlant:
    params = QuadrupleTankParameters(operating_point=values["operating_point"], max_level=values["max_level"],
                                     max_flow=values["max_flow"], sample_time=values["sample_time"],
                                     substeps=values["substeps"], gravity=values["gravity"])
    return QuadrupleTankPlant(params, values["initial_levels"] or None)
