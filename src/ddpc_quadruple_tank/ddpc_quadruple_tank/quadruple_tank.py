"""The quadruple-tank process of Johansson (IEEE TCST 8(3), 2000), in SI units.

Four tanks, two pumps: pump i delivers q_i (m^3/s) and a valve splits it, a
fraction gamma_i into a lower tank and 1 - gamma_i into the upper tank on the
other side. Lower tanks 1, 2 drain from upper tanks 3, 4 (Johansson's eq. 1):

    A1 dh1/dt = -a1 sqrt(2 g h1) + a3 sqrt(2 g h3) + gamma_1 q1
    A2 dh2/dt = -a2 sqrt(2 g h2) + a4 sqrt(2 g h4) + gamma_2 q2
    A3 dh3/dt = -a3 sqrt(2 g h3) + (1 - gamma_2) q2
    A4 dh4/dt = -a4 sqrt(2 g h4) + (1 - gamma_1) q1

The paper's inputs are pump voltages v_i with q_i = k_i v_i; here the inputs
are the flows q_i themselves (the ``flows`` topic), so k_i only sets the
operating point. With gamma_1 + gamma_2 > 1 the linearization has minimum
phase (Johansson's P-), with gamma_1 + gamma_2 < 1 a zero in the right half
plane (P+): at first the lower levels move against where they end up.

``levels = [h1, h2, h3, h4]`` in m; explicit Euler sub-stepped inside each sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ddpc_common.settings import setting
from ddpc_plant.three_tank import PlantStep

from .errors import QuadrupleTankError

GRAVITY = 9.81  # m/s^2
CM2 = 1e-4  # m^2 per cm^2

# Johansson (2000), Table II: (gamma_1, gamma_2), k_1, k_2 in cm^3/(V s), v_1 = v_2 in V, levels in cm
OPERATING_POINTS = {
    "minimum_phase": {"gammas": (0.70, 0.60), "k": (3.33, 3.35), "volts": (3.00, 3.00),
                      "levels_cm": (12.4, 12.7, 1.8, 1.4)},
    "non_minimum_phase": {"gammas": (0.43, 0.34), "k": (3.14, 3.29), "volts": (3.15, 3.15),
                          "levels_cm": (12.6, 13.0, 4.8, 4.9)},
}


@dataclass(frozen=True)
class QuadrupleTankParameters:
    """Johansson's Table I in SI units, and one of his two operating points (Table II)."""

    operating_point: str = setting("minimum_phase", "Johansson's P- (minimum_phase) or P+ (non_minimum_phase)",
                                   choices=tuple(OPERATING_POINTS))
    tank_areas: tuple[float, ...] = setting((28 * CM2, 32 * CM2, 28 * CM2, 32 * CM2), "A1..A4, tank cross-sections",
                                            unit="m^2", minimum=1e-9, maximum=1e3)
    outlet_areas: tuple[float, ...] = setting((0.071 * CM2, 0.057 * CM2, 0.071 * CM2, 0.057 * CM2),
                                              "a1..a4, outlet cross-sections", unit="m^2", minimum=1e-12, maximum=1e3)
    max_level: float = setting(0.20, "Tank height (levels are clipped and flagged there)", unit="m", minimum=1e-6,
                               maximum=1e3)
    max_flow: float = setting(1e-4, "Largest pump flow", unit="m^3/s", minimum=1e-12, maximum=1e3)
    gravity: float = setting(GRAVITY, "g, in the outflows a_i sqrt(2 g h_i)", unit="m/s^2", minimum=1e-6, maximum=1e3)
    sample_time: float = 5.0  # s (the shared node parameter sample_time)
    substeps: int = setting(50, "Euler sub-steps per sample", minimum=1, maximum=100000)

    def __post_init__(self) -> None:
        if self.operating_point not in OPERATING_POINTS:
            raise QuadrupleTankError(f"operating_point={self.operating_point!r} is invalid: valid values are "
                                     f"{tuple(OPERATING_POINTS)}")
        for name in ("tank_areas", "outlet_areas"):
            object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))  # from YAML lists too
            values = getattr(self, name)
            if len(values) != 4 or not all(np.isfinite(v) and v > 0 for v in values):
                raise QuadrupleTankError(f"{name}={list(values)} is invalid: valid is 4 finite values > 0, m^2")
        for name in ("max_level", "max_flow", "gravity", "sample_time"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise QuadrupleTankError(f"{name}={getattr(self, name)!r} is invalid: must be finite and > 0")
        if not (isinstance(self.substeps, int) and 1 <= self.substeps <= 100000):
            raise QuadrupleTankError(f"substeps={self.substeps!r} is invalid: an integer in [1, 100000]")

    @property
    def gammas(self) -> tuple[float, float]:
        return OPERATING_POINTS[self.operating_point]["gammas"]

    @property
    def operating_flows(self) -> np.ndarray:
        """q_i = k_i v_i at the operating point, m^3/s."""
        point = OPERATING_POINTS[self.operating_point]
        return np.array(point["k"]) * np.array(point["volts"]) * 1e-6  # cm^3/s -> m^3/s

    @property
    def operating_levels(self) -> np.ndarray:
        """Johansson's published levels at the operating point, m (rounded to 1 mm there)."""
        return np.array(OPERATING_POINTS[self.operating_point]["levels_cm"]) / 100.0


class QuadrupleTankPlant:
    """``make_step(flows)`` applies q1, q2 (m^3/s) over one sample and returns the :class:`PlantStep`."""

    def __init__(self, parameters: QuadrupleTankParameters | None = None, initial_levels=None):
        self.parameters = parameters or QuadrupleTankParameters()
        levels = self.parameters.operating_levels if initial_levels is None else initial_levels
        levels = np.asarray(levels, dtype=float)
        if levels.shape != (4,) or not np.all(np.isfinite(levels)) or np.any(levels < 0) \
                or np.any(levels > self.parameters.max_level):
            raise QuadrupleTankError(f"initial levels {np.asarray(levels).tolist()} are invalid: valid is 4 levels "
                                     f"in [0, {self.parameters.max_level}] m")
        self.levels = levels.copy()

    def derivative(self, levels: np.ndarray, flows: np.ndarray) -> np.ndarray:
        """dh/dt (4,), m/s, for levels (4,) in m and flows (2,) in m^3/s (Johansson's eq. 1)."""
        p = self.parameters
        out = np.asarray(p.outlet_areas) * np.sqrt(2.0 * p.gravity * np.maximum(levels, 0.0))
        g1, g2 = p.gammas
        q1, q2 = flows
        inflow = np.array([out[2] + g1 * q1, out[3] + g2 * q2, (1 - g2) * q2, (1 - g1) * q1])
        return (inflow - out) / np.asarray(p.tank_areas)

    def make_step(self, flows) -> PlantStep:
        """Apply ``flows`` (2,), m^3/s, clipped to [0, max_flow], for one sample (Euler sub-steps); the new levels."""
        p = self.parameters
        flows = np.asarray(flows, dtype=float)
        if flows.shape != (2,) or not np.all(np.isfinite(flows)):
            raise ValueError(f"flows {flows!r} are invalid: need 2 finite values in m^3/s")
        applied = np.clip(flows, 0.0, p.max_flow)
        levels, dt = self.levels.copy(), p.sample_time / p.substeps
        overflow, empty = set(), set()
        for _ in range(p.substeps):
            levels = levels + dt * self.derivative(levels, applied)
            overflow |= set(np.flatnonzero(levels > p.max_level).tolist())
            empty |= set(np.flatnonzero(levels < 0.0).tolist())
            levels = np.clip(levels, 0.0, p.max_level)
        self.levels = levels
        return PlantStep(levels.copy(), applied, bool(np.any(applied != flows)), sorted(overflow), sorted(empty))
