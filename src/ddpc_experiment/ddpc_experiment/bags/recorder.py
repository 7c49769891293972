"""The recorder: a collector that also writes every message into a rosbag2 MCAP bag, and /parameter_events,
the audit trail of every parameter change (issue 17)."""

from __future__ import annotations

from ddpc_common.node_base import parameter_events_subscription
from ddpc_experiment.bags.bag import PARAMETER_EVENTS, BagWriter
from ddpc_experiment.bags.collector import CollectorNode


class RecorderNode(CollectorNode):
    default_name = "ddpc_recorder"

    def __init__(self, node_name: str | None, namespace: str, samples: int, bag: BagWriter, hold_plant: bool = False,
                 shapes: dict | None = None, writers: dict | None = None, attributed: bool = True):
        self.bag = bag
        self.last_time = 0.0  # s, the newest levels sample seen: where a parameter event goes on the bag's clock
        super().__init__(node_name, namespace, samples, hold_plant, shapes, writers, attributed)
        parameter_events_subscription(self, self.on_parameter_event)

    def on_raw(self, topic, dims, data_offset, data, message) -> None:
        if topic == "levels":
            self.last_time = max(self.last_time, message.time)
        self.bag.write(topic, dims, data_offset, data, message.time)

    def on_parameter_event(self, payload: bytes) -> None:
        """A change seen after the levels of the sample at ``last_time``: it is in force from a later sample
        (the node logs which)."""
        self.bag.write_serialized(PARAMETER_EVENTS, bytes(payload), self.bag.start_ns + int(round(self.last_time * 1e9)))
