"""The simulated plant nodes' parameters (timing for every plant; the three tanks' own) and the plant they build:
no middleware."""

from __future__ import annotations

from ddpc_common.parameters import ParameterSpec
from ddpc_common.shared_parameters import CLOCK_TOLERANCE, MODE, SAMPLE_TIME, SAMPLES, SIGNALS
from ddpc_common.writers import ROLE_WRITERS, writers_parameter

from .three_tank import GRAVITY, ThreeTankParameters, ThreeTankPlant

TIMING_PARAMETERS = [  # every simulated plant node
    SAMPLE_TIME, MODE,
    ParameterSpec("rate", 1.0, "Realtime speed-up: the plant samples every sample_time / rate seconds", 1e-3, 1e4),
    SAMPLES,
    ParameterSpec("wait_for_subscribers", 2, "Start once this many readers match the levels topic", 0, 100),
    ParameterSpec("start_delay", 0.5, "Wait this long after the readers matched before sample 0 "
                  "(lets the other nodes match each other too)", 0.0, 60.0, unit="s"),
    ParameterSpec("phase", 0.0, "Realtime: where in its period the plant samples, as a fraction of it (many plants "
                  "in one process then do not all sample at once)", 0.0, 0.999999),
    ParameterSpec("resend_timeout", 1.0, "Lockstep: re-send levels if no flows arrive within this", 0.01, 60.0,
                  unit="s"),
    *SIGNALS,
    writers_parameter("flows", ROLE_WRITERS["flows"], "the controller"),
    CLOCK_TOLERANCE,
    ParameterSpec("pumps_off_level", -1.0, "Safe action (conflict on flows): inputs off when a level is at or above "
                  "this, else hold the flows applied before (-1: 90 % of max_level)", -1.0, 1e3, unit="m"),
    ParameterSpec("events", "", "Scenario events, a JSON list: noise, bias, parameter, leak, stuck (README, "
                  "'Scenario events'; empty: none)"),
]
PARAMETERS = TIMING_PARAMETERS + [  # the three tanks
    ParameterSpec("initial_levels", [0.0, 0.0, 0.0], "Initial levels h1, h2, h3", 0.0, 10.0, unit="m"),
    ParameterSpec("integrator", "euler", "euler (the paper) or rk4 (sub-stepped truth)", choices=("euler", "rk4")),
    ParameterSpec("substeps", 50, "RK4 sub-steps per sample", 1, 100000),
    ParameterSpec("tank_area", 0.0154, "S_A, tank cross-section", 1e-9, 1e3, unit="m^2"),
    ParameterSpec("pipe_area", 5e-5, "S_n, pipe cross-section", 1e-12, 1e3, unit="m^2"),
    ParameterSpec("max_level", 0.6, "H_max, tank height", 1e-6, 1e3, unit="m"),
    ParameterSpec("max_flow", 1e-4, "Q_max, largest pump flow", 1e-12, 1e3, unit="m^3/s"),
    ParameterSpec("gamma_1", 0.22, "Outflow coefficient pipe 1-3", 0.0, 1.0),
    ParameterSpec("gamma_2", 0.28, "Outflow coefficient tank 2", 0.0, 1.0),
    ParameterSpec("gamma_3", 0.27, "Outflow coefficient pipe 3-2", 0.0, 1.0),
    ParameterSpec("gamma_10", 0.28, "Outflow coefficient tank 1 (eq. 39 prints gamma_2)", 0.0, 1.0),
    ParameterSpec("gravity", GRAVITY, "g, in Torricelli's outflows (eqs. 36-39)", 1e-6, 1e3, unit="m/s^2"),
]


def plant_from_parameters(values: dict) -> ThreeTankPlant:
    names = ("tank_area", "pipe_area", "max_level", "max_flow", "gamma_1", "gamma_2", "gamma_3", "gamma_10",
             "gravity", "integrator", "substeps", "sample_time")
    params = ThreeTankParameters(**{name: values[name] for name in names})
    return ThreeTankPlant(params, values["initial_levels"])
