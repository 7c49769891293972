"""What the controller sends while the model learns (training, eq. 41) and the
small dither it may add during control. Times in s, flows in the inputs' units
(m^3/s for the pumps).

Signals, chosen per input (``signals``; empty: the paper's cosine on every input):

* ``cosine`` (eq. 41): amplitude cos(2 pi t*/period + phase_i) + offset when t* mod 10
  is even, else 0. With one phase for all inputs (the paper) the inputs are
  equal, so the model never sees their difference (README, "Excitation").
* ``prbs``: offset +- amplitude, a pseudo-random binary level held for ``hold`` s,
  drawn from ``seed`` and the input's index (inputs uncorrelated).
* ``multisine``: offset + amplitude s_i(t)/max|s_i|, s_i a sum of ``harmonics``
  sines of the fundamental 1/period with random phases from ``seed``; input i
  takes the harmonics i+1, i+1+m, i+1+2m, ... so no two inputs share a
  frequency (orthogonal over one period).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ddpc_common.settings import setting

from .errors import ControllerParameterError

SIGNALS = ("cosine", "prbs", "multisine")


def _binary_levels(seed: int, index: int, count: int) -> np.ndarray:
    """``count`` values of +-1 from the generator seeded by (seed, input index)."""
    return np.where(np.random.default_rng((seed, index)).random(count) < 0.5, -1.0, 1.0)


@dataclass(frozen=True)
class TrainingExcitation:
    """u(t) for 0 <= t <= duration (see the module docstring); ``__call__`` gives the (m,) inputs."""

    duration: float = setting(100.0, "Training phase 0 <= t <= this (eq. 41)", unit="s", minimum=0.0, maximum=1e9)
    amplitude: float = setting(2e-5, "Excitation amplitude (eq. 41)", unit="input unit", minimum=0.0, maximum=1e12)
    offset: float = setting(8e-5, "Excitation offset (eq. 41)", unit="input unit", minimum=-1e12, maximum=1e12)
    period: float = setting(100.0, "Cosine period (eq. 41), multisine fundamental period", unit="s", minimum=1e-3,
                            maximum=1e9)
    inputs: int = 2  # m, the node's `inputs`
    phases: tuple[float, ...] = setting((), "Phase of each input's cosine, or one for all ([] or all 0: the paper's "
                                        "Q1 = Q2, eq. 41)", unit="rad", minimum=-1e3, maximum=1e3)
    signals: tuple[str, ...] = setting((), f"Excitation of each input, one of {list(SIGNALS)}: one for all inputs "
                                       "or one per input ([]: cosine, eq. 41)", element=str)
    seed: int = setting(0, "Seed of the PRBS levels and the multisine phases", minimum=0, maximum=2**31)
    hold: float = setting(10.0, "PRBS: each level holds this long", unit="s", minimum=1e-3, maximum=1e9)
    harmonics: int = setting(3, "Multisine: sines per input (input i takes harmonics i+1, i+1+m, ...)", minimum=1,
                             maximum=1000)

    def __post_init__(self) -> None:
        # one phase for all inputs, and all 0 (the paper's) as none; the paper's cosine on every input as none
        phases = tuple(self.phases) * self.inputs if len(self.phases) == 1 else tuple(self.phases)
        object.__setattr__(self, "phases", () if all(p == 0.0 for p in phases) else phases)
        signals = tuple(self.signals)
        object.__setattr__(self, "signals", () if all(s == "cosine" for s in signals) else signals)
        if not (math.isfinite(self.duration) and self.duration >= 0):
            raise ControllerParameterError(f"training duration={self.duration!r} is invalid: finite and >= 0 s")
        if not (math.isfinite(self.period) and self.period > 0):
            raise ControllerParameterError(f"training period={self.period!r} is invalid: finite and > 0 s")
        if not (math.isfinite(self.hold) and self.hold > 0):
            raise ControllerParameterError(f"training hold={self.hold!r} is invalid: finite and > 0 s")
        if self.harmonics < 1:
            raise ControllerParameterError(f"training harmonics={self.harmonics!r} is invalid: valid is >= 1")
        if self.phases and (len(self.phases) != self.inputs or not all(math.isfinite(p) for p in self.phases)):
            raise ControllerParameterError(f"training phases={list(self.phases)} are invalid: valid is none or "
                                           f"{self.inputs} finite values in rad, one per input")
        if len(self.signals) not in (0, 1, self.inputs) or any(s not in SIGNALS for s in self.signals):
            raise ControllerParameterError(f"training signals={list(self.signals)} are invalid: valid is one of "
                                           f"{list(SIGNALS)} for all inputs, or {self.inputs} of them, one per input")
        object.__setattr__(self, "_prbs", [_binary_levels(self.seed, i, int(self.duration // self.hold) + 2)
                                           for i in range(self.inputs)])
        object.__setattr__(self, "_multisine", [self._multisine_terms(i) for i in range(self.inputs)])

    @property
    def in_phase(self) -> bool:
        """True if every input gets the same signal (the paper's (41): one cosine, one phase), so that a model
        learns nothing of the inputs' differences from it."""
        return self.inputs == 1 or (not self.signals and not self.phases)

    def signal(self, index: int) -> str:
        """The excitation of input ``index``: cosine, prbs or multisine."""
        return self.signals[index if len(self.signals) > 1 else 0] if self.signals else "cosine"

    def _multisine_terms(self, index: int) -> tuple[np.ndarray, np.ndarray, float]:
        """(harmonic numbers, phases, peak) of input ``index``'s multisine."""
        harmonics = index + 1 + self.inputs * np.arange(self.harmonics)
        phases = np.random.default_rng((self.seed, index, 1)).uniform(0.0, 2.0 * math.pi, self.harmonics)
        grid = np.linspace(0.0, 1.0, 4096, endpoint=False)
        peak = np.max(np.abs(np.sin(2.0 * math.pi * np.outer(grid, harmonics) + phases).sum(axis=1)))
        return harmonics, phases, float(peak)

    def active(self, time: float) -> bool:
        """True for 0 <= ``time`` <= duration (s): training (41) is on."""
        return time <= self.duration + 1e-9

    def _value(self, index: int, time: float, even: bool) -> float:
        kind = self.signal(index)
        if kind == "cosine":
            if not even:
                return 0.0
            phase = self.phases[index] if self.phases else 0.0
            # math.cos, not np.cos: the paper's case stays bit-identical (the closed loop amplifies round-off)
            return self.amplitude * math.cos(2.0 * math.pi * time / self.period + phase) + self.offset
        if kind == "prbs":
            levels = self._prbs[index]
            return self.offset + self.amplitude * float(levels[min(int(time / self.hold + 1e-9), len(levels) - 1)])
        harmonics, phases, peak = self._multisine[index]
        total = float(np.sin(2.0 * math.pi * harmonics * time / self.period + phases).sum())
        return self.offset + self.amplitude * total / peak

    def __call__(self, time: float) -> np.ndarray:
        even = (int(round(time)) % 10) % 2 == 0  # eq. 41: "t* mod 10 is even", t* in whole seconds
        return np.array([self._value(i, time, even) for i in range(self.inputs)])


@dataclass(frozen=True)
class Dither:
    """A small PRBS added to the law's inputs during control: +- amplitude_i, held ``hold`` s.

    It keeps the inputs' difference excited after training, at the cost of
    tracking (README, "Excitation"). ``amplitudes`` is one value per input
    (:meth:`for_inputs` spreads one value over all); none or all zeros (the
    default) is no dither.
    """

    amplitudes: tuple[float, ...] = setting((), "During control, add a PRBS of +- this to each input ([] or 0: "
                                            "none; one value for all inputs or one per input)", unit="input unit",
                                            minimum=0.0, maximum=1e12)
    hold: float = setting(10.0, "Dither: each level holds this long", unit="s", minimum=1e-3, maximum=1e9)
    seed: int = setting(0, "Seed of the dither", minimum=0, maximum=2**31)

    def __post_init__(self) -> None:
        if any(not (math.isfinite(a) and a >= 0) for a in self.amplitudes):
            raise ControllerParameterError(f"dither amplitudes={list(self.amplitudes)} are invalid: valid is finite "
                                           "values >= 0, one per input")
        if not (math.isfinite(self.hold) and self.hold > 0):
            raise ControllerParameterError(f"dither hold={self.hold!r} is invalid: finite and > 0 s")

    def for_inputs(self, inputs: int) -> Dither:
        """This dither with one amplitude per input (a single value taken for all ``inputs``)."""
        if len(self.amplitudes) == 1 and inputs > 1:
            return Dither(self.amplitudes * inputs, self.hold, self.seed)
        return self

    @property
    def active(self) -> bool:
        """True if any input is dithered."""
        return any(a > 0 for a in self.amplitudes)

    def __call__(self, time: float) -> np.ndarray:
        """The dither at ``time`` (m,): a level per input, the same for a whole ``hold``."""
        block = int(time / self.hold + 1e-9)
        signs = [1.0 if np.random.default_rng((self.seed, i, 2, block)).random() < 0.5 else -1.0
                 for i in range(len(self.amplitudes))]
        return np.asarray(self.amplitudes) * np.array(signs)
