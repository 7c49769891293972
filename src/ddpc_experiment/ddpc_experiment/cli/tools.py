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



def cmd_param(args) -> int:
    """Like `ros2 param list/get/set/describe`, without ROS: the parameter services of any node on the domain
    (ours on either runtime, or any ROS 2 node), from a Cyclone DDS participant named ``ddpc_param``."""
    import yaml

    from ddpc_common.errors import ParameterError, ServiceError
    from ddpc_common.runtime.cyclone_runtime import CycloneNodeContext
    from ddpc_common.runtime.parameter_services import ParameterClient

    node = args.node if args.node.startswith("/") else "/" + args.node
    client = ParameterClient(CycloneNodeContext("ddpc_param", args.namespace, {}), node, timeout=args.timeout)
    try:
        if args.action == "list":
            print("\n".join(client.list()))
        elif args.action == "get":
            for name, value in client.get(args.names).items():
                print(f"{name}: {value!r}")
        elif args.action == "describe":
            for name, descriptor in client.describe(args.names).items():
                read_only = " (read-only while running)" if descriptor.read_only else ""
                print(f"{name}: {descriptor.description}{read_only}; {descriptor.additional_constraints}")
        else:
            if len(args.names) != 2:
                print(f"{prog()} param set: give NAME VALUE (a YAML value: 40, 0.5, manual, [1.0e-5, 2.0e-5])",
                      file=sys.stderr)
                return 2
            name, text = args.names
            ok, reason = client.set({name: yaml.safe_load(text)})[name]
            if not ok:
                print(f"{prog()} param set: {node} refused {name} = {text}: {reason}", file=sys.stderr)
                return 1
            print(f"{node}: {name} = {text} set (in force from its next sample)")
    except (ServiceError, ParameterError) as error:
        print(f"{prog()} param {args.action}: {error}", file=sys.stderr)
        return 1
    finally:
        client.close()
    return 0
