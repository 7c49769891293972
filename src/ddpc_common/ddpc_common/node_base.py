"""What every ddpc node shares: receiving with validation and counting, and ``main``.

A node is a small class over a pure block. It talks only to a *context*
(publisher, subscription, timer, logger, parameters, shutdown) that one of the
runtimes provides: rclpy where it imports, Cyclone DDS otherwise.
"""

from __future__ import annotations

import collections
import os
import sys
import time

from . import contract
from .parameters import EXIT_BAD_PARAMETER, ParameterError, ParameterSpec, parse_ros_arguments, resolve_parameters

LOG_INTERVAL = 1.0  # s: at most one log line per kind of rejected message per second


class DdpcNode:
    """Base class: ``receive`` validates a message against the contract and counts rejects."""

    def __init__(self, context):
        self.context = context
        self.parameters = context.parameters
        self.rejected = collections.Counter()
        self._last_log: dict[str, float] = {}

    def receive(self, spec: contract.TopicSpec, dims, data_offset, data, shape=None):
        """The decoded :class:`~ddpc_common.contract.ArrayMessage`, or None if rejected (and counted)."""
        try:
            return contract.decode(spec, dims, data_offset, data, shape)
        except contract.ContractError as error:
            self.reject(error.kind, str(error))
            return None

    def reject(self, kind: str, text: str) -> None:
        self.rejected[kind] += 1
        self.warn_limited(f"reject:{kind}", f"rejected message ({kind}, {self.rejected[kind]} so far): {text}")

    def warn_limited(self, key: str, text: str) -> None:
        """A warning, at most once per LOG_INTERVAL for each ``key``."""
        now = time.monotonic()
        if now - self._last_log.get(key, -LOG_INTERVAL) >= LOG_INTERVAL:
            self._last_log[key] = now
            self.context.logger.warning(text)

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def rejected_counts(self) -> list[float]:
        """One count per kind, in the order of contract.REJECT_KINDS (the tail of every diagnostics payload)."""
        return [float(self.rejected[kind]) for kind in contract.REJECT_KINDS]


def rclpy_available() -> bool:
    if os.environ.get("DDPC_RUNTIME", "").lower() == "cyclonedds":
        return False
    try:
        import rclpy  # noqa: F401
    except ImportError:
        return False
    return True


def build_cyclone_node(node_class, default_name: str, specs: list[ParameterSpec], argv: list[str]):
    """Parse the ROS command line, validate parameters and build ``node_class`` on Cyclone DDS."""
    from .cyclone_runtime import CycloneNodeContext

    args = parse_ros_arguments(argv)
    name = args.node_name or default_name
    full_name = f"{args.namespace.rstrip('/')}/{name}"
    values = resolve_parameters(specs, args, full_name)
    return node_class(CycloneNodeContext(name, args.namespace, values))


def run_node(node_class, default_name: str, specs: list[ParameterSpec], argv=None) -> int:
    """``main()`` body shared by the three executables: rclpy if present, else Cyclone DDS."""
    argv = sys.argv[1:] if argv is None else argv
    if "-h" in argv or "--help" in argv:
        print(f"usage: {default_name} [--ros-args -p name:=value ... -r __ns:=/ns -r __node:=name "
              f"--params-file file.yaml]\n\nparameters:")
        for spec in specs:
            print(f"  {spec.name} (default {spec.default!r}; {spec.valid_range()}): {spec.description}")
        return 0
    if rclpy_available():
        from .rclpy_runtime import run_rclpy_node

        return run_rclpy_node(node_class, default_name, specs, argv)
    import logging

    from .cyclone_runtime import CycloneExecutor

    logging.basicConfig(level=logging.INFO, format="[%(levelname)s] [%(name)s]: %(message)s")
    try:
        node = build_cyclone_node(node_class, default_name, specs, argv)
    except (ParameterError, ValueError) as error:  # the pure classes raise ValueError subclasses
        print(f"[{default_name}] invalid parameter: {error}", file=sys.stderr)
        return EXIT_BAD_PARAMETER
    return CycloneExecutor(node).spin_until_interrupted()
