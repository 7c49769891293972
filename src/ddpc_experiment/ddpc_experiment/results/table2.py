"""Table 2 of the paper, reproduced, and how far each open convention moves it.

One run of each row is one draw of a distribution (results/ensemble.py); ``table2_ensemble`` runs N
members and gives each figure as a :class:`~ddpc_experiment.results.ensemble.Spread`.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

from ddpc_common.settings import default_of
from ddpc_controller.controller import ControllerSettings
from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.loop.scenario import Scenario
from ddpc_experiment.results.ensemble import format_value, perturbed, run_members, spreads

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
    """One row; in an ensemble (``table2_ensemble``) the figures u2, e2, h3_max and e2_control are Spreads."""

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


def _member_rows(base: Scenario | None, horizons, qp_backend: str, include_constrained: bool, member: int):
    return table2_rows(perturbed(base or Scenario(), member), horizons, qp_backend, include_constrained)


def table2_ensemble(members: int, base: Scenario | None = None, horizons=(5, 10, 15, 20, 25),
                    qp_backend: str = default_of(ControllerSettings, "qp_backend"), include_constrained: bool = True,
                    workers: int | None = None) -> list[Table2Row]:
    """``table2_rows`` over an ensemble of ``members`` (member k: P_0 moved by k units in the last place), the figures as Spreads."""
    runs = run_members(functools.partial(_member_rows, base, horizons, qp_backend, include_constrained), members,
                       workers)
    rows = []
    for index, row in enumerate(runs[0]):
        figures = spreads([{name: getattr(run[index], name) for name in ("u2", "e2", "h3_max", "e2_control")}
                           for run in runs])
        rows.append(dataclasses.replace(row, **figures))
    return rows


def _ratio(ours, paper) -> str:
    """ours / paper: the median's, and the range's where ``ours`` is a Spread."""
    if not paper:
        return "–"
    if hasattr(ours, "median"):
        if ours.low == ours.high:
            return f"{ours.median / paper:.3f}"
        return f"{ours.median / paper:.3f} [{ours.low / paper:.3f}, {ours.high / paper:.3f}]"
    return f"{ours / paper:.3f}"


def format_table(rows) -> str:
    """Markdown table, ours beside the paper's with the ratio; ensemble figures as median [min, max]."""
    lines = [
        "| controller | n_p | n_c | h3 <= 0.3 m | Σu²/N | paper | ratio | Σe²/N | paper | ratio | max h3 (m) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        name = "min-LS" if row.controller == "minls" else "MPC"
        paper_u2 = f"{row.paper_u2:.6e}" if row.paper_u2 else "–"
        paper_e2 = f"{row.paper_e2:.6e}" if row.paper_e2 else "–"
        lines.append(
            f"| {name} | {row.np or '–'} | {row.nc or '–'} | {'yes' if row.constrained else 'no'} "
            f"| {format_value(row.u2)} | {paper_u2} | {_ratio(row.u2, row.paper_u2)} "
            f"| {format_value(row.e2)} | {paper_e2} | {_ratio(row.e2, row.paper_e2)} | {format_value(row.h3_max, '.4f')} |"
        )
    return "\n".join(lines)
