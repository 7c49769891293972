"""How much of Table 2 is round-off (``ddpc sensitivity``): Table 2's Σe²/N over a small ensemble."""

from __future__ import annotations

from ddpc_experiment.results.table2 import table2_ensemble


def roundoff_sensitivity(members: int = 6, horizons=(5, 20)) -> str:
    """Σe²/N over ``members`` ensemble members (P_0 moved by 0 ... members - 1 units in the last place):
    how much of Table 2 is round-off.

    The adaptive loop (P0 = 1e10 I, the Q1 - Q2 direction unexcited by (41))
    amplifies differences in the last digits; rows that differ by less than the
    spread shown here cannot be ranked.
    """
    lines = ["| controller | Σe²/N min | Σe²/N max | spread |", "|---|---|---|---|"]
    for row in table2_ensemble(members, horizons=horizons, include_constrained=False):
        name = "min-LS" if row.controller == "minls" else f"MPC n_p = {row.np}"
        lines.append(f"| {name} | {row.e2.low:.4e} | {row.e2.high:.4e} | {(row.e2.high - row.e2.low) / row.e2.low:.1%} |")
    return "\n".join(lines)
