"""Table 2 metrics: Sigma ||u_i||^2 / N (m^6/s^2) and Sigma ||e_i||^2 / N (m^2),
plus max h3 and the h3 constraint violation (m), and two that Table 2 has not (issue 23):

* input travel, Sigma_k Sigma_j |u_j,k - u_j,k-1| / (Q_max,j - Q_min,j): how far the pumps move, in
  input ranges (a pump that swings its whole range up and back adds 2), over the control phase or a
  window of time;
* the final offset per controlled output, L y_N - z_ref(t_N-1), m: where the run ends against the
  reference in force at its last sample.
"""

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
    # Sigma |Delta u| / input range over the control samples (u_k - u_k-1 for every k after training, the
    # first one from the last training input), summed over the inputs; see input_travel
    input_travel: float = 0.0
    final_offset: tuple[float, ...] = ()  # L y_N - z_ref(t_N-1) per controlled output, m
    # input_travel over the samples t0 < t_k <= t1 of ``compute_metrics(..., travel_window=(t0, t1))``, else None
    input_travel_window: float | None = None

    def as_dict(self) -> dict:
        return asdict(self)


PAPER_BOUNDED_OUTPUT = 2  # h3, the level eq. 44 bounds


def input_travel(flows, lower, upper, counted=None) -> float:
    """Sigma over the samples k >= 1 with ``counted[k]`` of Sigma_j |u_j,k - u_j,k-1| / (upper_j - lower_j).

    ``flows`` (N, m) are u_0 .. u_N-1; ``counted`` (N,) bool (default every sample; k = 0 has no
    predecessor and never counts). Dimensionless: 1 is one input's whole range once.
    """
    flows = np.asarray(flows, dtype=float)
    span = np.asarray(upper, dtype=float) - np.asarray(lower, dtype=float)
    moves = np.abs(np.diff(flows, axis=0)) / span  # row k - 1: |u_k - u_k-1| per input
    counted = np.ones(len(flows), dtype=bool) if counted is None else np.asarray(counted, dtype=bool)
    return float(np.sum(moves[counted[1:]]))


def sample_errors(trajectory, scenario) -> tuple[np.ndarray, np.ndarray]:
    """The errors e_i (n, l), m, of the counted samples, and which samples of the trajectory (N,) bool they
    are, by the scenario's conventions: ``error_alignment`` "next" is e_i = z_i+1 - z_ref(t_i+1) (the error
    that u_i produced), else z_i - z_ref(t_i); ``metric_samples`` "control" counts the samples after training
    only, else every one."""
    selection = np.asarray(scenario.controller.selection, dtype=float)
    levels = np.asarray(trajectory.levels)
    if scenario.error_alignment == "next":
        nxt = np.vstack([levels[1:], np.asarray(trajectory.final_levels)[None, :]])
        references = np.vstack([trajectory.references[1:], trajectory.references[-1:]])
        errors = nxt @ selection.T - references
    else:
        errors = levels @ selection.T - trajectory.references
    counted = np.ones(len(levels), dtype=bool)
    if scenario.metric_samples == "control":
        counted = ~np.asarray(trajectory.training)
    return errors[counted], counted


def compute_metrics(trajectory, scenario, h3_bound: float | None = None,
                    travel_window: tuple[float, float] | None = None) -> Metrics:
    """Metrics over the samples the scenario's conventions select (see scenario.py).

    ``trajectory`` needs ``levels`` (N, r), ``flows`` (N, m), ``references`` (N, l),
    ``training`` (N,) and ``final_levels`` (r,). ``h3_max`` watches the output of the
    first soft upper bound, else the paper's h3. ``travel_window`` (t0, t1), s in the trajectory's
    times, adds the input travel over t0 < t_k <= t1 (the paper's intervals, eqs. 42-43: 500-700 s
    is the 40 moves at t_k = 505 .. 700 s).
    """
    selection = np.asarray(scenario.controller.selection, dtype=float)
    levels = np.asarray(trajectory.levels)
    errors, counted = sample_errors(trajectory, scenario)
    control = ~np.asarray(trajectory.training)[counted]
    flows = np.asarray(trajectory.flows)[counted]
    upper_bounds = [b for b in scenario.controller.soft_bounds if b.has_upper]
    watched = upper_bounds[0].output if upper_bounds else min(PAPER_BOUNDED_OUTPUT, levels.shape[1] - 1)
    h3 = levels[counted, watched]
    if h3_bound is None:
        bounds = [b.upper for b in upper_bounds if b.output == watched]
        h3_bound = min(bounds) if bounds else None
    h3_max = float(np.max(h3)) if h3.size else 0.0
    violation = max(0.0, h3_max - h3_bound) if h3_bound is not None else 0.0
    n = int(counted.sum())
    ctl = scenario.controller
    all_flows, times = np.asarray(trajectory.flows), np.asarray(trajectory.times)
    travel = input_travel(all_flows, ctl.flow_min, ctl.flow_max, ~np.asarray(trajectory.training))
    window = None
    if travel_window is not None:
        start, end = travel_window
        window = input_travel(all_flows, ctl.flow_min, ctl.flow_max, (times > start + 1e-9) & (times <= end + 1e-9))
    final = np.asarray(trajectory.final_levels, dtype=float) @ selection.T - np.asarray(trajectory.references)[-1]
    return Metrics(
        u2=float(np.sum(flows**2) / n),
        e2=float(np.sum(errors**2) / n),
        h3_max=h3_max,
        h3_violation=violation,
        samples=n,
        e2_control=float(np.sum(errors[control] ** 2) / n),
        input_travel=travel,
        final_offset=tuple(float(v) for v in final),
        input_travel_window=window,
    )
