"""What the training excitation does to the paper's MPC (``ddpc.py excitation``; README, "Excitation").

The paper's (41) drives both pumps with one signal, so the adapted model never
sees Q1 - Q2 and the QP's Hessian G (32) is nearly singular in that direction.
This runs the paper's scenario (MPC, n_p = 20) with the same amplitude and
offset under each excitation and reports tracking, the conditioning of G over
the control phase, and how often and how long OSQP had to work.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from ddpc_common.settings import default_of
from ddpc_controller.controller import ControllerSettings
from ddpc_controller.excitation import Dither
from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.results.ensemble import format_value, perturbed, run_members, spreads

# name -> changes to the paper's training (41) and dither
CASES = {
    "cosine, Q1 = Q2 (eq. 41, the paper)": ({}, ()),
    "cosine, phases 0 and π/2": ({"phases": (0.0, math.pi / 2)}, ()),
    "PRBS, hold 10 s": ({"signals": ("prbs",), "hold": 10.0}, ()),
    "PRBS, hold 10 s, offset 4.3e-5 m³/s (the mean flow of eq. 41)": ({"signals": ("prbs",), "hold": 10.0,
                                                                        "offset": 4.3e-5}, ()),
    "multisine, 3 harmonics per pump": ({"signals": ("multisine",)}, ()),
    "multisine, offset 4.3e-5 m³/s": ({"signals": ("multisine",), "offset": 4.3e-5}, ()),
    "eq. 41 + dither ±2e-6 m³/s in control": ({}, (2e-6, 2e-6)),
    "PRBS offset 4.3e-5 m³/s + dither ±2e-6 m³/s in control": ({"signals": ("prbs",), "hold": 10.0,
                                                               "offset": 4.3e-5}, (2e-6, 2e-6)),
}


HORIZON = default_of(ControllerSettings, "horizon")
BACKEND = "osqp"  # the study's table (README, "Excitation") was measured on OSQP: its iteration counts are a column


def excitation_scenario(training_changes: dict, dither: tuple[float, ...], horizon: int = HORIZON,
                        backend: str = BACKEND):
    scenario = scenario_for("mpc", horizon)
    controller = scenario.controller
    controller = dataclasses.replace(controller, qp_backend=backend,
                                     training=dataclasses.replace(controller.training, **training_changes),
                                     dither=Dither(dither, hold=10.0, seed=1) if dither else Dither())
    return dataclasses.replace(scenario, controller=controller)


def study(name: str, horizon: int = HORIZON, member: int = 0) -> dict:
    """Metrics and QP statistics of one case of CASES, for ensemble member ``member`` (0: unperturbed)."""
    conditions, iterations, solved = [], [], 0
    control_steps = 0

    def observe(k, controller, result):
        nonlocal solved, control_steps
        if result.law != "mpc":
            return
        control_steps += 1
        hessian, *_ = controller.law.last_qp
        n_u = controller.law.control_horizon * controller.dims.inputs
        eigenvalues = np.linalg.eigvalsh(hessian[:n_u, :n_u])
        floor = np.finfo(float).eps * eigenvalues[-1]  # cond(G) capped at 1/eps: numerically singular
        conditions.append(eigenvalues[-1] / max(eigenvalues[0], floor))
        if result.status != "unconstrained":
            solved += 1
            iterations.append(result.iterations)

    scenario = perturbed(excitation_scenario(*CASES[name], horizon=horizon), member)
    trajectory, metrics = simulate(scenario, observe)
    control = ~trajectory.training
    selection = np.asarray(scenario.controller.selection)
    following = np.vstack([trajectory.levels[1:], trajectory.final_levels[None, :]]) @ selection.T
    references = np.vstack([trajectory.references[1:], trajectory.references[-1:]])
    control_e2 = float(np.sum((following - references)[control] ** 2) / control.sum())
    return {"case": name, "e2": metrics.e2, "e2_control": control_e2, "u2": metrics.u2, "h3_max": metrics.h3_max,
            "condition_first": float(conditions[0]), "condition_first10": float(np.median(conditions[:10])),
            "condition_median": float(np.median(conditions)),
            "osqp_share": solved / max(control_steps, 1),
            "osqp_iterations_median": float(np.median(iterations)) if iterations else 0.0,
            "osqp_iterations_p95": float(np.percentile(iterations, 95)) if iterations else 0.0,
            "osqp_iterations_max": int(max(iterations, default=0))}


def _member_studies(horizon: int, member: int) -> list[dict]:
    return [study(name, horizon, member) for name in CASES]


def excitation_table(horizon: int = HORIZON, members: int = 1) -> str:
    """One row per case of CASES; with ``members`` > 1 every figure as median [min, max] over the ensemble."""
    runs = run_members(functools.partial(_member_studies, horizon), members)
    lines = [f"| excitation (MPC n_p = {horizon}, OSQP) | Σe²/N (m², all) | Σe²/N (m², control) | Σu²/N (m⁶/s²) | "
             "cond(G) first control sample | cond(G) median, first 10 | cond(G) median, all | samples needing OSQP | "
             "OSQP iterations median / p95 / max |", "|---|---|---|---|---|---|---|---|---|"]
    for index, name in enumerate(CASES):
        row = spreads([run[index] for run in runs])
        lines.append(f"| {name} | {format_value(row['e2'])} | {format_value(row['e2_control'])} | "
                     f"{format_value(row['u2'])} | {format_value(row['condition_first'], '.1e')} | "
                     f"{format_value(row['condition_first10'], '.1e')} | {format_value(row['condition_median'], '.1e')} | "
                     f"{format_value(row['osqp_share'], '.0%')} | {format_value(row['osqp_iterations_median'], '.0f')} / "
                     f"{format_value(row['osqp_iterations_p95'], '.0f')} / {format_value(row['osqp_iterations_max'], '.0f')} |")
    return "\n".join(lines)
