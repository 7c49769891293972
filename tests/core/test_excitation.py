"""The training excitations (41, PRBS, multisine), the dither, and the reference schedule, by hand-worked cases."""

import math

import numpy as np
import pytest

from ddpc_controller.controller import AdaptiveController, ControllerSettings
from ddpc_controller.errors import ControllerParameterError
from ddpc_controller.excitation import Dither, TrainingExcitation
from ddpc_controller.references import paper_references, schedule, schedule_table
from ddpc_estimator.network import NetworkDimensions


def test_the_paper_cosine_is_eq_41_sample_by_sample():
    excitation = TrainingExcitation()
    np.testing.assert_array_equal(excitation(0.0), [1e-4, 1e-4])  # 2e-5 cos 0 + 8e-5
    np.testing.assert_array_equal(excitation(5.0), [0.0, 0.0])  # t* mod 10 = 5: odd
    expected = 2e-5 * math.cos(2 * math.pi * 10.0 / 100.0) + 8e-5
    np.testing.assert_array_equal(excitation(10.0), [expected, expected])
    assert excitation.active(100.0) and not excitation.active(105.0)


def test_prbs_takes_two_levels_per_input_held_for_hold_and_differs_between_inputs():
    excitation = TrainingExcitation(duration=1000.0, amplitude=1e-5, offset=5e-5, signals=("prbs",), seed=3,
                                    hold=10.0)
    times = np.arange(0.0, 1000.0, 5.0)
    values = np.array([excitation(t) for t in times])
    for column in values.T:
        np.testing.assert_allclose(sorted(set(np.round(column, 12))), [4e-5, 6e-5])
    np.testing.assert_array_equal(values[0::2], values[1::2])  # each level holds 10 s = 2 samples
    deviations = values - 5e-5
    correlation = np.corrcoef(deviations.T)[0, 1]
    assert abs(correlation) < 0.3 and not np.array_equal(values[:, 0], values[:, 1])
    again = TrainingExcitation(duration=1000.0, amplitude=1e-5, offset=5e-5, signals=("prbs",), seed=3, hold=10.0)
    np.testing.assert_array_equal([again(t) for t in times], values)  # the seed fixes the sequence


def test_multisine_peaks_at_the_amplitude_and_its_inputs_are_orthogonal_over_a_period():
    excitation = TrainingExcitation(duration=100.0, amplitude=2e-5, offset=8e-5, period=100.0,
                                    signals=("multisine",), harmonics=3)
    times = np.linspace(0.0, 100.0, 2000, endpoint=False)
    values = np.array([excitation(t) for t in times]) - 8e-5
    np.testing.assert_allclose(np.max(np.abs(values), axis=0), [2e-5, 2e-5], rtol=1e-3)
    inner = np.mean(values[:, 0] * values[:, 1])
    assert abs(inner) < 1e-6 * np.mean(values[:, 0] ** 2)  # disjoint harmonics (1, 3, 5) and (2, 4, 6)


def test_signals_are_chosen_per_input_and_bad_ones_are_named():
    mixed = TrainingExcitation(signals=("cosine", "prbs"), seed=1)
    assert mixed.signal(0) == "cosine" and mixed.signal(1) == "prbs"
    assert mixed(5.0)[0] == 0.0 and round(mixed(5.0)[1], 12) in (6e-5, 1e-4)
    with pytest.raises(ControllerParameterError, match="valid is one of"):
        TrainingExcitation(signals=("chirp",))
    with pytest.raises(ControllerParameterError, match="hold"):
        TrainingExcitation(hold=0.0)


@pytest.mark.parametrize("changes, in_phase", [
    ({}, True),  # the paper's (41): one cosine for both pumps
    ({"signals": ("cosine", "cosine"), "phases": (0.0, 0.0)}, True),  # the same, spelt out
    ({"phases": (0.0, math.pi / 2)}, False),
    ({"signals": ("prbs",)}, False),  # each input its own sequence
    ({"signals": ("cosine", "prbs")}, False),
    ({"inputs": 1, "signals": ("prbs",)}, True),  # one input has no difference to excite
])
def test_in_phase_says_whether_the_inputs_differences_are_excited(changes, in_phase):
    assert TrainingExcitation(**changes).in_phase is in_phase


def test_dither_is_added_during_control_only_and_kept_within_the_bounds():
    dims = NetworkDimensions(3, 2, 1, 1)
    dither = Dither((1e-5, 1e-5), hold=5.0, seed=2)
    controller = AdaptiveController(dims, ControllerSettings(law="minls", dither=dither), 5.0)
    weights = np.zeros((3, dims.regressor_size))
    weights[:, 3:5] = np.eye(3)[:, :2] * 1e3  # y_k+1 = 1000 u_k on h1, h2: min-LS answers 1e-4 z_ref
    levels = np.array([0.1, 0.1, 0.1])
    assert controller.make_step(0.0, levels, weights).law == "training"  # no dither while training
    flows = [controller.make_step(t, levels, weights).flows for t in np.arange(200.0, 400.0, 5.0)]
    offsets = np.array(flows) - controller.law.make_step(weights, controller.history.outputs,
                                                         controller.history.inputs, [0.15, 0.2]).flows
    assert np.all(np.array(flows) >= 0.0) and np.all(np.array(flows) <= 1e-4)
    assert {round(v, 12) for v in offsets[:, 0]} <= {-1e-5, 1e-5, 0.0} and np.std(offsets[:, 0]) > 0
    assert ControllerSettings(dither=Dither((1e-5,))).dither.amplitudes == (1e-5, 1e-5)  # one value for all
    with pytest.raises(ControllerParameterError, match="one per input"):
        ControllerSettings(dither=Dither((1e-5, 1e-5, 1e-5)))


def test_a_schedule_table_gives_the_same_references_as_eqs_42_43_at_every_time():
    ends, rows = schedule_table(paper_references())
    assert ends == (400.0, 700.0, 1000.0, 1500.0)
    assert rows == ((0.15, 0.2), (0.3, 0.4), (0.15, 0.2), (0.15, 0.05))
    merged = schedule(ends, [v for row in rows for v in row])
    for time in np.arange(0.0, 1700.0, 2.5):
        assert [p(time) for p in merged] == [p(time) for p in paper_references()]
    with pytest.raises(ControllerParameterError, match="one row of l values per end time"):
        schedule((400.0, 700.0), [0.1, 0.2, 0.3])


def test_the_previewed_references_are_the_schedule_at_each_predicted_sample():
    dims = NetworkDimensions(3, 2, 1, 1)
    controller = AdaptiveController(dims, ControllerSettings(horizon=4, reference_preview=True), 5.0)
    rows = controller.horizon_reference(395.0)  # y_k .. y_k+3 at 395, 400, 405, 410 s; the step is after 400 s
    np.testing.assert_array_equal(rows, [[0.15, 0.2], [0.15, 0.2], [0.3, 0.4], [0.3, 0.4]])
    np.testing.assert_array_equal(rows[1], controller.target_reference(395.0))  # row 1: the held target
    controller.set_reference(405.0, [0.25, 0.25])  # a setpoint announced ahead is previewed too
    np.testing.assert_array_equal(controller.horizon_reference(395.0)[2:], [[0.25, 0.25], [0.25, 0.25]])
