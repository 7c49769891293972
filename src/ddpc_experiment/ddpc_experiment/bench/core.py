"""Benchmarks of the numerical core: estimator update and control cycle.

Every figure is a median and a p99 over many repetitions, measured side by
side in one run, so ratios compare like with like on a noisy machine.
"""

from __future__ import annotations

import time

import numpy as np

from ddpc_common.settings import default_of
from ddpc_controller import predictive
from ddpc_controller.controller import ControllerSettings
from ddpc_controller.errors import QpError
from ddpc_controller.minls import MinNormLeastSquaresController
from ddpc_controller.predictive import PredictiveController
from ddpc_controller.qp import DaqpBackend, OsqpBackend
from ddpc_estimator.kalman import FastKalmanFilter, FilterSettings, FullKalmanFilter
from ddpc_estimator.network import NetworkDimensions
from ddpc_estimator.realization import realize
from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.paper import scenario_for

SELECTION = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]


def stats(seconds) -> dict:
    """median and p99 in microseconds."""
    values = np.asarray(seconds) * 1e6
    return {"median_us": float(np.median(values)), "p99_us": float(np.percentile(values, 99)), "count": len(values)}


def _time_calls(function, arguments, warmup: int = 100) -> list[float]:
    """Wall time of each call; the first ``warmup`` calls (caches, allocator) are run but not counted."""
    for args in arguments[:warmup]:
        function(*args)
    out = []
    for args in arguments[warmup:]:
        start = time.perf_counter()
        function(*args)
        out.append(time.perf_counter() - start)
    return out


def estimator_update(repetitions: int = 3000) -> list[dict]:
    """Fast (Pi kron I_r) against full (nr x nr) Joseph update, for several sizes."""
    rows = []
    for outputs, lags in ((3, 5), (6, 10), (1, 5), (6, 5)):
        dims = NetworkDimensions(outputs, 2, lags, lags)
        rng = np.random.default_rng(0)
        data = [(np.append(rng.normal(size=dims.regressor_size - 1), 1.0), rng.normal(size=outputs))
                for _ in range(repetitions + 100)]
        settings = FilterSettings(initial_covariance=100.0)
        fast = stats(_time_calls(FastKalmanFilter(dims, settings).make_step, data))
        full_reps = max(20, repetitions // (10 if dims.weight_count > 100 else 3))
        full = stats(_time_calls(FullKalmanFilter(dims, settings).make_step, data[:full_reps + 20], warmup=20))
        rows.append({"r": outputs, "n_y": lags, "n_u": lags, "n": dims.regressor_size, "nr": dims.weight_count,
                     "fast": fast, "full": full, "speedup": full["median_us"] / fast["median_us"]})
    return rows


def control_states(horizon: int = default_of(ControllerSettings, "horizon")):
    """(weights, ybar, ubar, reference) at every MPC sample of the paper run: realistic QPs."""
    states = []
    original = predictive.PredictiveController.make_step

    def capture(self, weights, outputs_history, inputs_history, reference):
        states.append((weights.copy(), outputs_history.copy(), inputs_history.copy(), np.array(reference)))
        return original(self, weights, outputs_history, inputs_history, reference)

    predictive.PredictiveController.make_step = capture
    try:
        simulate(scenario_for("mpc", horizon))
    finally:
        predictive.PredictiveController.make_step = original
    return states


def constrained_cycle(backends=("osqp", "daqp"), preview: bool = False) -> list[dict]:
    """PC n_p = 20 on the constrained paper run (h3 <= 0.3 m), per backend, each in its own closed loop.

    ``total`` is the whole law per control sample (realization, QP update,
    solve, residual check); ``solve`` the backend's own timing of the samples
    that needed the solver (the others took the exact unconstrained optimum).
    """
    import dataclasses

    rows = []
    for backend in backends:
        scenario = scenario_for("mpc", 20, constrained=True, qp_backend=backend)
        scenario = dataclasses.replace(scenario, controller=dataclasses.replace(scenario.controller, reference_preview=preview))
        totals, solves, statuses = [], [], {}
        original = predictive.PredictiveController.make_step

        def timed(self, *args):
            start = time.perf_counter()
            result = original(self, *args)
            totals.append(time.perf_counter() - start)
            statuses[result.status] = statuses.get(result.status, 0) + 1
            if result.status not in ("unconstrained", "fallback"):
                solves.append(result.solve_time)
            return result

        predictive.PredictiveController.make_step = timed
        try:
            _, metrics = simulate(scenario)
        finally:
            predictive.PredictiveController.make_step = original
        rows.append({"backend": backend, "preview": preview, "total": stats(totals), "solve": stats(solves),
                     "statuses": statuses, "e2": metrics.e2, "h3_max": metrics.h3_max})
    return rows


def control_cycle(horizons=(5, 10, 15, 20, 25), rounds: int = 3) -> list[dict]:
    """Time from a sample to the flows, split into realization, QP build and solve.

    The states come from the paper run (300 samples each), replayed ``rounds`` times.
    ``solve`` is the product path (the exact unconstrained optimum when it is
    feasible, else the default backend, DAQP). Side by side on the same QPs:
    OSQP updated every sample, OSQP set up from scratch every sample, and DAQP;
    OSQP's first moves are compared with DAQP's (in units of Q_max).
    """
    dims = NetworkDimensions(3, 2, 5, 5)
    states = control_states()
    minls = MinNormLeastSquaresController(dims, SELECTION, [0, 0], [1e-4, 1e-4])
    calls = [(s[0], s[1], s[2], s[3]) for s in states] * rounds
    rows = [{"law": "minls", "np": None, "total": stats(_time_calls(minls.make_step, calls, warmup=20))}]
    return rows + [_mpc_cycle(dims, states, horizon, rounds) for horizon in horizons]


def _mpc_cycle(dims, states, horizon: int, rounds: int) -> dict:
    """One row of :func:`control_cycle` for MPC with ``horizon``."""
    # law: the default configuration (DAQP since issue 11, so the same as exact; kept to time the default)
    law = PredictiveController(dims, SELECTION, [0, 0], [1e-4, 1e-4], horizon=horizon)
    exact = PredictiveController(dims, SELECTION, [0, 0], [1e-4, 1e-4], horizon=horizon, backend_factory=DaqpBackend)
    always = PredictiveController(dims, SELECTION, [0, 0], [1e-4, 1e-4], horizon=horizon, backend_factory=OsqpBackend)
    times = {key: [] for key in ("realization", "build", "solve", "total", "osqp_update", "osqp_from_scratch", "daqp")}
    move_gaps, failures = [], {"product": 0, "osqp_update": 0, "osqp_from_scratch": 0, "daqp": 0}

    def timed(key, function, *args):
        start = time.perf_counter()
        try:
            result = function(*args)
        except QpError:
            failures[key] += 1
            result = None
        return result, time.perf_counter() - start

    for _ in range(rounds):
        for weights, ybar, ubar, ref in states:
            t0 = time.perf_counter()
            realize(dims, weights)
            t1 = time.perf_counter()
            qp = law.build_qp(weights, ybar, ubar, ref)
            t2 = time.perf_counter()
            shortcut = law.unconstrained_solution(*qp)
            if not shortcut:
                timed("product", law.backend.solve, *qp)
            times["realization"].append(t1 - t0)
            times["build"].append(t2 - t1)
            times["solve"].append(time.perf_counter() - t2)
            times["total"].append(time.perf_counter() - t1)
            updated, dt = timed("osqp_update", always.backend.solve, *qp)  # set up once, updated
            times["osqp_update"].append(dt)
            times["osqp_from_scratch"].append(timed("osqp_from_scratch", OsqpBackend(*law.problem.masks).solve, *qp)[1])
            other, dt = timed("daqp", exact.backend.solve, *qp)
            times["daqp"].append(dt)
            osqp_answer = shortcut or updated  # what the controller would apply with qp_backend=osqp
            if osqp_answer is not None and other is not None:
                move_gaps.append(float(np.max(np.abs(osqp_answer.x[:2] - other.x[:2]))))  # scaled: × Q_max
    return {"law": "mpc", "np": horizon, "nc": horizon - 1, **{key: stats(values) for key, values in times.items()},
            "first_move_gap_vs_daqp": {"median": float(np.median(move_gaps)), "max": float(np.max(move_gaps))},
            "solver_failures": failures}
