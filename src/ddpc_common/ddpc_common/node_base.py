"""What every ddpc node shares: receiving with validation and counting, and an executor base.

A node is a small class over a pure block. It talks only to a *context*
(:class:`~ddpc_common.context.NodeContext`: publisher, subscription, timer,
logger, parameters, shutdown) that one of the runtimes provides: rclpy where
it imports, Cyclone DDS otherwise. ``node_main.run_node`` is the executables' main.
"""

from __future__ import annotations

import collections
import contextlib
import time

from . import contract
from .errors import ParameterError

LOG_INTERVAL = 1.0  # s: at most one log line per kind of rejected message per second


@contextlib.contextmanager
def configuration(*error_types: type[Exception]):
    """Turn the pure blocks' own validation errors, raised while a node builds them from
    its parameters, into :class:`ParameterError` (exit status 2 at start-up)."""
    try:
        yield
    except error_types as error:
        raise ParameterError(str(error)) from error


class DdpcNode:
    """Base class: ``receive`` validates a message against the contract and counts rejects."""

    def __init__(self, context):
        self.context = context
        self.parameters = context.parameters
        self.rejected = collections.Counter()
        self._last_log: dict[str, float] = {}

    def describe(self) -> str:
        """One line for the start-up log: what this node runs (subclasses say more)."""
        return ""

    def summary(self) -> str:
        """One line for the log at the end."""
        return f"rejected {self.rejected_total} message(s)"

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


class ContextNode:
    """The smallest node: a context and nothing else (tools that only publish or subscribe)."""

    def __init__(self, context):
        self.context = context


class NodeExecutor:
    """Spins nodes (objects with a ``context``) until all of them asked to shut down.

    A runtime implements ``_attach(node)``, ``_detach(node)`` and ``_dispatch(timeout)``
    (wait up to ``timeout`` s and run what is due).
    """

    def __init__(self, *nodes):
        self.nodes = []
        for node in nodes:
            self.add_node(node)

    def add_node(self, node) -> None:
        self.nodes.append(node)
        self._attach(node)

    def spin_once(self, timeout: float = 0.1) -> None:
        self._dispatch(timeout)
        for node in [n for n in self.nodes if n.context.done]:
            self._retire(node)

    def _retire(self, node) -> None:
        """Take a finished node off the executor and delete its entities."""
        self._detach(node)
        node.context.close()
        self.nodes.remove(node)

    def shutdown(self) -> None:
        """Retire every node (for ``finally`` blocks of tools and tests)."""
        for node in list(self.nodes):
            self._retire(node)

    def spin(self) -> None:
        while self.nodes:
            self.spin_once()

    def spin_until_interrupted(self) -> int:
        """``spin()`` for a command's main: 0 when every node is done, 130 on Ctrl-C."""
        try:
            self.spin()
        except KeyboardInterrupt:
            return 130
        return 0

    def _attach(self, node) -> None:
        raise NotImplementedError

    def _detach(self, node) -> None:
        raise NotImplementedError

    def _dispatch(self, timeout: float) -> None:
        raise NotImplementedError
