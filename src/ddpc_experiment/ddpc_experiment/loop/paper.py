"""The paper's scenario (section 4) with a given controller: the factory every result and test starts from."""

from __future__ import annotations

import dataclasses

from ddpc_common.settings import default_of
from ddpc_controller.controller import ControllerSettings
from ddpc_controller.tracking_qp import SoftOutputBound
from ddpc_experiment.loop.scenario import Scenario

H3_BOUND = 0.3  # m, eq. 44


def paper_h3_bound(upper: float = H3_BOUND) -> SoftOutputBound:
    """h3 <= ``upper`` (eq. 44) as the constrained run uses it (README, "Soft output constraints").

    Tank 3 has no pump, so the flows reach h3 two samples later (relative
    degree 2) and y_k+1 is left out; the 3 mm back-off covers the network's
    prediction error when h3 comes up to the bound: with the bound's default
    move weight the worst of 32 runs reached 0.3023 m with 1 mm, 0.3006 m with
    3 mm (docs/control-quality.md, "Targets on the ensemble").
    """
    return SoftOutputBound(output=2, upper=upper, relative_degree=2, margin=3e-3, name="h3")


def scenario_for(law: str, horizon: int | None = None, constrained: bool = False, base: Scenario | None = None,
                 qp_backend: str = default_of(ControllerSettings, "qp_backend")) -> Scenario:
    """The paper scenario with the given controller; h3 <= 0.3 m as a soft bound when ``constrained``."""
    base = base or Scenario()
    soft = (paper_h3_bound(H3_BOUND),) if constrained else ()
    settings = dataclasses.replace(base.controller, law=law, horizon=horizon or default_of(ControllerSettings, "horizon"),
                                   control_horizon=0,
                                   soft_bounds=soft, qp_backend=qp_backend)
    return dataclasses.replace(base, controller=settings)
