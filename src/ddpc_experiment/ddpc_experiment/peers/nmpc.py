"""A nonlinear MPC that knows the true plant model (do-mpc + CasADi/IPOPT), the reference the
adaptive controllers are measured against (issue 11; the quadruple tank since issue 23). Optional:
``pip install '.[peers]'``.

The prediction model is the plant's own step with the flows scaled to [0, 1] by their range: for
the three tanks its Euler step (eqs. 33-39), for Johansson's quadruple tank (ddpc_quadruple_tank)
its ``substeps`` explicit Euler sub-steps of Johansson's eq. 1 per sample, as the plant integrates.
The cost is sum_i |L h_k+i - z_ref_i|^2 over the horizon (the held reference of eq. 30, or the
previewed one), the input bounds (40) are hard and a soft output bound becomes do-mpc's soft
nonlinear constraint. sgn(d) sqrt(|d|) is smoothed as d (d^2 + 1e-8)^(-1/4) so that IPOPT's
derivatives exist at d = 0 (the quadruple tank's sqrt(h), h >= 0, the same way); the plant itself
is not smoothed.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
from ddpc_quadruple_tank.quadruple_tank import QuadrupleTankParameters

from ddpc_controller.law import ControlResult

SMOOTHING = 1e-8  # m^2


def available() -> bool:
    import importlib.util

    return importlib.util.find_spec("do_mpc") is not None and importlib.util.find_spec("casadi") is not None


def _root(head):
    """sgn(d) sqrt(|d|), smoothed at d = 0: d (d^2 + SMOOTHING)^(-1/4)."""
    return head * (head**2 + SMOOTHING) ** -0.25


def _three_tank_step(casadi, p, h, flows):
    """h_k+1 of the three tanks (eqs. 33-39), one Euler step of a sample as the plant takes it."""
    def orifice(coefficient, head):
        return coefficient * p.pipe_area * np.sqrt(2.0 * p.gravity) * _root(head)

    q13, q32 = orifice(p.gamma_1, h[0] - h[2]), orifice(p.gamma_3, h[2] - h[1])
    q20, q10 = orifice(p.gamma_2, h[1]), orifice(p.gamma_10, h[0])
    rate = casadi.vertcat(flows[0] - q13 - q10, flows[1] + q32 - q20, q13 - q32) / p.tank_area
    return h + p.sample_time * rate


def _quadruple_tank_step(casadi, p, h, flows):
    """h_k+1 of Johansson's quadruple tank (his eq. 1; QuadrupleTankPlant.derivative): ``substeps`` Euler
    sub-steps of one sample, as the plant integrates (the plant's clipping at 0 and max_level left out)."""
    g1, g2 = p.gammas
    areas, outlets = p.tank_areas, p.outlet_areas
    dt = p.sample_time / p.substeps
    for _ in range(p.substeps):
        out = [outlets[i] * np.sqrt(2.0 * p.gravity) * _root(h[i]) for i in range(4)]
        inflow = [out[2] + g1 * flows[0], out[3] + g2 * flows[1], (1 - g2) * flows[1], (1 - g1) * flows[0]]
        h = h + dt * casadi.vertcat(*[(inflow[i] - out[i]) / areas[i] for i in range(4)])
    return h


class NmpcLaw:
    """``make_step(weights, outputs_history, inputs_history, reference)`` like the paper's laws; it reads
    the present levels (the whole state) from the history and ignores the network weights."""

    def __init__(self, parameters, selection, lower, upper, horizon: int, soft_bounds=(),
                 input_weight: float = 1e-8, bound_penalty: float = 1e4):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # do-mpc warns about its optional features at import
            import casadi
            import do_mpc
        p = parameters
        self.selection = np.asarray(selection, dtype=float)
        self.lower, self.upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        self.horizon = horizon
        l = self.selection.shape[0]
        self.states = 4 if isinstance(p, QuadrupleTankParameters) else 3
        model = do_mpc.model.Model("discrete")
        h = model.set_variable("_x", "h", (self.states, 1))
        v = model.set_variable("_u", "v", (2, 1))
        reference = model.set_variable("_tvp", "reference", (l, 1))
        flows = self.lower + (self.upper - self.lower) * casadi.vertcat(v[0], v[1])
        step = _quadruple_tank_step if self.states == 4 else _three_tank_step
        model.set_rhs("h", step(casadi, p, h, flows))
        model.setup()
        mpc = do_mpc.controller.MPC(model)
        mpc.settings.n_horizon = horizon
        mpc.settings.t_step = p.sample_time
        mpc.settings.store_full_solution = False
        mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0}
        error = casadi.mtimes(self.selection, h) - reference
        cost = casadi.sumsqr(error)
        scaled = casadi.DM((self.upper - self.lower) ** 2 * input_weight)  # R^PC = I in SI units, as the PC's
        mpc.set_objective(lterm=cost + casadi.dot(scaled, v**2), mterm=cost)
        mpc.set_rterm(v=0.0)  # eq. 32 has no move penalty
        mpc.bounds["lower", "_u", "v"] = 0.0
        mpc.bounds["upper", "_u", "v"] = 1.0
        for bound in soft_bounds:
            if bound.has_upper:
                mpc.set_nl_cons(f"h{bound.output + 1}_upper", h[bound.output], ub=bound.upper, soft_constraint=True,
                                penalty_term_cons=bound_penalty)
        self._targets = np.zeros((horizon + 1, l))
        template = mpc.get_tvp_template()

        def targets(_time):
            for i in range(horizon + 1):
                template["_tvp", i, "reference"] = self._targets[i]
            return template

        mpc.set_tvp_fun(targets)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)  # casadi 3.8 on do-mpc's numpy calls (casadi #2959)
            mpc.setup()
        self.mpc = mpc
        self._started = False

    def make_step(self, weights, outputs_history, inputs_history, reference) -> ControlResult:
        levels = np.asarray(outputs_history[: self.states], dtype=float).reshape(self.states, 1)
        reference = np.asarray(reference, dtype=float)
        if reference.ndim == 2:  # rows for y_k .. y_k+n_p-1; the last one holds for y_k+n_p
            self._targets = np.vstack([reference, reference[-1:]])
        else:
            self._targets = np.tile(reference, (self.horizon + 1, 1))
        if not self._started:
            self.mpc.x0 = levels
            self.mpc.set_initial_guess()
            self._started = True
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            scaled = np.clip(np.asarray(self.mpc.make_step(levels)).ravel(), 0.0, 1.0)
        elapsed = time.perf_counter() - start
        status = str(self.mpc.solver_stats.get("return_status", "solved"))
        return ControlResult(flows=self.lower + (self.upper - self.lower) * scaled, law="nmpc", status=status,
                             solve_time=elapsed)
