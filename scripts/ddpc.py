#!/usr/bin/env python3
"""ddpc command line: reproduce the paper's results.

    ddpc.py table2 [--json] [--qp-backend osqp|daqp]   Table 2 beside the paper's values
    ddpc.py conventions                                  how each open convention moves Table 2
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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="ddpc.py", description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    table2 = sub.add_parser("table2", help="reproduce Table 2 and the constrained case")
    table2.add_argument("--json", action="store_true", help="print the rows as a JSON list")
    table2.add_argument("--qp-backend", choices=("osqp", "daqp"), default="osqp")
    table2.set_defaults(func=cmd_table2)
    conventions = sub.add_parser("conventions", help="sensitivity of Table 2 to the paper's open conventions")
    conventions.set_defaults(func=cmd_conventions)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
