"""The recorder: a collector that also writes every message into a rosbag2 MCAP bag."""

from __future__ import annotations

from ddpc_experiment.bags.bag import BagWriter
from ddpc_experiment.bags.collector import CollectorNode


class RecorderNode(CollectorNode):
    def __init__(self, context, samples: int, bag: BagWriter, hold_plant: bool = False, shapes: dict | None = None,
                 writers: dict | None = None):
        self.bag = bag
        super().__init__(context, samples, hold_plant, shapes, writers)

    def on_raw(self, topic, dims, data_offset, data, message) -> None:
        self.bag.write(topic, dims, data_offset, data, message.time)
