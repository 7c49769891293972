"""``ddpc``: the project's command line (installed as ``ddpc``, ``python -m ddpc_experiment``,
``ros2 run ddpc_experiment ddpc``; ``scripts/ddpc.py`` is the same). Each command is a thin function in
``runs``, ``results`` or ``tools``; the work lives in the modules they call. The help of every command is
written once, here, and the README's command table is generated from it (``ddpc docs``).

Exit status: 0 done, 1 failed (message on stderr), 2 bad arguments or scenario, 3 (run, demo) the run
completed but an intruder or a conflict was seen, 130 interrupted.
"""

from __future__ import annotations

import argparse
import os
import sys

from ddpc_common.settings import default_of
from ddpc_controller.controller import LAWS, ControllerSettings
from ddpc_controller.qp import BACKENDS
from ddpc_experiment.cli import common, results, runs, tools
from ddpc_experiment.cli.common import BAG_ERRORS, ROOT

QP_BACKENDS = tuple(sorted(BACKENDS))
DEFAULT_BACKEND = default_of(ControllerSettings, "qp_backend")


def _scenario_options(what: str = "scenario YAML (default: the paper's, scenarios/paper.yaml)",
                      bounds: bool = True) -> argparse.ArgumentParser:
    """The scenario options several commands share (a parent parser): one name per setting, as the node
    parameter it sets (``--horizon`` is ``horizon``; ``--np`` stays as its short form)."""
    parent = argparse.ArgumentParser(add_help=False)
    parent.add_argument("--config", metavar="FILE", help=what)
    parent.add_argument("--controller", choices=LAWS, help="the control law after training (law)")
    parent.add_argument("--horizon", "--np", dest="horizon", type=int, metavar="N", help="prediction horizon n_p (horizon)")
    parent.add_argument("--control-horizon", "--nc", dest="control_horizon", type=int, metavar="N",
                        help="control horizon n_c (control_horizon; default n_p - 1)")
    parent.add_argument("--qp-backend", choices=QP_BACKENDS, help=f"QP solver (qp_backend; default "
                        f"{DEFAULT_BACKEND})")
    parent.set_defaults(h3_max=None, no_h3_constraint=False)
    if bounds:
        parent.add_argument("--h3-max", type=float, metavar="M", help="soft bound h3 <= H3_MAX m (eq. 44)")
        parent.add_argument("--no-h3-constraint", action="store_true", help="drop an h3 bound the config file sets")
    return parent


def _members(text: str) -> int:
    try:
        members = int(text)
    except ValueError:
        members = 0
    if members < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid: valid is a whole number of runs >= 1")
    return members


def _ensemble_option(parser: argparse.ArgumentParser, default: int | None = 1) -> None:
    """``--ensemble N``: N runs, member k with P_0 moved by k units in the last place, spread over the cores
    (results/ensemble.py)."""
    parser.add_argument("--ensemble", type=_members, default=default, metavar="N",
                        help="N runs, the filter's P_0 moved by 0 ... N-1 units in the last place, on every "
                        "core; figures as median [min, max]")


TRAVEL_WINDOW_HELP = ("also the input travel Σ|Δu| (in input ranges) over the samples T0 < t_k <= T1, s of the run's "
                      "clock")


def _bag_options() -> argparse.ArgumentParser:
    parent = argparse.ArgumentParser(add_help=False)
    parent.add_argument("bags", nargs="+", metavar="BAG")
    parent.add_argument("--config", metavar="FILE", help="scenario YAML for what a bag cannot say (bags without a ddpc "
                                         "scenario record); default: the paper's")
    parent.add_argument("--namespace", metavar="NS", help="the loop's namespace, for a bag with several")
    return parent


def build_parser(prog: str = "ddpc") -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name, func, text, parents=(), **defaults):
        p = sub.add_parser(name, help=text.replace("%", "%%"), description=text, parents=list(parents))
        p.set_defaults(func=func, **defaults)
        return p

    run = command("run", runs.cmd_run, "starts plant, estimator and controller as processes (`ros2 run` when ROS 2 "
                  "is sourced), records every topic into `--bag`, waits for the end, stops every node, prints the "
                  "metrics; a progress bar on a terminal, a line per 10 % otherwise. A node that dies fails the run "
                  "with its exit status and log (`<bag>/<node>.log`); Ctrl-C stops every node, closes the bag and "
                  "exits 130", [_scenario_options()])
    run.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    run.add_argument("--rate", type=float, default=1.0, metavar="R", help="realtime speed-up (plant samples every Ts/rate s)")
    run.add_argument("--bag", metavar="DIR", help="bag directory to create (default out/bags/run-<time>)")
    run.add_argument("--namespace", default="", metavar="NS", help="ROS namespace of the nodes, e.g. /tank1")
    run.add_argument("--timeout", type=float, metavar="S", help="give up after this many seconds of wall time")
    command("report", runs.cmd_report, "recomputes the metrics from the bag alone (equal to the live ones) over "
            "every complete sample it holds (a run stopped early, or cut at a missing levels sample, with where). "
            "Any rosbag2 MCAP bag of the ddpc topics works, `ros2 bag record` included: what the bag says wins "
            "(its samples, sample time, the law from `controller/diagnostics`, and with `/parameter_events` "
            "recorded, `ros2 bag record -a`, the controller's whole configuration: horizon, soft bounds, weights); "
            "the rest comes from its ddpc scenario record, else `--config`, else the paper's; `report` prints which "
            "setting came from where. Every error is one line, exit status 2", [_bag_options()],
            one_line_errors=BAG_ERRORS).add_argument("--travel-window", type=float, nargs=2, metavar=("T0", "T1"),
                                                     help=TRAVEL_WINDOW_HELP)
    plot = command("plot", runs.cmd_plot, "`runs.png`: every run overlaid, one panel per measured output (with the "
                   "references of the controlled outputs and each run's soft bounds) and one per input (with its "
                   "bounds), legends and title from what the bags hold; bags as for `report`. The paper's Figures 2 "
                   "and 3 are what `demo` draws", [_bag_options()], one_line_errors=BAG_ERRORS)
    plot.add_argument("--out", default="out", metavar="DIR")
    command("demo", runs.cmd_demo, "what `make demo` runs: min-LS, MPC n_p = 20 and MPC n_p = 20 with h3 <= 0.3 m "
            "through the node stack; bags, the paper's Figures 2 and 3, Table 2").add_argument("--out", default="out", metavar="DIR")
    table2 = command("table2", results.cmd_table2, "Table 2 in process, beside the paper, with ratios; with "
                     "`--ensemble N` every figure as median [min, max] over N runs")
    table2.add_argument("--json", action="store_true", help="print the rows as a JSON list")
    table2.add_argument("--qp-backend", choices=QP_BACKENDS, default=DEFAULT_BACKEND)
    _ensemble_option(table2)
    _ensemble_option(command("conventions", results.cmd_conventions, "how each open convention of the paper moves "
                             "Table 2"))
    command("sensitivity", results.cmd_sensitivity, "Σe²/N of six ensemble members (P_0 moved by 0 ... 5 units in the last place): how much of "
            "Table 2 is round-off")
    record = command("record", runs.cmd_record, "a standalone recorder of every ddpc topic (`--config`: the "
                     "scenario stored in the bag, for `report`); SIGTERM or Ctrl-C closes the bag")
    record.add_argument("bag", metavar="BAG")
    record.add_argument("--namespace", default="", metavar="NS")
    record.add_argument("--samples", type=int, default=0, metavar="N", help="stop once this many samples are in (0: never)")
    record.add_argument("--config", metavar="FILE", help="scenario YAML to store in the bag (for report)")
    record.add_argument("--levels-writers", metavar="NODES", help="the node(s) publishing levels, if not the project's plants "
                        "(counts --samples; every message is recorded whoever wrote it)")
    recover = command("recover", runs.cmd_recover, "rebuilds a complete bag from what a killed recorder left")
    recover.add_argument("bag", metavar="BAG")
    recover.add_argument("--out", metavar="DIR", help="new bag directory (default BAG-recovered)")
    bench = command("bench", results.cmd_bench, "what `make bench` runs (README, \"Benchmarks\"): printed and "
                    "written to --out")
    bench.add_argument("--quick", action="store_true", help="few repetitions (a smoke run)")
    bench.add_argument("--out", default="out/bench.json", metavar="FILE")
    bench.add_argument("--soak-samples", type=int, metavar="N", help="samples of the realtime memory soak (default 1e5)")
    bench.add_argument("--soak-rate", type=float, default=1000.0, metavar="R", help="realtime speed-up of the soak")
    echo = command("echo", tools.cmd_echo, "prints a topic, like `ros2 topic echo` (an rclpy node; no ros2cli needed)")
    echo.add_argument("topic", metavar="TOPIC", help="levels, flows, weights, reference, plant/diagnostics, ...")
    echo.add_argument("--namespace", default="", metavar="NS", help="node namespace, e.g. /tank1")
    echo.add_argument("--count", type=int, default=0, metavar="N", help="stop after this many messages (0: never)")
    setpoint = command("setpoint", tools.cmd_setpoint, "new references on the `setpoint` topic, in force from "
                       "sample K on, or at once if K is past (like `ros2 topic pub --once`)")
    setpoint.add_argument("values", nargs="+", type=float, metavar="V",
                          help="one value per controlled output, e.g. 0.3 0.2")
    setpoint.add_argument("--from-sample", type=int, default=0, metavar="K", help="the sample they hold from "
                          "(default 0: now)")
    setpoint.add_argument("--namespace", default="", metavar="NS")
    setpoint.add_argument("--wait", type=float, default=10.0, metavar="S", help="wait this long for a reader, s")
    param = command("param", tools.cmd_param, "like `ros2 param list/get/set/describe`, without ros2cli (rclpy's "
                    "parameter client): a node's live settings while it runs (docs/operations.md); set: NAME VALUE, in "
                    "force from the node's next sample")
    param.add_argument("action", choices=("list", "get", "set", "describe"))
    param.add_argument("node", metavar="NODE", help="the node, e.g. /tank1/controller_node")
    param.add_argument("names", nargs="*", metavar="NAME", help="get/describe: names; set: NAME VALUE")
    param.add_argument("--namespace", default="", metavar="NS", help="this tool's own namespace")
    param.add_argument("--timeout", type=float, default=5.0, metavar="S", help="wait this long for the node, s")
    console = command("console", tools.cmd_console, "the operator console in the browser: every loop on the "
                      "domain in one table, each loop's faceplate (trends, mode, setpoint, manual flows, the live "
                      "settings the nodes declare, health, the audit trail); every command through the nodes' "
                      "parameter services and the setpoint topic (docs/operations.md, \"The console\"). Needs "
                      "NiceGUI (`make venv` installs it; with a sourced ROS 2, requirements-ros.txt)")
    from ddpc_experiment.console.app import add_arguments as console_arguments

    console_arguments(console)
    command("docs", results.cmd_docs, "regenerates what is generated from the code: the topic table of "
            "docs/interfaces.md, docs/parameters.md, the README's command table, security/ddpc.policy.xml and the "
            "installed params files; `--screenshot`: instead, the console's faceplate during the worked example "
            "(docs/figures/console.png; `make screenshot`)").add_argument(
        "--screenshot", action="store_true", help="run the worked example with a console and screenshot it in "
        "headless chromium (on loopback: `make screenshot`)")
    excitation = command("excitation", results.cmd_excitation, "the paper's MPC under each training excitation "
                         "(the table in \"Excitation\")")
    excitation.add_argument("--horizon", "--np", dest="horizon", type=int, default=default_of(ControllerSettings, "horizon"),
                            metavar="N", help="prediction horizon n_p (horizon)")
    _ensemble_option(excitation)
    compare = command("compare", results.cmd_compare, "min-LS, PC, PC with preview, CFDL-MFAC, DeePC and (with "
                      "`make peers`) a true-model NMPC on one scenario: a table and one overlay figure (\"Compared "
                      "with other controllers\"; `make compare` runs four)",
                      [_scenario_options("scenario YAML (default: the paper's)")])
    compare.add_argument("--training-first", action="store_true",
                         help="Table 2's convention (default: training inside the run, as the true-model NMPC)")
    compare.add_argument("--deepc-samples", type=int, nargs="+", default=[100, 200, 400, 800], metavar="T",
                         help="offline data lengths for DeePC (one pair of rows each)")
    compare.add_argument("--deepc-seed", type=int, default=0, metavar="SEED")
    compare.add_argument("--search-mfac", action="store_true", help="tune CFDL-MFAC on this scenario first "
                         "(a 336-point grid) instead of its documented defaults")
    compare.add_argument("--out", default="out/compare", metavar="DIR", help="directory for the figure")
    compare.add_argument("--travel-window", type=float, nargs=2, metavar=("T0", "T1"), help=TRAVEL_WINDOW_HELP)
    _ensemble_option(compare)
    sweep = command("sweep", results.cmd_sweep, "a tuning study in process: every combination of the `--set` "
                    "values of the controller's parameters (named and parsed as `ros2 param set` takes them) and "
                    "the estimator's (estimator.alpha, ...), held reference and preview, with the metrics of "
                    "`compare` (docs/control-quality.md)",
                    [_scenario_options("scenario YAML (default: the paper's)")])
    sweep.add_argument("--set", dest="grid", nargs="+", action="append", default=[], metavar=("NAME", "VALUE"),
                       help="a controller parameter and its values, e.g. --set control_horizon 8 10 12 --set "
                       "move_weights [5e-4,5e-4], or an estimator one with estimator. in front (--set "
                       "estimator.alpha 0.01 0.1); repeat for a grid")
    sweep.add_argument("--reference", choices=("both", "held", "preview"), default="both",
                       help="held reference (eq. 30), the schedule previewed, or both (default)")
    sweep.add_argument("--split", type=float, metavar="T", help="also the control phase's Σe²/N before T and "
                       "from T on (s of the run's clock; they add up to the control phase's)")
    sweep.add_argument("--training-first", action="store_true",
                       help="Table 2's convention (default: training inside the run, as compare)")
    sweep.add_argument("--travel-window", type=float, nargs=2, metavar=("T0", "T1"), help=TRAVEL_WINDOW_HELP)
    sweep.add_argument("--nmpc", action="store_true", help="beside each row the true-model NMPC with the same "
                       "horizon, training, dither, bounds and reference, and the ratio (needs `make peers`)")
    _ensemble_option(sweep)
    _ensemble_option(command("robustness", results.cmd_robustness, "noise, a valve change, a leak, a sensor bias "
                             "and a stuck pump against the nominal run (\"Scenario events\")"))
    fleet = command("fleet", results.cmd_fleet, "N namespaced loops in realtime in 3 W container processes (W "
                    "with --group loop): a live summary, then a table per loop (late samples, latency, fallbacks, "
                    "watchdog, resets, Σe²/N of the recorded ones); dead estimator or controller workers are "
                    "restarted, a dead plant worker's loops stopped (\"Fleet\")",
                    [_scenario_options("scenario YAML (default: the paper's); each loop starts from other initial "
                                       "levels", bounds=False)])
    fleet.add_argument("--loops", type=int, required=True, metavar="N")
    fleet.add_argument("--workers", type=int, default=1, metavar="W", help="container processes per node kind "
                       "(--group kind), or in all (--group loop)")
    fleet.add_argument("--group", choices=("kind", "loop"), default="kind",  # stack.fleet.GROUPS
                       help="what a worker hosts: the nodes of one kind (a dead estimator or controller worker is "
                       "restarted), or whole loops (a loop's messages stay in its process: less CPU per "
                       "loop-sample; a dead worker's loops stop)")
    fleet.add_argument("--lean", action="store_true", help="nodes without parameter services and /rosout (about 5 "
                       "DDS endpoints each instead of 25): settings from the params file only, no `ros2 param` or "
                       "console settings; a thousand loops start so")
    fleet.add_argument("--rate", type=float, default=1.0, metavar="R", help="realtime speed-up (1: Ts = 5 s of wall time)")
    fleet.add_argument("--duration", type=float, default=60.0, metavar="S", help="wall time, s")
    fleet.add_argument("--record", default="1", metavar="K", help="how many loops to record into bags (a number or all)")
    fleet.add_argument("--out", default="out/fleet", metavar="DIR", help="directory for bags, logs and the params file")
    for kind in ("plant", "estimator", "controller"):  # stack.fleet.KINDS (not imported to build the parser)
        fleet.add_argument(f"--{kind}-prefix", metavar="CMD", help=f"start the {kind} workers under this command, e.g. "
                                                   f"'ip netns exec {kind}s' or 'ssh host' (docs/deployment.md)")
    fleet.add_argument("--json", metavar="FILE", help="also write the per-loop figures to this file")
    golden = command("golden", results.cmd_golden, "checks Table 2, the conventions and the constrained runs "
                     "against their ensemble bands in `tests/golden/figures.json`: the median of 8 runs, and "
                     "min-LS's unperturbed run (`--write --ensemble N`: regenerate the file from N runs, default 64)")
    golden.add_argument("--file", default=str(ROOT / "tests" / "golden" / "figures.json"), metavar="FILE")
    golden.add_argument("--write", action="store_true", help="regenerate the file (when a change is intended)")
    golden.add_argument("--ensemble", type=_members, metavar="N", help="with --write: the ensemble's size "
                        "(default 64)")
    return parser


def command_table(parser: argparse.ArgumentParser | None = None) -> str:
    """The README's command table: each command's usage and help, from the parser itself."""
    parser = parser or build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    rows = ["| command | does |", "|---|---|"]
    for name, sub in action.choices.items():
        usage = sub.format_usage().split(" ", 2)[2].strip()  # after "usage: ddpc"
        usage = " ".join(usage.split()).replace("[-h] ", "").replace("[-h]", "").strip().replace("|", "\\|")
        rows.append(f"| `{usage}` | {sub.description} |")
    return "\n".join(rows) + "\n"


def main(argv=None, prog: str = "ddpc") -> int:
    common.PROG[0] = prog
    args = build_parser(prog).parse_args(argv)
    # Nodes, recorder and tools stay on this host unless the user chose otherwise (README, "Loopback")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    try:
        return args.func(args)
    except getattr(args, "one_line_errors", ()) as error:
        print(f"{prog} {args.command}: {error}", file=sys.stderr)
        return 2
