"""The simulated plant nodes' parameters (timing for every plant; the three tanks' own) and the plant they build:
no middleware."""

from __future__ import annotations

from ddpc_common.parameters import ParameterSpec
from ddpc_common.settings import from_parameters, parameter_specs
from ddpc_common.shared_parameters import CLOCK_TOLERANCE, HEALTH_PERIOD, MODE, SAMPLE_TIME, SAMPLES, SIGNALS
from ddpc_common.writers import ROLE_WRITERS, writers_parameter

from .three_tank import ThreeTankParameters, ThreeTankPlant

TIMING_PARAMETERS = [  # every simulated plant node
    SAMPLE_TIME, MODE,
    ParameterSpec("rate", 1.0, "Realtime speed-up: the plant samples every sample_time / rate seconds", 1e-3, 1e4),
    SAMPLES,
    ParameterSpec("wait_for_subscribers", 2, "Start once this many readers match the levels topic", 0, 100),
    ParameterSpec("wait_for_readers", "", "Start also only once each of these ROS nodes reads the levels topic: "
                  "names relative to this node's namespace or absolute, comma-separated (a recorder that must "
                  "not miss sample 0; any other reader, an intruder's too, counts only for wait_for_subscribers; "
                  "empty: none named)"),
    ParameterSpec("start_delay", 0.5, "Wait this long after the readers matched before sample 0 "
                  "(lets the other nodes match each other too)", 0.0, 60.0, unit="s"),
    ParameterSpec("phase", 0.0, "Realtime: where in each period of the clock the plant samples, as a fraction of "
                  "it, however late its process spins (many plants then do not all sample at once; 0: a period "
                  "after the node was built)", 0.0, 0.999999),
    ParameterSpec("resend_timeout", 1.0, "Lockstep: re-send levels if no flows arrive within this", 0.01, 60.0,
                  unit="s"),
    *SIGNALS,
    writers_parameter("flows", ROLE_WRITERS["flows"], "the controller"),
    CLOCK_TOLERANCE,
    HEALTH_PERIOD,
    ParameterSpec("pumps_off_level", -1.0, "Safe action (conflict on flows): inputs off when a level is at or above "
                  "this, else hold the flows applied before (-1: 90 % of max_level)", -1.0, 1e3, unit="m"),
    ParameterSpec("events", "", "Scenario events, a JSON list: noise, bias, parameter, leak, stuck (README, "
                  "'Scenario events'; empty: none)"),
]
PARAMETERS = TIMING_PARAMETERS + [  # the three tanks: Table 1, declared in ThreeTankParameters
    ParameterSpec("initial_levels", [0.0, 0.0, 0.0], "Initial levels h1, h2, h3", 0.0, 10.0, unit="m"),
    *parameter_specs(ThreeTankParameters),
]


def plant_from_parameters(values: dict) -> ThreeTankPlant:
    params = from_parameters(ThreeTankParameters, values, sample_time=values["sample_time"])
    return ThreeTankPlant(params, values["initial_levels"])
