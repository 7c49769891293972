"""What every control law returns, and the one step API min-LS (eq. 28) and MPC (eq. 32) share."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass
class ControlResult:
    """What one control step produced (flows in m^3/s) and how."""

    flows: np.ndarray  # (m,), after clipping to the input bounds
    law: str  # "minls", "mpc", "hold", "training"
    status: str = "ok"
    rank: int | None = None  # rank of L N_hat used by min-LS
    iterations: int = 0
    solve_time: float = 0.0  # s
    slack: float = 0.0  # largest soft-constraint slack, m
    fallback_reason: str = ""
    saturated: bool = False


class ControlLaw(Protocol):
    """A law maps the network weights and the regressor history to the next input."""

    def make_step(self, weights: np.ndarray, outputs_history: np.ndarray, inputs_history: np.ndarray,
                  reference: np.ndarray) -> ControlResult:
        """u_k from X_hat_k (r x n), ybar_k (r n_y,), ubar_{k-1} (m (n_u - 1),) and the reference (l,), m."""
        ...
