"""A second process that writes well-formed messages into a running loop (issue 14's intruder).

    python -m tests.faults.intruder MODE NAMESPACE [--name NODE] [--start K] [--after-reported] [--until N]

It watches ``levels`` and, for every levels sample k it sees from ``--start`` until ``--until``:

* ``ahead``: flows for k+1, k+2, k+3 at Q_max (right layout, sizes, range and sample index);
* ``race``: flows for k at Q_max, racing the controller;
* ``weights``: weights for k (every weight 0.5), as a second estimator.

Its writers are created at sample ``--start`` (a writer that appears mid-run); with
``--after-reported`` it writes nothing until the plant's diagnostics count it as an
unexpected writer (so the test can check the nodes report a writer when it is
discovered, before it sends anything). ``--name controller_node`` impersonates
the controller. At exit it prints how many messages it wrote.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ddpc_common import contract
from ddpc_common.node_base import DdpcNode
from ddpc_common.ros import NodeExecutor

Q_MAX = 1e-4  # m^3/s


class Intruder:
    def __init__(self, node: DdpcNode, mode: str, start: int, until: int, after_reported: bool):
        self.node, self.mode, self.start, self.until = node, mode, start, until
        self.send = None
        self.reported = not after_reported
        self.written = 0
        self.armed_at = None
        node.array_subscription(contract.LEVELS, self.on_levels)
        node.array_subscription(contract.PLANT_DIAGNOSTICS, self.on_plant_diagnostics)

    def on_plant_diagnostics(self, dims, offset, data) -> None:
        fields = contract.plant_fields(3, 2)
        if self.send is not None and data[offset + fields.index("unexpected_writers")] >= 1:
            self.reported = True

    def _writer(self):
        """(send, matched readers) of the intruder's writer."""
        spec = contract.WEIGHTS if self.mode == "weights" else contract.FLOWS
        return self.node.array_publisher(spec), lambda: self.node.subscriber_count(spec)

    def on_levels(self, dims, offset, data) -> None:
        k, t = int(data[0]), float(data[1])
        if k < self.start or k >= self.until:
            return
        if self.send is None:
            self.send, self.matched = self._writer()
        # every reader of the run matched (plant, estimator, recorder; for weights controller, recorder):
        # what is written before a reader matched never reaches it, in DDS, so it could not be in the bag
        if not self.reported or self.matched() < (2 if self.mode == "weights" else 3):
            return
        if self.armed_at is None:  # the writer has seen the readers; give the readers time to see the writer
            self.armed_at = time.monotonic() + 0.2
        if time.monotonic() < self.armed_at:
            return
        if self.mode == "ahead":
            for j in (1, 2, 3):
                self.send(k + j, t + 5.0 * j, [Q_MAX, Q_MAX])
                self.written += 1
        elif self.mode == "weights":
            self.send(k, t, np.full((3, 26), 0.5))
            self.written += 1
        else:
            self.send(k, t, [Q_MAX, Q_MAX])
            self.written += 1


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("mode", choices=("ahead", "race", "weights"))
    parser.add_argument("namespace")
    parser.add_argument("--name", default="intruder")
    parser.add_argument("--start", type=int, default=0)
    parser.add_argument("--after-reported", action="store_true")
    parser.add_argument("--until", type=int, default=2**31, help="ignore levels from this sample on (the run's end)")
    parser.add_argument("--seconds", type=float, default=120.0)
    args = parser.parse_args()
    node = DdpcNode(args.name, namespace=args.namespace)
    intruder = Intruder(node, args.mode, args.start, args.until, args.after_reported)
    executor = NodeExecutor(node)
    print("intruder ready", flush=True)
    deadline = time.monotonic() + args.seconds
    try:
        while time.monotonic() < deadline:
            executor.spin_once(0.02)
    except KeyboardInterrupt:
        pass
    print(f"intruder wrote {intruder.written} messages", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
