"""A node that listens to every ddpc topic and keeps the samples by index, so a run
over DDS can be turned back into a :class:`Trajectory` and scored like the core."""

from __future__ import annotations

import time

from ddpc_common import contract
from ddpc_common.node_base import DdpcNode
from ddpc_common.writers import ROLE_WRITERS, WriterPolicy
from ddpc_experiment.bags.samples import SampleStore


class CollectorNode(DdpcNode):
    """Subscribes to every topic; ``on_raw(topic, dims, offset, data)`` is called for each valid message.

    ``shapes`` (``topic_shapes(scenario)``): the sizes of the run; a message of other sizes (a rogue
    writer) is rejected and counted, so it cannot size the store.
    ``hold_plant``: subscribe to ``levels`` only SETTLE s after every other topic has a publisher. A plant that
    waits for this collector among its levels readers then cannot start before the collector has
    found every node of the run (discovery between two of the nodes can be slower than the run).
    Writers: every valid message goes to ``on_raw`` (a recorder keeps them all), but only those of the
    topic's ddpc node in this namespace (``ROLE_WRITERS``) go into the store that the metrics are made of;
    the others are counted in ``foreign`` (per topic).
    """

    default_name = "collector"
    # s between finding the last writer and reading levels (releasing the plant). DDS matches a writer and a
    # reader on each side separately: this reader may see a writer before that writer sends to it (under
    # load 0.6 s and more after: a run lost the controller's first 7 diagnostics; with 1 s a three-process
    # run on a CI host ended incomplete)
    SETTLE = 2.0

    def __init__(self, node_name: str | None, namespace: str, samples: int, hold_plant: bool = False,
                 shapes: dict | None = None, writers: dict | None = None, attributed: bool = True, **node_options):
        """``writers``: topic -> the nodes trusted for it, over ``ROLE_WRITERS`` (a user's plant: its name);
        ``node_options`` go to rclpy's Node (``cli_args``: remappings)."""
        super().__init__(node_name, namespace=namespace, attributed=attributed, **node_options)
        self.store = SampleStore(samples)
        self.shapes = dict(shapes or {})  # topic -> payload shape of the run (others are rejected); {}: any
        self.received = 0  # every message taken from the readers, valid or not
        self.roles = WriterPolicy(self.get_namespace(), {**ROLE_WRITERS, **(writers or {})})
        self.foreign: dict[str, int] = {}  # topic -> valid messages from writers other than the topic's node
        self.levels_subscribed = False
        self._found_all_at: float | None = None  # monotonic time every writer but the plant's was found
        for spec in contract.ALL_TOPICS:
            if spec is not contract.LEVELS:
                self._subscribe(spec)
        if hold_plant:
            self._release_timer = self.create_timer(0.05, self._release_plant)
        else:
            self._subscribe(contract.LEVELS)

    def _subscribe(self, spec) -> None:
        self.array_subscription(spec, lambda dims, off, data: self.on_message(spec, dims, off, data), keep_all=True)
        self.levels_subscribed = self.levels_subscribed or spec is contract.LEVELS

    def without_publisher(self) -> list[str]:
        """The topics (other than levels) on which no publisher has been found yet."""
        return [spec.name for spec in contract.ALL_TOPICS if spec is not contract.LEVELS
                and spec not in contract.OPTIONAL_TOPICS and self._writers_found(spec) == 0]

    def _writers_found(self, spec) -> int:
        return self.publisher_count(spec) if spec.name in self._subscriptions_by_topic else \
            self.count_publishers(spec.name)

    def _release_plant(self) -> None:
        if self.without_publisher():
            self._found_all_at = None
            return
        now = time.monotonic()
        if self._found_all_at is None:
            self._found_all_at = now
        if now - self._found_all_at >= self.SETTLE:
            self._subscribe(contract.LEVELS)
            self._release_timer.cancel()

    def on_message(self, spec, dims, data_offset, data) -> None:
        self.received += 1
        message = self.receive(spec, dims, data_offset, data, self.shapes.get(spec.name))
        if message is None:
            return
        writer = self.source.writer
        if self.roles.permits(spec.name, writer):
            self.store.add(spec.name, message)
        else:
            self.foreign[spec.name] = self.foreign.get(spec.name, 0) + 1
            self.roles.new_unexpected(spec.name, [writer])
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
