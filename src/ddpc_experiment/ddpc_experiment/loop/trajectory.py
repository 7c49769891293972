"""The sampled signals of one run, from the in-process loop or recovered from a bag."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Trajectory:
    """Sampled signals of one run; row k belongs to t_k."""

    times: np.ndarray  # (N,), s
    levels: np.ndarray  # (N, 3), m: y_k
    flows: np.ndarray  # (N, 2), m^3/s: u_k applied over [t_k, t_k+1)
    references: np.ndarray  # (N, l), m: z_ref(t_k)
    training: np.ndarray  # (N,), bool
    final_levels: np.ndarray | None = None  # y_N, m
    # the plant's own levels, (N + 1, r) with y_N, where they differ from the measured ones (scenario events:
    # noise, bias); in process only
    true_levels: np.ndarray | None = None

    def as_true(self) -> "Trajectory":
        """This run with the plant's own levels in place of the measured ones (itself without events)."""
        if self.true_levels is None:
            return self
        return Trajectory(self.times, self.true_levels[:-1], self.flows, self.references, self.training,
                          self.true_levels[-1])
