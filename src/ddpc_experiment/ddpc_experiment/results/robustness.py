"""Each scenario event against the nominal run, for min-LS, PC and PC with preview (``ddpc.py robustness``).

The events are the plant's (ddpc_plant/events.py), on the paper scenario (training first, as Table 2);
event times are times of the run, s. Σe²/N is computed from the plant's own levels (``Trajectory.as_true``):
with noise or a biased sensor the measured error is not the error the process sees.
"""

from __future__ import annotations

import dataclasses
import functools

from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.metrics import compute_metrics
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.loop.scenario import Scenario
from ddpc_experiment.results.ensemble import Spread, format_value, perturbed, run_members
from ddpc_plant.events import events_from_dicts

EVENTS = {
    "nominal": [],
    "noise σ = 1 mm on every level (seed 0)": [{"kind": "noise", "at": 105.0, "sigma": [1e-3, 1e-3, 1e-3]}],
    "valve: γ1 × 0.7 from 800 s": [{"kind": "parameter", "at": 800.0, "name": "gamma_1", "factor": 0.7}],
    "leak from tank 1, 5e-6 m² from 600 s": [{"kind": "leak", "at": 600.0, "tank": 0, "area": 5e-6}],
    "h2 sensor +5 mm from 600 s": [{"kind": "bias", "at": 600.0, "offset": [0.0, 0.005, 0.0]}],
    "pump 1 stuck 900-1100 s": [{"kind": "stuck", "at": 900.0, "until": 1100.0, "input": 0}],
}
LAWS = {"min-LS": ("minls", False), "PC n_p = 20": ("mpc", False), "PC n_p = 20, preview": ("mpc", True)}


def robustness_rows(base: Scenario | None = None) -> dict[str, dict[str, tuple[float, float]]]:
    """{event: {law: (Σe²/N of the true levels, max h3)}}."""
    out = {}
    for label, items in EVENTS.items():
        out[label] = {}
        for name, (law, preview) in LAWS.items():
            scenario = scenario_for(law, 20, base=base)
            scenario = dataclasses.replace(scenario, events=events_from_dicts(items), controller=dataclasses.replace(
                scenario.controller, reference_preview=preview))
            trajectory, _ = simulate(scenario)
            metrics = compute_metrics(trajectory.as_true(), scenario)
            out[label][name] = (metrics.e2, metrics.h3_max)
    return out


def _member_rows(base: Scenario | None, member: int):
    return robustness_rows(perturbed(base or Scenario(), member))


def robustness_table(base: Scenario | None = None, members: int = 1) -> str:
    """One row per event; with ``members`` > 1 each Σe²/N (and its ratio to the nominal run's, member by
    member) as median [min, max] over the ensemble."""
    runs = run_members(functools.partial(_member_rows, base), members)
    lines = ["| event | " + " | ".join(f"{name}: Σe²/N (× nominal)" for name in LAWS) + " |",
             "|---|" + "---|" * len(LAWS)]
    for label in EVENTS:
        cells = []
        for name in LAWS:
            e2 = Spread(tuple(run[label][name][0] for run in runs))
            ratio = Spread(tuple(run[label][name][0] / run["nominal"][name][0] for run in runs))
            cells.append(f"{format_value(e2)} ({format_value(ratio, '.2f')})")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
