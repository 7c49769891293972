"""How much of Table 2 is round-off (``ddpc.py sensitivity``)."""

from __future__ import annotations

import dataclasses

from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.paper import scenario_for


def roundoff_sensitivity(perturbations=(0.0, 1e-12, 2e-12, 3e-12, 4e-12, 5e-12), horizons=(5, 20)) -> str:
    """Sigma e^2 / N when h1(0) is moved by a picometre: how much of Table 2 is round-off.

    The adaptive loop (P0 = 1e10 I, the Q1 - Q2 direction unexcited by (41))
    amplifies differences in the last digits; rows that differ by less than the
    spread shown here cannot be ranked.
    """
    lines = ["| controller | Σe²/N min | Σe²/N max | spread |", "|---|---|---|---|"]
    for law, horizon in [("minls", None)] + [("mpc", h) for h in horizons]:
        values = []
        for delta in perturbations:
            scenario = scenario_for(law, horizon)
            scenario = dataclasses.replace(scenario, initial_levels=(delta, 0.0, 0.0))
            values.append(simulate(scenario)[1].e2)
        name = "min-LS" if law == "minls" else f"MPC n_p = {horizon}"
        lines.append(f"| {name} | {min(values):.4e} | {max(values):.4e} | {(max(values) - min(values)) / min(values):.1%} |")
    return "\n".join(lines)
