"""Golden figures: Table 2, each convention, and the constrained and previewed runs per backend.

``ddpc.py golden`` compares the current figures with ``tests/golden/figures.json``;
``ddpc.py golden --write`` regenerates that file when a change of the figures is intended
(README, "Golden figures"). The test suite fails on any figure that moved by more than
``RELATIVE_TOLERANCE``: a change of a convention (error alignment, metric samples,
reference timing), of the slack formulation or of a backend shows up there.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.results.conventions import CONVENTIONS, convention_variant
from ddpc_experiment.results.table2 import table2_rows

RELATIVE_TOLERANCE = 1e-6  # the runs are deterministic on one platform; round-off moves them by 1e-13 or so
FIELDS = ("u2", "e2", "e2_control", "h3_max")


def _row_key(row) -> str:
    name = "minls" if row.controller == "minls" else f"mpc{row.np}"
    return name + ("_h3" if row.constrained else "")


def _figures(metrics) -> dict:
    return {name: getattr(metrics, name) for name in FIELDS}


def golden_figures() -> dict:
    """Every figure the golden file holds, computed now (29 closed-loop runs, a few seconds)."""
    table = {_row_key(row): _figures(row) for row in table2_rows()}
    conventions = {}
    for label, changes in CONVENTIONS.items():
        base = convention_variant(changes)
        conventions[label] = {law: _figures(simulate(scenario_for(law, 20, base=base))[1]) for law in ("minls", "mpc")}
    runs = {}
    for backend in ("daqp", "osqp"):
        for constrained in (False, True):
            for preview in (False, True):
                scenario = scenario_for("mpc", 20, constrained, qp_backend=backend)
                scenario = dataclasses.replace(scenario, training_inside_duration=True, controller=dataclasses.replace(
                    scenario.controller, reference_preview=preview))
                key = f"{backend} {'h3 <= 0.3' if constrained else 'no bound'} {'preview' if preview else 'held'}"
                runs[key] = _figures(simulate(scenario)[1])
    return {"table2": table, "conventions": conventions, "training_inside_duration": runs}


def differences(current: dict, golden: dict, tolerance: float = RELATIVE_TOLERANCE) -> list[str]:
    """One line per figure that is missing or moved by more than ``tolerance`` (relative)."""
    out = []

    def walk(now, then, where):
        if isinstance(then, dict):
            for key in sorted(set(now) | set(then)):
                if key not in now or key not in then:
                    out.append(f"{where}{key}: {'missing now' if key not in now else 'not in the golden file'}")
                else:
                    walk(now[key], then[key], f"{where}{key}.")
        elif abs(now - then) > tolerance * max(abs(then), 1e-300):
            out.append(f"{where[:-1]}: {now:.9e} now, {then:.9e} golden ({(now - then) / then:+.2e})")

    walk(current, golden, "")
    return out


def write_golden(path: Path) -> dict:
    figures = golden_figures()
    path.write_text(json.dumps(figures, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    return figures
