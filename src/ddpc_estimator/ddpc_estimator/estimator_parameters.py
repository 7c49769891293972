"""The estimator node's parameters (declared with type, range, unit and meaning): no middleware."""

from __future__ import annotations

from ddpc_common.parameters import ParameterSpec
from ddpc_common.settings import parameter_specs
from ddpc_common.shared_parameters import (
    CLOCK_TOLERANCE,
    HEALTH_PERIOD,
    LIVE,
    MAX_AHEAD,
    MODE,
    NETWORK,
    SAMPLES,
    SIGNALS,
)
from ddpc_common.writers import ROLE_WRITERS, writers_parameter

from .kalman import FilterSettings

PARAMETERS = [
    *NETWORK,
    *parameter_specs(FilterSettings),  # alpha, beta, initial_covariance, initial_weights (eqs. 9-12)
    ParameterSpec("filter", "fast", "fast (Pi kron I_r, O(n^2)) or full (nr x nr)", choices=("fast", "full")),
    ParameterSpec("max_covariance_trace", 1e20, "Reset the filter when trace(P) exceeds this", 1.0, 1e300),
    MODE, SAMPLES, MAX_AHEAD,
    ParameterSpec("checkpoint", "", "File to save the filter state to and resume from ('' : none)"),
    ParameterSpec("checkpoint_every", 1, "Save the checkpoint every this many samples", 1, 10**9),
    ParameterSpec("resync_after", 10, "Lockstep: when the levels are this many samples ahead of a sample still "
                  "missing its levels or flows (lost while the loop went on without us), re-synchronize", 1, 10**6),
    *SIGNALS,
    writers_parameter("levels", ROLE_WRITERS["levels"], "the plant"),
    writers_parameter("flows", ROLE_WRITERS["flows"], "the controller"),
    CLOCK_TOLERANCE,
    HEALTH_PERIOD,
    ParameterSpec("adapt", True, "Adapt the weights (eqs. 9-15); false freezes the model, the history still moves",
                  live=True),
    ParameterSpec("reset_model", False, "Set true to restart the model from x_0 and P_0 (eq. 9) at the next sample; "
                  "the node sets it back to false", live=True),
    *LIVE,
]
