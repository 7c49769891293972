"""The paper's results and the project's own: table2, golden, compare, fleet, robustness, excitation,
sensitivity, conventions, bench, docs."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from ddpc_experiment.cli.common import (
    ROOT,
    prog,
    scenario_or_none,
)


def cmd_table2(args) -> int:
    from ddpc_experiment.results.table2 import format_table, table2_ensemble, table2_rows

    rows = table2_rows(qp_backend=args.qp_backend) if args.ensemble == 1 else table2_ensemble(
        args.ensemble, qp_backend=args.qp_backend)
    if args.json:
        print(json.dumps([_plain(row) for row in rows], indent=2))
    else:
        print(f"Table 2 (QP backend: {args.qp_backend}); last row: MPC n_p = 20 with h3 <= 0.3 m (eq. 44)")
        print(_ensemble_line(args.ensemble) + "\n")
        print(format_table(rows))
    return 0


def _ensemble_line(members: int) -> str:
    if members == 1:
        return ("One run (member 0 of an ensemble): another machine may give figures a few % apart; "
                "--ensemble N gives their spread.")
    return f"Ensemble of {members} runs, P_0 moved by 0 ... {members - 1} units in the last place: median [min, max]."


def _plain(row) -> dict:
    """A row for JSON: each Spread as {"median", "min", "max", "values"}."""
    import dataclasses

    from ddpc_experiment.results.ensemble import Spread

    def value(item):
        if isinstance(item, Spread):
            return {"median": item.median, "min": item.low, "max": item.high, "values": list(item.values)}
        return item

    return {field.name: value(getattr(row, field.name)) for field in dataclasses.fields(row)}


def cmd_golden(args) -> int:
    from ddpc_experiment.results import golden
    from ddpc_experiment.results.ensemble import run_members

    path = Path(args.file)
    if args.write:
        golden.write_golden(path, args.ensemble or golden.MEMBERS)
        print(f"written: {path} ({args.ensemble or golden.MEMBERS} members)")
        return 0
    stored = json.loads(path.read_text(encoding="utf-8"))
    members = stored["check_members"]  # the bands are those of a median of this many
    moved = golden.differences(golden.check_values(run_members(golden.golden_figures, members)), stored)
    for line in moved:
        print(line)
    print(f"{len(moved)} figures outside their bands in {path}" if moved else
          f"every figure (min-LS: the unperturbed run; the rest: the median of {members} members) is inside its "
          f"band in {path}")
    return 1 if moved else 0


def cmd_compare(args) -> int:
    import dataclasses

    from ddpc_experiment.results import compare

    scenario = scenario_or_none(args, "compare")
    if scenario is None:
        return 2
    scenario = dataclasses.replace(scenario, training_inside_duration=not args.training_first)
    if args.search_mfac:
        best, ranked = compare.mfac_search(scenario)
        print("CFDL-MFAC grid search (Σe²/N, best ten):")
        for e2, tuning in ranked[:10]:
            print(f"  {e2:.4e}  rho={tuning.rho:g} lam={tuning.lam:g} eta={tuning.eta:g} mu={tuning.mu:g}")
        mfac = best
    else:
        mfac = None
    window = tuple(args.travel_window) if args.travel_window else None
    if args.ensemble == 1:
        rows, notes = compare.compare_rows(scenario, tuple(args.deepc_samples), args.deepc_seed, mfac,
                                           travel_window=window)
    else:
        rows, notes = compare.compare_ensemble(scenario, args.ensemble, tuple(args.deepc_samples), args.deepc_seed,
                                               mfac, travel_window=window)
    bound = next((b for b in scenario.controller.soft_bounds if b.has_upper), None)
    bounded = f"h{bound.output + 1} (bound {bound.upper:g})" if bound else "h3" if scenario.dims.outputs == 3 else \
        f"h{min(2, scenario.dims.outputs - 1) + 1}"
    name = Path(args.config).stem if args.config else "paper"
    convention = "training first, as Table 2" if args.training_first else "training inside the run, every sample"
    print(f"{name}{' with ' + bounded if bound else ''}: {convention}; QP backend {scenario.controller.qp_backend}")
    print(_ensemble_line(args.ensemble) + "\n")
    print(compare.format_rows(rows, bounded, window))
    for note in notes:
        print(f"\nnote: {note}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    figure = out / f"compare-{name}{'-bound' if bound else ''}.png"
    compare.plot_rows(rows, figure, [f"h{i + 1} (m)" for i in range(scenario.dims.outputs)],
                      scenario.controller.soft_bounds)
    print(f"\nfigure: {figure}")
    return 0


def cmd_sweep(args) -> int:
    import dataclasses

    from ddpc_experiment.errors import ScenarioError
    from ddpc_experiment.results import sweep

    scenario = scenario_or_none(args, "sweep")
    if scenario is None:
        return 2
    scenario = dataclasses.replace(scenario, training_inside_duration=not args.training_first)
    grid = {}
    for name, *values in args.grid:  # a name without values is coerce_grid's to refuse
        if name in grid:
            print(f"{prog()} sweep: --set {name}: given twice", file=sys.stderr)
            return 2
        grid[name] = values
    previews = {"both": (False, True), "held": (False,), "preview": (True,)}[args.reference]
    if args.nmpc:
        from ddpc_experiment.peers import nmpc
        from ddpc_experiment.results.compare import NMPC_MISSING

        if not nmpc.available():
            print(f"{prog()} sweep: --nmpc: {NMPC_MISSING}", file=sys.stderr)
            return 2
    try:
        grid = sweep.coerce_grid(scenario, grid)
        total = len(sweep.grid_points(grid)) * len(previews)
        from tqdm import tqdm

        window = tuple(args.travel_window) if args.travel_window else None
        if args.ensemble == 1:
            with tqdm(total=total, desc="sweep", unit="run", disable=not sys.stderr.isatty()) as bar:
                rows = sweep.sweep_rows(scenario, grid, previews, args.split, window, lambda done, _: bar.update(1),
                                        oracle=args.nmpc)
        else:
            with tqdm(total=args.ensemble, desc="sweep", unit="member", disable=not sys.stderr.isatty()) as bar:
                rows = sweep.sweep_ensemble(scenario, grid, args.ensemble, previews, args.split, window,
                                            lambda done, _: bar.update(1), oracle=args.nmpc)
    except ScenarioError as error:
        print(f"{prog()} sweep: {error}", file=sys.stderr)
        return 2
    name = Path(args.config).stem if args.config else "paper"
    print(f"{name}: {total * args.ensemble} runs, training {'first' if args.training_first else 'inside the run'}, "
          f"QP backend {scenario.controller.qp_backend}")
    print(_ensemble_line(args.ensemble) + "\n")
    print(sweep.format_sweep(rows, args.split, bounded=bool(scenario.controller.soft_bounds)))
    return 0


def cmd_fleet(args) -> int:
    from ddpc_experiment.stack import fleet

    scenario = scenario_or_none(args, "fleet")
    if scenario is None:
        return 2
    if args.loops < 1 or args.workers < 1 or args.duration <= 0 or args.rate <= 0:
        print(f"{prog()} fleet: --loops and --workers must be >= 1, --duration and --rate > 0", file=sys.stderr)
        return 2
    import shlex

    prefixes = {kind: shlex.split(getattr(args, f"{kind}_prefix") or "") for kind in fleet.KINDS}
    try:
        fleet.check_group(args.group, prefixes)
    except ValueError as error:
        print(f"{prog()} fleet: {error}", file=sys.stderr)
        return 2
    record = range(args.loops) if args.record == "all" else range(min(int(args.record), args.loops))
    hosted = ("per node kind" if args.group == "kind" else "each hosting whole loops") + \
        (", lean nodes" if args.lean else "")
    print(f"fleet: {args.loops} loops ({scenario.controller.law}"
          f"{' n_p = ' + str(scenario.controller.horizon) if scenario.controller.law == 'mpc' else ''}), "
          f"{args.workers} worker(s) {hosted}, realtime x{args.rate:g}, {args.duration:g} s, "
          f"recording {len(record)} loop(s) into {args.out}", flush=True)
    result = fleet.run_fleet(scenario, args.loops, args.out, args.workers, args.rate, args.duration, record,
                             report=lambda line: print(line, flush=True), prefixes=prefixes, group=args.group,
                             lean=args.lean)
    print()
    print(fleet.format_result(result))
    if args.json:
        Path(args.json).write_text(json.dumps({"samples": result.samples, "steady_cpu_us": result.steady_cpu_us,
                                               "trace": {"fields": ["wall_s", "loop_samples", "worker_cpu_s",
                                                                    "worker_rss_mb"], "rows": result.trace},
                                               "loops": [
            {"namespace": s.namespace, "samples": s.samples, "unseen": s.unseen, "repeated": s.repeated,
             "late": s.late, "late_samples": s.late_samples,
             "p99_latency_s": s.p99_latency, "latencies_s": s.latencies, "fallbacks": s.fallbacks,
             "watchdog": s.watchdog, "watchdog_samples": s.watchdog_samples, "resets": s.resets, "e2": s.e2,
             "failed": s.failed} for s in result.stats]}, indent=1), encoding="utf-8")
    failed = [s for s in result.stats if s.failed]
    return 1 if failed else 0


def cmd_robustness(args) -> int:
    from ddpc_experiment.results.robustness import robustness_table

    print("Each scenario event against the nominal run (paper scenario, Σe²/N of the plant's own levels).")
    print(_ensemble_line(args.ensemble) + "\n")
    print(robustness_table(members=args.ensemble))
    return 0


def cmd_excitation(args) -> int:
    from ddpc_experiment.results.excitation import excitation_table

    print(_ensemble_line(args.ensemble) + "\n")
    print(excitation_table(args.horizon, args.ensemble))
    return 0


def cmd_sensitivity(args) -> int:
    from ddpc_experiment.results.sensitivity import roundoff_sensitivity

    print("Σe²/N of six ensemble members (P_0 moved by 0 ... 5 units in the last place):\n")
    print(roundoff_sensitivity())
    return 0


def cmd_conventions(args) -> int:
    from ddpc_experiment.results.conventions import convention_table

    print("Ratio to Table 2 under each reading of the paper's open conventions (one change at a time).")
    print(_ensemble_line(args.ensemble) + "\n")
    print(convention_table(members=args.ensemble))
    return 0


def cmd_bench(args) -> int:
    import json
    import platform
    import time as _time
    from pathlib import Path

    from ddpc_experiment.bench import console as bench_console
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
    print("the rclpy floor: bare rclpy loops (Ts = 5 s) ...", file=sys.stderr, flush=True)
    result["rclpy_floor"] = bench_stack.rclpy_floor(4, 20.0, 8.0) if quick else bench_stack.rclpy_floor()
    for key, monitor in (("rclpy_floor_contract", False), ("rclpy_floor_monitored", True)):
        print(f"the rclpy floor with the fleet's seven messages{' and monitors' if monitor else ''} ...",
              file=sys.stderr, flush=True)
        result[key] = (bench_stack.rclpy_floor(4, 20.0, 8.0, True, monitor) if quick
                       else bench_stack.rclpy_floor(contract_messages=True, monitor=monitor))
    print("fleet soak (realtime, Ts = 5 s) ...", file=sys.stderr, flush=True)
    result["fleet_soak"] = bench_stack.fleet_soak(4, 40.0) if quick else bench_stack.fleet_soak()
    samples = args.soak_samples or (500 if quick else 10**5)
    print(f"memory soak ({samples} samples, realtime) ...", file=sys.stderr, flush=True)
    result["memory_soak"] = bench_stack.memory_soak(samples, args.soak_rate)
    loops = 20 if quick else 1000
    print(f"console beside {loops} loops' traffic (Ts = 5 s, headless chromium) ...", file=sys.stderr, flush=True)
    result["console"] = bench_console.console_beside_loops(loops, 30.0 if quick else 120.0)
    result["wall_s"] = _time.time() - started
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2), encoding="utf-8")
    print(format_bench(result))
    print(f"\nwritten: {args.out}")
    return 0


def cmd_docs(args) -> int:
    """Rewrite what is generated from the code: the topic table of docs/interfaces.md (the contract),
    docs/parameters.md (the nodes' parameter specs), the README's command table (this parser), the SROS2
    policy security/ddpc.policy.xml (ddpc_common.security_policy) and the params files of the shipped
    scenarios (src/ddpc_experiment/config, installed to share/ddpc_experiment/config)."""
    if args.screenshot:
        from ddpc_experiment.console import screenshot

        path = ROOT / "docs" / "figures" / "console.png"
        screenshot.take(ROOT, path)
        print(f"written: {path}")
        return 0
    from ddpc_common import contract_table, parameter_table, security_policy
    from ddpc_experiment.cli import readme
    from ddpc_experiment.loop.node_parameters import node_parameter_specs
    from ddpc_experiment.loop.params_files import CONFIG, shipped_params_files
    from ddpc_experiment.loop.scenario_fields import field_names

    written = {ROOT / "docs" / "interfaces.md": contract_table.rewrite,
               ROOT / "README.md": readme.rewrite}
    for path, rewrite in written.items():
        path.write_text(rewrite(path.read_text(encoding="utf-8")), encoding="utf-8")
        print(f"written: {path}")
    generated = {ROOT / "docs" / "parameters.md": parameter_table.markdown(node_parameter_specs(), field_names()),
                 ROOT / "security" / "ddpc.policy.xml": security_policy.policy_xml(),
                 **{CONFIG / name: text for name, text in shipped_params_files().items()}}
    for path, text in generated.items():
        path.write_text(text, encoding="utf-8")
        print(f"written: {path}")
    return 0

