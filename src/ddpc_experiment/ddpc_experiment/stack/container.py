"""``ddpc_container``: many ddpc nodes in one process, on one EventsExecutor (the ROS 2 composition idea).

    python -m ddpc_experiment.stack.container /loop0001/plant_node /loop0001/estimator_node \\
        /loop0001/controller_node /loop0002/plant_node ... --ros-args --params-file fleet.yaml

Each positional argument is a fully qualified node name whose last part says what it
is (plant_node, quadruple_tank_node, estimator_node, controller_node); its parameters
come from the ``/loop0001/plant_node:`` section of the params files (ROS params-file
format, ``/**`` for all). The process ends when every node has finished (``samples``),
or on Ctrl-C or SIGTERM. Exit status as the node executables: 0 (finished or stopped), 2 for a bad parameter.
The nodes subscribe without writer attribution (node_base.DdpcNode, ``attributed``): an unexpected writer on a
guarded topic puts a node into its safe action instead of having its messages refused one by one.
"""

from __future__ import annotations

import signal
import sys

from rclpy.exceptions import ParameterException

from ddpc_common.errors import ParameterError
from ddpc_common.node_main import exit_with_parent
from ddpc_common.parameters import EXIT_BAD_PARAMETER
from ddpc_common.ros import NodeExecutor, init
from ddpc_experiment.stack.in_process import NODES, PLANTS

KINDS = {node_class.default_name: node_class for node_class in (*PLANTS.values(), *(c for c, _ in NODES))}


def split(full_name: str) -> tuple[str, str]:
    """(namespace, node name) of ``/ns/.../name``; the name must be one of KINDS."""
    namespace, _, name = full_name.rpartition("/")
    if not full_name.startswith("/") or name not in KINDS:
        raise ParameterError(f"node {full_name!r} is invalid: valid is /<namespace>/<kind>, kind one of "
                             f"{sorted(KINDS)}")
    return namespace or "/", name


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    cut = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    names, ros_args = argv[:cut], argv[cut:]
    exit_with_parent()
    try:
        if not names:
            raise ParameterError("no nodes given: valid is one or more /<namespace>/<kind> before --ros-args")
        init(["ddpc_container", *ros_args], own_signals=True)
        nodes = []
        for full_name in names:
            namespace, name = split(full_name)
            nodes.append(KINDS[name](name, namespace=namespace, attributed=False))
    except (ParameterError, ParameterException) as error:
        print(f"[ddpc_container] invalid parameter: {error}", file=sys.stderr)
        return EXIT_BAD_PARAMETER
    executor = NodeExecutor(*nodes, events=True)
    print(f"[ddpc_container] {len(nodes)} nodes on rclpy", flush=True)
    stopped_by = executor.spin_until_interrupted()
    if stopped_by:
        print(f"[ddpc_container] stopped ({signal.Signals(stopped_by).name})", flush=True)
    executor.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
