#!/usr/bin/env python3
"""ddpc command line: reproduce the paper's results.

    ddpc.py table2 [--json] [--qp-backend osqp|daqp]   Table 2 beside the paper's values
    ddpc.py conventions                                  how each open convention moves Table 2
    ddpc.py echo TOPIC [--namespace NS] [--count N]      print a ddpc topic (no ROS 2 needed)
"""

from __future__ import annotations

import argparse
import json
import sys


def cmd_table2(args) -> int:
    from ddpc_experiment.table2 import format_table, table2_rows

    rows = table2_rows(qp_backend=args.qp_backend)
    if args.json:
        print(json.dumps([row.as_dict() for row in rows], indent=2))
    else:
        print(f"Table 2 (QP backend: {args.qp_backend}); last row: PC n_p = 20 with h3 <= 0.3 m (eq. 44)\n")
        print(format_table(rows))
    return 0


def cmd_conventions(args) -> int:
    from ddpc_experiment.table2 import convention_table

    print("Ratio to Table 2 under each reading of the paper's open conventions (one change at a time):\n")
    print(convention_table())
    return 0


def cmd_echo(args) -> int:
    """Like `ros2 topic echo`, on the Cyclone runtime (loopback by default)."""
    from ddpc_common import contract
    from ddpc_common.cyclone_runtime import CycloneExecutor, CycloneNodeContext

    specs = {spec.name: spec for spec in contract.ALL_TOPICS}
    if args.topic.strip("/") not in specs:
        print(f"unknown topic {args.topic!r}: valid topics are {sorted(specs)}", file=sys.stderr)
        return 2
    spec = specs[args.topic.strip("/")]
    context = CycloneNodeContext("ddpc_echo", args.namespace, {})
    seen = [0]

    def show(dims, data_offset, data):
        labels = " x ".join(f"{label}:{size}" for label, size, _ in dims)
        print(f"sample {int(data[0])}  t = {data[1]:g} s  [{labels}]  {list(data[data_offset:])}", flush=True)
        seen[0] += 1
        if args.count and seen[0] >= args.count:
            context.done = True

    context.subscription(spec, show)

    class _Echo:
        pass

    node = _Echo()
    node.context = context
    executor = CycloneExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except KeyboardInterrupt:
        return 130
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="ddpc.py", description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    table2 = sub.add_parser("table2", help="reproduce Table 2 and the constrained case")
    table2.add_argument("--json", action="store_true", help="print the rows as a JSON list")
    table2.add_argument("--qp-backend", choices=("osqp", "daqp"), default="osqp")
    table2.set_defaults(func=cmd_table2)
    conventions = sub.add_parser("conventions", help="sensitivity of Table 2 to the paper's open conventions")
    conventions.set_defaults(func=cmd_conventions)
    echo = sub.add_parser("echo", help="print the messages of one ddpc topic")
    echo.add_argument("topic", help="levels, flows, weights, reference, plant/diagnostics, ...")
    echo.add_argument("--namespace", default="", help="node namespace, e.g. /tank1")
    echo.add_argument("--count", type=int, default=0, help="stop after this many messages (0: never)")
    echo.set_defaults(func=cmd_echo)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
