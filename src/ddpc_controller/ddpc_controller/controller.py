"""The controller as one sample-by-sample block: levels and weights in, flows out.

During the training phase it applies the excitation (41); afterwards the
chosen law, min-LS (eq. 28) or predictive control (eq. 32), on the latest
weights. It keeps its own history of the levels it saw and the flows it sent,
so ybar_k and ubar_{k-1} are the ones the plant really received.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ddpc_common.ordered import matmul
from ddpc_common.settings import setting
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
MODES = ("auto", "manual", "hold")  # issue 17: the law, the operator's flows, the last flows frozen

# The move weight a soft bound brings when move_weights is left empty: under the paper's h3 <= 0.3 m the
# adapted MPC otherwise swings both pumps up to half their range every sample while the bound binds. Of the
# weights measured (0.005 ... 0.1, with the bound's 3 mm back-off), 0.07 is the one that keeps the input
# travel within 3 ranges and max h3 within 0.302 m on every member of 32-member ensembles, held and
# previewed, with the training first and inside (docs/control-quality.md, "Targets on the ensemble").
BOUNDED_MOVE_WEIGHT = 7e-2

@dataclass
class ControllerSettings:
    """Everything a controller needs; defaults are the paper's section 4.

    The fields made with ``setting`` are also the controller node's parameters of the same name, declared
    here once (ddpc_common.settings); ``training`` and ``dither`` are declared as ``training.<field>`` and
    ``dither.<field>``, each soft bound as ``soft_bounds.<name>.<field>``. ``live`` ones may change while
    the node runs.
    """

    law: str = setting("mpc", "Control law after training: minls (eq. 28) or mpc (eq. 32)", choices=LAWS, live=True)
    horizon: int = setting(20, "n_p, prediction horizon", unit="samples", minimum=2, maximum=500, live=True)
    control_horizon: int = setting(0, "n_c, free moves (0: n_p - 1)", unit="samples", minimum=0, maximum=499,
                                   live=True)
    qp_backend: str = setting("daqp", "QP solver: daqp (exact dual active set, qp.py) or osqp; README, \"QP cost\"",
                              choices=tuple(BACKENDS), live=True)
    rank_tolerance: float = setting(1e-9, "min-LS: singular values below this times sigma_max count as 0",
                                    minimum=0.0, maximum=0.999, live=True)
    selection: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))  # L (eq. 22): z = [h1, h2]
    flow_min: tuple[float, ...] = setting((0.0, 0.0), "Lower bound of each input (eq. 40)", unit="input unit",
                                          minimum=-1e12, maximum=1e12, live=True)
    flow_max: tuple[float, ...] = setting((1e-4, 1e-4), "Upper bound of each input (eq. 40)", unit="input unit",
                                          minimum=-1e12, maximum=1e12, live=True)
    soft_bounds: tuple[SoftOutputBound, ...] = ()
    output_weights: tuple[float, ...] = setting((), "Diagonal of Q^PC (eq. 32): one per controlled output, or one "
                                                "for all ([]: all 1)", minimum=0.0, maximum=1e12, live=True)
    input_weights: tuple[float, ...] = setting((), "Diagonal of R^PC (eq. 32) on the absolute input: one per input, "
                                               "or one for all ([]: all 1, the paper; lower it for inputs of order 1)",
                                               minimum=0.0, maximum=1e12, live=True)
    references: tuple[PiecewiseConstant, ...] = field(default_factory=paper_references)
    training: TrainingExcitation = field(default_factory=TrainingExcitation)
    dither: Dither = field(default_factory=Dither)  # added to the law's inputs during control (none by default)
    reference_timing: str = setting("next", "Aim at z_ref(t_k+1) (next, eq. 23) or z_ref(t_k) (current)",
                                    choices=REFERENCE_TIMING)
    reference_preview: bool = setting(False, "MPC: use the schedule (and setpoints announced ahead) at every "
                                      "predicted sample, z_ref(t_k+i), instead of holding the target over the "
                                      "horizon (eq. 30, the paper)", live=True)
    # issue 18 (MPC only; the defaults are the paper's QP, eq. 32; docs/control-quality.md)
    move_weights: tuple[float, ...] = setting((), "MPC: penalty on each input's moves, 1/2 W_j ((u_k+i - u_k+i-1) / "
                                              "(flow_max - flow_min))^2 over the n_c moves from the input applied "
                                              "last; one per input or one for all. []: none without a soft bound "
                                              f"(the paper), {BOUNDED_MOVE_WEIGHT:g} on each input with one (a "
                                              "binding bound makes the QP swing the pumps otherwise); 0: none",
                                              unit="output unit^2", minimum=0.0, maximum=1e12, live=True)
    steady_state_weight: float = setting(0.0, "MPC: the error the last move would leave if held for ever (the "
                                         "adapted model's equilibrium) costs this many predicted samples of Q^PC "
                                         "(0: none, the paper)", minimum=0.0, maximum=1e12, live=True)
    control_mode: str = setting("auto", "auto: the law; manual: the operator's manual_flows, held (the estimator keeps "
                        "adapting); hold: the last flows frozen. Back to auto is bumpless", choices=MODES, live=True)
    manual_flows: tuple[float, ...] = setting((), "Manual mode: the flows to apply, one per input ([]: the flows "
                                              "in force when manual began)", unit="input unit", minimum=-1e12,
                                              maximum=1e12, live=True)
    setpoint_tracking: bool = setting(False, "In manual and hold the reference follows the measured controlled "
                                      "outputs (L y), so auto resumes without a jump (a DCS's setpoint tracking)",
                                      live=True)
    move_max: tuple[float, ...] = setting((), "Move limit |u_k - u_k-1| <= this, one per input or one for all: hard "
                                          "in the QP (every free move), a clip for min-LS ([]: none, the paper)",
                                          unit="input unit", minimum=0.0, maximum=1e12, live=True)

    @property
    def move_weights_in_force(self) -> tuple[float, ...]:
        """``move_weights``, or where none are given and a soft bound is set, BOUNDED_MOVE_WEIGHT on each input."""
        if self.move_weights or not self.soft_bounds:
            return self.move_weights
        return (BOUNDED_MOVE_WEIGHT,) * len(self.flow_min)

    def __post_init__(self) -> None:
        for name, choices in (("law", LAWS), ("reference_timing", REFERENCE_TIMING), ("qp_backend", BACKENDS),
                              ("control_mode", MODES)):
            check_choice(name, getattr(self, name), choices, ControllerParameterError)
        inputs, controlled = len(self.flow_min), len(self.selection)
        if len(self.flow_max) != inputs:
            raise ControllerParameterError(f"flow_max={list(self.flow_max)} is invalid: valid is m = {inputs} values "
                                           "(as flow_min), one bound per input")
        self.dither = self.dither.for_inputs(inputs)
        if self.dither.amplitudes and len(self.dither.amplitudes) != inputs:
            raise ControllerParameterError(f"dither.amplitudes={list(self.dither.amplitudes)} are invalid: valid is "
                                           f"none, one value for all, or m = {inputs} values, one per input")
        for name, size in (("output_weights", controlled), ("input_weights", inputs), ("move_weights", inputs)):
            weights = tuple(getattr(self, name))
            if len(weights) == 1:  # one value for all
                weights = weights * size
            if weights and (len(weights) != size or any(not (np.isfinite(w) and w >= 0) for w in weights)):
                raise ControllerParameterError(f"{name}={list(weights)} are invalid: valid is none, one value for "
                                               f"all, or {size} values (finite, >= 0)")
            setattr(self, name, weights)
        move = tuple(self.move_max) * inputs if len(self.move_max) == 1 else tuple(self.move_max)
        if move and (len(move) != inputs or any(not (np.isfinite(d) and d > 0) for d in move)):
            raise ControllerParameterError(f"move_max={list(self.move_max)} is invalid: valid is none, one value for "
                                           f"all, or m = {inputs} values, finite and > 0")
        self.move_max = move
        if self.manual_flows and (len(self.manual_flows) != inputs or any(
                not (lo <= f <= hi) for f, lo, hi in zip(self.manual_flows, self.flow_min, self.flow_max))):
            raise ControllerParameterError(f"manual_flows={list(self.manual_flows)} are invalid: valid is none or "
                                           f"m = {inputs} values within [flow_min, flow_max] = "
                                           f"{[[a, b] for a, b in zip(self.flow_min, self.flow_max)]}")
        if any(lo >= hi for lo, hi in zip(self.flow_min, self.flow_max)):
            raise ControllerParameterError(f"flow_min={list(self.flow_min)} and flow_max={list(self.flow_max)} are "
                                           "invalid: valid is flow_min < flow_max for every input")
        if len(self.references) != controlled:
            raise ControllerParameterError(
                f"{len(self.references)} reference profiles given for {controlled} controlled outputs"
            )
        if len({bound.name for bound in self.soft_bounds}) != len(self.soft_bounds):
            raise ControllerParameterError(f"soft bound names {[b.name for b in self.soft_bounds]} are invalid: "
                                           "valid is one name per bound")


class AdaptiveController:
    """``make_step(time, levels, weights)`` -> :class:`ControlResult` (flows for the next sample)."""

    def __init__(self, dims: NetworkDimensions, settings: ControllerSettings, sample_time: float = 5.0):
        self.dims = dims
        self.settings = settings
        self.sample_time = sample_time
        self.law: ControlLaw = self.build_law(dims, settings)
        self.history = RegressorHistory(dims)
        self.last_flows = np.zeros(dims.inputs)
        self.setpoints: list[tuple[float, np.ndarray]] = []  # (from time in s, z_ref (l,)), by time
        self.manual_output = np.asarray(settings.manual_flows, dtype=float) if settings.manual_flows else None
        self.tracked: np.ndarray | None = None  # setpoint tracking in manual/hold: L y of the last sample

    @staticmethod
    def build_law(dims: NetworkDimensions, settings: ControllerSettings) -> ControlLaw:
        """The law of ``settings`` (raises ControllerParameterError for an inconsistent one)."""
        common = dict(selection=settings.selection, lower=settings.flow_min, upper=settings.flow_max)
        if settings.law == "minls":
            return MinNormLeastSquaresController(dims, rank_tolerance=settings.rank_tolerance, **common)
        return PredictiveController(dims, horizon=settings.horizon, control_horizon=settings.control_horizon or None,
                                    soft_bounds=settings.soft_bounds, backend_factory=BACKENDS[settings.qp_backend],
                                    rank_tolerance=settings.rank_tolerance,
                                    output_weight=np.diag(settings.output_weights) if settings.output_weights else None,
                                    input_weight=np.diag(settings.input_weights) if settings.input_weights else None,
                                    move_weight=np.diag(settings.move_weights_in_force)
                                    if any(settings.move_weights_in_force) else None,
                                    steady_state_weight=settings.steady_state_weight,
                                    move_max=settings.move_max or None, **common)

    def retune(self, settings: ControllerSettings) -> None:
        """Change the settings while running (issue 17): the law is built anew from ``settings`` (raising
        ControllerParameterError, and changing nothing, for an inconsistent one); the history, the flows in
        force and the setpoints stay, so the next move starts from the flows in force (bumpless).

        Entering manual starts from the flows in force unless ``manual_flows`` changed with it; a change of
        ``manual_flows`` applies them."""
        if (len(settings.flow_min), len(settings.selection)) != (len(self.settings.flow_min),
                                                                 len(self.settings.selection)):
            raise ControllerParameterError("the number of inputs and of controlled outputs cannot change while "
                                           "running")
        law = self.build_law(self.dims, settings)
        old = self.settings
        if settings.manual_flows != old.manual_flows and settings.manual_flows:
            self.manual_output = np.asarray(settings.manual_flows, dtype=float)
        elif settings.control_mode == "manual" and old.control_mode != "manual":
            self.manual_output = self.last_flows.copy()
        self.settings, self.law = settings, law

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
        """z_ref at ``time`` (l,), m: the measured L y while setpoint tracking in manual/hold, else the latest
        setpoint in force, else the schedule."""
        if self.tracked is not None and self.settings.control_mode != "auto":
            return self.tracked.copy()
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
        """Flows for the sample at ``time``: manual or hold (``control_mode``), training, the law, or (if the law
        cannot act) hold; the law's flows within the move limits (``move_max``).

        The fallback chain is MPC -> min-LS (QP failed) -> hold the last flows
        (min-LS found a rank-0 model, or the weights or the answer are not finite).
        """
        self.history.push_output(levels)
        settings, training = self.settings, self.settings.training
        if settings.control_mode == "auto" and self.tracked is not None:  # back from manual with setpoint tracking:
            self._resume_from_tracked(time)
        if settings.control_mode != "auto":
            result = self._manual_or_hold(levels)
        elif training.active(time):
            flows = training(time)
            if training.signals and set(training.signals) != {"cosine"}:  # (41) itself stays exactly as printed
                flows = np.clip(flows, self.settings.flow_min, self.settings.flow_max)
            result = ControlResult(flows=flows, law="training")
        elif not np.all(np.isfinite(weights)):
            result = self._hold("the weights are not finite")
        else:
            preview = self.settings.reference_preview and self.settings.law == "mpc"
            target = self.horizon_reference(time) if preview else self.target_reference(time)
            result = self.law.make_step(weights, self.history.outputs, self.history.inputs, target)
            if result.rank == 0:
                result = self._hold(f"{result.fallback_reason + '; ' if result.fallback_reason else ''}"
                                    "min-LS model has rank 0 (no input effect identified)")
            elif not np.all(np.isfinite(result.flows)):
                result = self._hold("the control law returned non-finite flows")
            elif self.settings.dither.active:
                result.flows = np.clip(result.flows + self.settings.dither(time), self.settings.flow_min,
                                       self.settings.flow_max)
            if settings.move_max and result.law in LAWS:
                result.flows = self.limit_moves(result.flows)
        self.history.push_input(result.flows)
        self.last_flows = result.flows.copy()
        return result

    def _resume_from_tracked(self, time: float) -> None:
        """Back in auto after setpoint tracking: the reference stays where the measurement was (no jump) until
        the schedule's next step, from which the schedule is followed again (or until the next setpoint)."""
        self.set_reference(time, self.tracked)
        self.tracked = None
        if self.setpoints[:-1] and self.setpoints[-2][0] <= time:
            return  # an operator's setpoint was in force: the tracked value replaces it, and stays
        steps = [end for profile in self.settings.references for end in profile.ends[:-1] if end > time + 1e-9]
        if steps:
            step = min(steps) + 1e-6  # the schedule's value changes just after an end time (references.py)
            self.setpoints.append((step, np.array([p(step) for p in self.settings.references])))

    def limit_moves(self, flows) -> np.ndarray:
        """``flows`` within |u_k - u_k-1| <= move_max of the flows in force, and within the input bounds (the
        bounds win where the two cannot both hold)."""
        low = np.maximum(self.last_flows - self.settings.move_max, self.settings.flow_min)
        high = np.minimum(self.last_flows + self.settings.move_max, self.settings.flow_max)
        return np.clip(np.clip(flows, low, np.maximum(low, high)), self.settings.flow_min, self.settings.flow_max)

    def _manual_or_hold(self, levels) -> ControlResult:
        """Manual: the operator's flows (or the flows in force when manual began); hold: the last flows."""
        if self.settings.setpoint_tracking:
            self.tracked = matmul(self.settings.selection, levels)
        if self.settings.control_mode == "manual":
            flows = self.last_flows if self.manual_output is None else self.manual_output
            return ControlResult(flows=np.clip(flows, self.settings.flow_min, self.settings.flow_max), law="manual",
                                 status="manual")
        return ControlResult(flows=self.last_flows.copy(), law="hold", status="hold")

    def _hold(self, reason: str) -> ControlResult:
        return ControlResult(flows=self.last_flows.copy(), law="hold", status="hold", fallback_reason=reason)

    def hold_step(self, levels, flows, law: str = "hold", status: str = "hold", reason: str = "") -> ControlResult:
        """Apply ``flows`` without the law (watchdog, warm-up), keeping the history consistent."""
        flows = np.clip(np.asarray(flows, dtype=float), self.settings.flow_min, self.settings.flow_max)
        self.history.push_output(levels)
        self.history.push_input(flows)
        self.last_flows = flows.copy()
        return ControlResult(flows=flows, law=law, status=status, fallback_reason=reason)
