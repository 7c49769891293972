"""Tools on the ddpc topics and parameters, as rclpy nodes: echo, setpoint, param."""

from __future__ import annotations

import sys

from ddpc_experiment.cli.common import (
    prog,
)


def cmd_echo(args) -> int:
    """Like `ros2 topic echo` (loopback by default)."""
    from ddpc_common import contract
    from ddpc_common.node_base import DdpcNode
    from ddpc_common.ros import NodeExecutor

    specs = {spec.name: spec for spec in contract.ALL_TOPICS}
    if args.topic.strip("/") not in specs:
        print(f"unknown topic {args.topic!r}: valid topics are {sorted(specs)}", file=sys.stderr)
        return 2
    node = DdpcNode("ddpc_echo", namespace=args.namespace)
    seen = [0]

    def show(dims, data_offset, data):
        labels = " x ".join(f"{label}:{size}" for label, size, _ in dims)
        print(f"sample {int(data[0])}  t = {data[1]:g} s  [{labels}]  {list(data[data_offset:])}", flush=True)
        seen[0] += 1
        if args.count and seen[0] >= args.count:
            node.finish()

    node.array_subscription(specs[args.topic.strip("/")], show)
    NodeExecutor(node).spin_until_interrupted()  # --count reached, or Ctrl-C
    return 0


def cmd_setpoint(args) -> int:
    """Like `ros2 topic pub --once setpoint`: new references from sample --from-sample on."""
    import time as _time

    from ddpc_common import contract
    from ddpc_common.node_base import DdpcNode
    from ddpc_common.ros import NodeExecutor

    node = DdpcNode("ddpc_setpoint", namespace=args.namespace)
    publish = node.array_publisher(contract.SETPOINT)
    executor = NodeExecutor(node)
    deadline = _time.monotonic() + args.wait
    while node.subscriber_count(contract.SETPOINT) < 1:
        if _time.monotonic() > deadline:
            print(f"{prog()} setpoint: no reader of {args.namespace or ''}/setpoint within {args.wait:g} s "
                  "(is the controller running, on this domain?)", file=sys.stderr)
            executor.shutdown()
            return 1
        executor.spin_once(0.05)
    publish(args.from_sample, 0.0, args.values)
    node.finish()  # leaves once every reader acknowledged it
    executor.shutdown()
    print(f"setpoint {args.values} from sample {args.from_sample} sent")
    return 0


def cmd_console(args) -> int:
    """The console's node and web server until Ctrl-C (ddpc_experiment.console.app)."""
    from ddpc_experiment.console.app import run

    return run(args)


def cmd_param(args) -> int:
    """Like `ros2 param list/get/set/describe`: rclpy's parameter client on any node of the domain, from a
    node named ``ddpc_param``; values are read as ``ros2 param set`` reads them."""
    import rclpy
    from rcl_interfaces.msg import Parameter as ParameterMessage
    from rclpy.node import Node
    from rclpy.parameter import get_parameter_value, parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient

    from ddpc_common.ros import init

    init()
    target = args.node if args.node.startswith("/") else "/" + args.node
    node = Node("ddpc_param", namespace=args.namespace or None)
    client = AsyncParameterClient(node, target)

    def answer(future, what: str):
        rclpy.spin_until_future_complete(node, future, timeout_sec=args.timeout)
        if not future.done() or future.result() is None:
            raise TimeoutError(f"{target} did not answer {what} within {args.timeout:g} s")
        return future.result()

    try:
        if not client.wait_for_services(timeout_sec=args.timeout):
            raise TimeoutError(f"no parameter services of {target} within {args.timeout:g} s (is it running, on "
                               "this domain and discovery range?)")
        if args.action == "list":
            print("\n".join(sorted(answer(client.list_parameters(), "list").result.names)))
        elif args.action == "get":
            values = answer(client.get_parameters(args.names), "get").values
            for name, value in zip(args.names, values):
                print(f"{name}: {parameter_value_to_python(value)!r}")
        elif args.action == "describe":
            for item in answer(client.describe_parameters(args.names), "describe").descriptors:
                read_only = " (read-only while running)" if item.read_only else ""
                print(f"{item.name}: {item.description}{read_only}; {item.additional_constraints}")
        else:
            if len(args.names) != 2:
                print(f"{prog()} param set: give NAME VALUE (as ros2 param set reads it: 40, 0.5, manual, "
                      "[1.0e-5, 2.0e-5])", file=sys.stderr)
                return 2
            name, text = args.names
            request = ParameterMessage(name=name, value=get_parameter_value(text))
            result = answer(client.set_parameters([request]), "set").results[0]
            if not result.successful:
                print(f"{prog()} param set: {target} refused {name} = {text}: {result.reason}", file=sys.stderr)
                return 1
            print(f"{target}: {name} = {text} set (in force from its next sample)")
    except TimeoutError as error:
        print(f"{prog()} param {args.action}: {error}", file=sys.stderr)
        return 1
    finally:
        node.destroy_node()
    return 0
