"""Runs through the node stack and their bags: run, demo, report, plot, record, recover."""

from __future__ import annotations

import sys
from pathlib import Path

from ddpc_experiment.cli.common import (
    EXIT_INTRUDER,
    load_runs,
    print_metrics,
    prog,
    scenario_from_args,
)


def cmd_run(args) -> int:
    import time as _time

    from ddpc_experiment.bags.report import describe
    from ddpc_experiment.errors import RunError, ScenarioError
    from ddpc_experiment.stack.orchestrator import run_scenario

    try:
        scenario = scenario_from_args(args)
    except (ScenarioError, ValueError) as error:
        print(f"{prog()} run: {error}", file=sys.stderr)
        return 2
    bag = args.bag or str(Path("out") / "bags" / _time.strftime("run-%Y%m%d-%H%M%S"))
    try:
        result = run_scenario(scenario, bag, namespace=args.namespace, mode=args.mode, rate=args.rate,
                              label=describe(scenario), timeout=args.timeout)
    except KeyboardInterrupt:
        print(f"interrupted: every node stopped, the bag so far is closed in {bag}", file=sys.stderr)
        return 130
    except (RunError, FileExistsError) as error:
        print(f"{prog()} run failed: {error}", file=sys.stderr)
        return 1
    print_metrics(describe(scenario), result.metrics)
    late = f", {result.late_samples} late samples held by the plant" if args.mode == "realtime" else ""
    print(f"bag: {result.bag} ({result.wall_time:.1f} s wall{late})")
    for line in result.incidents:
        print(f"  {line}")
    if result.failed:
        for line in _logged_errors(Path(result.bag)):
            print(f"  {line}", file=sys.stderr)
        print(f"{prog()} run failed: someone other than the run's nodes wrote to its topics, or two writers "
              f"conflicted (see above and the node logs in {result.bag})", file=sys.stderr)
        return EXIT_INTRUDER
    return 0


def _logged_errors(log_dir: Path, limit: int = 20) -> list[str]:
    """The first ``limit`` ERROR lines of the node logs in ``log_dir``: who the unexpected writer was."""
    lines = []
    for log in sorted(log_dir.glob("*.log")):
        lines += [f"{log.stem}: {line}" for line in log.read_text(encoding="utf-8", errors="replace").splitlines()
                  if line.startswith("[ERROR]")]
    return lines[:limit]


def cmd_report(args) -> int:
    from ddpc_experiment.bags.incidents import guard_report
    from ddpc_experiment.bags.report import describe
    from ddpc_experiment.loop.metrics import compute_metrics

    for bag, run in zip(args.bags, load_runs(args)):
        metrics = run.metrics if args.travel_window is None else compute_metrics(
            run.trajectory, run.scenario, travel_window=tuple(args.travel_window))
        print_metrics(f"{bag} [{describe(run.scenario)}]", metrics)
        print(f"  {run.scenario.samples} samples ({run.scenario.samples * run.scenario.sample_time:g} s); "
              + "; ".join(run.facts.notes()))
        for line in guard_report(run.store, run.scenario.dims.outputs, run.scenario.dims.inputs)[0]:
            print(f"  {line}")
        for line in run.change_lines():
            print(f"  parameter change: {line}")
    return 0


def _plot(bags, runs, out_dir):
    """One figure of every run: each measured output with its reference and soft bounds, each input with its
    bounds, legends and title from what the bags hold (the paper's Figures 2 and 3 are `demo`'s)."""

    from ddpc_experiment.bags.report import describe
    from ddpc_experiment.figures import runs_figure

    Path(out_dir).mkdir(parents=True, exist_ok=True)
    labelled = [(f"{Path(bag).name}: {describe(run.scenario)}", run.scenario, run.trajectory)
                for bag, run in zip(bags, runs)]
    changes = [[(t, ", ".join(f"{n}={v}" for n, v in values.items())) for t, _, _, values in run.changes]
               for run in runs]
    return [runs_figure(labelled, str(Path(out_dir) / "runs.png"), changes)]


def _paper_figures(runs, out_dir):
    """The paper's Figure 2 (the unconstrained runs overlaid) and Figure 3 (the MPC runs, with the h3 bound)."""

    from ddpc_experiment.bags.report import describe
    from ddpc_experiment.figures import figure2, figure3

    runs = [(describe(run.scenario), run.scenario, run.trajectory) for run in runs]
    written = [figure2([(label, t) for label, s, t in runs if not s.controller.soft_bounds],
                       str(Path(out_dir) / "figure2.png"))]
    pcs = [(label, s, t) for label, s, t in runs if s.controller.law == "mpc"]
    bounds = [b.upper for _, s, _ in pcs for b in s.controller.soft_bounds if b.output == 2 and b.has_upper]
    written.append(figure3([(label, t) for label, _, t in pcs], min(bounds), str(Path(out_dir) / "figure3.png")))
    return written


def cmd_plot(args) -> int:
    written = _plot(args.bags, load_runs(args), args.out)
    for path in written:
        print(f"figure: {path}")
    return 0


def cmd_demo(args) -> int:
    import shutil

    from ddpc_experiment.bags.report import describe, load_run
    from ddpc_experiment.errors import RunError
    from ddpc_experiment.loop.paper import scenario_for
    from ddpc_experiment.results.table2 import format_table, table2_rows
    from ddpc_experiment.stack.orchestrator import run_scenario

    out = Path(args.out)
    bags = out / "bags"
    runs = [("minls", scenario_for("minls")), ("pc20", scenario_for("mpc", 20)),
            ("pc20_h3", scenario_for("mpc", 20, constrained=True))]
    lines = ["# ddpc demo: the paper experiment through the node stack", "",
             "| run | Σu²/N (live) | Σe²/N (live) | max h3 (m) | Σu²/N (from bag) | Σe²/N (from bag) | wall (s) |",
             "|---|---|---|---|---|---|---|"]
    loaded = []  # each bag read back once, for the table and the figures
    for name, scenario in runs:
        shutil.rmtree(bags / name, ignore_errors=True)
        try:
            result = run_scenario(scenario, str(bags / name), label=describe(scenario))
        except RunError as error:
            print(f"demo: {name} failed: {error}", file=sys.stderr)
            return 1
        loaded.append(load_run(bags / name))
        replay = loaded[-1].metrics
        print_metrics(describe(scenario), result.metrics)
        if result.failed:
            print(f"demo: {name}: intruder or conflict seen: " + "; ".join(result.incidents), file=sys.stderr)
            return EXIT_INTRUDER
        lines.append(f"| {describe(scenario)} | {result.metrics.u2:.6e} | {result.metrics.e2:.6e} | "
                     f"{result.metrics.h3_max:.4f} | {replay.u2:.6e} | {replay.e2:.6e} | {result.wall_time:.1f} |")
    figures = _paper_figures(loaded, out)
    lines += ["", "## Table 2 (in-process core, every horizon) beside the paper", "",
              "One run of each row (member 0): another machine may draw figures a few % apart; "
              "`ddpc table2 --ensemble 32` gives each as median [min, max] (README, \"Results: Table 2\").", "",
              format_table(table2_rows())]
    (out / "table2.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines[-10:]))
    print(f"\nbags: {bags}/{{minls,pc20,pc20_h3}}\nfigures: {', '.join(figures)}\ntable: {out / 'table2.md'}")
    return 0


def cmd_record(args) -> int:
    """A standalone recorder: SIGTERM and Ctrl-C close the bag cleanly."""
    import signal

    from ddpc_common.ros import NodeExecutor, init
    from ddpc_experiment.bags.bag import BagWriter
    from ddpc_experiment.bags.recorder import RecorderNode
    from ddpc_experiment.loop.scenario_file import load_scenario, scenario_to_yaml

    def stop(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    scenario_yaml = scenario_to_yaml(load_scenario(args.config)) if args.config else ""
    try:
        bag = BagWriter(args.bag, args.namespace, scenario_yaml)
    except FileExistsError as error:
        print(f"{prog()} record: {error}", file=sys.stderr)
        return 1
    init(own_signals=True)  # SIGINT and SIGTERM stop the loop below, with the context still valid for the drain
    executor = NodeExecutor()
    plant = {"levels": args.levels_writers, "plant/diagnostics": args.levels_writers} if args.levels_writers else None
    recorder = RecorderNode(None, args.namespace, args.samples, bag, writers=plant)
    executor.add_node(recorder)
    print(f"recording into {args.bag}", flush=True)
    try:
        while not (args.samples and recorder.complete()):
            executor.spin_once(0.1)
    except KeyboardInterrupt:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # one stop is enough: finish the bag
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        recorder.drain(executor)  # what the readers already hold belongs in the bag
    finally:
        bag.close()
    print(f"bag closed: {sum(bag.counts.values())} messages in {args.bag}", flush=True)
    return 0


def cmd_recover(args) -> int:
    from ddpc_experiment.bags.bag import recover_bag

    target = args.out or str(args.bag).rstrip("/") + "-recovered"
    try:
        count = recover_bag(args.bag, target)
    except (FileNotFoundError, FileExistsError) as error:
        print(f"{prog()} recover: {error}", file=sys.stderr)
        return 1
    print(f"recovered {count} messages into {target} (the chunk being written when the recorder died is lost)")
    return 0

