"""The quadruple tank (Johansson 2000): his operating points, and the zero that makes P+ non-minimum phase."""

import numpy as np
import pytest
from ddpc_quadruple_tank.errors import QuadrupleTankError
from ddpc_quadruple_tank.quadruple_tank import QuadrupleTankParameters, QuadrupleTankPlant
from scipy.linalg import eig


def _settle(point: str) -> tuple[QuadrupleTankPlant, np.ndarray]:
    parameters = QuadrupleTankParameters(point)
    plant = QuadrupleTankPlant(parameters)
    for _ in range(3000):  # 15000 s: far past every time constant
        plant.make_step(parameters.operating_flows)
    return plant, parameters.operating_flows


@pytest.mark.parametrize("point", ["minimum_phase", "non_minimum_phase"])
def test_the_operating_point_is_johanssons_table_2(point):
    plant, _ = _settle(point)
    # his levels are published to 1 mm and his parameters rounded: agreement to 2 mm
    np.testing.assert_allclose(plant.levels, plant.parameters.operating_levels, atol=2e-3)


def _zeros(point: str) -> np.ndarray:
    """Invariant zeros of the linearization from (q1, q2) to (h1, h2) at the operating point."""
    plant, flows = _settle(point)
    levels, step = plant.levels.copy(), 1e-7
    a = np.column_stack([(plant.derivative(levels + step * e, flows) - plant.derivative(levels - step * e, flows))
                         / (2 * step) for e in np.eye(4)])
    b = np.column_stack([(plant.derivative(levels, flows + 1e-9 * e) - plant.derivative(levels, flows - 1e-9 * e))
                         / 2e-9 for e in np.eye(2)])
    c = np.hstack([np.eye(2), np.zeros((2, 2))])
    system = np.block([[a, b], [c, np.zeros((2, 2))]])
    pencil = np.block([[np.eye(4), np.zeros((4, 2))], [np.zeros((2, 6))]])
    values = eig(system, pencil, right=False)
    return values[np.isfinite(values)].real


def test_minimum_phase_zeros_are_stable_and_the_other_point_has_one_in_the_right_half_plane():
    assert np.all(_zeros("minimum_phase") < 0)  # gamma_1 + gamma_2 = 1.3 > 1
    zeros = _zeros("non_minimum_phase")  # gamma_1 + gamma_2 = 0.77 < 1
    assert np.sum(zeros > 0) == 1 and np.sum(zeros < 0) == 1


def test_bad_settings_are_named():
    with pytest.raises(QuadrupleTankError, match="operating_point='upside_down' is invalid"):
        QuadrupleTankParameters("upside_down")
    with pytest.raises(QuadrupleTankError, match="initial levels"):
        QuadrupleTankPlant(initial_levels=[0.1, 0.1, 0.1])
