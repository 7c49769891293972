"""Table 2 metrics: Sigma ||u_i||^2 / N (m^6/s^2) and Sigma ||e_i||^2 / N (m^2),
plus max h3 and the h3 constraint violation (m)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass
class Metrics:
    u2: float  # Sigma ||u_i||^2 / N, m^6/s^2
    e2: float  # Sigma ||e_i||^2 / N, m^2
    h3_max: float  # m, over the counted samples: the output with a soft upper bound (h3 in the paper, eq. 44)
    h3_violation: float  # max(0, max h3 - bound), m; 0 without a bound
    samples: int  # N
    # the control phase's share of e2: Sigma over the counted samples after training of ||e_i||^2, / N (so
    # e2 - e2_control is what the training contributes; with the training counted it is the same for every law)
    e2_control: float = 0.0

    def as_dict(self) -> dict:
        return asdict(self)


PAPER_BOUNDED_OUTPUT = 2  # h3, the level eq. 44 bounds


def compute_metrics(trajectory, scenario, h3_bound: float | None = None) -> Metrics:
    """Metrics over the samples the scenario's conventions select (see scenario.py).

    ``trajectory`` needs ``levels`` (N, r), ``flows`` (N, m), ``references`` (N, l),
    ``training`` (N,) and ``final_levels`` (r,). ``h3_max`` watches the output of the
    first soft upper bound, else the paper's h3.
    """
    selection = np.asarray(scenario.controller.selection, dtype=float)
    levels = np.asarray(trajectory.levels)
    if scenario.error_alignment == "next":
        # e_i = z_{i+1} - z_ref(t_{i+1}), so the error that u_i produced
        nxt = np.vstack([levels[1:], np.asarray(trajectory.final_levels)[None, :]])
        references = np.vstack([trajectory.references[1:], trajectory.references[-1:]])
        errors = nxt @ selection.T - references
    else:
        errors = levels @ selection.T - trajectory.references
    counted = np.ones(len(levels), dtype=bool)
    if scenario.metric_samples == "control":
        counted = ~np.asarray(trajectory.training)
    control = ~np.asarray(trajectory.training)[counted]
    flows = np.asarray(trajectory.flows)[counted]
    errors = errors[counted]
    upper_bounds = [b for b in scenario.controller.soft_bounds if b.has_upper]
    watched = upper_bounds[0].output if upper_bounds else min(PAPER_BOUNDED_OUTPUT, levels.shape[1] - 1)
    h3 = levels[counted, watched]
    if h3_bound is None:
        bounds = [b.upper for b in upper_bounds if b.output == watched]
        h3_bound = min(bounds) if bounds else None
    h3_max = float(np.max(h3)) if h3.size else 0.0
    violation = max(0.0, h3_max - h3_bound) if h3_bound is not None else 0.0
    n = int(counted.sum())
    return Metrics(
        u2=float(np.sum(flows**2) / n),
        e2=float(np.sum(errors**2) / n),
        h3_max=h3_max,
        h3_violation=violation,
        samples=n,
        e2_control=float(np.sum(errors[control] ** 2) / n),
    )
