"""Messages of a run kept by sample index, turned back into a :class:`Trajectory`.

Used live (the recorder in ``ddpc.py run``) and offline (``ddpc.py report BAG``),
so both compute the metrics from the same data in the same way.
"""

from __future__ import annotations

import numpy as np

from ddpc_common import contract

from .closed_loop import Trajectory

TOPICS = {spec.name: spec for spec in contract.ALL_TOPICS}


class SampleStore:
    def __init__(self, samples: int):
        self.samples = samples
        self.messages: dict[str, dict[int, contract.ArrayMessage]] = {name: {} for name in TOPICS}

    def add(self, topic: str, message: contract.ArrayMessage) -> None:
        self.messages[topic][message.sample] = message

    @property
    def measured(self) -> int:
        """How many samples of levels have arrived."""
        return len(self.messages["levels"])

    def complete(self) -> bool:
        m = self.messages
        return (len(m["levels"]) > self.samples
                and all(len(m[t]) >= self.samples for t in ("flows", "reference", "controller/diagnostics")))

    def missing(self) -> dict[str, int]:
        need = {"levels": self.samples + 1, "flows": self.samples, "reference": self.samples,
                "controller/diagnostics": self.samples}
        return {t: n - len(set(range(n)) & set(self.messages[t])) for t, n in need.items()}

    def plant_complete(self) -> bool:
        """Every measurement is in (realtime: the controller may have missed samples; the plant held)."""
        return len(self.messages["levels"]) > self.samples

    def late_samples(self) -> int:
        """Samples with no flows from the controller (the plant held the previous ones)."""
        return sum(1 for k in range(self.samples) if k not in self.messages["flows"])

    def trajectory(self) -> Trajectory:
        """Row k for sample k. A sample the controller missed (realtime) takes the previous
        sample's flows, reference and diagnostics: what the plant's zero-order hold applied."""
        m, n = self.messages, self.samples

        def stack(topic):
            rows, last = [], None
            for k in range(n):
                message = m[topic].get(k)
                if message is None and last is None:
                    message = m[topic][min(m[topic])]  # nothing before: the first one there is
                last = message if message is not None else last
                rows.append(last.values)
            return np.array(rows)

        laws = {code: name for name, code in contract.LAW_CODES.items()}
        diag = stack("controller/diagnostics")
        return Trajectory(
            times=np.array([m["levels"][k].time for k in range(n)]), levels=stack("levels"), flows=stack("flows"),
            references=stack("reference"), training=diag[:, 0] == contract.LAW_CODES["training"],
            laws=[laws[int(code)] for code in diag[:, 0]], statuses=[], slacks=diag[:, 5],
            final_levels=m["levels"][n].values,
        )
