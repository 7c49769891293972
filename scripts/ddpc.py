#!/usr/bin/env python3
"""ddpc command line: reproduce the paper's results.

    ddpc.py table2 [--json] [--qp-backend osqp|daqp]   Table 2 beside the paper's values
    ddpc.py conventions                                  how each open convention moves Table 2
    ddpc.py sensitivity                                  how much of Table 2 is round-off
    ddpc.py golden [--write]                             the golden figures (tests/golden/figures.json)
    ddpc.py robustness                                   scenario events against the nominal run
    ddpc.py compare [--config FILE] [--h3-max M]         the paper's laws beside CFDL-MFAC and DeePC, one figure
    ddpc.py fleet --loops N [--workers W] [--duration S] many namespaced loops in realtime, a table per loop
    ddpc.py excitation [--np N]                          the paper's MPC under each training excitation
    ddpc.py echo TOPIC [--namespace NS] [--count N]      print a ddpc topic (no ROS 2 needed)
    ddpc.py run [--controller minls|mpc] [--np N] ...    the experiment through the node stack, into a bag
    ddpc.py report BAG                                    metrics recomputed from a bag alone
    ddpc.py plot BAG [BAG ...] [--out DIR]                Figures 2 and 3 from bags
    ddpc.py demo [--out DIR]                              min-LS, MPC 20, MPC 20 with h3 <= 0.3 m: bags, figures, table
    ddpc.py record BAG [--namespace NS] [--samples N]     record every ddpc topic until N samples, Ctrl-C or SIGTERM
    ddpc.py recover BAG [--out DIR]                       rebuild a complete bag from what a killed recorder left
    ddpc.py bench [--quick] [--out FILE]                  benchmarks: estimator, control cycle, stack, memory, DDS
    ddpc.py setpoint V [V ...] [--from-sample K]         new references on the setpoint topic (no ROS 2 needed)
    ddpc.py docs                                          regenerate docs/interfaces.md's topic table, docs/parameters.md

Exit status: 0 done, 1 failed (message on stderr), 2 bad arguments or scenario,
3 (run, demo) the run completed but an intruder or a conflict was seen, 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXIT_INTRUDER = 3  # the run completed, but someone else wrote to its topics or two writers conflicted


def cmd_table2(args) -> int:
    from ddpc_experiment.results.table2 import format_table, table2_rows

    rows = table2_rows(qp_backend=args.qp_backend)
    if args.json:
        print(json.dumps([row.as_dict() for row in rows], indent=2))
    else:
        print(f"Table 2 (QP backend: {args.qp_backend}); last row: MPC n_p = 20 with h3 <= 0.3 m (eq. 44)\n")
        print(format_table(rows))
    return 0


def cmd_golden(args) -> int:
    from ddpc_experiment.results import golden

    path = Path(args.file)
    if args.write:
        golden.write_golden(path)
        print(f"written: {path}")
        return 0
    moved = golden.differences(golden.golden_figures(), json.loads(path.read_text(encoding="utf-8")))
    for line in moved:
        print(line)
    print(f"{len(moved)} figures differ from {path}" if moved else f"every figure equals {path}")
    return 1 if moved else 0


def _scenario_or_none(args, command: str):
    """The scenario of the command line, or None after printing what is wrong with it."""
    from ddpc_experiment.errors import ScenarioError

    try:
        return _scenario_from_args(args)
    except ScenarioError as error:
        print(f"ddpc.py {command}: {error}", file=sys.stderr)
        return None


def cmd_compare(args) -> int:
    import dataclasses

    from ddpc_experiment.results import compare

    scenario = _scenario_or_none(args, "compare")
    if scenario is None:
        return 2
    scenario = dataclasses.replace(scenario, training_inside=not args.training_first)
    if args.search_mfac:
        best, ranked = compare.mfac_search(scenario)
        print("CFDL-MFAC grid search (Σe²/N, best ten):")
        for e2, tuning in ranked[:10]:
            print(f"  {e2:.4e}  rho={tuning.rho:g} lam={tuning.lam:g} eta={tuning.eta:g} mu={tuning.mu:g}")
        mfac = best
    else:
        mfac = None
    rows, notes = compare.compare_rows(scenario, tuple(args.deepc_samples), args.deepc_seed, mfac)
    bound = next((b for b in scenario.controller.soft_bounds if b.upper is not None), None)
    bounded = f"h{bound.output + 1} (bound {bound.upper:g})" if bound else "h3" if scenario.dims.outputs == 3 else \
        f"h{min(2, scenario.dims.outputs - 1) + 1}"
    name = Path(args.config).stem if args.config else "paper"
    convention = "training first, as Table 2" if args.training_first else "training inside the run, every sample"
    print(f"{name}{' with ' + bounded if bound else ''}: {convention}; QP backend {scenario.controller.qp_backend}\n")
    print(compare.format_rows(rows, bounded))
    for note in notes:
        print(f"\nnote: {note}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    figure = out / f"compare-{name}{'-bound' if bound else ''}.png"
    compare.plot_rows(rows, figure, [f"h{i + 1} (m)" for i in range(scenario.dims.outputs)],
                      scenario.controller.soft_bounds)
    print(f"\nfigure: {figure}")
    return 0


def cmd_fleet(args) -> int:
    from ddpc_experiment.stack import fleet

    scenario = _scenario_or_none(args, "fleet")
    if scenario is None:
        return 2
    if args.loops < 1 or args.workers < 1 or args.duration <= 0 or args.rate <= 0:
        print("ddpc.py fleet: --loops and --workers must be >= 1, --duration and --rate > 0", file=sys.stderr)
        return 2
    record = range(args.loops) if args.record == "all" else range(min(int(args.record), args.loops))
    print(f"fleet: {args.loops} loops ({scenario.controller.law}"
          f"{' n_p = ' + str(scenario.controller.horizon) if scenario.controller.law == 'mpc' else ''}), "
          f"{args.workers} worker(s) per node kind, realtime x{args.rate:g}, {args.duration:g} s, "
          f"recording {len(record)} loop(s) into {args.out}", flush=True)
    import shlex

    result = fleet.run_fleet(scenario, args.loops, args.out, args.workers, args.rate, args.duration, record,
                             report=lambda line: print(line, flush=True),
                             prefixes={kind: shlex.split(getattr(args, f"{kind}_prefix") or "") for kind in fleet.KINDS})
    print()
    print(fleet.format_result(result))
    if args.json:
        Path(args.json).write_text(json.dumps({"samples": result.samples, "loops": [
            {"namespace": s.namespace, "samples": s.samples, "late": s.late, "late_samples": s.late_samples,
             "p99_latency_s": s.p99_latency, "latencies_s": s.latencies, "fallbacks": s.fallbacks,
             "watchdog": s.watchdog, "watchdog_samples": s.watchdog_samples, "resets": s.resets, "e2": s.e2,
             "failed": s.failed} for s in result.stats]}, indent=1), encoding="utf-8")
    failed = [s for s in result.stats if s.failed]
    return 1 if failed else 0


def cmd_robustness(args) -> int:
    from ddpc_experiment.results.robustness import robustness_table

    print("Each scenario event against the nominal run (paper scenario, Σe²/N of the plant's own levels):\n")
    print(robustness_table())
    return 0


def cmd_excitation(args) -> int:
    from ddpc_experiment.results.excitation import excitation_table

    print(excitation_table(args.np))
    return 0


def cmd_sensitivity(args) -> int:
    from ddpc_experiment.results.sensitivity import roundoff_sensitivity

    print("Σe²/N with h1(0) moved by 0 ... 5 pm (1e-12 m), six runs each:\n")
    print(roundoff_sensitivity())
    return 0


def cmd_conventions(args) -> int:
    from ddpc_experiment.results.conventions import convention_table

    print("Ratio to Table 2 under each reading of the paper's open conventions (one change at a time):\n")
    print(convention_table())
    return 0


def cmd_echo(args) -> int:
    """Like `ros2 topic echo`, on the current runtime (loopback by default)."""
    from ddpc_common import contract, runtime
    from ddpc_common.node_base import ContextNode

    specs = {spec.name: spec for spec in contract.ALL_TOPICS}
    if args.topic.strip("/") not in specs:
        print(f"unknown topic {args.topic!r}: valid topics are {sorted(specs)}", file=sys.stderr)
        return 2
    spec = specs[args.topic.strip("/")]
    context = runtime.node_context("ddpc_echo", args.namespace)
    seen = [0]

    def show(dims, data_offset, data):
        labels = " x ".join(f"{label}:{size}" for label, size, _ in dims)
        print(f"sample {int(data[0])}  t = {data[1]:g} s  [{labels}]  {list(data[data_offset:])}", flush=True)
        seen[0] += 1
        if args.count and seen[0] >= args.count:
            context.done = True

    context.subscription(spec, show)
    runtime.executor(ContextNode(context)).spin_until_interrupted()  # --count reached, or Ctrl-C
    return 0


def cmd_setpoint(args) -> int:
    """Like `ros2 topic pub --once setpoint`: new references from sample --from-sample on."""
    import time as _time

    from ddpc_common import contract, runtime
    from ddpc_common.node_base import ContextNode

    context = runtime.node_context("ddpc_setpoint", args.namespace)
    publish = context.publisher(contract.SETPOINT)
    executor = runtime.executor(ContextNode(context))
    deadline = _time.monotonic() + args.wait
    while context.subscriber_count(contract.SETPOINT) < 1:
        if _time.monotonic() > deadline:
            print(f"ddpc.py setpoint: no reader of {args.namespace or ''}/setpoint within {args.wait:g} s "
                  "(is the controller running, on this domain?)", file=sys.stderr)
            executor.shutdown()
            return 1
        executor.spin_once(0.05)
    publish(args.from_sample, 0.0, args.values)
    context.shutdown()  # once every reader acknowledged it
    executor.shutdown()
    print(f"setpoint {args.values} from sample {args.from_sample} sent")
    return 0


def _scenario_from_args(args):
    import dataclasses

    from ddpc_experiment.loop.scenario import Scenario
    from ddpc_experiment.loop.scenario_file import load_scenario
    from ddpc_experiment.results.table2 import paper_h3_bound

    scenario = load_scenario(args.config) if args.config else Scenario()
    ctl = scenario.controller
    changes = {}
    if args.controller:
        changes["law"] = args.controller
    if args.np is not None:
        changes["horizon"] = args.np
        changes["control_horizon"] = None
    if args.nc is not None:
        changes["control_horizon"] = args.nc
    if args.qp_backend:
        changes["qp_backend"] = args.qp_backend
    if args.h3_max is not None:
        changes["soft_bounds"] = (paper_h3_bound(args.h3_max),)
    if args.no_h3_constraint:
        changes["soft_bounds"] = tuple(b for b in ctl.soft_bounds if b.output != 2)
    return dataclasses.replace(scenario, controller=dataclasses.replace(ctl, **changes))


def _print_metrics(title, metrics, stream=None):
    print(f"{title}: Σu²/N = {metrics.u2:.6e} m⁶/s², Σe²/N = {metrics.e2:.6e} m² (control phase "
          f"{metrics.e2_control:.6e}), max h3 = {metrics.h3_max:.4f} m, h3 violation = {metrics.h3_violation:.4f} m, "
          f"N = {metrics.samples}", file=stream or sys.stdout)


def cmd_run(args) -> int:
    import time as _time
    from pathlib import Path

    from ddpc_experiment.bags.report import describe
    from ddpc_experiment.errors import RunError, ScenarioError
    from ddpc_experiment.stack.orchestrator import run_scenario

    try:
        scenario = _scenario_from_args(args)
    except (ScenarioError, ValueError) as error:
        print(f"ddpc.py run: {error}", file=sys.stderr)
        return 2
    bag = args.bag or str(Path("out") / "bags" / _time.strftime("run-%Y%m%d-%H%M%S"))
    try:
        result = run_scenario(scenario, bag, namespace=args.namespace, mode=args.mode, rate=args.rate,
                              label=describe(scenario), timeout=args.timeout)
    except KeyboardInterrupt:
        print(f"interrupted: every node stopped, the bag so far is closed in {bag}", file=sys.stderr)
        return 130
    except (RunError, FileExistsError) as error:
        print(f"ddpc.py run failed: {error}", file=sys.stderr)
        return 1
    _print_metrics(describe(scenario), result.metrics)
    late = f", {result.late_samples} late samples held by the plant" if args.mode == "realtime" else ""
    print(f"bag: {result.bag} ({result.wall_time:.1f} s wall{late})")
    for line in result.incidents:
        print(f"  {line}")
    if result.failed:
        print("ddpc.py run failed: someone other than the run's nodes wrote to its topics, or two writers "
              f"conflicted (see above and the node logs in {result.bag})", file=sys.stderr)
        return EXIT_INTRUDER
    return 0


def _load_runs(args):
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


BAG_ERRORS = (OSError, ValueError, KeyError)  # missing or unreadable bag or config, bad scenario, bad MCAP


def cmd_report(args) -> int:
    from ddpc_experiment.bags.incidents import guard_report
    from ddpc_experiment.bags.report import describe

    for bag, run in zip(args.bags, _load_runs(args)):
        _print_metrics(f"{bag} [{describe(run.scenario)}]", run.metrics)
        print(f"  {run.scenario.samples} samples ({run.scenario.samples * run.scenario.sample_time:g} s); "
              + "; ".join(run.facts.notes()))
        for line in guard_report(run.store, run.scenario.dims.outputs, run.scenario.dims.inputs)[0]:
            print(f"  {line}")
    return 0


def _plot(bags, runs, out_dir):
    """One figure of every run: each measured output with its reference and soft bounds, each input with its
    bounds, legends and title from what the bags hold (the paper's Figures 2 and 3 are `demo`'s)."""
    from pathlib import Path

    from ddpc_experiment.bags.report import describe
    from ddpc_experiment.figures import runs_figure

    Path(out_dir).mkdir(parents=True, exist_ok=True)
    labelled = [(f"{Path(bag).name}: {describe(run.scenario)}", run.scenario, run.trajectory)
                for bag, run in zip(bags, runs)]
    return [runs_figure(labelled, str(Path(out_dir) / "runs.png"))]


def _paper_figures(runs, out_dir):
    """The paper's Figure 2 (the unconstrained runs overlaid) and Figure 3 (the MPC runs, with the h3 bound)."""
    from pathlib import Path

    from ddpc_experiment.bags.report import describe
    from ddpc_experiment.figures import figure2, figure3

    runs = [(describe(run.scenario), run.scenario, run.trajectory) for run in runs]
    written = [figure2([(label, t) for label, s, t in runs if not s.controller.soft_bounds],
                       str(Path(out_dir) / "figure2.png"))]
    pcs = [(label, s, t) for label, s, t in runs if s.controller.law == "mpc"]
    bounds = [b.upper for _, s, _ in pcs for b in s.controller.soft_bounds if b.output == 2 and b.upper is not None]
    written.append(figure3([(label, t) for label, _, t in pcs], min(bounds), str(Path(out_dir) / "figure3.png")))
    return written


def cmd_plot(args) -> int:
    written = _plot(args.bags, _load_runs(args), args.out)
    for path in written:
        print(f"figure: {path}")
    return 0


def cmd_demo(args) -> int:
    import shutil
    from pathlib import Path

    from ddpc_experiment.bags.report import describe, load_run
    from ddpc_experiment.errors import RunError
    from ddpc_experiment.results.table2 import format_table, scenario_for, table2_rows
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
        _print_metrics(describe(scenario), result.metrics)
        if result.failed:
            print(f"demo: {name}: intruder or conflict seen: " + "; ".join(result.incidents), file=sys.stderr)
            return EXIT_INTRUDER
        lines.append(f"| {describe(scenario)} | {result.metrics.u2:.6e} | {result.metrics.e2:.6e} | "
                     f"{result.metrics.h3_max:.4f} | {replay.u2:.6e} | {replay.e2:.6e} | {result.wall_time:.1f} |")
    figures = _paper_figures(loaded, out)
    lines += ["", "## Table 2 (in-process core, every horizon) beside the paper", "", format_table(table2_rows())]
    (out / "table2.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines[-10:]))
    print(f"\nbags: {bags}/{{minls,pc20,pc20_h3}}\nfigures: {', '.join(figures)}\ntable: {out / 'table2.md'}")
    return 0


def cmd_record(args) -> int:
    """A standalone recorder: SIGTERM and Ctrl-C close the bag cleanly."""
    import signal

    from ddpc_common import runtime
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
        print(f"ddpc.py record: {error}", file=sys.stderr)
        return 1
    executor = runtime.executor()
    plant = {"levels": args.levels_writers, "plant/diagnostics": args.levels_writers} if args.levels_writers else None
    recorder = RecorderNode(runtime.node_context("ddpc_recorder", args.namespace), args.samples, bag, writers=plant)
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
        print(f"ddpc.py recover: {error}", file=sys.stderr)
        return 1
    print(f"recovered {count} messages into {target} (the chunk being written when the recorder died is lost)")
    return 0


def cmd_docs(args) -> int:
    """Rewrite the generated parts of the docs from the code: the topic table of docs/interfaces.md
    (from the contract), docs/parameters.md (from the nodes' parameter specs), the SROS2 policy
    security/ddpc.policy.xml (from ddpc_common.security_policy) and the params files of the shipped
    scenarios (src/ddpc_experiment/config, installed to share/ddpc_experiment/config)."""
    from pathlib import Path

    from ddpc_common import contract_table, parameter_table, security_policy
    from ddpc_experiment.loop.node_parameters import node_parameter_specs
    from ddpc_experiment.loop.scenario_fields import field_names

    docs = Path(__file__).resolve().parents[1] / "docs"
    path = docs / "interfaces.md"
    path.write_text(contract_table.rewrite(path.read_text(encoding="utf-8")), encoding="utf-8")
    print(f"written: {path}")
    path = docs / "parameters.md"
    path.write_text(parameter_table.markdown(node_parameter_specs(), field_names()), encoding="utf-8")
    print(f"written: {path}")
    path = docs.parent / "security" / "ddpc.policy.xml"
    path.write_text(security_policy.policy_xml(), encoding="utf-8")
    print(f"written: {path}")
    from ddpc_experiment.loop.params_files import CONFIG, shipped_params_files

    for name, text in shipped_params_files().items():
        (CONFIG / name).write_text(text, encoding="utf-8")
        print(f"written: {CONFIG / name}")
    return 0


def cmd_bench(args) -> int:
    import json
    import os
    import platform
    import time as _time
    from pathlib import Path

    from ddpc_experiment.bench import core as bench_core
    from ddpc_experiment.bench import stack as bench_stack
    from ddpc_experiment.bench.report import format_bench

    quick = args.quick
    started = _time.time()
    result = {
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform()},
        "quick": quick,
    }
    print("estimator update ...", file=sys.stderr, flush=True)
    result["estimator"] = bench_core.estimator_update(300 if quick else 5000)
    print("control cycle ...", file=sys.stderr, flush=True)
    result["control_cycle"] = bench_core.control_cycle((5, 20) if quick else (5, 10, 15, 20, 25), 1 if quick else 3)
    result["constrained_cycle"] = [row for preview in (False, True) for row in bench_core.constrained_cycle(
        preview=preview)]
    print("whole stack ...", file=sys.stderr, flush=True)
    result["stack"] = bench_stack.whole_stack(1 if quick else 3)
    print("messaging ...", file=sys.stderr, flush=True)
    result["messaging"] = bench_stack.messaging(200 if quick else 3000)
    print("fleet capacity (realtime, Ts = 5 s) ...", file=sys.stderr, flush=True)
    result["fleet"] = bench_stack.fleet_capacity((4,), ("mpc",), 20.0) if quick else bench_stack.fleet_capacity()
    print("fleet soak (realtime, Ts = 5 s) ...", file=sys.stderr, flush=True)
    result["fleet_soak"] = bench_stack.fleet_soak(4, 40.0) if quick else bench_stack.fleet_soak()
    samples = args.soak_samples or (500 if quick else 10**5)
    print(f"memory soak ({samples} samples, realtime) ...", file=sys.stderr, flush=True)
    result["memory_soak"] = bench_stack.memory_soak(samples, args.soak_rate)
    result["wall_s"] = _time.time() - started
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2), encoding="utf-8")
    print(format_bench(result))
    print(f"\nwritten: {args.out}")
    return 0


def _add_run_arguments(run: argparse.ArgumentParser) -> None:
    run.add_argument("--config", help="scenario YAML (default: the paper's, scenarios/paper.yaml)")
    run.add_argument("--controller", choices=("minls", "mpc"))
    run.add_argument("--np", type=int, help="prediction horizon n_p")
    run.add_argument("--nc", type=int, help="control horizon n_c (default n_p - 1)")
    run.add_argument("--qp-backend", choices=("osqp", "daqp"))
    run.add_argument("--h3-max", type=float, help="soft constraint h3 <= H3_MAX m (eq. 44)")
    run.add_argument("--no-h3-constraint", action="store_true", help="drop an h3 bound the config file sets")
    run.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    run.add_argument("--rate", type=float, default=1.0, help="realtime speed-up (plant samples every Ts/rate s)")
    run.add_argument("--bag", help="bag directory to create (default out/bags/run-<time>)")
    run.add_argument("--namespace", default="", help="ROS namespace of the nodes, e.g. /tank1")
    run.add_argument("--timeout", type=float, help="give up after this many seconds of wall time")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ddpc.py", description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    table2 = sub.add_parser("table2", help="reproduce Table 2 and the constrained case")
    table2.add_argument("--json", action="store_true", help="print the rows as a JSON list")
    table2.add_argument("--qp-backend", choices=("daqp", "osqp"), default="daqp")
    table2.set_defaults(func=cmd_table2)
    conventions = sub.add_parser("conventions", help="sensitivity of Table 2 to the paper's open conventions")
    conventions.set_defaults(func=cmd_conventions)
    golden = sub.add_parser("golden", help="compare Table 2, the conventions and the constrained runs with the "
                                           "golden figures (--write: regenerate them)")
    golden.add_argument("--file", default=str(ROOT / "tests" / "golden" / "figures.json"))
    golden.add_argument("--write", action="store_true", help="regenerate the file (when a change is intended)")
    golden.set_defaults(func=cmd_golden)
    compare_cmd = sub.add_parser("compare", help="min-LS, PC, PC with preview, CFDL-MFAC and DeePC on one scenario")
    compare_cmd.add_argument("--config", help="scenario YAML (default: the paper's)")
    compare_cmd.add_argument("--h3-max", type=float, help="soft bound h3 <= H3_MAX m (eq. 44) for the laws with bounds")
    compare_cmd.add_argument("--training-first", action="store_true",
                             help="Table 2's convention (default: training inside the run, as the true-model NMPC)")
    compare_cmd.add_argument("--deepc-samples", type=int, nargs="+", default=[100, 200, 400, 800],
                             help="offline data lengths for DeePC (one pair of rows each)")
    compare_cmd.add_argument("--deepc-seed", type=int, default=0)
    compare_cmd.add_argument("--search-mfac", action="store_true", help="tune CFDL-MFAC on this scenario first "
                             "(a 336-point grid) instead of its documented defaults")
    compare_cmd.add_argument("--out", default="out/compare", help="directory for the figure")
    compare_cmd.set_defaults(func=cmd_compare, controller=None, np=None, nc=None, qp_backend=None,
                             no_h3_constraint=False)
    fleet_cmd = sub.add_parser("fleet", help="N namespaced loops in realtime in a few container processes")
    fleet_cmd.add_argument("--loops", type=int, required=True)
    fleet_cmd.add_argument("--config", help="scenario YAML (default: the paper's); each loop starts from other "
                           "initial levels")
    fleet_cmd.add_argument("--controller", choices=("minls", "mpc"))
    fleet_cmd.add_argument("--np", type=int)
    fleet_cmd.add_argument("--workers", type=int, default=1, help="container processes per node kind")
    fleet_cmd.add_argument("--rate", type=float, default=1.0, help="realtime speed-up (1: Ts = 5 s of wall time)")
    fleet_cmd.add_argument("--duration", type=float, default=60.0, help="wall time, s")
    fleet_cmd.add_argument("--record", default="1", help="how many loops to record into bags (a number or all)")
    fleet_cmd.add_argument("--out", default="out/fleet", help="directory for bags, logs and the params file")
    for kind in ("plant", "estimator", "controller"):  # stack.fleet.KINDS (not imported to build the parser)
        fleet_cmd.add_argument(f"--{kind}-prefix", help=f"start the {kind} workers under this command, e.g. "
                                                        f"'ip netns exec {kind}s' or 'ssh host' (docs/deployment.md)")
    fleet_cmd.add_argument("--json", help="also write the per-loop figures to this file")
    fleet_cmd.set_defaults(func=cmd_fleet, nc=None, qp_backend=None, h3_max=None, no_h3_constraint=False)
    robustness = sub.add_parser("robustness", help="noise, valve change, leak, sensor bias, stuck pump against the "
                                                   "nominal run, for min-LS, PC and PC with preview")
    robustness.set_defaults(func=cmd_robustness)
    sensitivity = sub.add_parser("sensitivity", help="how much of Table 2 is round-off (picometre perturbations)")
    sensitivity.set_defaults(func=cmd_sensitivity)
    excitation = sub.add_parser("excitation", help="the paper's MPC under each training excitation (README table)")
    excitation.add_argument("--np", type=int, default=20, help="prediction horizon n_p")
    excitation.set_defaults(func=cmd_excitation)
    echo = sub.add_parser("echo", help="print the messages of one ddpc topic")
    echo.add_argument("topic", help="levels, flows, weights, reference, plant/diagnostics, ...")
    echo.add_argument("--namespace", default="", help="node namespace, e.g. /tank1")
    echo.add_argument("--count", type=int, default=0, help="stop after this many messages (0: never)")
    echo.set_defaults(func=cmd_echo)
    run = sub.add_parser("run", help="run the experiment through the node stack and record a bag")
    _add_run_arguments(run)
    run.set_defaults(func=cmd_run)
    report = sub.add_parser("report", help="metrics recomputed from bags (any rosbag2 MCAP bag of ddpc topics)")
    plot = sub.add_parser("plot", help="Figures 2 and 3 (PNG) from bags")
    for command in (report, plot):
        command.add_argument("bags", nargs="+")
        command.add_argument("--config", help="scenario YAML for bags without a ddpc scenario record "
                                              "(ros2 bag record); default: the paper's")
        command.add_argument("--namespace", help="the loop's namespace, for a bag with several")
    plot.add_argument("--out", default="out")
    report.set_defaults(func=cmd_report, one_line_errors=BAG_ERRORS)
    plot.set_defaults(func=cmd_plot, one_line_errors=BAG_ERRORS)
    demo = sub.add_parser("demo", help="the paper experiment through the node stack: bags, figures, table")
    demo.add_argument("--out", default="out")
    demo.set_defaults(func=cmd_demo)
    record = sub.add_parser("record", help="record every ddpc topic into a bag")
    record.add_argument("bag")
    record.add_argument("--namespace", default="")
    record.add_argument("--samples", type=int, default=0, help="stop once this many samples are in (0: never)")
    record.add_argument("--config", help="scenario YAML to store in the bag (for report)")
    record.add_argument("--levels-writers", help="the node(s) publishing levels, if not the project's plants "
                        "(counts --samples; every message is recorded whoever wrote it)")
    record.set_defaults(func=cmd_record)
    recover = sub.add_parser("recover", help="rebuild a complete bag from a killed recorder's file")
    recover.add_argument("bag")
    recover.add_argument("--out", help="new bag directory (default BAG-recovered)")
    recover.set_defaults(func=cmd_recover)
    setpoint = sub.add_parser("setpoint", help="publish new references for the controller (the setpoint topic)")
    setpoint.add_argument("values", nargs="+", type=float, help="one value per controlled output, e.g. 0.3 0.2")
    setpoint.add_argument("--from-sample", type=int, default=0, help="the sample they hold from (default: now)")
    setpoint.add_argument("--namespace", default="")
    setpoint.add_argument("--wait", type=float, default=10.0, help="wait this long for a reader, s")
    setpoint.set_defaults(func=cmd_setpoint)
    docs = sub.add_parser("docs", help="rewrite docs/interfaces.md's topic table (contract) and docs/parameters.md (node specs)")
    docs.set_defaults(func=cmd_docs)
    bench = sub.add_parser("bench", help="benchmarks, printed and written to out/bench.json")
    bench.add_argument("--quick", action="store_true", help="few repetitions (a smoke run)")
    bench.add_argument("--out", default="out/bench.json")
    bench.add_argument("--soak-samples", type=int, help="samples of the realtime memory soak (default 1e5)")
    bench.add_argument("--soak-rate", type=float, default=1000.0, help="realtime speed-up of the soak")
    bench.set_defaults(func=cmd_bench)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    # Nodes, recorder and tools stay on this host unless the user chose otherwise (docs: README, Loopback)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    try:
        return args.func(args)
    except getattr(args, "one_line_errors", ()) as error:
        print(f"ddpc.py {args.command}: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
