"""What a run needs for its metrics, kept by sample index in preallocated arrays.

Used live (the recorder in ``ddpc.py run``) and offline (``ddpc.py report BAG``),
so both compute the metrics from the same data in the same way. Memory is
O(samples) floats, about 100 bytes a sample: a 10^5-sample run needs ~10 MB.
Weights and diagnostics go to the bag only; of those the store keeps the
sample indices seen and the last message.
"""

from __future__ import annotations

import numpy as np

from ddpc_common import contract
from ddpc_experiment.loop.trajectory import Trajectory

TOPICS = {spec.name: spec for spec in contract.ALL_TOPICS}
LAW_FIELD = contract.CONTROLLER_FIELDS.index("law")


class SampleStore:
    def __init__(self, samples: int):
        self.samples = samples
        self.times = np.zeros(samples + 1)
        # sized by the first message of each (r outputs, m inputs, l references)
        self.levels = np.zeros((samples + 1, 0))
        self.flows = np.zeros((samples, 0))
        self.references = np.zeros((samples, 0))
        self.laws = np.zeros(samples)
        self.present = {name: np.zeros(samples + 1, dtype=bool) for name in TOPICS}
        self.last: dict[str, contract.ArrayMessage] = {}
        self.conflicts: dict[str, set[int]] = {}  # topic -> samples that came again with other values
        self.applied: dict[int, np.ndarray] = {}  # sample -> the flows the plant reports applying

    def add(self, topic: str, message: contract.ArrayMessage) -> None:
        k = message.sample
        limit = self.samples + 1 if topic == "levels" else self.samples
        if k >= limit:
            return  # beyond the run (a node that goes on)
        array = {"levels": "levels", "flows": "flows", "reference": "references"}.get(topic)
        if array is not None and getattr(self, array).shape[1] != message.values.size:
            if self.present[topic].any():
                return  # a message of another size than the run's (the nodes reject it too)
            setattr(self, array, np.zeros((len(getattr(self, array)), message.values.size)))
        if self.present[topic][k]:
            if not np.array_equal(self._stored(topic, k, message), message.values):
                self.conflicts.setdefault(topic, set()).add(k)  # two writers: the first one is kept
            return
        self.present[topic][k] = True
        self.last[topic] = message
        if topic == "levels":
            self.levels[k], self.times[k] = message.values, message.time
        elif topic == "flows":
            self.flows[k] = message.values
        elif topic == "reference":
            self.references[k] = message.values
        elif topic == "controller/diagnostics":
            self.laws[k] = message.values[LAW_FIELD]
        elif topic == "plant/diagnostics" and self.flows.shape[1]:
            self.applied[k] = message.values[: self.flows.shape[1]].copy()

    def _stored(self, topic: str, k: int, message):
        """What is kept of ``topic`` at sample k (for a topic the store keeps no array: the new values)."""
        array = {"levels": self.levels, "flows": self.flows, "reference": self.references}.get(topic)
        return message.values if array is None else array[k]

    def count(self, topic: str) -> int:
        return int(self.present[topic].sum())

    @property
    def measured(self) -> int:
        """How many samples of levels have arrived."""
        return self.count("levels")

    def complete(self) -> bool:
        return self.measured > self.samples and all(
            self.count(t) >= self.samples for t in ("flows", "reference", "controller/diagnostics"))

    def plant_complete(self) -> bool:
        """Every measurement is in (realtime: the controller may have missed samples; the plant held)."""
        return self.measured > self.samples

    def missing(self) -> dict[str, str]:
        """Per topic a run needs, how many samples are missing and which (the first few), e.g. ``"2 (0, 1)"``."""
        need = {"levels": self.samples + 1, "flows": self.samples, "reference": self.samples,
                "controller/diagnostics": self.samples}
        out = {}
        for topic, n in need.items():
            absent = np.flatnonzero(~self.present[topic][:n])
            shown = ", ".join(str(k) for k in absent[:5]) + (", ..." if len(absent) > 5 else "")
            out[topic] = f"{len(absent)} ({shown})" if len(absent) else "0"
        return out

    def late_samples(self) -> int:
        """Samples with no flows from the controller (the plant held the previous ones)."""
        return self.samples - self.count("flows")

    def _held(self, topic: str, values: np.ndarray) -> np.ndarray:
        """``values`` with each missing sample taken from the one before (the first present for a leading gap)."""
        present = self.present[topic][: len(values)]
        if not present.any():
            raise ValueError(f"no {topic} messages in this run")
        index = np.where(present, np.arange(len(values)), -1)
        index = np.maximum.accumulate(index)
        index[index < 0] = int(np.argmax(present))
        return values[index]

    def trajectory(self) -> Trajectory:
        """Row k for sample k. A sample the controller missed (realtime) takes the previous
        sample's flows, reference and law: what the plant's zero-order hold applied. A sample
        whose flows came twice with different values (two writers, in a bag that cannot say
        which wrote which) takes the flows the plant reports applying."""
        n = self.samples
        laws = self._held("controller/diagnostics", self.laws)
        flows = self._held("flows", self.flows)
        for k in self.conflicts.get("flows", ()):
            if k in self.applied and k < n:
                flows[k] = self.applied[k]
        return Trajectory(
            times=self.times[:n].copy(), levels=self.levels[:n].copy(), flows=flows,
            references=self._held("reference", self.references),
            training=laws == contract.LAW_CODES["training"], final_levels=self.levels[n].copy(),
        )
