"""quadruple_tank_node: Johansson's quadruple-tank process on the ddpc topics.

The same node logic as plant_node (lockstep or realtime, zero-order hold,
diagnostics), publishing four levels h1..h4 (m) on ``levels`` and applying two
pump flows q1, q2 (m^3/s) from ``flows``.
"""

from __future__ import annotations

from ddpc_common.node_main import run_node
from ddpc_plant.plant_node import SimulatedPlantNode

from .errors import QuadrupleTankError
from .quadruple_tank_parameters import PARAMETERS, plant_from_parameters


class QuadrupleTankNode(SimulatedPlantNode):
    default_name = "quadruple_tank_node"
    specs = PARAMETERS
    errors = (QuadrupleTankError,)
    make_plant = staticmethod(plant_from_parameters)

    def label(self) -> str:
        return f"quadruple tank ({self.parameters['operating_point'].replace('_', ' ')})"


def main(args=None):
    return run_node(QuadrupleTankNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
