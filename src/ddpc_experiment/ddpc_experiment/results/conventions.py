"""How far each reading of the paper's open conventions moves Table 2 (``ddpc.py conventions``)."""

from __future__ import annotations

import dataclasses

from ddpc_experiment.loop.scenario import Scenario
from ddpc_experiment.results.table2 import table2_rows

CONVENTIONS = {
    "defaults": {},
    "x0 = ones": {"initial_weights": "ones"},
    "x0 = zeros": {"initial_weights": "zeros"},
    "training inside the 1500 s": {"training_inside_duration": True},
    "metrics over control samples only": {"metric_samples": "control"},
    "e_i at sample i": {"error_alignment": "same"},
    "reference z_ref(t_k), not t_k+1": {"reference_timing": "current"},
}


def convention_variant(changes: dict) -> Scenario:
    scenario = Scenario()
    estimator_keys = {"initial_weights"}
    controller_keys = {"reference_timing"}
    est = {k: v for k, v in changes.items() if k in estimator_keys}
    ctl = {k: v for k, v in changes.items() if k in controller_keys}
    top = {k: v for k, v in changes.items() if k not in estimator_keys | controller_keys}
    return dataclasses.replace(
        scenario, estimator=dataclasses.replace(scenario.estimator, **est),
        controller=dataclasses.replace(scenario.controller, **ctl), **top,
    )


def convention_table(horizons=(20,)) -> str:
    """How far each alternative reading moves the ratios to Table 2 (min-LS and MPC)."""
    lines = ["| convention | min-LS u² ratio | min-LS e² ratio | "
             + " | ".join(f"MPC{h} u² ratio | MPC{h} e² ratio" for h in horizons) + " |",
             "|---|---|---|" + "---|---|" * len(horizons)]
    for label, changes in CONVENTIONS.items():
        rows = table2_rows(convention_variant(changes), horizons=horizons, include_constrained=False)
        cells = " | ".join(f"{r.u2 / r.paper_u2:.3f} | {r.e2 / r.paper_e2:.3f}" for r in rows)
        lines.append(f"| {label} | {cells} |")
    return "\n".join(lines)
