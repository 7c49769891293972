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
        self.writers = 0  # what publisher_count answers
        self.done = False

    def publisher(self, spec):
        self.sent[spec.name] = []

        def publish(sample, time_s, values):
            self.sent[spec.name].append(contract.encode(spec, sample, time_s, values))

        return publish

    def subscription(self, spec, callback, keep_all=False):
        self.callbacks[spec.name] = callback

    def timer(self, period, callback):
        self.timers.append((period, callback))

    def subscriber_count(self, spec):
        return self.readers

    def publisher_count(self, spec):
        return self.writers

    def shutdown(self):
        self.done = True

    def close(self):
        self.callbacks, self.timers = {}, []

    def deliver(self, spec, sample, time_s, values):
        self.callbacks[spec.name](*contract.encode(spec, sample, time_s, values))

    def deliver_raw(self, topic, dims, offset, data):
        self.callbacks[topic](dims, offset, data)

    def last(self, topic):
        dims, offset, data = self.sent[topic][-1]
        return contract.decode(next(s for s in contract.ALL_TOPICS if s.name == topic), dims, offset, data)
