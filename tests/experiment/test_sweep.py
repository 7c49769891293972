"""`ddpc sweep` (results/sweep.py): a grid of controller parameters, each point what the node would run."""

import dataclasses
import re
from pathlib import Path

import pytest

from ddpc_experiment.cli import main
from ddpc_experiment.errors import ScenarioError
from ddpc_experiment.loop.metrics import compute_metrics
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.loop.scenario_file import load_scenario
from ddpc_experiment.results.compare import _with, run_law
from ddpc_experiment.results.sweep import coerce_grid, format_sweep, sweep_rows

ROOT = Path(__file__).resolve().parents[2]


def _paper():
    return dataclasses.replace(scenario_for("mpc", 20), training_inside_duration=True)


def test_a_grid_runs_every_combination_held_and_previewed_and_scores_as_compare_does():
    scenario = _paper()
    grid = coerce_grid(scenario, {"control_horizon": ["5", "0"], "move_weights": ["[0, 0]", "[5e-3, 5e-3]"]})
    assert grid == {"control_horizon": [5, 0], "move_weights": [[0.0, 0.0], [5e-3, 5e-3]]}
    rows = sweep_rows(scenario, grid, split=400.0, travel_window=(500.0, 700.0))
    assert [(r.settings["control_horizon"], r.settings["move_weights"][0], r.preview) for r in rows] == [
        (5, 0.0, False), (5, 0.0, True), (5, 5e-3, False), (5, 5e-3, True),
        (0, 0.0, False), (0, 0.0, True), (0, 5e-3, False), (0, 5e-3, True)]
    for row in rows[2:4] + rows[6:8]:  # scored as compare scores the same settings
        changed = _with(scenario, control_horizon=row.settings["control_horizon"], move_weights=(5e-3, 5e-3),
                        reference_preview=row.preview)
        expected = compute_metrics(run_law(changed)[0], changed, travel_window=(500.0, 700.0))
        assert row.metrics == expected
    for row in rows:
        assert row.e2_before + row.e2_after == pytest.approx(row.metrics.e2_control, rel=1e-12)
        assert row.e2_before > 0 and row.e2_after > 0  # the paper's steps fall on both sides of 400 s
    assert len({r.metrics.e2_control for r in rows}) == len(rows)  # every point a different run
    table = format_sweep(rows, split=400.0)
    assert table.splitlines()[0].startswith("| control_horizon | move_weights | reference |")
    assert "| 5 | [0.005, 0.005] | preview |" in table and "t ≥ 400 s" in table and len(table.splitlines()) == 10
    # a Markdown table: every line has as many cells as the header (the | of Σ|Δu| escaped)
    assert len({len(re.split(r"(?<!\\)\|", line)) for line in table.splitlines()}) == 1


def test_a_soft_bound_group_and_the_training_are_sweepable_by_their_node_names():
    scenario = dataclasses.replace(scenario_for("mpc", 20, constrained=True), training_inside_duration=True)
    name = scenario.controller.soft_bounds[0].name
    grid = coerce_grid(scenario, {f"soft_bounds.{name}.relative_degree": ["3"], "training.phases": ["[0, 1.5708]"]})
    (held,) = sweep_rows(scenario, grid, previews=(False,))
    changed = _with(scenario, soft_bounds=(dataclasses.replace(scenario.controller.soft_bounds[0], relative_degree=3),),
                    training=dataclasses.replace(scenario.controller.training, phases=(0.0, 1.5708)))
    assert held.metrics == compute_metrics(run_law(changed)[0], changed)


@pytest.mark.parametrize("grid, message", [
    ({"banana": ["1"]}, "'banana' is not a controller or estimator setting of this scenario: valid are ['law', "
                        "'horizon'"),
    ({"outputs": ["3"]}, "'outputs' is not a controller or estimator setting"),  # the node's, not the controller's
    ({"reference_preview": ["true"]}, "'reference_preview' is not a controller"),  # every point runs both
    ({"soft_bounds.h3.upper": ["0.3"]}, "'soft_bounds.h3.upper' is not a controller"),  # no bound here
    ({"alpha": ["0.1"]}, "'alpha' is not a controller or estimator setting"),  # the estimator's: estimator.alpha
    ({"estimator.filter": ["full"]}, "'estimator.filter' is not a controller"),  # the node's, not a filter setting
    ({"horizon": ["1"]}, "parameter 'horizon' = '1' is invalid: valid is an integer in [2, 500]"),
    ({"estimator.beta": ["0"]}, "parameter 'estimator.beta' = '0' is invalid: valid is a number in [1e-300, 1e+12]"),
    ({"estimator.initial_weights": ["eye"]}, "valid is one of ['unit', 'ones', 'zeros']"),
    ({"horizon": []}, "'horizon' has no values"),
])
def test_a_bad_grid_is_refused_naming_what_is_valid(grid, message):
    with pytest.raises(ScenarioError) as error:
        coerce_grid(_paper(), grid)
    assert message in str(error.value)


def test_the_estimators_filter_settings_are_sweepable_as_estimator_dot_their_node_names():
    scenario = _paper()
    grid = coerce_grid(scenario, {"estimator.initial_covariance": ["1e8", "1e10"], "estimator.alpha": ["0.05"]})
    assert grid == {"estimator.initial_covariance": [1e8, 1e10], "estimator.alpha": [0.05]}
    rows = sweep_rows(scenario, grid, previews=(False,))
    for row, p0 in zip(rows, (1e8, 1e10)):
        changed = dataclasses.replace(scenario, estimator=dataclasses.replace(scenario.estimator, alpha=0.05,
                                                                              initial_covariance=p0))
        assert row.metrics == compute_metrics(run_law(changed)[0], changed)
    assert rows[0].metrics.e2 != rows[1].metrics.e2  # P_0 reaches the run
    assert scenario.estimator.alpha == 0.01  # the scenario itself is left as it was
    assert format_sweep(rows).splitlines()[0].startswith("| estimator.initial_covariance | estimator.alpha |")


def test_settings_that_do_not_fit_together_are_refused_before_any_run():
    scenario = _paper()
    grid = coerce_grid(scenario, {"flow_max": ["[0, 0]"]})
    with pytest.raises(ScenarioError, match="flow_min < flow_max"):
        sweep_rows(scenario, grid)


def test_the_command_prints_the_table_and_exits_2_on_a_bad_grid(capsys):
    config = str(ROOT / "scenarios" / "quadruple_tank_nmp.yaml")
    assert main(["sweep", "--config", config, "--horizon", "40", "--set", "control_horizon", "10",
                 "--set", "move_weights", "[5e-4,5e-4]", "--set", "training.signals", "[cosine]",
                 "--reference", "held", "--split", "400"]) == 0
    out = capsys.readouterr().out
    assert "quadruple_tank_nmp: 1 runs, training inside the run" in out
    # docs/control-quality.md: the previous recommendation at P+ on the paper's training (41), 82 % of its
    # control-phase error in the fill after the training
    line = next(line for line in out.splitlines() if line.startswith("| 10 |"))
    cells = [cell.strip() for cell in line.strip("|").split("|")]
    e2_control, before, after = float(cells[5]), float(cells[-2]), float(cells[-1])
    assert before + after == pytest.approx(e2_control, rel=1e-3) and 0.75 < before / e2_control < 0.9
    assert main(["sweep", "--set", "banana", "1"]) == 2
    assert "ddpc sweep: 'banana' is not a controller or estimator setting" in capsys.readouterr().err
    assert main(["sweep", "--set", "horizon", "20", "--set", "horizon", "40"]) == 2
    assert "--set horizon: given twice" in capsys.readouterr().err
    assert main(["sweep", "--set", "horizon"]) == 2
    assert "ddpc sweep: 'horizon' has no values" in capsys.readouterr().err


def test_an_empty_grid_is_the_scenarios_own_settings():
    scenario = _paper()
    (held,) = sweep_rows(scenario, {}, previews=(False,))
    assert held.settings == {} and held.metrics == compute_metrics(run_law(scenario)[0], scenario)


def test_the_recommended_quadruple_tank_setting_as_a_sweep_equals_compares_row():
    from ddpc_experiment.results.compare import recommended

    scenario = dataclasses.replace(load_scenario(ROOT / "scenarios" / "quadruple_tank_nmp.yaml"),
                                   training_inside_duration=True)
    better, _ = recommended(scenario)
    ctl = better.controller
    grid = coerce_grid(scenario, {"horizon": [str(ctl.horizon)], "control_horizon": [str(ctl.control_horizon)],
                                  "move_weights": [str(list(ctl.move_weights))]})
    (held,) = sweep_rows(scenario, grid, previews=(False,))
    assert held.metrics == compute_metrics(run_law(better)[0], better)


def test_the_oracle_runs_once_per_information_and_stands_beside_every_row(monkeypatch):
    """--nmpc: the NMPC's run depends on the horizon, training, dither, bounds and reference, not on the MPC's
    own cost, so a grid over the move weight runs it once per horizon and reference. A stand-in law (min-LS)
    takes the NMPC's place here: do-mpc is optional."""
    from ddpc_experiment.results import sweep

    calls = []

    def stand_in(scenario, horizon, preview):
        calls.append((horizon, preview))
        return _with(scenario, law="minls", reference_preview=False), None

    monkeypatch.setattr(sweep, "true_model_nmpc", stand_in)
    scenario = _paper()
    grid = coerce_grid(scenario, {"horizon": ["10", "20"], "move_weights": ["[0, 0]", "[5e-3, 5e-3]"]})
    rows = sweep_rows(scenario, grid, split=400.0, oracle=True)
    assert calls == [(10, False), (10, True), (20, False), (20, True)]
    minls = _with(scenario, law="minls", reference_preview=False)
    expected = compute_metrics(run_law(minls)[0], minls)
    (alone,) = sweep_rows(minls, {}, previews=(False,), split=400.0)  # the stand-in's own split
    for row in rows:
        assert row.nmpc == expected
        assert (row.nmpc_before, row.nmpc_after) == (alone.e2_before, alone.e2_after)
    assert alone.e2_before + alone.e2_after == pytest.approx(expected.e2_control, rel=1e-12)
    table = format_sweep(rows, split=400.0)
    assert table.splitlines()[0].endswith("| NMPC Σe²/N control | ÷ NMPC | NMPC final offset (mm) | NMPC, t < 400 s "
                                          "| NMPC, t ≥ 400 s |")
    ratio = rows[-1].metrics.e2_control / expected.e2_control
    assert table.splitlines()[-1].endswith(f"| {expected.e2_control:.4e} | {ratio:.2f} | +0.00 / +0.00 | "
                                           f"{alone.e2_before:.4e} | {alone.e2_after:.4e} |")
    calls.clear()  # a move limit acts on any law's flows, the NMPC's too: one run per value
    sweep_rows(scenario, coerce_grid(scenario, {"move_max": ["[]", "[1e-5, 1e-5]"]}), previews=(False,), oracle=True)
    assert calls == [(20, False), (20, False)]


def test_the_oracle_without_do_mpc_is_refused_with_what_to_install(monkeypatch, capsys):
    from ddpc_experiment.peers import nmpc

    monkeypatch.setattr(nmpc, "available", lambda: False)
    assert main(["sweep", "--set", "horizon", "10", "--nmpc"]) == 2
    assert "sweep: --nmpc: do-mpc is not installed (make peers" in capsys.readouterr().err
