"""Tools on the ddpc topics, with or without ROS 2: echo, setpoint."""

from __future__ import annotations

import sys

from ddpc_experiment.cli.common import (
    prog,
)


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
            print(f"{prog()} setpoint: no reader of {args.namespace or ''}/setpoint within {args.wait:g} s "
                  "(is the controller running, on this domain?)", file=sys.stderr)
            executor.shutdown()
            return 1
        executor.spin_once(0.05)
    publish(args.from_sample, 0.0, args.values)
    context.shutdown()  # once every reader acknowledged it
    executor.shutdown()
    print(f"setpoint {args.values} from sample {args.from_sample} sent")
    return 0

