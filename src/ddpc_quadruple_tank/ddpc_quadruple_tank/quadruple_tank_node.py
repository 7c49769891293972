"""quadruple_tank_node: Johansson's quadruple-tank process on the ddpc topics.

The same node logic as plant_node (lockstep or realtime, zero-order hold,
diagnostics), publishing four levels h1..h4 (m) on ``levels`` and applying two
pump flows q1, q2 (m^3/s) from ``flows``.
"""

from __future__ import annotations

from ddpc_common.node_main import run_node
from ddpc_common.parameters import ParameterSpec
from ddpc_plant.plant_node import TIMING_PARAMETERS, SimulatedPlantNode

from .errors import QuadrupleTankError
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


class QuadrupleTankNode(SimulatedPlantNode):
    errors = (QuadrupleTankError,)
    make_plant = staticmethod(plant_from_parameters)

    def label(self) -> str:
        return f"quadruple tank ({self.parameters['operating_point'].replace('_', ' ')})"


def main(args=None):
    return run_node(QuadrupleTankNode, "quadruple_tank_node", PARAMETERS, args)


if __name__ == "__main__":
    raise SystemExit(main())
