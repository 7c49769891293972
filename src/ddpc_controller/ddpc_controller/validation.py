"""The checks both control laws make of their settings (the selection L, eq. 22; input bounds, eq. 40)."""

from __future__ import annotations

import numpy as np

from .errors import ControllerParameterError


def check_selection(selection, outputs: int) -> np.ndarray:
    """L of eq. 22: (l x r), finite."""
    selection = np.atleast_2d(np.asarray(selection, dtype=float))
    if selection.ndim != 2 or selection.shape[1] != outputs or selection.shape[0] < 1:
        raise ControllerParameterError(f"selection L has shape {selection.shape}, expected (l, {outputs}) with l >= 1")
    if not np.all(np.isfinite(selection)):
        raise ControllerParameterError("selection L must be finite")
    return selection


def check_bounds(lower, upper, inputs: int) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper), each (m,), finite with lower < upper (eq. 40), else ControllerParameterError."""
    lower = np.broadcast_to(np.asarray(lower, dtype=float), (inputs,)).copy()
    upper = np.broadcast_to(np.asarray(upper, dtype=float), (inputs,)).copy()
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and np.all(lower < upper)):
        raise ControllerParameterError(
            f"input bounds lower={lower.tolist()} upper={upper.tolist()} are invalid: need finite lower < upper"
        )
    return lower, upper
