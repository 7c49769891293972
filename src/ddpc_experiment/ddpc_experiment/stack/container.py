"""``ddpc_container``: many ddpc nodes in one process, on one EventsExecutor (the ROS 2 composition idea).

    python -m ddpc_experiment.stack.container /loop0001/plant_node /loop0001/estimator_node \\
        /loop0001/controller_node /loop0002/plant_node ... --ros-args --params-file fleet.yaml

Each positional argument is a fully qualified node name whose last part says what it
is (plant_node, quadruple_tank_node, estimator_node, controller_node); its parameters
come from the ``/loop0001/plant_node:`` section of the params files (ROS params-file
format, ``/**`` for all). The process ends when every node has finished (``samples``),
or on Ctrl-C or SIGTERM. Exit status as the node executables: 0 (finished or stopped), 2 for a bad parameter.

``--lean`` (before ``--ros-args``) builds the nodes without rclpy's parameter services, type description
service and ``/rosout`` writer: about 5 DDS endpoints a node instead of about 25. Their parameters come from
the command line and params files only (``ros2 param`` and the console's settings form do not reach them;
the scenario's ``operations`` still apply), and they log to the process's output only. A participant's
cost to build and to discover an endpoint grows with the endpoints there are: a fleet of a thousand loops
starts only so (README, "Fleet").

``--tally=TOPIC`` (before ``--ros-args``) sends what the nodes publish on their diagnostics topics, a few
figures a sample (stack/tally.py), on ``TOPIC`` every TALLY_PERIOD s: how a fleet watches its loops.

The nodes subscribe without writer attribution (node_base.DdpcNode, ``attributed``): an unexpected writer on a
guarded topic puts a node into its safe action instead of having its messages refused one by one.
"""

from __future__ import annotations

import os
import signal
import sys

from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from ddpc_common.errors import ParameterError
from ddpc_common.node_main import exit_with_parent
from ddpc_common.parameters import EXIT_BAD_PARAMETER
from ddpc_common.ros import NodeExecutor, init
from ddpc_experiment.stack import tally
from ddpc_experiment.stack.in_process import NODES, PLANTS

LEAN = "--lean"
LEAN_OPTIONS = {"start_parameter_services": False, "enable_rosout": False}  # rclpy's Node options
LEAN_ARGUMENTS = ["-p", "start_type_description_service:=false"]  # rclpy's parameter, for every node here

KINDS = {node_class.default_name: node_class for node_class in (*PLANTS.values(), *(c for c, _ in NODES))}
TALLY_KINDS = {**{c.default_name: tally.PLANT for c in PLANTS.values()}, "estimator_node": tally.ESTIMATOR,
               "controller_node": tally.CONTROLLER}

TALLY = "--tally="
TALLY_PERIOD = 1.0  # s between two tally messages
# a fleet's reader that matches after the first samples still gets them: the last TALLY_DEPTH messages are kept
TALLY_DEPTH = 600
TALLY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=TALLY_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


class TallyNode(Node):
    """Sends the records of ``nodes``' diagnostics (stack/tally.py) on ``topic`` every TALLY_PERIOD s; done
    once every one of them is, after its last records went out (the executor then waits for the fleet's
    acknowledgement, ros.NodeExecutor)."""

    def __init__(self, topic: str, nodes: list):
        namespace, _, name = topic.rpartition("/")
        super().__init__(f"{name}_tally", namespace=namespace or "/", start_parameter_services=False,
                         enable_rosout=False)
        self.done = False
        self.nodes = nodes
        self.tally = tally.Tally()
        for position, node in enumerate(nodes):
            kind = TALLY_KINDS[node.get_name()]
            node.tap(tally.TOPICS[kind], self.tally.recorder(position, kind))
        self.publisher = self.create_publisher(Float64MultiArray, topic, TALLY_QOS)
        self.create_timer(TALLY_PERIOD, self.send)

    def send(self) -> None:
        finished = all(node.done for node in self.nodes)
        records = self.tally.take()
        if records:
            message = Float64MultiArray()
            message.layout.dim = [MultiArrayDimension(label="record", size=len(records) // tally.RECORD,
                                                      stride=len(records)),
                                  MultiArrayDimension(label="field", size=tally.RECORD, stride=tally.RECORD)]
            message.data = records
            self.publisher.publish(message)
        self.done = finished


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
    lean = LEAN in names
    topics = [name[len(TALLY):] for name in names if name.startswith(TALLY)]
    names = [name for name in names if name != LEAN and not name.startswith(TALLY)]
    if lean:
        ros_args = [*(ros_args or ["--ros-args"]), *LEAN_ARGUMENTS]
    exit_with_parent()
    try:
        if not names:
            raise ParameterError("no nodes given: valid is one or more /<namespace>/<kind> (and "
                                 f"{LEAN}, {TALLY}TOPIC) before --ros-args")
        if len(topics) > 1 or (topics and not topics[0].startswith("/")):
            raise ParameterError(f"tally {' '.join(topics)!r} is invalid: valid is one {TALLY}/absolute/topic")
        init(["ddpc_container", *ros_args], own_signals=True)
        nodes = []
        for full_name in names:
            namespace, name = split(full_name)
            nodes.append(KINDS[name](name, namespace=namespace, attributed=False, **(LEAN_OPTIONS if lean else {})))
        tallies = [TallyNode(topic, nodes) for topic in topics]
    except (ParameterError, ParameterException) as error:
        print(f"[ddpc_container] invalid parameter: {error}", file=sys.stderr)
        return EXIT_BAD_PARAMETER
    executor = NodeExecutor(*nodes, *tallies, events=True)
    lean_note = " (lean: no parameter services, no /rosout)" if lean else ""
    tally_note = f", their tally on {topics[0]}" if topics else ""
    print(f"[ddpc_container] {len(nodes)} nodes on rclpy{lean_note}{tally_note}", flush=True)
    stopped_by = executor.spin_until_interrupted()
    if stopped_by:
        print(f"[ddpc_container] stopped ({signal.Signals(stopped_by).name})", flush=True)
        executor.shutdown()
        return 0
    # Every node finished, and its readers acknowledged what it wrote (or LINGER passed): the process ends
    # without destroying its endpoints one by one. Each destruction is announced to every participant on the
    # host (rmw republishes the participant's graph information on every change), so the end of a fleet's
    # containers, thousands of endpoints each, took both cores for a minute and made the last samples of the
    # loops still running late (200 loops: 30 late samples, none so); the others drop the participant that
    # goes with the process, and its endpoints with it, when its lease runs out.
    print(f"[ddpc_container] finished ({len(nodes)} nodes)", flush=True)
    sys.stderr.flush()
    os._exit(0)


if __name__ == "__main__":
    raise SystemExit(main())
