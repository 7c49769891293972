"""A node that listens to every ddpc topic and keeps the samples by index, so a run
over DDS can be turned back into a :class:`Trajectory` and scored like the core."""

from __future__ import annotations

import numpy as np

from ddpc_common import contract
from ddpc_common.node_base import DdpcNode

from .closed_loop import Trajectory


class CollectorNode(DdpcNode):
    def __init__(self, context, samples: int):
        super().__init__(context)
        self.samples = samples
        self.messages: dict[str, dict[int, contract.ArrayMessage]] = {spec.name: {} for spec in contract.ALL_TOPICS}
        for spec in contract.ALL_TOPICS:
            context.subscription(spec, lambda dims, off, data, spec=spec: self.on_message(spec, dims, off, data))

    def on_message(self, spec, dims, data_offset, data) -> None:
        message = self.receive(spec, dims, data_offset, data)
        if message is not None:
            self.messages[spec.name][message.sample] = message

    def complete(self) -> bool:
        m = self.messages
        return (len(m["levels"]) > self.samples and all(len(m[t]) >= self.samples for t in ("flows", "reference"))
                and len(m["controller/diagnostics"]) >= self.samples)

    def trajectory(self) -> Trajectory:
        m, n = self.messages, self.samples

        def stack(topic):
            return np.array([m[topic][k].values for k in range(n)])

        laws = {code: name for name, code in contract.LAW_CODES.items()}
        diag = stack("controller/diagnostics")
        return Trajectory(
            times=np.array([m["levels"][k].time for k in range(n)]), levels=stack("levels"), flows=stack("flows"),
            references=stack("reference"), training=diag[:, 0] == contract.LAW_CODES["training"],
            laws=[laws[int(code)] for code in diag[:, 0]], statuses=[], slacks=diag[:, 5],
            final_levels=m["levels"][n].values,
        )
