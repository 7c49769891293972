"""Table 2, each convention and the constrained and previewed runs against tests/golden/figures.json.

A change that moves any figure by more than 1e-6 (relative) fails here: a convention (error alignment,
metric samples, reference timing), the slack formulation, a backend, the estimator. When the change is
intended, regenerate the file with ``scripts/ddpc.py golden --write`` and say why in the commit.
"""

import json
from pathlib import Path

import pytest

from ddpc_experiment.results import golden

GOLDEN = Path(__file__).resolve().parents[1] / "golden" / "figures.json"


@pytest.fixture(scope="module")
def figures():
    return golden.golden_figures()


def test_every_figure_equals_the_golden_file(figures):
    moved = golden.differences(figures, json.loads(GOLDEN.read_text(encoding="utf-8")))
    assert not moved, "\n".join(moved + ["(intended? scripts/ddpc.py golden --write)"])


def test_a_moved_or_missing_figure_is_reported(figures):
    stored = json.loads(GOLDEN.read_text(encoding="utf-8"))
    stored["table2"]["mpc20"]["e2"] *= 1 + 2e-6
    del stored["conventions"]["e_i at sample i"]
    moved = golden.differences(figures, stored)
    assert len(moved) == 2
    assert moved[0].startswith("conventions.e_i at sample i: not in the golden file")
    assert moved[1].startswith("table2.mpc20.e2:") and "-2.00e-06" in moved[1]


def test_each_convention_moves_the_figures(figures):
    """Every convention the golden file holds makes a difference, so a mutation of it cannot go unseen."""
    default = figures["conventions"]["defaults"]
    for label, rows in figures["conventions"].items():
        if label == "defaults" or label.startswith("x0"):  # P0 = 1e10 I forgets x0 in one sample (README)
            continue
        for law in ("minls", "mpc"):
            assert abs(rows[law]["e2"] - default[law]["e2"]) > 1e-4 * default[law]["e2"], (label, law)


def test_the_control_phase_part_is_the_same_training_cost_for_every_law(figures):
    """Issue 11: with the training counted, e2 - e2_control is the training's share, the same for all laws."""
    shares = {key: row["e2"] - row["e2_control"] for key, row in figures["table2"].items()}
    assert max(shares.values()) - min(shares.values()) < 1e-12, shares
    assert all(0 < row["e2_control"] < row["e2"] for row in figures["table2"].values())
