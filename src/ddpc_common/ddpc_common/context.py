"""What a ddpc node needs from its runtime (Cyclone DDS, rclpy, or the tests' fake).

A node class talks only to this; the runtimes (cyclone_runtime.py,
rclpy_runtime.py) and tests/nodes/fake_context.py implement it.
"""

from __future__ import annotations

from typing import Callable, Protocol

from .contract import TopicSpec
from .writers import MessageSource, Writer

# callback(dims as [(label, size, stride)], data_offset, data) for every message received
MessageCallback = Callable[[list, int, object], None]
# publish(sample index, sample time in s, values)
Publish = Callable[[int, float, object], None]


class NodeContext(Protocol):
    name: str
    namespace: str
    parameters: dict  # validated values by parameter name
    logger: object  # .info / .warning / .error
    done: bool  # set by shutdown(); the executor then retires the node
    source: MessageSource | None  # of the message being delivered (set by the runtime before each callback)
    attributes_writers: bool  # True if ``source.writer`` names each message's writer (Cyclone), False (rclpy)

    def publisher(self, spec: TopicSpec) -> Publish: ...

    def health_publisher(self) -> Callable[[object, float], None]:
        """publish(health.Health, time in s): the node's status on /diagnostics (diagnostic_msgs/DiagnosticArray)."""
        ...

    def subscription(self, spec: TopicSpec, callback: MessageCallback, keep_all: bool = False) -> None: ...

    def timer(self, period: float, callback: Callable[[], None], phase: float = 0.0) -> None:
        """``callback`` every ``period`` s; ``phase`` (s, 0 <= phase < period) shifts when in the period it fires."""
        ...

    def subscriber_count(self, spec: TopicSpec) -> int:
        """Readers matched by this node's writer of ``spec``."""
        ...

    def publisher_count(self, spec: TopicSpec) -> int:
        """Writers found for this node's subscription of ``spec``."""
        ...

    def writers(self, spec: TopicSpec) -> list[Writer]:
        """The writers discovered for this node's subscription of ``spec``, with their ROS nodes."""
        ...

    def serve_parameters(self, store, offer: bool = True) -> object:
        """Offer the ROS 2 parameter services on ``store`` (live_parameters.ParameterStore): ros2 param set
        reaches ``store.set_parameters``, and accepted changes are announced on /parameter_events (``offer``
        False: no services, only :meth:`set_parameters`; rclpy offers its own services regardless)."""
        ...

    def set_parameters(self, changes: dict, caller: str) -> tuple[bool, str]:
        """Change parameters from inside the node (a scenario's operations) as a client would: through the
        store, announced on /parameter_events. (accepted, reason)."""
        ...

    def shutdown(self) -> None:
        """Stop: no more callbacks; the executor closes the node once :meth:`acknowledged`."""
        ...

    def acknowledged(self, timeout: float = 0.0) -> bool:
        """True once every matched reader acknowledged what this node wrote (waiting up to ``timeout`` s)."""
        ...

    def close(self) -> None: ...
