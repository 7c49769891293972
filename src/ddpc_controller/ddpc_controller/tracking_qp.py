"""The QP of eq. 32 with input bounds (40) and soft output bounds (44), as one problem object.

Set up once (:class:`TrackingQp` builds the sparsity and the constant blocks),
then updated every sample from the realized network (19) (:meth:`TrackingQp.update`),
the osqp-python pattern; both backends in :mod:`.qp` solve what it returns.

Decision variables z = [v; s]:

- v (n_c m): the moves u_k .. u_k+n_c-1 scaled to the input range,
  u = lower + (upper - lower) v, so (40) reads 0 <= v <= 1;
- s: the slacks of the soft bounds, in units of ``SoftOutputBound.scale``
  (eps = scale s, so they are as well conditioned as v). With
  ``slack="per_sample"`` (the default) there is one slack per bound and
  predicted sample from y_k+d on (d = ``relative_degree``); with
  ``slack="shared"`` one per bound for the whole horizon.

Cost 1/2 z^T P z + q^T z with P = blkdiag(D G D, w2 scale^2 I) and
q = [D f; w1 scale 1] (G, f of eq. 32, D = diag(upper - lower)); constraints
l <= A z <= u: the identity rows (0 <= v <= 1, s >= 0), then per bound and
predicted sample sign (y_k+i - bound) - scale s <= 0.

Two optional terms (issue 23; both off by default, which is the paper's QP):

- A move penalty (``move_weight`` W, m x m, per input range squared): the cost gains
  1/2 sum_j dv_j^T W dv_j over j = 0 .. n_c-1 with dv_j = v_j - v_j-1, the moves in input ranges
  ((u_k+j - u_k+j-1) / (upper - lower)), and v_-1 the input applied last, (u_k-1 - lower) / (upper - lower).
  With the difference matrix T (dv = T v - E v_-1, E = [I_m; 0]) that is
  P += T^T W~ T and q += -T^T W~ E v_-1 (W~ = I_n_c kron W).
- A steady-state error weight (``steady_state_weight`` w_s): the error the last move would leave if held
  for ever, e_ss = L y_ss(u_k+n_c-1) - z_ref,n_p-1, costs 1/2 w_s e_ss^T Q^PC e_ss (w_s counts it as w_s
  more predicted samples). y_ss(u) = K u + y_0 is the equilibrium of (19) with the bias states held:
  for x = [x'; b] (b the last ``bias_states`` entries, constant), x'_ss = A' x'_ss + N' u + A_b b gives
  K = C' (I - A')^-1 N' and y_0 = C' (I - A')^-1 A_b b. Where I - A' is singular (a pole of the
  adapted model at 1) the term is left out for that sample.

Why one slack per sample and rows from y_k+d (``shared`` and d = 1, an earlier
default, traded tracking badly; README, "Soft output constraints", has the figures):

- A shared slack costs w2 eps^2 + w1 eps with eps = max_i sign (y_k+i - bound),
  a worst case over the horizon: once any predicted sample must exceed the
  bound, every other sample may exceed it by as much at no extra cost.
- The row that most often must exceed it is y_k+1 of h3: no flow reaches
  tank 3 within one sample (Euler: h3_k+1 depends on h1_k, h2_k, h3_k only),
  so that row is fixed by the present state, and its estimated input gain is
  noise. With one shared slack it sets eps for the whole horizon; an exact
  solver that takes the row at face value answers its noisy gain with
  bang-bang moves between the pumps, which then mislead the estimator.
  ``relative_degree`` leaves such rows out.
- One slack per predicted sample prices each violation where it happens.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ddpc_common.ordered import matmul
from ddpc_common.settings import setting

from .errors import ControllerParameterError
from .qp import unconstrained_minimiser

SLACKS = ("per_sample", "shared")


@dataclass(frozen=True)
class SoftOutputBound:
    """Soft bound on one measured output y[output] (output unit, m for levels): lower or upper, or both.

    The violation eps >= 0 costs 1/2 w2 eps^2 + w1 eps, per predicted sample
    (``slack="per_sample"``) or once for the horizon's worst (``"shared"``).
    A node declares each field as ``soft_bounds.<name>.<field>``; an infinite
    ``upper`` or ``lower`` is no bound on that side.
    """

    output: int = setting(0, "Output index y[output] (0..r-1) the bound applies to (eq. 44: h3 is 2)", minimum=0,
                          maximum=999)
    upper: float = setting(math.inf, "Soft upper bound (inf: none)", unit="output unit", minimum=-1e12,
                           maximum=math.inf, live=True)
    lower: float = setting(-math.inf, "Soft lower bound (-inf: none)", unit="output unit", minimum=-math.inf,
                           maximum=1e12, live=True)
    quadratic_weight: float = setting(1e4, "w2, slack penalty per output unit^2 (Q^PC = I weighs errors per m^2)",
                                      minimum=0.0, maximum=1e12, live=True)
    linear_weight: float = setting(1e2, "w1, slack penalty per output unit", minimum=0.0, maximum=1e12, live=True)
    slack: str = setting("per_sample", "One slack per predicted sample (per_sample) or one for the horizon (shared)",
                         choices=SLACKS)
    scale: float = setting(0.1, "Slack unit of the scaled QP (eps = scale s)", unit="output unit", minimum=1e-12,
                           maximum=1e12)
    # The bound applies to y_k+relative_degree .. y_k+n_p-1: an output that the inputs reach only after d samples
    # (h3 of the three tanks: d = 2) has y_k+1 .. y_k+d-1 fixed by the present state, and rows for them would only
    # feed the noise of their estimated input gains to the QP (bang-bang moves, see the module docstring).
    relative_degree: int = setting(1, "The bound applies from y_k+d on: d = samples before the inputs reach the "
                                   "output (three tanks, h3: 2)", minimum=1, maximum=10**6)
    margin: float = setting(0.0, "Back-off: the QP keeps the prediction this far inside the bound", unit="output unit",
                            minimum=0.0, maximum=1e12, live=True)
    name: str = "bound"  # the node parameters' group: soft_bounds.<name>.upper

    @property
    def has_upper(self) -> bool:
        return self.upper < math.inf

    @property
    def has_lower(self) -> bool:
        return self.lower > -math.inf

    def check(self, outputs: int) -> None:
        """Raise ControllerParameterError unless the bound fits r = ``outputs`` measured outputs."""
        if not (0 <= self.output < outputs):
            raise ControllerParameterError(f"soft bound output index {self.output} is invalid: valid range 0..{outputs - 1}")
        if not (self.has_upper or self.has_lower):
            raise ControllerParameterError("soft bound needs an upper or a lower value")
        for name in ("upper", "lower"):
            if np.isnan(getattr(self, name)):
                raise ControllerParameterError(f"soft bound {name}=nan is invalid: valid is a number (inf: none)")
        if self.has_upper and self.has_lower and self.lower >= self.upper:
            raise ControllerParameterError(f"soft bound lower={self.lower} must be < upper={self.upper}")
        if not (self.quadratic_weight > 0 and self.linear_weight >= 0):
            raise ControllerParameterError("soft bound weights need quadratic_weight > 0 and linear_weight >= 0")
        if self.slack not in SLACKS:
            raise ControllerParameterError(f"soft bound slack={self.slack!r} is invalid: valid is one of {list(SLACKS)}")
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise ControllerParameterError(f"soft bound scale={self.scale!r} is invalid: valid is a finite value > 0")
        if not (isinstance(self.relative_degree, (int, np.integer)) and self.relative_degree >= 1):
            raise ControllerParameterError(f"soft bound relative_degree={self.relative_degree!r} is invalid: valid is "
                                           "an integer >= 1")
        if not (np.isfinite(self.margin) and self.margin >= 0):
            raise ControllerParameterError(f"soft bound margin={self.margin!r} is invalid: valid is a finite value >= 0")
        if self.has_upper and self.has_lower and self.lower + self.margin >= self.upper - self.margin:
            raise ControllerParameterError(f"soft bound margin={self.margin} leaves no room between lower={self.lower} "
                                           f"and upper={self.upper}")


class QpData(NamedTuple):
    """min 1/2 z^T P z + q^T z  s.t.  l <= A z <= u, dense arrays."""

    hessian: np.ndarray  # P (n, n)
    linear: np.ndarray  # q (n,)
    constraints: np.ndarray  # A (n + n_soft, n); its first n rows are the identity
    lower: np.ndarray  # l (n + n_soft,)
    upper: np.ndarray  # u (n + n_soft,)


def blocking_matrix(horizon: int, control_horizon: int, inputs: int) -> np.ndarray:
    """M of eq. 32: ((n_p - 1) m x n_c m), u_{k+j} = u_{k+min(j, n_c-1)}."""
    moves = horizon - 1
    blocking = np.zeros((moves * inputs, control_horizon * inputs))
    for j in range(moves):
        block = min(j, control_horizon - 1)
        blocking[j * inputs : (j + 1) * inputs, block * inputs : (block + 1) * inputs] = np.eye(inputs)
    return blocking


def prediction_matrices(state_matrix, input_matrix, output_matrix, horizon):
    """Stacked free and forced responses of w_i = C A^i x + sum_j C A^{i-1-j} B u_j, i = 0..n_p-1 (eq. 31).

    Returns (F ((n_p q) x ns), Phi ((n_p q) x ((n_p - 1) m))) for C of q rows.
    Phi is block lower-triangular Toeplitz in the Markov parameters C A^i B,
    assembled with one gather instead of a loop over its blocks.
    """
    q = output_matrix.shape[0]
    m = input_matrix.shape[1]
    moves = max(horizon - 1, 0)
    ns = state_matrix.shape[0]
    powers = np.empty((horizon, q, ns))
    powers[0] = output_matrix
    # C A^i for i < horizon by doubling: rows [C; ...; C A^(h-1)] times A^h give the next h powers
    done, square = 1, state_matrix
    while done < horizon:
        take = min(done, horizon - done)
        powers[done : done + take] = matmul(powers[:take].reshape(take * q, ns), square).reshape(take, q, ns)
        done += take
        if done < horizon:
            square = matmul(square, square)
    markov = np.zeros((horizon, q, m))  # markov[i] = C A^i B; the last one stays zero (the "no effect" block)
    markov[: horizon - 1] = matmul(powers[: horizon - 1], input_matrix)
    rows, cols = np.indices((horizon, moves))
    index = np.where(cols < rows, rows - 1 - cols, horizon - 1)
    forced = markov[index].transpose(0, 2, 1, 3).reshape(horizon * q, moves * m)
    return powers.reshape(horizon * q, -1), forced


class TrackingQp:
    """The scaled QP of eq. 32 plus the soft bounds, for fixed sizes, weights and bounds.

    ``selection`` L (l x r), ``lower``/``upper`` (m,) input bounds (40),
    ``output_weight`` Q^PC (l x l), ``input_weight`` R^PC (m x m).
    """

    def __init__(self, horizon: int, control_horizon: int, selection, lower, upper, output_weight, input_weight,
                 soft_bounds: tuple[SoftOutputBound, ...] = (), move_weight=None, steady_state_weight: float = 0.0,
                 bias_states: int = 0, move_max=None):
        self.horizon, self.control_horizon = horizon, control_horizon
        self.selection = np.asarray(selection, dtype=float)
        self.lower, self.upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        m = self.lower.size
        self.blocking = blocking_matrix(horizon, control_horizon, m)
        self.scale = self.upper - self.lower  # u = diag(scale) v + lower per input
        self._scale_matrix = np.diag(np.tile(self.scale, control_horizon))  # D
        self._blocked_scaled = self.blocking @ self._scale_matrix  # M D
        offset = np.tile(self.lower, control_horizon)  # u = D v + offset keeps v in [0, 1]
        self._offset_moves = self.blocking @ offset
        self._weight_q = np.kron(np.eye(horizon), output_weight)  # Qt
        input_cost = self._scale_matrix @ np.kron(np.eye(control_horizon), input_weight)
        self._hessian_r = input_cost @ self._scale_matrix  # D Rt D
        self._linear_r = input_cost @ offset  # D Rt offset
        self.inputs_size = control_horizon * m  # n_u
        # the move penalty: dv = T v - E v_-1 (module docstring); its Hessian T^T W~ T is constant
        self.move_weight = None if move_weight is None else np.asarray(move_weight, dtype=float)
        if self.move_weight is not None:
            difference = np.kron(np.eye(control_horizon) - np.eye(control_horizon, k=-1), np.eye(m))  # T
            weighted = np.kron(np.eye(control_horizon), self.move_weight) @ difference  # W~ T
            self._hessian_r = self._hessian_r + difference.T @ weighted
            self._move_linear = -weighted[:m].T  # -T^T W~ E: times v_-1 gives the linear term
        self.steady_state_weight = float(steady_state_weight)
        self.bias_states = int(bias_states)
        self._output_weight = np.asarray(output_weight, dtype=float)
        self.steady_state_used = 0  # samples where the steady-state term was in the QP (I - A' invertible)
        self.rows = self._bound_rows(soft_bounds)
        # predicted samples y_k+i each bound side constrains: i = relative_degree .. n_p-1
        self.samples = [np.arange(bound.relative_degree, horizon) for *_, bound in self.rows]
        counts = [len(samples) for samples in self.samples]
        per_row = [count if bound.slack == "per_sample" else 1 for count, (*_, bound) in zip(counts, self.rows)]
        self._slack_start = np.concatenate([[0], np.cumsum(per_row)]).astype(int) + self.inputs_size
        self.size = int(self._slack_start[-1])  # n = n_u + number of slacks
        self._row_start = np.concatenate([[0], np.cumsum(counts)]).astype(int) + self.size
        n_soft = int(sum(counts))
        # move limits |u_k+j - u_k+j-1| <= move_max (issue 17): the first move by its box rows (set every sample
        # from u_k-1), the later free moves by difference rows v_j - v_j-1 (in scaled units) after the soft rows
        self.move_max = None if move_max is None else np.asarray(move_max, dtype=float)
        moves = np.zeros((0, self.size))
        if self.move_max is not None:
            moves = np.zeros(((control_horizon - 1) * m, self.size))
            for j in range(1, control_horizon):
                for i in range(m):
                    moves[(j - 1) * m + i, j * m + i], moves[(j - 1) * m + i, (j - 1) * m + i] = 1.0, -1.0
            step = np.tile(self.move_max / self.scale, control_horizon - 1)
        self._constraints = np.vstack([np.eye(self.size), np.zeros((n_soft, self.size)), moves])
        self._hessian = np.zeros((self.size, self.size))
        self._linear = np.zeros(self.size)
        self._lower = np.concatenate([np.zeros(self.size), np.full(n_soft, -np.inf),
                                      -step if self.move_max is not None else []])
        self._upper = np.concatenate([np.ones(self.inputs_size), np.full(self.size - self.inputs_size, np.inf),
                                      np.zeros(n_soft), step if self.move_max is not None else []])
        for index, (*_, bound) in enumerate(self.rows):
            slacks = self._slacks(index)
            self._hessian[slacks, slacks] = bound.quadratic_weight * bound.scale ** 2
            self._linear[slacks] = bound.linear_weight * bound.scale
            rows = np.arange(self._row_start[index], self._row_start[index + 1])
            columns = np.arange(slacks.start, slacks.stop)
            self._constraints[rows, columns if columns.size == rows.size else columns[0]] = -bound.scale
        self.masks = self._masks()

    @staticmethod
    def _bound_rows(soft_bounds) -> list[tuple[int, float, float, SoftOutputBound]]:
        """(output, sign, bound value with its margin, bound) per soft bound side: sign +1 upper, -1 lower."""
        rows = []
        for bound in soft_bounds:
            if bound.has_upper:
                rows.append((bound.output, 1.0, bound.upper - bound.margin, bound))
            if bound.has_lower:
                rows.append((bound.output, -1.0, bound.lower + bound.margin, bound))
        return rows

    def _slacks(self, index: int) -> slice:
        return slice(self._slack_start[index], self._slack_start[index + 1])

    def _constraint_rows(self, index: int) -> slice:
        return slice(self._row_start[index], self._row_start[index + 1])

    def _masks(self) -> tuple[np.ndarray, np.ndarray]:
        """The sparsity of (P, A), fixed for the problem's life: every entry that update() may set."""
        hessian = self._hessian != 0
        hessian[: self.inputs_size, : self.inputs_size] = True
        hessian[np.diag_indices(self.size)] = True
        constraint = self._constraints != 0
        constraint[self.size :, : self.inputs_size] = True
        return hessian, constraint

    def update(self, model, xbar, reference, previous_input=None) -> QpData:
        """The numbers of this sample from the realized network ``model`` (19) and its state ``xbar``.

        ``previous_input`` u_k-1 (m,), the input applied last, is needed with a move penalty or move limits:
        |u_k - u_k-1| <= move_max, within the input bounds (which win where both cannot hold).

        ``reference`` is z_ref (l,) held over the horizon (eq. 30) or (n_p, l), one row per
        predicted output y_k .. y_k+n_p-1 (preview). The error prediction (31) of the augmented
        model (30) is formed from the output prediction of (19), since e_i = L y_i - z_ref_i:
        F xt = (I kron L) F_y xbar - z_ref and Phi = (I kron L) Phi_y. The same output prediction
        serves the soft bounds.
        """
        horizon, l = self.horizon, self.selection.shape[0]
        reference = np.asarray(reference, dtype=float)
        if reference.shape not in ((l,), (horizon, l)):
            raise ControllerParameterError(f"reference of shape {reference.shape}: valid is ({l},) held or "
                                           f"({horizon}, {l}) previewed")
        y_free, y_forced = prediction_matrices(model.state_matrix, model.input_matrix, model.output_matrix, horizon)
        r = model.output_matrix.shape[0]
        free_outputs = matmul(y_free, xbar).reshape(horizon, r)  # y_k .. y_k+n_p-1 with u = 0
        errors0 = (matmul(free_outputs, self.selection.T) - reference).reshape(-1)  # (30), (31)
        forced = np.einsum("lr,irj->ilj", self.selection, y_forced.reshape(horizon, r, -1)).reshape(horizon * l, -1)
        forced_blocked = matmul(forced, self._blocked_scaled)
        residual0 = errors0 + matmul(forced, self._offset_moves)
        weighted = matmul(self._weight_q, forced_blocked)
        n_u = self.inputs_size
        self._hessian[:n_u, :n_u] = matmul(forced_blocked.T, weighted) + self._hessian_r  # D G D (32)
        self._linear[:n_u] = matmul(weighted.T, residual0) + self._linear_r  # D f (32)
        if self.move_weight is not None:
            if previous_input is None:
                raise ControllerParameterError("a move penalty needs the input applied last, u_k-1")
            self._linear[:n_u] += matmul(self._move_linear, (np.asarray(previous_input, dtype=float) - self.lower)
                                          / self.scale)
        if self.steady_state_weight > 0:
            self._add_steady_state(model, xbar, reference)
        for index, (output, sign, value, _) in enumerate(self.rows):
            samples = self.samples[index]  # y_k+d .. y_k+n_p-1
            rows = samples * r + output
            constraint_rows = self._constraint_rows(index)
            self._constraints[constraint_rows, :n_u] = sign * matmul(y_forced[rows], self._blocked_scaled)
            predicted = free_outputs[samples, output] + matmul(y_forced[rows], self._offset_moves)
            self._upper[constraint_rows] = sign * (value - predicted)
        if self.move_max is not None:
            if previous_input is None:
                raise ControllerParameterError("move limits need the flows in force, u_k-1")
            m = self.lower.size
            low = np.clip((np.asarray(previous_input, dtype=float) - self.move_max - self.lower) / self.scale, 0.0, 1.0)
            high = np.clip((np.asarray(previous_input, dtype=float) + self.move_max - self.lower) / self.scale, 0.0, 1.0)
            self._lower[:m], self._upper[:m] = low, np.maximum(low, high)
        return QpData(self._hessian.copy(), self._linear.copy(), self._constraints.copy(), self._lower.copy(),
                      self._upper.copy())

    def steady_state(self, model, xbar) -> tuple[np.ndarray, np.ndarray] | None:
        """(K (r x m), y_0 (r,)) with y_ss = K u + y_0 the equilibrium of ``model`` (19) under a constant u,
        the last ``bias_states`` states held at their values in ``xbar``; None where I - A' is singular."""
        state, inputs, output = model.state_matrix, model.input_matrix, model.output_matrix
        free = state.shape[0] - self.bias_states  # x' = the states that move
        system = np.eye(free) - state[:free, :free]  # I - A'
        right = np.column_stack([inputs[:free], matmul(state[:free, free:], xbar[free:])])  # [N', A_b b]
        if not np.all(np.isfinite(system)) or np.linalg.cond(system) > 1e12:
            return None
        solved = matmul(output[:, :free], np.linalg.solve(system, right))  # LAPACK: this optional term is not CPU-exact
        if not np.all(np.isfinite(solved)):
            return None
        return solved[:, :-1], solved[:, -1]

    def _add_steady_state(self, model, xbar, reference) -> None:
        """P and q += the steady-state error weight of the last move (module docstring)."""
        steady = self.steady_state(model, xbar)
        if steady is None:
            return
        gain, y0 = steady
        m = self.lower.size
        target = reference[-1] if reference.ndim == 2 else reference  # z_ref for y_k+n_p-1
        slope = matmul(self.selection, gain) * self.scale  # L K D_m: e_ss per unit of v_last
        residual = matmul(self.selection, matmul(gain, self.lower) + y0) - target  # e_ss at v_last = 0
        weighted = self.steady_state_weight * matmul(self._output_weight, slope)
        last = slice(self.inputs_size - m, self.inputs_size)  # v_k+n_c-1
        self._hessian[last, last] += matmul(slope.T, weighted)
        self._linear[last] += matmul(weighted.T, residual)
        self.steady_state_used += 1

    def unconstrained_point(self, qp: QpData) -> np.ndarray | None:
        """The unconstrained minimiser -G^-1 f with zero slacks, if it satisfies every constraint.

        For a convex QP such a point is the solution (no constraint active, and
        s = 0 is optimal since w1 >= 0). It is exact, where OSQP's ADMM
        stops within its tolerance: with the paper's R^PC the Hessian has
        eigenvalues down to 1e-8 (scaled units) in the Q1 - Q2 direction that
        the training (41) never excites, and ADMM's answer in that flat
        direction is off by up to a few % of Q_max. Returns None otherwise.

        The minimiser comes from :func:`~ddpc_controller.qp.unconstrained_minimiser`, the same bits on
        every CPU (:mod:`ddpc_common.ordered` says why that matters).
        """
        n_u = self.inputs_size
        minimiser = unconstrained_minimiser(qp.hessian[:n_u, :n_u], qp.linear[:n_u])
        if minimiser is None:
            return None
        point = np.zeros(self.size)
        point[:n_u] = minimiser
        values = matmul(qp.constraints, point)
        if not (np.all(np.isfinite(point)) and np.all(values >= qp.lower) and np.all(values <= qp.upper)):
            return None
        return point

    def violations(self, x: np.ndarray) -> list[np.ndarray]:
        """eps per bound side, one per constrained predicted sample (or one shared), output unit."""
        return [bound.scale * x[self._slacks(index)] for index, (*_, bound) in enumerate(self.rows)]
