"""How far each reading of the paper's open conventions moves Table 2 (``ddpc.py conventions``)."""

from __future__ import annotations

import dataclasses

from ddpc_experiment.loop.scenario import Scenario
from ddpc_experiment.results.ensemble import Spread, format_value
from ddpc_experiment.results.table2 import table2_ensemble, table2_rows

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


def convention_table(horizons=(20,), members: int = 1) -> str:
    """How far each alternative reading moves the ratios to Table 2 (min-LS and MPC); with ``members`` > 1
    each ratio as median [min, max] over the ensemble."""
    def ratio(ours, paper):
        if members == 1:
            return f"{ours / paper:.3f}"
        return format_value(Spread(tuple(value / paper for value in ours.values)), ".3f")

    lines = ["| convention | min-LS u² ratio | min-LS e² ratio | "
             + " | ".join(f"MPC{h} u² ratio | MPC{h} e² ratio" for h in horizons) + " |",
             "|---|---|---|" + "---|---|" * len(horizons)]
    for label, changes in CONVENTIONS.items():
        variant = convention_variant(changes)
        rows = table2_rows(variant, horizons=horizons, include_constrained=False) if members == 1 else \
            table2_ensemble(members, variant, horizons=horizons, include_constrained=False)
        cells = " | ".join(f"{ratio(r.u2, r.paper_u2)} | {ratio(r.e2, r.paper_e2)}" for r in rows)
        lines.append(f"| {label} | {cells} |")
    return "\n".join(lines)
