"""The paper's experiment (section 4) as data, with its open conventions explicit.

The paper leaves some conventions open; each is a field here, with the
default that comes closest to Table 2 (see README, "Conventions"):

* ``initial_weights`` (estimator): x_0 = I_{nr x 1} read as MATLAB eye(nr, 1).
* ``training_inside_duration``: True puts the 100 s training inside the 1500 s run
  (t = 0 ... 1500 s); False runs the training first and then 1500 s of control.
* ``metric_samples``: "all" counts every sample in Sigma/N, "control" only those after training.
* ``error_alignment``: "same" takes e_i = z_i - z_ref(t_i); "next" takes
  e_i = z_{i+1} - z_ref(t_{i+1}) paired with u_i.
* ``reference_timing`` (controller): min-LS and MPC aim at z_ref(t_{k+1}) ("next", eq. 23) or z_ref(t_k).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from ddpc_quadruple_tank.quadruple_tank import QuadrupleTankParameters

from ddpc_common.validation import check_choice
from ddpc_controller.controller import ControllerSettings
from ddpc_estimator.kalman import FilterSettings
from ddpc_estimator.network import NetworkDimensions
from ddpc_experiment.errors import ScenarioError
from ddpc_plant.events import PlantEvent
from ddpc_plant.three_tank import ThreeTankParameters

METRIC_SAMPLES = ("all", "control")
ERROR_ALIGNMENT = ("same", "next")


# plant model name -> (parameters class, outputs r, inputs m)
PLANT_MODELS = {"three_tank": (ThreeTankParameters, 3, 2), "quadruple_tank": (QuadrupleTankParameters, 4, 2)}


def plant_model(plant) -> str:
    """The name of ``plant``'s model (a key of PLANT_MODELS)."""
    return next(name for name, (kind, _, _) in PLANT_MODELS.items() if isinstance(plant, kind))


@dataclass
class Scenario:
    plant: ThreeTankParameters | QuadrupleTankParameters = field(default_factory=ThreeTankParameters)
    initial_levels: tuple[float, ...] = (0.0, 0.0, 0.0)
    output_lags: int = 5  # n_y
    input_lags: int = 5  # n_u
    estimator: FilterSettings = field(default_factory=FilterSettings)
    filter: str = "fast"
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    duration: float = 1500.0  # s
    training_inside_duration: bool = False
    metric_samples: str = "all"
    error_alignment: str = "next"
    events: tuple[PlantEvent, ...] = ()  # applied by the plant (node or in process): ddpc_plant/events.py
    operations: tuple = ()  # operator actions on the controller and the estimator (loop/operations.py)

    def __post_init__(self) -> None:
        check_choice("metric_samples", self.metric_samples, METRIC_SAMPLES, ScenarioError)
        check_choice("error_alignment", self.error_alignment, ERROR_ALIGNMENT, ScenarioError)
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ScenarioError(f"duration={self.duration!r} is invalid: finite and > 0 s")

    @property
    def dims(self) -> NetworkDimensions:
        _, outputs, inputs = PLANT_MODELS[plant_model(self.plant)]
        return NetworkDimensions(outputs=outputs, inputs=inputs, output_lags=self.output_lags,
                                 input_lags=self.input_lags)

    @property
    def sample_time(self) -> float:
        return self.plant.sample_time

    @property
    def time_offset(self) -> float:
        """Where the reference clock starts: references (42-43) start after training if it runs first."""
        return 0.0 if self.training_inside_duration else self.controller.training.duration + self.sample_time

    @property
    def samples(self) -> int:
        """Number of control samples k = 0 .. samples-1 (t_k = k Ts)."""
        total = self.duration + (0.0 if self.training_inside_duration else self.time_offset)
        return int(round(total / self.sample_time))
