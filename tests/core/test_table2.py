"""The paper scenario end to end in process: Table 2 and the h3 constraint (eq. 44).

No test ranks MPC against min-LS: their Σe²/N differ by less than the round-off spread of
this adaptive loop (README, "How much of this table is round-off"). The exact figures are
held by tests/core/test_golden.py.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.results.table2 import table2_rows

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def rows():
    return table2_rows()


def test_input_energy_within_25_percent_of_table2(rows):
    for row in rows:
        if row.paper_u2:
            assert 0.75 < row.u2 / row.paper_u2 < 1.25, row


def test_tracking_error_within_factor_2_of_table2(rows):
    for row in rows:
        if row.paper_e2:
            assert 0.5 < row.e2 / row.paper_e2 < 2.0, row


def test_h3_constraint_holds_only_when_imposed(rows):
    constrained = next(r for r in rows if r.constrained)
    free = next(r for r in rows if r.controller == "mpc" and r.np == 20 and not r.constrained)
    assert constrained.h3_max <= 0.302  # both backends: tests/core/test_tracking_qp.py
    assert free.h3_max > 0.33


@pytest.mark.parametrize("law", ["minls", "mpc"])
def test_levels_track_each_reference_step(law):
    trajectory, _ = simulate(scenario_for(law, 20))
    times = trajectory.times
    offset = times[~trajectory.training][0]  # references (42-43) start after the training phase
    # the last sample before each reference change (t = 400, 700, 1000, 1500 s)
    for end in (400.0, 700.0, 1000.0, 1495.0):
        k = int(np.searchsorted(times, offset + end))
        error = np.abs(trajectory.levels[k, :2] - trajectory.references[k])
        assert np.all(error < 0.01), (law, end, error)


def test_table2_cli_json_has_the_documented_keys():
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "ddpc.py"), "table2", "--json"],
                         check=True, capture_output=True, text=True).stdout
    rows = json.loads(out)
    assert len(rows) == 7
    keys = {"controller", "np", "nc", "constrained", "u2", "e2", "h3_max", "paper_u2", "paper_e2"}
    assert all(keys <= set(row) for row in rows)
    assert rows[0]["controller"] == "minls" and rows[-1]["constrained"] is True


@pytest.mark.parametrize("backend", ["osqp", "daqp"])
def test_reference_preview_tracks_better_than_the_held_reference_of_eq_30(backend):
    """references.preview: the MPC sees the schedule's steps coming (README, "Reference preview")."""
    import dataclasses

    held = scenario_for("mpc", 20)
    held = dataclasses.replace(held, controller=dataclasses.replace(held.controller, qp_backend=backend))
    previewed = dataclasses.replace(held, controller=dataclasses.replace(held.controller, reference_preview=True))
    e2_held, e2_preview = simulate(held)[1].e2, simulate(previewed)[1].e2
    assert e2_preview < 0.7 * e2_held  # 2.45e-3 and 2.39e-3 against 3.75e-3: far beyond the round-off spread
