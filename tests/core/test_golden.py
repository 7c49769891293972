"""Table 2, each convention and the constrained and previewed runs against tests/golden/figures.json.

The file holds each figure's ensemble (results/ensemble.py): a closed-loop figure of this adaptive loop is
one draw of a distribution, so what is checked is the median of 8 members, against the band such a median
spans (results/golden.py); the min-LS figures, which round-off does not move, are held to 1e-6 of the
unperturbed run. A change that moves figures out of their bands fails here: a convention (error alignment,
metric samples, reference timing), the slack formulation, a backend, the estimator. When the change is
intended, regenerate the file with ``ddpc golden --write`` and say why.
"""

import copy
import dataclasses
import json
from pathlib import Path

import pytest

from ddpc_experiment.results import golden
from ddpc_experiment.results.ensemble import run_members

GOLDEN = Path(__file__).resolve().parents[1] / "golden" / "figures.json"


@pytest.fixture(scope="module")
def stored():
    return json.loads(GOLDEN.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def members(stored):
    """golden_figures of members 0 .. 7, on every core."""
    return run_members(golden.golden_figures, stored["check_members"])


@pytest.fixture(scope="module")
def figures(members):
    return members[0]


@pytest.fixture(scope="module")
def checked(members):
    return golden.check_values(members)


def test_every_figure_is_inside_its_band(checked, stored):
    moved = golden.differences(checked, stored)
    assert not moved, "\n".join(moved + ["(intended? ddpc golden --write)"])


def test_the_file_is_an_ensemble_and_a_median_is_checked(figures, checked, stored):
    """The bands were measured on an ensemble (not one run): a median's band lies inside the members' range;
    min-LS's figure is the unperturbed run's (round-off does not move it), the others a median."""
    assert stored["members"] >= 32 and stored["check_members"] == 8 and stored["perturbation"] == "P_0 + k ulp"
    entry = stored["figures"]["table2"]["mpc20"]["e2"]
    assert entry["min"] <= entry["check_low"] < entry["median"] < entry["check_high"] <= entry["max"]
    assert checked["table2"]["minls"]["e2"] == figures["table2"]["minls"]["e2"]
    assert stored["figures"]["table2"]["minls"]["e2"]["run"] == pytest.approx(figures["table2"]["minls"]["e2"],
                                                                              rel=1e-6)


def test_a_moved_or_missing_figure_is_reported(checked, stored):
    changed = copy.deepcopy(stored)
    band = changed["figures"]["table2"]["mpc20"]["e2"]
    width = band["check_high"] - band["check_low"]
    for key in ("run", "median", "min", "max", "check_low", "check_high"):
        band[key] += 3 * width  # the band moved past the figure by more than its margin
    changed["figures"]["table2"]["minls"]["u2"]["run"] *= 1 + 2e-6  # min-LS: 1e-6 of the run
    del changed["figures"]["conventions"]["e_i at sample i"]
    moved = golden.differences(checked, changed)
    assert len(moved) == 3, moved
    assert moved[0].startswith("conventions.e_i at sample i: not in the golden file")
    assert moved[1].startswith("table2.minls.u2:") and "outside its value" in moved[1]
    assert moved[2].startswith("table2.mpc20.e2:") and "outside the band of a median of 8" in moved[2]


def test_each_convention_moves_the_figures_past_their_bands(stored):
    """Every convention the golden file holds moves Σe²/N of both laws out of the defaults' band, so a
    mutation of it cannot hide in the round-off spread."""
    conventions = stored["figures"]["conventions"]
    for label, rows in conventions.items():
        if label == "defaults" or label.startswith("x0"):  # P0 = 1e10 I forgets x0 in one sample (README)
            continue
        for law in ("minls", "mpc"):
            low, high = golden.band_of(conventions["defaults"][law]["e2"], f"conventions.defaults.{law}.e2")
            moved_low, moved_high = golden.band_of(rows[law]["e2"], f"conventions.{label}.{law}.e2")
            assert moved_high < low or moved_low > high, (label, law, (low, high), (moved_low, moved_high))


def test_the_control_phase_part_is_the_same_training_cost_for_every_law(figures):
    """With the training counted, e2 - e2_control is the training's share, the same for all laws."""
    shares = {key: row["e2"] - row["e2_control"] for key, row in figures["table2"].items()}
    assert max(shares.values()) - min(shares.values()) < 1e-12, shares
    assert all(0 < row["e2_control"] < row["e2"] for row in figures["table2"].values())


def test_an_ensemble_member_is_the_scenario_with_p0_moved_by_units_in_the_last_place():
    import numpy as np

    from ddpc_experiment.loop.scenario import Scenario
    from ddpc_experiment.results.ensemble import perturbed

    base = Scenario()
    assert perturbed(base, 0) is base
    moved = perturbed(base, 3)
    p0 = base.estimator.initial_covariance
    assert moved.estimator.initial_covariance == np.nextafter(np.nextafter(np.nextafter(p0, np.inf), np.inf), np.inf)
    assert moved.estimator.initial_covariance - p0 == pytest.approx(3 * np.spacing(p0))
    assert dataclasses.replace(moved, estimator=base.estimator) == base
