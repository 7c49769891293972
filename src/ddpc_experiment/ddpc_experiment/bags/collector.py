"""A node that listens to every ddpc topic and keeps the samples by index, so a run
over DDS can be turned back into a :class:`Trajectory` and scored like the core."""

from __future__ import annotations

from ddpc_common import contract
from ddpc_common.node_base import DdpcNode
from ddpc_experiment.bags.samples import SampleStore


class CollectorNode(DdpcNode):
    """Subscribes to every topic; ``on_raw(topic, dims, offset, data)`` is called for each valid message."""

    def __init__(self, context, samples: int):
        super().__init__(context)
        self.store = SampleStore(samples)
        self.received = 0  # every message taken from the readers, valid or not
        for spec in contract.ALL_TOPICS:
            context.subscription(spec, lambda dims, off, data, spec=spec: self.on_message(spec, dims, off, data),
                                 keep_all=True)

    def on_message(self, spec, dims, data_offset, data) -> None:
        self.received += 1
        message = self.receive(spec, dims, data_offset, data)
        if message is not None:
            self.store.add(spec.name, message)
            self.on_raw(spec.name, dims, data_offset, data, message)

    def on_raw(self, topic, dims, data_offset, data, message) -> None:
        """Hook for subclasses (the recorder)."""

    def drain(self, executor, quiet: float = 0.05) -> None:
        """Take what the readers still hold (a recorder told to stop): spin until ``quiet`` s pass with
        nothing new."""
        before = -1
        while self.received != before:
            before = self.received
            executor.spin_once(quiet)

    def complete(self) -> bool:
        return self.store.complete()

    def trajectory(self):
        return self.store.trajectory()
