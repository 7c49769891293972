"""estimator_node: adapts the network weights (eqs. 9-15) from ``levels`` and ``flows``
and publishes X_hat_k on ``weights`` plus ``estimator/diagnostics`` every sample.

Sample k is processed once levels_k and, for k > 0, flows_k-1 are in (lockstep);
in realtime mode a missing flows_k-1 is replaced by the last flows received,
as the plant's zero-order hold does.
"""

from __future__ import annotations

import numpy as np

from ddpc_common import contract
from ddpc_common.node_base import DdpcNode, run_node
from ddpc_common.parameters import ParameterSpec

from .estimator import NetworkEstimator
from .kalman import FilterSettings
from .network import NetworkDimensions

PARAMETERS = [
    ParameterSpec("output_lags", 5, "n_y, past outputs in the regressor", 1, 100),
    ParameterSpec("input_lags", 5, "n_u, past inputs in the regressor", 1, 100),
    ParameterSpec("alpha", 0.01, "Q = alpha I, learning rate (eq. 10)", 0.0, 1e12),
    ParameterSpec("beta", 0.001, "R = beta I (eq. 12)", 1e-300, 1e12),
    ParameterSpec("initial_covariance", 1e10, "P_0 = p0 I", 1e-300, 1e300),
    ParameterSpec("initial_weights", "unit", "x_0: unit = eye(nr,1), ones, zeros", choices=("unit", "ones", "zeros")),
    ParameterSpec("filter", "fast", "fast (Pi kron I_r, O(n^2)) or full (nr x nr)", choices=("fast", "full")),
    ParameterSpec("mode", "lockstep", "lockstep or realtime", choices=("lockstep", "realtime")),
    ParameterSpec("samples", 0, "Stop after publishing this many samples (0: never)", 0, 2**31),
]

OUTPUTS, INPUTS = 3, 2


class EstimatorNode(DdpcNode):
    def __init__(self, context):
        super().__init__(context)
        p = self.parameters
        self.dims = NetworkDimensions(OUTPUTS, INPUTS, p["output_lags"], p["input_lags"])
        settings = FilterSettings(p["alpha"], p["beta"], p["initial_covariance"], p["initial_weights"])
        self.estimator = NetworkEstimator(self.dims, settings, p["filter"])
        self.next_sample = 0
        self.levels: dict[int, contract.ArrayMessage] = {}
        self.flows: dict[int, np.ndarray] = {}
        self.last_flows: np.ndarray | None = None
        self.last_output = None  # (sample, time, EstimatorStep) last published
        self.publish_weights = context.publisher(contract.WEIGHTS)
        self.publish_diagnostics = context.publisher(contract.ESTIMATOR_DIAGNOSTICS)
        context.subscription(contract.LEVELS, self.on_levels)
        context.subscription(contract.FLOWS, self.on_flows)

    def _done(self, sample: int) -> bool:
        samples = self.parameters["samples"]
        return bool(samples) and sample >= samples

    def on_levels(self, dims, data_offset, data) -> None:
        message = self.receive(contract.LEVELS, dims, data_offset, data, (OUTPUTS,))
        if message is None or self._done(message.sample):
            return
        if message.sample < self.next_sample or message.sample in self.levels:
            self.reject("duplicate", f"levels for sample {message.sample} already received")
            if message.sample == self.next_sample - 1 and self.last_output is not None:
                self._publish(*self.last_output)  # lockstep re-send: a reader may have missed our answer
            return
        self.levels[message.sample] = message
        self._process()

    def on_flows(self, dims, data_offset, data) -> None:
        message = self.receive(contract.FLOWS, dims, data_offset, data, (INPUTS,))
        if message is None:
            return
        if message.sample < self.next_sample - 1:
            self.reject("stale", f"flows for sample {message.sample}, already at {self.next_sample}")
            return
        self.flows[message.sample] = message.values
        self._process()

    def _process(self) -> None:
        while self.next_sample in self.levels:
            k = self.next_sample
            previous = None
            if k > 0:
                previous = self.flows.pop(k - 1, None)
                if previous is None:
                    if self.parameters["mode"] == "lockstep":
                        return  # wait for flows_k-1
                    previous = self.last_flows if self.last_flows is not None else np.zeros(INPUTS)
                self.last_flows = previous
            message = self.levels.pop(k)
            step = self.estimator.make_step(message.values, previous)
            self.last_output = (k, message.time, step)
            self._publish(k, message.time, step)
            self.next_sample += 1
            if self._done(self.next_sample):
                self.context.shutdown()
                return


    def _publish(self, sample: int, time_s: float, step) -> None:
        self.publish_weights(sample, time_s, step.weights)
        self.publish_diagnostics(sample, time_s, [*step.innovation, step.covariance_trace, float(step.updated),
                                                  float(self.rejected_total)])


def main(args=None):
    return run_node(EstimatorNode, "estimator_node", PARAMETERS, args)


if __name__ == "__main__":
    raise SystemExit(main())
