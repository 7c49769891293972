"""``main()`` of the node executables.

Exit status: 0 when the node finished (``samples`` reached) or was stopped by
its operator (Ctrl-C, SIGTERM: it logs "stopped" and its last line, which
reaches ``/rosout``), 2 for a bad parameter (value, type, or an
inconsistency the node finds while building its blocks). Any other error while running is a crash:
it propagates with its traceback (exit status 1), it is not "invalid parameter".
"""

from __future__ import annotations

import ctypes
import faulthandler
import os
import signal
import sys
import threading
import time

from rclpy.exceptions import ParameterException
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.utilities import get_rmw_implementation_identifier

from .errors import ParameterError
from .parameters import EXIT_BAD_PARAMETER, deprecated, documented
from .ros import NodeExecutor, init

RCLError = rclpy_implementation.RCLError  # rcl refused something: the command line, the SROS2 keystore


def print_help(default_name: str, specs) -> None:
    print(f"usage: {default_name} [--ros-args -p name:=value ... -r __ns:=/ns -r __node:=name "
          f"--params-file file.yaml]\n\nparameters (read at start-up):")
    for spec in documented(specs):
        print(f"  {spec.name} (default {spec.default!r}; {spec.valid_range()}): {spec.text}")
    for item in deprecated(specs):
        print(f"  {item.spec.name}: deprecated, use {item.instead}")


PR_SET_PDEATHSIG = 1  # linux/prctl.h
PARENT_POLL = 1.0  # s between two looks at whether the process that started this one still runs
# s a node started by ddpc.py run or fleet may take from its last line to its exit (rclpy's shutdown at exit
# included) before it writes its threads' stacks to its log; the starter gives up after ros.NodeExecutor.LINGER
EXIT_REPORT = 10.0


def _running(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as handle:
            return handle.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except (OSError, IndexError):
        return False


def _stop_when_gone(pid: int) -> None:
    while _running(pid):
        time.sleep(PARENT_POLL)
    os.kill(os.getpid(), signal.SIGTERM)


def exit_with_parent(environ=None) -> bool:
    """Stop (SIGTERM) this process when the one that started it dies, even by SIGKILL, so that it leaves
    no node behind. ``DDPC_EXIT_WITH_PARENT`` holds the starter's PID (``ddpc.py run`` and ``fleet`` set it
    for their children): a thread looks at it every PARENT_POLL s, also when a wrapper stands between
    (``ros2 run``), and Linux's parent-death signal covers the direct parent. True when it was set up."""
    value = (os.environ if environ is None else environ).get("DDPC_EXIT_WITH_PARENT", "")
    if not value.isdigit() or not sys.platform.startswith("linux"):
        return False
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    threading.Thread(target=_stop_when_gone, args=(int(value),), name="ddpc-exit-with-parent", daemon=True).start()
    return True


def run_node(node_class, argv=None) -> int:
    """Build ``node_class`` (a DdpcNode with its ``default_name`` and ``specs``) on the ROS command line
    ``argv`` (rclpy reads ``-p``, ``-r``, ``--params-file``, ``--enclave``) and spin it."""
    argv = sys.argv[1:] if argv is None else argv
    if "-h" in argv or "--help" in argv:
        print_help(node_class.default_name, node_class.specs)
        return 0
    watched = exit_with_parent()
    name = node_class.default_name
    try:
        init(["ddpc", *argv], own_signals=True)  # the process's context: --enclave, log levels
        node = node_class(cli_args=list(argv))  # the node's own: also when the context was made before (tests)
    except (ParameterError, ParameterException) as error:
        print(f"[{name}] invalid parameter: {error}", file=sys.stderr)
        return EXIT_BAD_PARAMETER
    except RCLError as error:  # rcl refused the command line, or SROS2 found no keystore or enclave
        print(f"[{name}] {error}", file=sys.stderr)
        return EXIT_BAD_PARAMETER
    node.get_logger().info(f"started on rclpy ({get_rmw_implementation_identifier()}) in namespace "
                           f"{node.get_namespace()}" + (f": {node.describe()}" if node.describe() else ""))
    executor = NodeExecutor(node)
    stopped_by = executor.spin_until_interrupted()
    node.get_logger().info((f"stopped ({signal.Signals(stopped_by).name})" if stopped_by else "finished")
                           + f": {node.summary()}")
    if watched:  # its starter waits for it to exit: if it does not, its log says where it is
        faulthandler.dump_traceback_later(EXIT_REPORT)
    executor.shutdown()
    return 0
