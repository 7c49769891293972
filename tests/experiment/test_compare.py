"""The controllers of ``ddpc.py compare``: CFDL-MFAC and DeePC on hand-worked cases, and the table."""

import dataclasses
import functools
from pathlib import Path

import numpy as np
import pytest

from ddpc_experiment.loop.scenario import Scenario
from ddpc_experiment.peers.deepc import DeepcLaw, DeepcTuning, hankel
from ddpc_experiment.peers.mfac import MfacLaw, MfacTuning
from ddpc_experiment.results.compare import _with, compare_rows, format_rows, recommended
from ddpc_experiment.results.ensemble import perturbed, run_members


def test_mfac_one_step_by_hand():
    """l = m = 1, inputs in [0, 2]: Delta u = (1.0 - 0.6) / 2 = 0.2 scaled, Delta y = 0.05.

    Phi = 0.03 + 0.5 (0.05 - 0.03 * 0.2) 0.2 / (0.01 + 0.04) = 0.118;
    u = 0.5 + 0.6 * 0.118 (0.3 - 0.2) / (2e-3 + 0.118^2), scaled, times 2.
    """
    tuning = MfacTuning(eta=0.5, mu=0.01, rho=0.6, lam=2e-3, phi_initial=0.03, b2=1e-3, alpha=1000.0)
    law = MfacLaw([[1.0]], [0.0], [2.0], tuning)
    result = law.make_step(None, np.array([0.2, 0.15]), np.array([1.0, 0.6]), np.array([0.3]))
    assert law.phi[0, 0] == pytest.approx(0.118, rel=1e-12)
    expected = 0.5 + 0.6 * 0.118 * 0.1 / (2e-3 + 0.118**2)
    assert result.flows[0] == pytest.approx(2.0 * min(expected, 1.0), rel=1e-12)


def test_mfac_resets_a_diagonal_that_changed_sign():
    law = MfacLaw([[1.0]], [0.0], [1.0], MfacTuning(eta=1.0, mu=1e-6, phi_initial=0.03))
    law.make_step(None, np.array([0.1, 0.2]), np.array([0.5, 0.4]), np.array([0.3]))  # Delta y < 0 for Delta u > 0
    assert law.phi[0, 0] == 0.03


def test_hankel_by_hand():
    signal = np.arange(10.0).reshape(5, 2)  # rows (0,1), (2,3), ...
    np.testing.assert_array_equal(hankel(signal, 2), [[0, 2, 4, 6], [1, 3, 5, 7], [2, 4, 6, 8], [3, 5, 7, 9]])


def test_deepc_predicts_a_linear_plant_exactly_from_its_data():
    """y_i+1 = 0.9 y_i + 0.5 u_i: with exact data, the chosen g's Y_f g is that plant's answer to U_f g."""
    rng = np.random.default_rng(1)
    inputs, outputs, y = rng.uniform(0, 1, (200, 1)), np.zeros((200, 1)), 0.0
    for i, u in enumerate(inputs[:, 0]):
        y = 0.9 * y + 0.5 * u
        outputs[i] = y
    tuning = DeepcTuning(past=3, horizon=6, lambda_g=1e-9, lambda_y=1e6, lambda_u=1e6, lambda_one=0.0)
    law = DeepcLaw(inputs, outputs, [[1.0]], [0.0], [1.0], tuning=tuning)
    y, history = 0.0, []
    for u in (0.2, 0.7, 0.4, 0.1):
        law.observe([y], [u])
        history.append(y)
        y = 0.9 * y + 0.5 * u
    result = law.make_step(None, np.array([y]), np.array([0.1]), np.array([2.0]))
    moves = law.u_future @ law.last_g
    predicted = law.y_future @ law.last_g
    state, expected = y, []
    for u in moves:
        state = 0.9 * state + 0.5 * u
        expected.append(state)
    np.testing.assert_allclose(predicted, expected, atol=1e-5)
    assert 0.0 <= result.flows[0] <= 1.0


def test_deepc_refuses_too_little_data_with_what_it_needs():
    with pytest.raises(ValueError, match="at least 89 offline samples"):
        DeepcLaw(np.zeros((80, 2)), np.zeros((80, 3)), np.eye(3)[:2], [0, 0], [1, 1])


def test_compare_fills_every_row():
    scenario = dataclasses.replace(Scenario(), duration=400.0, training_inside_duration=True)
    rows, notes = compare_rows(scenario, deepc_samples=(60, 200))
    names = [row.controller for row in rows]
    same = " (PC recommended: the defaults)"  # the paper plant's recommendation: no rows of its own
    assert names[:4] == ["min-LS (eq. 28)", f"PC n_p = 20 (eq. 32), held reference{same}",
                         f"PC n_p = 20, reference preview{same}", "CFDL-MFAC (Hou & Jin 2011)"]
    assert [n for n in names if n.startswith("DeePC")] == ["DeePC T_ini = 5, N = 20, T = 200, held",
                                                          "DeePC T_ini = 5, N = 20, T = 200, preview"]  # 60: too few
    assert any("DeePC, 60 offline samples" in note and "at least 89" in note for note in notes)
    for row in rows:
        assert np.isfinite([row.e2, row.e2_control, row.u2, row.step_median_ms, row.step_p99_ms]).all(), row
        assert 0 < row.e2_control < row.e2
    table = format_rows(rows, "h3")
    assert table.count("\n") == len(rows) + 1


@pytest.mark.slow
def test_the_true_model_nmpc_reproduces_the_issue_figures():
    """do-mpc + IPOPT on the plant's own equations (optional: make peers): issue 11 measured 3.904e-3 held,
    2.444e-3 with preview (training inside, every sample)."""
    from ddpc_experiment.peers import nmpc

    if not nmpc.available():
        pytest.skip("do-mpc/casadi are not installed (make peers): the optional true-model NMPC is not tested")
    from ddpc_experiment.results.compare import _row

    scenario = dataclasses.replace(Scenario(), training_inside_duration=True)
    ctl = scenario.controller
    held = _row("nmpc", _with(scenario, reference_preview=False),
                nmpc.NmpcLaw(scenario.plant, ctl.selection, ctl.flow_min, ctl.flow_max, ctl.horizon), "")
    assert held.e2 == pytest.approx(3.904e-3, rel=0.01)
    previewed = _row("nmpc", _with(scenario, reference_preview=True),
                     nmpc.NmpcLaw(scenario.plant, ctl.selection, ctl.flow_min, ctl.flow_max, ctl.horizon), "")
    assert previewed.e2 == pytest.approx(2.444e-3, rel=0.02)


@pytest.mark.parametrize("point", ["minimum_phase", "non_minimum_phase"])
def test_the_nmpc_predicts_one_sample_of_the_quadruple_tank_as_the_plant_steps(point):
    """The true-model NMPC's prediction model (issue 23) is the plant's own step: from levels away from the
    operating point, with unequal flows, CasADi's h_k+1 equals QuadrupleTankPlant.make_step to the sqrt
    smoothing: h (h^2 + 1e-8)^(-1/4) = sqrt(h) (1 - 1e-8 / (4 h^2) + ...), a relative 4e-6 on the outflow of
    h = 2.5 cm, 3e-8 m over the sample; swapped pumps or one Euler step in place of 50 are off by 1e-3 m or more."""
    from ddpc_experiment.peers import nmpc

    if not nmpc.available():
        pytest.skip("do-mpc/casadi are not installed (make peers): the optional true-model NMPC is not tested")
    import casadi
    from ddpc_quadruple_tank.quadruple_tank import QuadrupleTankParameters, QuadrupleTankPlant

    parameters = QuadrupleTankParameters(operating_point=point)
    levels, flows = np.array([0.12, 0.05, 0.03, 0.08]), np.array([2.5e-5, 0.7e-5])
    plant = QuadrupleTankPlant(parameters, levels)
    expected = plant.make_step(flows).levels
    h = casadi.SX.sym("h", 4)
    q = casadi.SX.sym("q", 2)
    step = casadi.Function("step", [h, q], [nmpc._quadruple_tank_step(casadi, parameters, h, q)])
    predicted = np.asarray(step(levels, flows)).ravel()
    np.testing.assert_allclose(predicted, expected, rtol=0, atol=1e-7)
    assert np.max(np.abs(expected - levels)) > 1e-3  # the step moved the levels: the check is not vacuous


def test_the_recommended_options_per_plant_kind():
    """RECOMMENDED reaches the controller: every input's move weight, the horizon and n_c (n_c back to n_p - 1
    when only the horizon changes), the steady-state weight; for the three tanks the defaults themselves, which
    with a soft bound include the bound's move weight."""
    from ddpc_controller.controller import BOUNDED_MOVE_WEIGHT
    from ddpc_experiment.loop.paper import scenario_for
    from ddpc_experiment.loop.scenario_file import load_scenario

    scenario = scenario_for("mpc", 20, constrained=True)
    bounded, label = recommended(scenario)
    assert bounded is scenario and label == "PC recommended: the defaults"
    assert bounded.controller.move_weights == () and bounded.controller.move_weights_in_force == (BOUNDED_MOVE_WEIGHT,) * 2
    assert scenario_for("mpc", 20).controller.move_weights_in_force == ()  # no bound: the paper's QP
    assert dataclasses.replace(scenario.controller, move_weights=(0.0,)).move_weights_in_force == (0.0, 0.0)
    quadruple, label = recommended(load_scenario(Path(__file__).resolve().parents[2] / "scenarios" / "quadruple_tank_nmp.yaml"))
    ctl = quadruple.controller
    assert (ctl.horizon, ctl.control_horizon, ctl.steady_state_weight) == (40, 15, 0.0)
    assert ctl.move_weights == (0.0, 0.0) and ctl.soft_bounds == ()
    assert "n_p = 40, n_c = 15" in label and "in-phase" not in label
    cosine = dataclasses.replace(quadruple, controller=dataclasses.replace(
        quadruple.controller, training=dataclasses.replace(quadruple.controller.training, signals=("cosine",))))
    in_phase, label = recommended(cosine)  # the paper's training (41): the setting that needs
    ctl = in_phase.controller
    assert (ctl.horizon, ctl.control_horizon, ctl.move_weights) == (40, 10, (5e-4, 5e-4))
    assert "n_p = 40, n_c = 10" in label and label.endswith("for an in-phase training")


def _scored(scenario, window=(500.0, 700.0), **changes):
    from ddpc_experiment.loop.metrics import compute_metrics
    from ddpc_experiment.results.compare import run_law

    changed = _with(scenario, **changes)
    return compute_metrics(run_law(changed)[0], changed, travel_window=window)


def _scored_member(scenario, member, window=(500.0, 700.0)):
    return _scored(perturbed(scenario, member), window)


@pytest.mark.parametrize("training_inside_duration", [True, False])
def test_a_soft_bound_left_at_its_defaults_runs_smoothly_on_every_ensemble_member(training_inside_duration):
    """Under h3 <= 0.3 m (``--h3-max 0.3``) with every other setting at its default, held reference: on each of
    8 ensemble members the input travel while the bound and the setpoints conflict (t = 500 ... 700 s of the
    reference clock) stays within 3 input ranges and max h3 within 0.302 m (measured on 32 members: at most
    1.98 ranges and 0.3006 m, docs/control-quality.md). With the move weight off (the paper's QP) the pumps
    chatter on every member: the target is not met by default without it."""
    from ddpc_experiment.loop.paper import scenario_for

    scenario = dataclasses.replace(scenario_for("mpc", 20, constrained=True),
                                   training_inside_duration=training_inside_duration)
    window = (500.0, 700.0) if training_inside_duration else (605.0, 805.0)  # training first: the clock moved
    smooth = run_members(functools.partial(_scored_member, scenario, window=window), 8)
    chatter = run_members(functools.partial(_scored_member, _with(scenario, move_weights=(0.0,)), window=window), 8)
    assert all(m.input_travel_window <= 3.0 for m in smooth), [m.input_travel_window for m in smooth]
    assert all(m.h3_max <= 0.302 for m in smooth), [m.h3_max for m in smooth]
    assert all(m.input_travel_window > 10.0 for m in chatter), [m.input_travel_window for m in chatter]


@pytest.mark.parametrize("name", ["quadruple_tank_mp", "quadruple_tank_nmp"])
def test_after_the_papers_training_the_in_phase_recommendation_ends_on_its_setpoints(name):
    """The scenarios with the paper's training (41) in place of their PRBS: the recommendation for it ends
    within 1 mm and beats min-LS (on 16 ensemble members 0.34-0.44 of min-LS's control-phase Σe²/N at P-,
    0.48-0.63 at P+), where the PRBS one ends 15 mm off at P+."""
    from ddpc_experiment.loop.scenario_file import load_scenario

    scenario = dataclasses.replace(load_scenario(Path(__file__).resolve().parents[2] / "scenarios" / f"{name}.yaml"),
                                   training_inside_duration=True)
    ctl = scenario.controller
    scenario = _with(scenario, training=dataclasses.replace(ctl.training, signals=("cosine",)))
    better, _ = recommended(scenario)
    minls = _scored(scenario, law="minls", reference_preview=False)
    chosen = _scored(better, reference_preview=False)
    assert max(abs(v) for v in chosen.final_offset) <= 1e-3, chosen.final_offset
    assert chosen.e2_control <= 0.8 * minls.e2_control, (chosen.e2_control, minls.e2_control)


@pytest.mark.parametrize("name", ["quadruple_tank_mp", "quadruple_tank_nmp"])
def test_the_recommended_quadruple_tank_setting_ends_on_its_setpoints(name):
    """Issue 23's target: held and previewed, within 1 mm of each setpoint at the end and no worse than min-LS
    over the control phase. With the scenarios' PRBS training min-LS acts in Q1 - Q2 too, and at P+ (a
    right-half-plane zero) the one-step inverse loses the loop, as do the MPC defaults (n_p = 20)."""
    from ddpc_experiment.loop.scenario_file import load_scenario

    scenario = dataclasses.replace(load_scenario(Path(__file__).resolve().parents[2] / "scenarios" / f"{name}.yaml"),
                                   training_inside_duration=True)
    better, _ = recommended(scenario)
    minls = _scored(scenario, law="minls", reference_preview=False)
    defaults = _scored(scenario, law="mpc", reference_preview=False)
    for preview in (False, True):
        chosen = _scored(better, reference_preview=preview)
        assert max(abs(v) for v in chosen.final_offset) <= 1e-3, (preview, chosen.final_offset)
        assert chosen.e2_control <= minls.e2_control, (preview, chosen.e2_control, minls.e2_control)
        if name == "quadruple_tank_nmp":  # measured: 3.9e-3 / 9e-4 of min-LS, which ends 70 mm off
            assert max(abs(v) for v in minls.final_offset) > 0.05 and max(abs(v) for v in defaults.final_offset) > 0.05
            assert chosen.e2_control <= 0.01 * minls.e2_control, (preview, chosen.e2_control, minls.e2_control)
