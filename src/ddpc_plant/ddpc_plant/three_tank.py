"""Nonlinear three-tank plant of section 4 (eqs. 33-39, Table 1).

State and output are the liquid levels ``levels = [h1, h2, h3]`` in m; the
inputs are the pump flows ``flows = [Q1, Q2]`` in m^3/s. Tank 3 sits between
tanks 1 and 2 (eqs. 34, 36, 37).

The paper discretizes with explicit Euler at Ts = 5 s; that is the default
(``integrator="euler"``). ``integrator="rk4"`` sub-steps classical RK4 inside
each sample to give a "truth" trajectory against which the Euler error can be
measured.

Physical limits: flows saturate to [0, Qmax] (eq. 40). A level that would leave
[0, Hmax] is clipped to the bound and *flagged* in :class:`PlantStep`
(``overflow`` above Hmax, ``empty`` below 0), never clipped silently.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ddpc_common.settings import setting

from .errors import PlantParameterError

GRAVITY = 9.81  # m/s^2

INTEGRATORS = ("euler", "rk4")


@dataclass(frozen=True)
class ThreeTankParameters:
    """Table 1 of the paper, SI units.

    ``gamma_10`` is the outflow coefficient of tank 1: the paper prints
    gamma_2 in eq. 39, so the default equals ``gamma_2``.
    """

    tank_area: float = setting(0.0154, "S_A, tank cross-section", unit="m^2", minimum=1e-9, maximum=1e3)
    pipe_area: float = setting(5e-5, "S_n, pipe cross-section", unit="m^2", minimum=1e-12, maximum=1e3)
    max_level: float = setting(0.6, "H_max, tank height", unit="m", minimum=1e-6, maximum=1e3)
    max_flow: float = setting(1e-4, "Q_max, largest pump flow", unit="m^3/s", minimum=1e-12, maximum=1e3)
    gamma_1: float = setting(0.22, "Outflow coefficient pipe 1-3 (eq. 36)", minimum=0.0, maximum=1.0)
    gamma_2: float = setting(0.28, "Outflow coefficient tank 2 (eq. 38)", minimum=0.0, maximum=1.0)
    gamma_3: float = setting(0.27, "Outflow coefficient pipe 3-2 (eq. 37)", minimum=0.0, maximum=1.0)
    gamma_10: float = setting(0.28, "Outflow coefficient tank 1 (eq. 39 prints gamma_2)", minimum=0.0, maximum=1.0)
    gravity: float = setting(GRAVITY, "g, in Torricelli's outflows (eqs. 36-39)", unit="m/s^2", minimum=1e-6,
                             maximum=1e3)
    sample_time: float = 5.0  # Ts, s (the shared node parameter sample_time)
    integrator: str = setting("euler", "euler (the paper) or rk4 (sub-stepped truth)", choices=INTEGRATORS)
    substeps: int = setting(50, "RK4 sub-steps per sample", minimum=1, maximum=100000)

    def __post_init__(self) -> None:
        positive = ("tank_area", "pipe_area", "max_level", "max_flow", "gravity", "sample_time")
        for name in positive:
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise PlantParameterError(f"plant parameter {name}={value!r} is invalid: must be a finite number > 0")
        for name in ("gamma_1", "gamma_2", "gamma_3", "gamma_10"):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0 <= value <= 1):
                raise PlantParameterError(f"plant parameter {name}={value!r} is invalid: valid range is [0, 1]")
        if self.integrator not in INTEGRATORS:
            raise PlantParameterError(
                f"plant parameter integrator={self.integrator!r} is invalid: valid values are {INTEGRATORS}"
            )
        if not (isinstance(self.substeps, int) and 1 <= self.substeps <= 100000):
            raise PlantParameterError(f"plant parameter substeps={self.substeps!r} is invalid: integer in [1, 100000]")


@dataclass
class PlantStep:
    """Result of one sample: the new levels (m) and what the limits did."""

    levels: np.ndarray  # shape (3,), m
    applied_flows: np.ndarray  # shape (2,), m^3/s, after saturation
    flows_saturated: bool = False
    overflow: list[int] = field(default_factory=list)  # tank indices (0-based) clipped at H_max
    empty: list[int] = field(default_factory=list)  # tank indices clipped at 0


def _orifice_flow(coefficient: float, area: float, head: np.ndarray | float, gravity: float):
    """Torricelli flow gamma * S_n * sgn(dh) * sqrt(2 g |dh|), m^3/s (eqs. 36-39)."""
    return coefficient * area * np.sign(head) * np.sqrt(2.0 * gravity * np.abs(head))


class ThreeTankPlant:
    """Discrete-time three-tank plant, eqs. 33-39.

    ``make_step(flows)`` applies ``flows`` (shape (2,), m^3/s) over one sample
    and returns the :class:`PlantStep` (the next levels, shape (3,), m, and what
    the limits did).
    """

    def __init__(self, parameters: ThreeTankParameters | None = None, initial_levels=(0.0, 0.0, 0.0)):
        self.parameters = parameters or ThreeTankParameters()
        self.initial_levels = self._check_levels(initial_levels)
        self.levels = self.initial_levels.copy()

    def _check_levels(self, levels) -> np.ndarray:
        levels = np.asarray(levels, dtype=float)
        if levels.shape != (3,) or not np.all(np.isfinite(levels)):
            raise PlantParameterError(f"initial levels {levels.tolist()} are invalid: valid is 3 finite values in m")
        if np.any(levels < 0) or np.any(levels > self.parameters.max_level):
            raise PlantParameterError(
                f"initial levels {levels.tolist()} are invalid: valid range is [0, {self.parameters.max_level}] m"
            )
        return levels

    def reset(self, levels=None) -> np.ndarray:
        """Back to ``levels`` (r,), m, or the initial levels; returns them."""
        self.levels = self.initial_levels.copy() if levels is None else self._check_levels(levels)
        return self.levels.copy()

    def derivative(self, levels: np.ndarray, flows: np.ndarray) -> np.ndarray:
        """dh/dt in m/s for levels (3,) in m and flows (2,) in m^3/s (eqs. 33-39)."""
        p = self.parameters
        h1, h2, h3 = levels
        q13 = _orifice_flow(p.gamma_1, p.pipe_area, h1 - h3, p.gravity)  # eq. 36
        q32 = _orifice_flow(p.gamma_3, p.pipe_area, h3 - h2, p.gravity)  # eq. 37
        q20 = _orifice_flow(p.gamma_2, p.pipe_area, h2, p.gravity)  # eq. 38
        q10 = _orifice_flow(p.gamma_10, p.pipe_area, h1, p.gravity)  # eq. 39
        return np.array(
            [
                flows[0] - q13 - q10,  # eq. 33
                flows[1] + q32 - q20,  # eq. 35
                q13 - q32,  # eq. 34
            ]
        ) / p.tank_area

    def saturate(self, flows) -> tuple[np.ndarray, bool]:
        """Clip flows to [0, Q_max] (eq. 40); returns (flows, whether any was clipped)."""
        flows = np.asarray(flows, dtype=float)
        if flows.shape != (2,) or not np.all(np.isfinite(flows)):
            raise ValueError(f"flows {flows!r} are invalid: need 2 finite values in m^3/s")
        clipped = np.clip(flows, 0.0, self.parameters.max_flow)
        return clipped, bool(np.any(clipped != flows))

    def make_step(self, flows) -> PlantStep:
        """Advance one sample Ts with zero-order-held ``flows``; return the new levels and limit flags."""
        p = self.parameters
        applied, saturated = self.saturate(flows)
        if p.integrator == "euler":
            nxt = self.levels + p.sample_time * self.derivative(self.levels, applied)
        else:
            dt = p.sample_time / p.substeps
            nxt = self.levels.copy()
            for _ in range(p.substeps):
                k1 = self.derivative(nxt, applied)
                k2 = self.derivative(nxt + 0.5 * dt * k1, applied)
                k3 = self.derivative(nxt + 0.5 * dt * k2, applied)
                k4 = self.derivative(nxt + dt * k3, applied)
                nxt = nxt + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        overflow = [int(i) for i in np.flatnonzero(nxt > p.max_level)]
        empty = [int(i) for i in np.flatnonzero(nxt < 0.0)]
        self.levels = np.clip(nxt, 0.0, p.max_level)
        return PlantStep(self.levels.copy(), applied, saturated, overflow, empty)
