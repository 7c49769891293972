"""Golden figures: Table 2, each convention, and the constrained and previewed runs per backend.

``ddpc golden`` checks the current figures against ``tests/golden/figures.json``; ``ddpc golden --write``
regenerates that file from an ensemble when a change of the figures is intended (README, "Golden figures").

A closed-loop figure of this adaptive loop is one draw of a distribution (results/ensemble.py); one run
may fall anywhere in it, and the tails are long (of 64 runs, one lands past twice the range of 64 others).
So a figure is checked as the median of ``CHECK_MEMBERS`` members, against the range that such a median
spans when drawn from the file's ensemble (``check_low`` .. ``check_high``), widened by ``MARGIN`` of that
range and by at least ``FLOOR`` of the figure. Measured on 128 members (docs/control-quality.md): a median
of 8 fell outside a band built from 64 others, so widened, 2 times in 336 000 draws.

The min-LS figures are the exception: round-off does not move them (the same to 1e-11 under every
OpenBLAS kernel, and the same 7 digits on two CPUs of different kinds), so the unperturbed run is held to
``RELATIVE_TOLERANCE``, as every figure used to be. Changing a convention (error alignment, metric samples,
reference timing), the slack formulation, a backend or the estimator moves figures out of their bands
(tests/core/test_golden.py checks that each convention does).
"""

from __future__ import annotations

import dataclasses
import json
import statistics
from pathlib import Path

from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.loop.scenario import Scenario
from ddpc_experiment.results.conventions import CONVENTIONS, convention_variant
from ddpc_experiment.results.ensemble import perturbed, run_members, spreads
from ddpc_experiment.results.table2 import table2_rows

RELATIVE_TOLERANCE = 1e-6  # for the figures round-off does not move (min-LS's)
CHECK_MEMBERS = 8  # the ensemble a check takes: its median is what is compared
MARGIN = 0.5  # the band of a median is widened by this share of its width on each side
FLOOR = 1e-4  # and by at least this share of the figure (figures whose members nearly agree, e.g. max h3)
MEMBERS = 64  # the ensemble ``--write`` takes by default
_RESAMPLES = 2000  # medians of CHECK_MEMBERS drawn from the written ensemble, for each figure's band
FIELDS = ("u2", "e2", "e2_control", "h3_max")


def exact(path: str) -> bool:
    """Whether the figure at ``path`` ("table2.minls.e2", ...) is one round-off does not move: min-LS's."""
    return "minls" in path.split(".")


def _row_key(row) -> str:
    name = "minls" if row.controller == "minls" else f"mpc{row.np}"
    return name + ("_h3" if row.constrained else "")


def _figures(metrics) -> dict:
    return {name: getattr(metrics, name) for name in FIELDS}


def golden_figures(member: int = 0) -> dict:
    """Every figure the golden file holds, for ensemble member ``member`` (29 closed-loop runs, a few
    seconds); member 0 is the unperturbed run."""
    table = {_row_key(row): _figures(row) for row in table2_rows(perturbed(Scenario(), member))}
    conventions = {}
    for label, changes in CONVENTIONS.items():
        base = perturbed(convention_variant(changes), member)
        conventions[label] = {law: _figures(simulate(scenario_for(law, 20, base=base))[1]) for law in ("minls", "mpc")}
    runs = {}
    for backend in ("daqp", "osqp"):
        for constrained in (False, True):
            for preview in (False, True):
                scenario = scenario_for("mpc", 20, constrained, qp_backend=backend)
                scenario = dataclasses.replace(scenario, training_inside_duration=True, controller=dataclasses.replace(
                    scenario.controller, reference_preview=preview))
                key = f"{backend} {'h3 <= 0.3' if constrained else 'no bound'} {'preview' if preview else 'held'}"
                runs[key] = _figures(simulate(perturbed(scenario, member))[1])
    return {"table2": table, "conventions": conventions, "training_inside_duration": runs}


def golden_bands(members: int = MEMBERS, workers: int | None = None) -> dict:
    """What the golden file holds: every figure's ensemble over ``members`` members (``bands_of``)."""
    return bands_of(run_members(golden_figures, members, workers))


def bands_of(member_figures: list[dict]) -> dict:
    """The golden file's contents from the members' golden_figures (member 0 first): every figure as {run
    (member 0), median, min, max, check_low, check_high}; the last two bound the median of CHECK_MEMBERS
    members drawn from these."""
    import numpy as np

    rng = np.random.default_rng(0)

    def leaves(node):
        if isinstance(node, dict):
            return {key: leaves(value) for key, value in node.items()}
        values = np.asarray(node.values)
        take = min(CHECK_MEMBERS, values.size)
        medians = [float(np.median(rng.choice(values, take, replace=False))) for _ in range(_RESAMPLES)]
        return {"run": node.values[0], "median": node.median, "min": node.low, "max": node.high,
                "check_low": min(medians), "check_high": max(medians)}

    bands = leaves(spreads(member_figures))
    return {"members": len(member_figures), "check_members": CHECK_MEMBERS, "perturbation": "P_0 + k ulp",
            "figures": bands}


def check_values(members: list[dict]) -> dict:
    """The figures a check compares, from ``members`` (golden_figures of members 0, 1, ...): min-LS's of
    member 0, every other one the median over the members."""
    def walk(nodes, where):
        if isinstance(nodes[0], dict):
            return {key: walk([node[key] for node in nodes], f"{where}{key}.") for key in nodes[0]}
        return nodes[0] if exact(where[:-1]) else statistics.median(nodes)

    return walk(members, "")


def band_of(entry: dict, path: str) -> tuple[float, float]:
    """The interval the checked figure at ``path`` must lie in, from its golden ``entry``."""
    if exact(path):
        pad = RELATIVE_TOLERANCE * max(abs(entry["run"]), 1e-300)
        return entry["run"] - pad, entry["run"] + pad
    pad = max(MARGIN * (entry["check_high"] - entry["check_low"]), FLOOR * abs(entry["median"]))
    return entry["check_low"] - pad, entry["check_high"] + pad


def differences(current: dict, golden: dict) -> list[str]:
    """One line per figure of ``current`` (check_values) that is missing or outside its band in ``golden``
    (the file's contents)."""
    out = []

    def walk(now, then, where):
        if "run" in then and not isinstance(then["run"], dict):
            low, high = band_of(then, where[:-1])
            if not low <= now <= high:
                kind = "its value" if exact(where[:-1]) else \
                    f"the band of a median of {golden['check_members']} ({golden['members']} members)"
                out.append(f"{where[:-1]}: {now:.9e} now, outside {kind} [{low:.9e}, {high:.9e}]")
            return
        for key in sorted(set(now) | set(then)):
            if key not in now or key not in then:
                out.append(f"{where}{key}: {'missing now' if key not in now else 'not in the golden file'}")
            else:
                walk(now[key], then[key], f"{where}{key}.")

    walk(current, golden["figures"], "")
    return out


def write_golden(path: Path, members: int = MEMBERS, workers: int | None = None) -> dict:
    bands = golden_bands(members, workers)
    path.write_text(json.dumps(bands, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    return bands
