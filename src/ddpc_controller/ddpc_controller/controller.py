"""The controller as one sample-by-sample block: levels and weights in, flows out.

During the training phase it applies the excitation (41); afterwards the
chosen law, min-LS (eq. 28) or predictive control (eq. 32), on the latest
weights. It keeps its own history of the levels it saw and the flows it sent,
so ybar_k and ubar_{k-1} are the ones the plant really received.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ddpc_common.validation import check_choice
from ddpc_estimator.network import NetworkDimensions, RegressorHistory

from .errors import ControllerParameterError
from .excitation import Dither, TrainingExcitation
from .law import ControlLaw, ControlResult
from .minls import MinNormLeastSquaresController
from .predictive import PredictiveController
from .qp import BACKENDS
from .references import PiecewiseConstant, paper_references
from .tracking_qp import SoftOutputBound

LAWS = ("minls", "mpc")
REFERENCE_TIMING = ("next", "current")


@dataclass
class ControllerSettings:
    """Everything a controller needs; defaults are the paper's section 4."""

    law: str = "mpc"
    horizon: int = 20  # n_p
    control_horizon: int | None = None  # n_c, default n_p - 1
    selection: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))  # L: z = [h1, h2]
    lower: tuple[float, ...] = (0.0, 0.0)  # m^3/s (40)
    upper: tuple[float, ...] = (1e-4, 1e-4)  # m^3/s (40)
    soft_bounds: tuple[SoftOutputBound, ...] = ()
    output_weights: tuple[float, ...] = ()  # diagonal of Q^PC (32), one per controlled output; (): all 1
    input_weights: tuple[float, ...] = ()  # diagonal of R^PC (32), one per input; (): all 1
    references: tuple[PiecewiseConstant, ...] = field(default_factory=paper_references)
    training: TrainingExcitation = field(default_factory=TrainingExcitation)
    dither: Dither = field(default_factory=Dither)  # added to the law's inputs during control (none by default)
    # Which reference the law aims at from sample k: "next" uses z_ref(t_{k+1}) as in eq. 23, "current" z_ref(t_k).
    reference_timing: str = "next"
    # MPC only: False holds the target over the horizon (eq. 30, the paper); True uses the schedule (and the
    # setpoints already announced) at every predicted sample, z_ref(t_k+i), as time-varying references
    preview: bool = False
    rank_tolerance: float = 1e-9
    qp_backend: str = "daqp"  # exact dual active set (qp.py), or "osqp"; README, "QP cost"
    # --- issue 23 (MPC only; the defaults are the paper's QP, eq. 32) ---
    # move penalty: diagonal of W per input, cost 1/2 sum_j W_j ((u_j,k+i - u_j,k+i-1) / (upper_j - lower_j))^2
    # over the n_c moves, u_k-1 the input applied last; in m^2 of tracking error (Q^PC = I): 1e-3 prices a
    # full-range move like a 3.2 cm error on one predicted sample. () or all 0: no move penalty
    move_weights: tuple[float, ...] = ()
    # steady-state error weight w_s: the error L y_ss - z_ref that the last move would leave if held for ever
    # (the adapted model's equilibrium) costs w_s times Q^PC, as w_s more predicted samples. 0: none
    steady_state_weight: float = 0.0

    def __post_init__(self) -> None:
        for name, choices in (("law", LAWS), ("reference_timing", REFERENCE_TIMING), ("qp_backend", BACKENDS)):
            check_choice(name, getattr(self, name), choices, ControllerParameterError)
        if self.dither.active and len(self.dither.amplitudes) != len(self.lower):
            raise ControllerParameterError(f"dither amplitudes={list(self.dither.amplitudes)} are invalid: valid is "
                                           f"m = {len(self.lower)} values, one per input")
        for name, size in (("output_weights", len(self.selection)), ("input_weights", len(self.lower)),
                           ("move_weights", len(self.lower))):
            weights = getattr(self, name)
            if weights and (len(weights) != size or any(not (np.isfinite(w) and w >= 0) for w in weights)):
                raise ControllerParameterError(f"{name}={list(weights)} are invalid: valid is none or {size} finite "
                                               "values >= 0")
        if not (np.isfinite(self.steady_state_weight) and self.steady_state_weight >= 0):
            raise ControllerParameterError(f"steady_state_weight={self.steady_state_weight!r} is invalid: valid is a "
                                           "finite value >= 0")
        if len(self.references) != len(self.selection):
            raise ControllerParameterError(
                f"{len(self.references)} reference profiles given for {len(self.selection)} controlled outputs"
            )


class AdaptiveController:
    """``make_step(time, levels, weights)`` -> :class:`ControlResult` (flows for the next sample)."""

    def __init__(self, dims: NetworkDimensions, settings: ControllerSettings, sample_time: float = 5.0):
        self.dims = dims
        self.settings = settings
        self.sample_time = sample_time
        common = dict(selection=settings.selection, lower=settings.lower, upper=settings.upper)
        self.law: ControlLaw
        if settings.law == "minls":
            self.law = MinNormLeastSquaresController(dims, rank_tolerance=settings.rank_tolerance, **common)
        else:
            self.law = PredictiveController(dims, horizon=settings.horizon, control_horizon=settings.control_horizon,
                                            soft_bounds=settings.soft_bounds,
                                            backend_factory=BACKENDS[settings.qp_backend],
                                            rank_tolerance=settings.rank_tolerance,
                                            output_weight=np.diag(settings.output_weights) if settings.output_weights
                                            else None,
                                            input_weight=np.diag(settings.input_weights) if settings.input_weights
                                            else None,
                                            move_weight=np.diag(settings.move_weights) if any(settings.move_weights)
                                            else None,
                                            steady_state_weight=settings.steady_state_weight, **common)
        self.history = RegressorHistory(dims)
        self.last_flows = np.zeros(dims.inputs)
        self.setpoints: list[tuple[float, np.ndarray]] = []  # (from time in s, z_ref (l,)), by time

    def set_reference(self, from_time: float, values) -> None:
        """z_ref = ``values`` (l,) from ``from_time`` (s) on, over the schedule and earlier setpoints.

        The newest setpoint wins from its time on: setpoints announced earlier for ``from_time`` or later
        are dropped (an operator's new value replaces the pending ones, as on any controller)."""
        values = np.asarray(values, dtype=float)
        if values.shape != (len(self.settings.selection),) or not np.all(np.isfinite(values)):
            raise ControllerParameterError(f"setpoint {values.tolist()} is invalid: valid is "
                                           f"{len(self.settings.selection)} finite values")
        self.setpoints = [*(s for s in self.setpoints if s[0] < from_time), (from_time, values)]

    def reference(self, time: float) -> np.ndarray:
        """z_ref at ``time`` (l,), m: the latest setpoint in force, else the schedule."""
        current = [values for start, values in self.setpoints if start <= time + 1e-9]
        if current:
            return current[-1].copy()
        return np.array([profile(time) for profile in self.settings.references])

    def _aim(self) -> float:
        """How far ahead of t_k the held target is taken, s: Ts for "next" (eq. 23), 0 for "current"."""
        return self.sample_time if self.settings.reference_timing == "next" else 0.0

    def target_reference(self, time: float) -> np.ndarray:
        """The reference the law aims at from sample ``time``."""
        return self.reference(time + self._aim())

    def horizon_reference(self, time: float) -> np.ndarray:
        """Preview: z_ref for the predicted outputs y_k .. y_k+n_p-1, shape (n_p, l); row 1 is the held target."""
        return np.array([self.reference(time + self._aim() + (i - 1) * self.sample_time)
                         for i in range(self.settings.horizon)])

    def make_step(self, time: float, levels, weights) -> ControlResult:
        """Flows for the sample at ``time``: training, the law, or (if the law cannot act) hold.

        The fallback chain is MPC -> min-LS (QP failed) -> hold the last flows
        (min-LS found a rank-0 model, or the weights or the answer are not finite).
        """
        self.history.push_output(levels)
        training = self.settings.training
        if training.active(time):
            flows = training(time)
            if training.signals and set(training.signals) != {"cosine"}:  # (41) itself stays exactly as printed
                flows = np.clip(flows, self.settings.lower, self.settings.upper)
            result = ControlResult(flows=flows, law="training")
        elif not np.all(np.isfinite(weights)):
            result = self._hold("the weights are not finite")
        else:
            preview = self.settings.preview and self.settings.law == "mpc"
            target = self.horizon_reference(time) if preview else self.target_reference(time)
            result = self.law.make_step(weights, self.history.outputs, self.history.inputs, target)
            if result.rank == 0:
                result = self._hold(f"{result.fallback_reason + '; ' if result.fallback_reason else ''}"
                                    "min-LS model has rank 0 (no input effect identified)")
            elif not np.all(np.isfinite(result.flows)):
                result = self._hold("the control law returned non-finite flows")
            elif self.settings.dither.active:
                result.flows = np.clip(result.flows + self.settings.dither(time), self.settings.lower,
                                       self.settings.upper)
        self.history.push_input(result.flows)
        self.last_flows = result.flows.copy()
        return result

    def _hold(self, reason: str) -> ControlResult:
        return ControlResult(flows=self.last_flows.copy(), law="hold", status="hold", fallback_reason=reason)

    def hold_step(self, levels, flows, law: str = "hold", status: str = "hold", reason: str = "") -> ControlResult:
        """Apply ``flows`` without the law (watchdog, warm-up), keeping the history consistent."""
        flows = np.clip(np.asarray(flows, dtype=float), self.settings.lower, self.settings.upper)
        self.history.push_output(levels)
        self.history.push_input(flows)
        self.last_flows = flows.copy()
        return ControlResult(flows=flows, law=law, status=status, fallback_reason=reason)
