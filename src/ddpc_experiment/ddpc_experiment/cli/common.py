"""What several commands share: the scenario from the command line, the metrics line, bags loaded."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[4]  # the repository (golden figures, docs), for the commands that need it
EXIT_INTRUDER = 3  # the run completed, but someone else wrote to its topics or two writers conflicted
PROG = ["ddpc"]  # the command's name in messages: ddpc, or ddpc.py from scripts/


def prog() -> str:
    return PROG[0]


BAG_ERRORS = (OSError, ValueError, KeyError)  # missing or unreadable bag or config, bad scenario, bad MCAP


def scenario_or_none(args, command: str):
    """The scenario of the command line, or None after printing what is wrong with it."""
    from ddpc_experiment.errors import ScenarioError

    try:
        return scenario_from_args(args)
    except ScenarioError as error:
        print(f"{prog()} {command}: {error}", file=sys.stderr)
        return None


def scenario_from_args(args):
    import dataclasses

    from ddpc_experiment.loop.paper import paper_h3_bound
    from ddpc_experiment.loop.scenario import Scenario
    from ddpc_experiment.loop.scenario_file import load_scenario

    scenario = load_scenario(args.config) if args.config else Scenario()
    ctl = scenario.controller
    changes = {}
    if args.controller:
        changes["law"] = args.controller
    if args.horizon is not None:
        changes["horizon"] = args.horizon
        changes["control_horizon"] = 0
    if args.control_horizon is not None:
        changes["control_horizon"] = args.control_horizon
    if args.qp_backend:
        changes["qp_backend"] = args.qp_backend
    if args.h3_max is not None:
        changes["soft_bounds"] = (paper_h3_bound(args.h3_max),)
    if args.no_h3_constraint:
        changes["soft_bounds"] = tuple(b for b in ctl.soft_bounds if b.output != 2)
    return dataclasses.replace(scenario, controller=dataclasses.replace(ctl, **changes))


def print_metrics(title, metrics, stream=None):
    print(f"{title}: Σu²/N = {metrics.u2:.6e} m⁶/s², Σe²/N = {metrics.e2:.6e} m² (control phase "
          f"{metrics.e2_control:.6e}), max h3 = {metrics.h3_max:.4f} m, h3 violation = {metrics.h3_violation:.4f} m, "
          f"N = {metrics.samples}", file=stream or sys.stdout)
    window = "" if metrics.input_travel_window is None else f" ({metrics.input_travel_window:.2f} in the window)"
    offsets = ", ".join(f"{1e3 * value:+.2f}" for value in metrics.final_offset)
    print(f"  input travel Σ|Δu| / input range = {metrics.input_travel:.2f} over the control phase{window}; "
          f"final offset L y_N - z_ref = [{offsets}] mm", file=stream or sys.stdout)


def load_runs(args):
    """Every bag of ``args.bags`` scored (report, plot); a bad bag or config is a one-line error."""
    from ddpc_experiment.bags.report import load_run

    runs = []
    for bag in args.bags:
        run = load_run(bag, args.config, args.namespace)
        if args.config and run.scenario_source == "bag":
            print(f"{bag}: the bag carries its own scenario; --config {args.config} is not used", file=sys.stderr)
        elif run.scenario_source != "bag":
            print(f"{bag}: no ddpc scenario in the bag: scenario {run.scenario_source}, "
                  "references from its reference topic", file=sys.stderr)
        if run.rejected:
            print(f"{bag}: {run.rejected} message(s) break the topic contract and were left out", file=sys.stderr)
        runs.append(run)
    return runs

