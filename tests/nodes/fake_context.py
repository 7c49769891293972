"""A node context with no middleware: the node logic alone, driven by hand."""

import logging

from ddpc_common import contract
from ddpc_common.parameters import RosArguments, resolve_parameters


class FakeContext:
    """A :class:`~ddpc_common.context.NodeContext` with no middleware: what is published is kept in ``sent``."""

    def __init__(self, specs, **parameters):
        self.name, self.namespace = "fake", ""
        self.parameters = resolve_parameters(specs, RosArguments(parameters=parameters), "/fake")
        self.logger = logging.getLogger("fake")
        self.sent: dict[str, list] = {}
        self.callbacks: dict[str, object] = {}
        self.timers = []
        self.readers = 0  # what subscriber_count answers
        self.writer_count = 0  # what publisher_count answers
        self.done = False
        self.source = None  # MessageSource of the message being delivered
        self.attributes_writers = True  # like Cyclone; set False to act like rclpy
        self.discovered: dict[str, list] = {}  # topic -> Writer list that writers() answers

    def publisher(self, spec):
        self.sent[spec.name] = []

        def publish(sample, time_s, values):
            self.sent[spec.name].append(contract.encode(spec, sample, time_s, values))

        return publish

    def health_publisher(self):
        self.health = []  # (health.Health, time s), every status published

        def publish(status, time_s):
            self.health.append((status, time_s))

        return publish

    def subscription(self, spec, callback, keep_all=False):
        self.callbacks[spec.name] = callback

    def timer(self, period, callback, phase=0.0):
        self.timers.append((period, callback))

    def subscriber_count(self, spec):
        return self.readers

    def publisher_count(self, spec):
        return self.writer_count or len(self.discovered.get(spec.name, []))

    def writers(self, spec):
        return list(self.discovered.get(spec.name, []))

    def serve_parameters(self, store, offer=True):
        self.store = store  # what ros2 param set would reach: tests call set_parameters

    def set_parameters(self, changes, caller="a test"):
        return self.store.set_parameters(changes, caller)

    def shutdown(self):
        self.done = True

    def acknowledged(self, timeout=0.0):
        return True

    def close(self):
        self.callbacks, self.timers = {}, []

    def deliver(self, spec, sample, time_s, values, source=None):
        """Deliver one message, as if written by ``source`` (a MessageSource; None: unknown writer and time)."""
        self.source = source
        try:
            self.callbacks[spec.name](*contract.encode(spec, sample, time_s, values))
        finally:
            self.source = None

    def run_timers(self):
        for _, callback in list(self.timers):
            callback()

    def deliver_raw(self, topic, dims, offset, data):
        self.callbacks[topic](dims, offset, data)

    def last(self, topic):
        dims, offset, data = self.sent[topic][-1]
        return contract.decode(next(s for s in contract.ALL_TOPICS if s.name == topic), dims, offset, data)
