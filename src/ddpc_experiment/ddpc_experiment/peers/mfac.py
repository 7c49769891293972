"""Compact-form dynamic-linearization model-free adaptive control (CFDL-MFAC), MIMO.

Hou and Jin, "Data-driven model-free adaptive control for a class of MIMO
nonlinear discrete-time systems", IEEE TNN 22(12), 2011. With
Delta y_k = y_k - y_k-1 and Delta u_k-1 = u_k-1 - u_k-2 (inputs scaled to
[0, 1] by their range, outputs in their own unit):

    Phi_k = Phi_k-1 + eta (Delta y_k - Phi_k-1 Delta u_k-1) Delta u_k-1^T / (mu + |Delta u_k-1|^2)
    reset: phi_ii = phi_ii(1) if |phi_ii| < b2, |phi_ii| > alpha b2 or its sign changed;
           phi_ij = phi_ij(1) (i != j) if |phi_ij| > b1
    u_k = u_k-1 + rho Phi_k^T (z_ref - L y_k) / (lambda + |Phi_k|^2)

Phi (l x m) is the pseudo-Jacobian of the controlled outputs; the law uses
only the last two samples, not the network weights.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ddpc_controller.law import ControlResult


@dataclass(frozen=True)
class MfacTuning:
    """The CFDL-MFAC constants. The defaults are the best of ``ddpc.py compare --search-mfac`` on the paper
    scenario (training inside, a 336-point grid over rho, lambda, eta, mu; README, "Compared with other
    controllers"): Σe²/N 3.894e-3, on a plateau (the grid's best is 0.01 % lower, at rho = 2.5, mu = 10)."""

    eta: float = 0.1  # step of the pseudo-Jacobian estimate
    mu: float = 1.0  # its regularization, (input scale)^2
    rho: float = 2.0  # step of the control law
    lam: float = 3e-4  # lambda, move penalty, (output unit / input scale)^2
    phi_initial: float = 0.03  # phi_ii(1); one pump at full flow raises its tank ~3 cm per 5 s sample
    b1: float = 0.1  # off-diagonal limit
    b2: float = 1e-3  # diagonal lower limit
    alpha: float = 50.0  # diagonal upper limit alpha b2


class MfacLaw:
    """``make_step(weights, outputs_history, inputs_history, reference)`` like the paper's laws; weights unused."""

    def __init__(self, selection, lower, upper, tuning: MfacTuning | None = None):
        self.selection = np.asarray(selection, dtype=float)
        self.lower, self.upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        self.tuning = tuning or MfacTuning()
        l, m = self.selection.shape[0], self.lower.size
        self.phi_initial = self.tuning.phi_initial * np.eye(l, m)
        self.phi = self.phi_initial.copy()

    def _scaled(self, flows) -> np.ndarray:
        return (np.asarray(flows, dtype=float) - self.lower) / (self.upper - self.lower)

    def _reset(self) -> None:
        t = self.tuning
        for i in range(self.phi.shape[0]):
            for j in range(self.phi.shape[1]):
                value, first = self.phi[i, j], self.phi_initial[i, j]
                if i == j:
                    if abs(value) < t.b2 or abs(value) > t.alpha * t.b2 or np.sign(value) != np.sign(first):
                        self.phi[i, j] = first
                elif abs(value) > t.b1:
                    self.phi[i, j] = first

    def make_step(self, weights, outputs_history, inputs_history, reference) -> ControlResult:
        r, m, t = self.selection.shape[1], self.lower.size, self.tuning
        reference = np.asarray(reference, dtype=float)
        target = reference[1] if reference.ndim == 2 else reference  # one step ahead: no use for a preview
        outputs = self.selection @ outputs_history[:r]
        previous_outputs = self.selection @ outputs_history[r : 2 * r]
        last, before = self._scaled(inputs_history[:m]), self._scaled(inputs_history[m : 2 * m])
        move = last - before
        self.phi = self.phi + t.eta * np.outer((outputs - previous_outputs) - self.phi @ move, move) / (
            t.mu + move @ move)
        self._reset()
        step = t.rho * self.phi.T @ (target - outputs) / (t.lam + np.sum(self.phi**2))
        scaled = np.clip(last + step, 0.0, 1.0)
        flows = self.lower + (self.upper - self.lower) * scaled
        return ControlResult(flows=flows, law="mfac", saturated=bool(np.any(scaled != last + step)))
