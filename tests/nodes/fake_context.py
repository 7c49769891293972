"""A real ddpc node that is never spun: its callbacks are driven by hand and what it publishes is kept.

``probe(NodeClass, **parameters)`` builds the node (rclpy, on this test process's private domain and
loopback) and returns ``(node, ctx)``; ``ctx`` delivers messages straight into the node's callbacks, as if
written by a given writer at a given time, keeps every message the node publishes (``sent``, ``last``) and
every status it puts on /diagnostics (``health``), runs its timers, and stands in for what discovery would
say (``readers``, ``writer_count``, ``discovered``). conftest.py destroys the nodes after each test.
"""

import itertools
import logging

from ddpc_common import contract
from ddpc_common.parameters import ros_arguments
from ddpc_common.writers import UNKNOWN

NODES = []  # every node built here, destroyed by tests/conftest.py after each test
_names = itertools.count()


class Probe:
    def __init__(self, node):
        self.node = node
        self.sent: dict[str, list] = {name: [] for name in node._publishers_by_topic}
        self.health: list = []  # (health.Health, None): every status published on /diagnostics
        self.readers = 0  # what subscriber_count answers
        self.writer_count = 0  # what publisher_count answers (else the writers discovered)
        self.discovered: dict[str, list] = {}  # topic -> Writer list that the graph would show
        node._write = self._write
        node._publish_status = self._publish_status
        node.subscriber_count = lambda spec: self.readers
        node.publisher_count = lambda spec: self.writer_count or len(self.discovered.get(spec.name, []))
        node.writers_of = lambda topic, grace=None: list(self.discovered.get(topic, []))
        if node._health_publisher is None:
            node._health_publisher = object()  # statuses go to self.health only
        node.get_logger = lambda: _LOGGER  # what the node logs reaches pytest's caplog (logger "fake")
        if node.live is not None:
            node.live.logger = _LOGGER

    def _publish_status(self, status):
        self.health.append((status, None))
        self.node._published_level = status.level

    def _write(self, spec, publisher, message):
        self.sent.setdefault(spec.name, []).append(
            ([(d.label, d.size, d.stride) for d in message.layout.dim], message.layout.data_offset,
             list(message.data)))

    @property
    def callbacks(self) -> dict:
        return self.node._callbacks

    @property
    def done(self) -> bool:
        return self.node.done

    @property
    def timers(self) -> list:
        """(period s, callback) of every timer of the node, in creation order."""
        return [(timer.timer_period_ns * 1e-9, timer.callback) for timer in self.node.timers]

    def run_timers(self) -> None:
        for _, callback in self.timers:
            callback()

    def set_parameters(self, changes, caller="a test"):
        """A live change as ros2 param set makes it, once rclpy's descriptor checks have passed."""
        return self.node.live.set_parameters(changes, caller)

    def deliver(self, spec, sample, time_s, values, source=None):
        """Deliver one message, as if written by ``source`` (a MessageSource; None: unknown writer and time)."""
        self.node.deliver(spec.name, *contract.encode(spec, sample, time_s, values), source or UNKNOWN)

    def deliver_raw(self, topic, dims, offset, data):
        self.node.deliver(topic, dims, offset, data)

    def last(self, topic):
        dims, offset, data = self.sent[topic][-1]
        return contract.decode(next(s for s in contract.ALL_TOPICS if s.name == topic), dims, offset, data)


_LOGGER = logging.getLogger("fake")


def probe(node_class, *args, attributed=True, **parameters):
    """(node, Probe) of ``node_class`` named ``fake`` with ``parameters``, given on its ROS command line
    (``-p name:=value`` as ``ddpc run`` writes them, read by rcl); ``args`` go first (a collector's)."""
    if args:
        node = node_class("fake", "", *args, attributed=attributed, **parameters)
    else:
        node = node_class("fake", attributed=attributed, cli_args=ros_arguments(parameters))
    NODES.append(node)
    return node, Probe(node)


def resolved(node_class, argv, namespace=None) -> dict:
    """The parameters ``node_class`` resolves from the ROS command line ``argv`` (rcl reads -p and params
    files; the node declares and checks), the node destroyed again."""
    node = node_class(namespace=namespace, cli_args=list(argv))
    try:
        return dict(node.parameters)
    finally:
        node.destroy_node()
