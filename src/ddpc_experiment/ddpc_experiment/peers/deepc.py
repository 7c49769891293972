"""DeePC (Coulson, Lygeros, Dörfler, "Data-enabled predictive control: in the shallows of the DeePC", ECC 2019),
regularized, on the project's QP backends.

An offline experiment gives T samples (u^d_i, y^d_i+1), each input paired with
the output it produced; their block-Hankel matrices of
depth T_ini + N split into past (U_p, Y_p) and future (U_f, Y_f) rows. Each
sample, with the last T_ini inputs and outputs (u_ini, y_ini), DeePC solves

    min_g  sum_i |L y_i - z_ref_i|^2_Q + |u_i|^2_R + lambda_g |g|^2 + lambda_y |Y_p g - y_ini|^2
           + lambda_u |U_p g - u_ini|^2 + lambda_1 (1^T g - 1)^2
    s.t.   lower <= U_f g <= upper,  soft output bounds on Y_f g (one slack per sample)

with u = U_f g and y = Y_f g over the next N samples; the first input is applied.
1^T g = 1 (softly) lets the data's operating point through: the plant is
affine about it, not linear. Inputs are scaled to [0, 1] by their range.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ddpc_controller.errors import QpError
from ddpc_controller.law import ControlResult
from ddpc_controller.qp import BACKENDS


@dataclass(frozen=True)
class DeepcTuning:
    past: int = 5  # T_ini
    horizon: int = 20  # N
    lambda_g: float = 1e-3
    lambda_y: float = 1e4
    lambda_u: float = 1e4
    lambda_one: float = 1e4
    bound_weight: float = 1e4  # w2 of a soft output bound, per unit^2; linear weight w2 / 100


def hankel(signal: np.ndarray, depth: int) -> np.ndarray:
    """Block-Hankel matrix (depth * width) x (T - depth + 1) of ``signal`` (T x width)."""
    count = signal.shape[0] - depth + 1
    if count < 1:
        raise ValueError(f"{signal.shape[0]} samples cannot fill a Hankel matrix of depth {depth}")
    return np.concatenate([signal[i : i + count].T for i in range(depth)], axis=0)


class DeepcLaw:
    """``make_step(weights, outputs_history, inputs_history, reference)``; weights unused, own history kept."""

    def __init__(self, inputs_data, outputs_data, selection, lower, upper, soft_bounds=(),
                 tuning: DeepcTuning | None = None, backend: str = "daqp"):
        self.tuning = t = tuning or DeepcTuning()
        self.selection = np.asarray(selection, dtype=float)
        self.lower, self.upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        self.scale = self.upper - self.lower
        inputs = (np.asarray(inputs_data, dtype=float) - self.lower) / self.scale
        outputs = np.asarray(outputs_data, dtype=float)
        self.m, self.r = inputs.shape[1], outputs.shape[1]
        depth = t.past + t.horizon
        columns = inputs.shape[0] - depth + 1
        needed = (self.m + self.r) * t.past + self.m * t.horizon  # persistency of excitation: rows of [U; Y_p]
        if columns < needed:
            raise ValueError(f"DeePC needs at least {needed + depth - 1} offline samples for T_ini={t.past}, "
                             f"N={t.horizon}; got {inputs.shape[0]}")
        u_h, y_h = hankel(inputs, depth), hankel(outputs, depth)
        self.u_past, self.u_future = u_h[: self.m * t.past], u_h[self.m * t.past :]
        self.y_past, self.y_future = y_h[: self.r * t.past], y_h[self.r * t.past :]
        self.data_samples = inputs.shape[0]
        self.soft_rows = [(b.output, b.upper) for b in soft_bounds if b.has_upper]
        n_g, n_s, N = columns, len(self.soft_rows) * t.horizon, t.horizon
        self.n_g, self.size = n_g, n_g + n_s
        z = np.kron(np.eye(N), self.selection) @ self.y_future  # controlled outputs over the horizon
        self._controlled = z
        constant = (t.lambda_g * np.eye(n_g) + t.lambda_y * self.y_past.T @ self.y_past
                    + t.lambda_u * self.u_past.T @ self.u_past + t.lambda_one * np.ones((n_g, n_g)) + z.T @ z)
        self._hessian = np.zeros((self.size, self.size))
        self._hessian[:n_g, :n_g] = constant
        self._hessian[n_g:, n_g:] = t.bound_weight * np.eye(n_s)
        rows = [np.eye(self.size), np.hstack([self.u_future, np.zeros((self.m * N, n_s))])]
        for index, (output, _) in enumerate(self.soft_rows):
            block = np.zeros((N, self.size))
            block[:, :n_g] = self.y_future[output :: self.r]
            block[:, n_g + index * N : n_g + (index + 1) * N] = -np.eye(N)
            rows.append(block)
        self._constraints = np.vstack(rows)
        self._lower = np.concatenate([np.full(n_g, -np.inf), np.zeros(n_s), np.zeros(self.m * N),
                                      np.full(n_s, -np.inf)])
        self._upper = np.concatenate([np.full(self.size, np.inf), np.ones(self.m * N),
                                      np.concatenate([np.full(N, bound) for _, bound in self.soft_rows]
                                                     or [np.zeros(0)])])
        self.backend = BACKENDS[backend](self._hessian != 0, self._constraints != 0)
        self._inputs: list[np.ndarray] = []
        self._outputs: list[np.ndarray] = []
        self.last_g = np.zeros(n_g)

    def observe(self, levels, flows) -> None:
        """Every sample's y_k and the u_k applied after it, training included (run_law calls it)."""
        self._outputs = [*self._outputs[-self.tuning.past :], np.asarray(levels, dtype=float)]
        self._inputs = [*self._inputs[-self.tuning.past :], (np.asarray(flows, dtype=float) - self.lower) / self.scale]

    def make_step(self, weights, outputs_history, inputs_history, reference) -> ControlResult:
        t, N = self.tuning, self.tuning.horizon
        if len(self._inputs) < t.past:
            raise QpError(f"DeePC needs T_ini = {t.past} past samples; has {len(self._inputs)}")
        outputs = [*self._outputs[len(self._outputs) - t.past + 1 :], np.asarray(outputs_history[: self.r], float)]
        inputs = self._inputs[len(self._inputs) - t.past :]
        reference = np.asarray(reference, dtype=float)
        # y_f holds y_k+1 .. y_k+N; a preview (n_p, l) gives rows 1 .. (held after its end)
        targets = (np.array([reference[min(i, len(reference) - 1)] for i in range(1, N + 1)]).reshape(-1)
                   if reference.ndim == 2 else np.tile(reference, N))
        # the data pair u_i with y_i+1 (the output that input produced), so the past is u_k-T_ini .. u_k-1 with
        # y_k-T_ini+1 .. y_k (the newest measurement included) and the future u_k .. with y_k+1 ..
        u_ini, y_ini = np.concatenate(inputs), np.concatenate(outputs)
        linear = np.zeros(self.size)
        linear[: self.n_g] = -(self._controlled.T @ targets + t.lambda_y * self.y_past.T @ y_ini
                               + t.lambda_u * self.u_past.T @ u_ini + t.lambda_one * np.ones(self.n_g))
        linear[self.n_g :] = t.bound_weight / 100.0
        start = time.perf_counter()
        solution = self.backend.solve(self._hessian, linear, self._constraints, self._lower, self._upper)
        elapsed = time.perf_counter() - start
        self.last_g = solution.x[: self.n_g]  # for inspection: U_f g and Y_f g are the plan
        scaled = np.clip(self.u_future[: self.m] @ self.last_g, 0.0, 1.0)
        return ControlResult(flows=self.lower + self.scale * scaled, law="deepc", status=solution.status,
                             iterations=solution.iterations, solve_time=elapsed)
