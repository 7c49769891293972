"""The input travel and the final offset (issue 23) on hand-worked trajectories."""

import dataclasses
import re

import numpy as np
import pytest

from ddpc_experiment.loop.metrics import compute_metrics, input_travel
from ddpc_experiment.loop.scenario import Scenario
from ddpc_experiment.loop.trajectory import Trajectory


def test_input_travel_by_hand():
    """Inputs in [0, 2] and [1, 5] (ranges 2 and 4): moves (1, -2), (-1, 2), (0.5, 0) give
    |1|/2 + |-2|/4 = 1.0, |-1|/2 + |2|/4 = 1.0, |0.5|/2 + 0 = 0.25."""
    flows = np.array([[0.0, 1.0], [1.0, -1.0], [0.0, 1.0], [0.5, 1.0]])
    assert input_travel(flows, [0.0, 1.0], [2.0, 5.0]) == pytest.approx(2.25, rel=1e-15)
    # only the moves into samples 2 and 3 (sample 0 has no predecessor and never counts)
    assert input_travel(flows, [0.0, 1.0], [2.0, 5.0], [True, False, True, True]) == pytest.approx(1.25, rel=1e-15)
    assert input_travel(flows, [0.0, 1.0], [2.0, 5.0], [True, True, False, False]) == pytest.approx(1.0, rel=1e-15)


def _trajectory():
    """Six samples of 5 s, training k = 0, 1; u_k in m^3/s of the paper's range [0, 1e-4]."""
    times = np.arange(6) * 5.0
    flows = 1e-4 * np.array([[0.2, 0.2], [0.2, 0.4], [1.0, 0.0], [0.0, 1.0], [0.5, 1.0], [0.5, 0.75]])
    levels = np.zeros((6, 3))
    references = np.tile([0.15, 0.2], (6, 1))
    references[-1] = [0.3, 0.4]
    training = np.array([True, True, False, False, False, False])
    return Trajectory(times, levels, flows, references, training, np.array([0.31, 0.395, 0.1]))


def test_metrics_travel_over_the_control_phase_and_a_window():
    """Moves in ranges of 1e-4: k = 2: (0.8, 0.4) -> 1.2 (the first control move, from the last training
    input); k = 3: (1, 1) -> 2; k = 4: (0.5, 0) -> 0.5; k = 5: (0, 0.25) -> 0.25; control phase 3.95.
    Window (10, 20]: t_k = 15, 20 -> 2.5. Final offset: L y_N - z_ref(t_5) = (0.31 - 0.3, 0.395 - 0.4)."""
    metrics = compute_metrics(_trajectory(), Scenario(), travel_window=(10.0, 20.0))
    assert metrics.input_travel == pytest.approx(3.95, rel=1e-12)
    assert metrics.input_travel_window == pytest.approx(2.5, rel=1e-12)
    assert metrics.final_offset == pytest.approx((0.01, -0.005), abs=1e-15)
    assert compute_metrics(_trajectory(), Scenario()).input_travel_window is None


def test_travel_is_in_input_ranges_and_offset_uses_the_selection():
    """The same moves with the flows' range halved count twice; L = [h3] reads the third level."""
    scenario = Scenario()
    ctl = dataclasses.replace(scenario.controller, flow_max=(2e-4, 2e-4), selection=((0.0, 0.0, 1.0),),
                              references=scenario.controller.references[:1])
    metrics = compute_metrics(dataclasses.replace(_trajectory(), references=_trajectory().references[:, :1]),
                              dataclasses.replace(scenario, controller=ctl))
    assert metrics.input_travel == pytest.approx(3.95 / 2, rel=1e-12)
    assert metrics.final_offset == pytest.approx((0.1 - 0.3,), abs=1e-15)


def test_compare_prints_the_travel_and_the_offset():
    from ddpc_experiment.results.compare import CompareRow, format_rows

    row = CompareRow("PC", 4e-3, 2e-3, 1e-9, 0.3, 0.0, "data", 1.0, 2.0, None, 44.853, 22.301, (1e-3, -2.5e-4))
    table = format_rows([row], "h3", (500.0, 700.0))
    header, _, line = table.splitlines()
    assert "Σ\\|Δu\\| (control)" in header and "Σ\\|Δu\\| 500–700 s" in header and "final offset (mm)" in header
    assert "| 44.85 | 22.30 | +1.00 / -0.25 |" in line
    cells = re.compile(r"(?<!\\)\|")  # a cell border, not an escaped | inside a cell
    assert len(cells.split(header)) == len(cells.split(line)) == len(cells.split(table.splitlines()[1]))
    assert "500–700" not in format_rows([row], "h3").splitlines()[0]
