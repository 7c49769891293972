"""Three-tank plant, eqs. 33-39, against hand-worked numbers."""

import math

import numpy as np
import pytest

from ddpc_plant.errors import PlantParameterError
from ddpc_plant.three_tank import ThreeTankParameters, ThreeTankPlant


def test_derivative_matches_hand_worked_case():
    plant = ThreeTankPlant()
    levels = np.array([0.4, 0.1, 0.2])  # h1, h2, h3
    flows = np.array([5e-5, 2e-5])
    s_n, g = 5e-5, 9.81
    q13 = 0.22 * s_n * math.sqrt(2 * g * 0.2)  # h1 - h3 = 0.2 (eq. 36)
    q32 = 0.27 * s_n * math.sqrt(2 * g * 0.1)  # h3 - h2 = 0.1 (eq. 37)
    q20 = 0.28 * s_n * math.sqrt(2 * g * 0.1)  # eq. 38
    q10 = 0.28 * s_n * math.sqrt(2 * g * 0.4)  # eq. 39 with gamma_2
    expected = np.array([5e-5 - q13 - q10, 2e-5 + q32 - q20, q13 - q32]) / 0.0154
    np.testing.assert_allclose(plant.derivative(levels, flows), expected, rtol=1e-14)


def test_flow_reverses_with_head_sign():
    plant = ThreeTankPlant()
    # tank 3 above tank 1: Q13 < 0, so tank 1 gains water with no pump flow
    rate = plant.derivative(np.array([0.0, 0.0, 0.3]), np.zeros(2))
    assert rate[0] > 0 and rate[1] > 0 and rate[2] < 0


def test_euler_step_is_one_explicit_step_of_5_s():
    plant = ThreeTankPlant(initial_levels=(0.2, 0.1, 0.15))
    start = plant.levels.copy()
    flows = np.array([6e-5, 3e-5])
    expected = start + 5.0 * plant.derivative(start, flows)
    np.testing.assert_allclose(plant.make_step(flows).levels, expected, rtol=1e-15)


def test_first_step_from_empty_tanks_only_fills_by_pumps():
    plant = ThreeTankPlant()
    levels = plant.make_step([1e-4, 5e-5]).levels
    np.testing.assert_allclose(levels, [5 * 1e-4 / 0.0154, 5 * 5e-5 / 0.0154, 0.0], rtol=1e-15)


def test_flows_saturate_to_bounds_and_say_so():
    plant = ThreeTankPlant()
    step = plant.make_step([2e-4, -1e-5])
    np.testing.assert_array_equal(step.applied_flows, [1e-4, 0.0])
    assert step.flows_saturated


def test_overflow_is_clipped_and_flagged():
    plant = ThreeTankPlant(initial_levels=(0.599, 0.0, 0.0))
    step = plant.make_step([1e-4, 0.0])
    assert plant.levels[0] == 0.6
    assert step.overflow == [0]
    assert step.empty == []


def test_rk4_truth_is_close_to_euler_and_converges():
    flows = np.array([8e-5, 6e-5])
    euler = ThreeTankPlant(initial_levels=(0.2, 0.1, 0.15))
    fine = ThreeTankPlant(ThreeTankParameters(integrator="rk4", substeps=200), initial_levels=(0.2, 0.1, 0.15))
    finer = ThreeTankPlant(ThreeTankParameters(integrator="rk4", substeps=400), initial_levels=(0.2, 0.1, 0.15))
    for _ in range(20):
        a, b, c = (plant.make_step(flows).levels for plant in (euler, fine, finer))
    assert np.max(np.abs(b - c)) < 1e-9  # RK4 converged
    gap = np.max(np.abs(a - b))
    assert 1e-5 < gap < 5e-3  # Euler at 5 s is close but not exact


@pytest.mark.parametrize(
    "changes, word",
    [({"tank_area": 0.0}, "tank_area"), ({"gamma_1": 1.5}, "gamma_1"), ({"integrator": "heun"}, "integrator"),
     ({"sample_time": float("nan")}, "sample_time")],
)
def test_invalid_parameters_are_named(changes, word):
    with pytest.raises(PlantParameterError, match=word):
        ThreeTankParameters(**changes)


def test_invalid_initial_levels_are_rejected():
    with pytest.raises(PlantParameterError, match="valid range"):
        ThreeTankPlant(initial_levels=(0.7, 0.0, 0.0))
