"""Table 2 of the paper, reproduced, and how far each open convention moves it."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ddpc_common.settings import default_of
from ddpc_controller.controller import ControllerSettings
from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.loop.scenario import Scenario

# Table 2: (controller, n_p) -> (Sigma u^2 / N, Sigma e^2 / N)
PAPER_TABLE2 = {
    ("minls", None): (2.810578e-9, 3.472702e-3),
    ("mpc", 5): (2.731188e-9, 3.465359e-3),
    ("mpc", 10): (2.731148e-9, 3.465435e-3),
    ("mpc", 15): (2.732690e-9, 3.462436e-3),
    ("mpc", 20): (2.737842e-9, 3.454841e-3),
    ("mpc", 25): (2.738486e-9, 3.458818e-3),
}


@dataclass
class Table2Row:
    controller: str
    np: int | None
    nc: int | None
    constrained: bool
    u2: float
    e2: float
    h3_max: float
    paper_u2: float | None
    paper_e2: float | None
    e2_control: float = 0.0  # the control phase's share of e2 (Metrics.e2_control)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def table2_rows(base: Scenario | None = None, horizons=(5, 10, 15, 20, 25), qp_backend: str = default_of(ControllerSettings, "qp_backend"),
                include_constrained: bool = True):
    """min-LS, MPC for each horizon (n_c = n_p - 1), and MPC n_p = 20 with h3 <= 0.3 m."""
    cases = [("minls", None, False)] + [("mpc", h, False) for h in horizons]
    if include_constrained:
        cases.append(("mpc", 20, True))
    rows = []
    for law, horizon, constrained in cases:
        _, metrics = simulate(scenario_for(law, horizon, constrained, base, qp_backend))
        paper = PAPER_TABLE2.get((law, horizon)) if not constrained else None
        rows.append(Table2Row(
            controller=law, np=horizon, nc=None if horizon is None else horizon - 1, constrained=constrained,
            u2=metrics.u2, e2=metrics.e2, h3_max=metrics.h3_max,
            paper_u2=paper[0] if paper else None, paper_e2=paper[1] if paper else None, e2_control=metrics.e2_control,
        ))
    return rows


def format_table(rows) -> str:
    """Markdown table, ours beside the paper's with the ratio."""
    lines = [
        "| controller | n_p | n_c | h3 <= 0.3 m | Σu²/N | paper | ratio | Σe²/N | paper | ratio | max h3 (m) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        name = "min-LS" if row.controller == "minls" else "MPC"

        def ratio(ours, paper):
            return f"{ours / paper:.3f}" if paper else "–"

        lines.append(
            f"| {name} | {row.np or '–'} | {row.nc or '–'} | {'yes' if row.constrained else 'no'} "
            f"| {row.u2:.6e} | {row.paper_u2 or 0:.6e} | {ratio(row.u2, row.paper_u2)} "
            f"| {row.e2:.6e} | {row.paper_e2 or 0:.6e} | {ratio(row.e2, row.paper_e2)} | {row.h3_max:.4f} |"
        )
    return "\n".join(lines).replace("| 0.000000e+00 |", "| – |")
