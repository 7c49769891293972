"""What the faceplate of one loop shows, from the loop's topics: the trend's series (measured outputs with
their references and soft bounds, inputs with their bounds and move limit), the controller's and the
estimator's health from their diagnostics, late samples and Σe²/N so far. No middleware: the ROS adapter
hands over each message's (dims, data_offset, data), the Float64MultiArray as ddpc_common.contract reads it.

The bounds drawn at a sample are the settings the console knew then (the controller's parameters as last
read or announced on /parameter_events): a retune shows as a step in the bound's line.
"""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np

from ddpc_common import contract
from ddpc_common.errors import ContractError
from ddpc_experiment.console.trends import Trend

LAWS = {code: name for name, code in contract.LAW_CODES.items()}
STATUSES = {code: name for name, code in contract.STATUS_CODES.items() if name != "ok"}  # 0 is "solved"
OUTPUTS, INPUTS = "outputs", "inputs"


def _values(spec, dims, data_offset, data) -> contract.ArrayMessage:
    """The message checked against ``spec``, whatever its dimension labels (``output_label``, ``input_label``
    rename them)."""
    labels = tuple(str(dim[0]) for dim in dims)
    if len(labels) == len(spec.labels):
        spec = dataclasses.replace(spec, labels=labels)
    return contract.decode(spec, dims, data_offset, data)


class LoopView:
    """One loop (a namespace) as the console sees it. ``parameters`` is the controller's, by name, as the
    console last read or saw them announced (the soft bounds, the input bounds, the move limit, L)."""

    def __init__(self, namespace: str, capacity: int | None = None):
        self.namespace = namespace
        self.trend = Trend() if capacity is None else Trend(capacity)
        self.parameters: dict[str, object] = {}
        self.levels: dict[int, np.ndarray] = {}  # sample -> y_k, until its reference came (for e²)
        self.references: dict[int, np.ndarray] = {}
        self.e2_sum, self.e2_samples = 0.0, 0
        self.late = 0  # plant samples stepped with flows of an earlier sample (flows_age >= 1)
        self.plant_samples = 0
        self.last_flows: np.ndarray | None = None
        self.controller: dict[str, float | str] = {}  # the newest controller/diagnostics, by field
        self.estimator: dict[str, float] = {}
        self.sample = -1  # the newest sample seen on any topic
        self.rejected = 0  # messages this console could not read (counted, shown)
        self.reference_size = self.input_size = 0  # l and m, as the newest messages have them
        self.log: collections.deque = collections.deque(maxlen=200)  # (stamp s, level, node, text) from /rosout
        self.subscribed: set[str] = set()  # the loop's topics the console reads (the ROS adapter's)

    # -- the loop's topics -------------------------------------------------------------------------------
    def on_levels(self, dims, data_offset, data) -> None:
        message = self._read(contract.LEVELS, dims, data_offset, data)
        if message is None:
            return
        label = message.labels[0]
        for i, value in enumerate(message.values):
            self.trend.add(OUTPUTS, f"{label} {i + 1}", message.sample, message.time, value)
        for name, output, upper, lower in self.soft_bounds():
            if output < len(message.values):
                if math.isfinite(upper):
                    self.trend.add(OUTPUTS, f"{name} upper", message.sample, message.time, upper)
                if math.isfinite(lower):
                    self.trend.add(OUTPUTS, f"{name} lower", message.sample, message.time, lower)
        self.levels[message.sample] = message.values
        self._error(message.sample)

    def on_reference(self, dims, data_offset, data) -> None:
        message = self._read(contract.REFERENCE, dims, data_offset, data)
        if message is None:
            return
        for i, value in enumerate(message.values):
            self.trend.add(OUTPUTS, f"reference {i + 1}", message.sample, message.time, value)
        self.references[message.sample] = message.values
        self.reference_size = len(message.values)
        self._error(message.sample)

    def on_flows(self, dims, data_offset, data) -> None:
        message = self._read(contract.FLOWS, dims, data_offset, data)
        if message is None:
            return
        flows = message.values
        label = message.labels[0]
        for i, value in enumerate(flows):
            self.trend.add(INPUTS, f"{label} {i + 1}", message.sample, message.time, value)
        for name in ("flow_min", "flow_max"):
            for i, value in enumerate(_per_input(self.parameters.get(name), len(flows))):
                self.trend.add(INPUTS, f"{name} {i + 1}", message.sample, message.time, value)
        move = _per_input(self.parameters.get("move_max"), len(flows))
        if move and self.last_flows is not None and len(self.last_flows) == len(flows):
            for i, (previous, limit) in enumerate(zip(self.last_flows, move)):
                self.trend.add(INPUTS, f"move limit {i + 1} +", message.sample, message.time, previous + limit)
                self.trend.add(INPUTS, f"move limit {i + 1} -", message.sample, message.time, previous - limit)
        self.last_flows = flows
        self.input_size = len(flows)

    def on_plant_diagnostics(self, dims, data_offset, data) -> None:
        """flows_age (the plant's late samples): the field two before the guard counts (contract.plant_fields)."""
        message = self._read(contract.PLANT_DIAGNOSTICS, dims, data_offset, data)
        if message is None:
            return
        flows_age = message.values[-len(contract.REJECT_FIELDS) - len(contract.PLANT_TIMING_FIELDS)]
        self.plant_samples += 1
        self.late += int(flows_age >= 1)

    def on_controller_diagnostics(self, dims, data_offset, data) -> None:
        message = self._read(contract.CONTROLLER_DIAGNOSTICS, dims, data_offset, data)
        if message is not None:
            self.controller = dict(zip(contract.CONTROLLER_FIELDS, message.values.tolist()))
            self.controller["sample"] = message.sample

    def on_estimator_diagnostics(self, dims, data_offset, data) -> None:
        message = self._read(contract.ESTIMATOR_DIAGNOSTICS, dims, data_offset, data)
        if message is None:
            return
        outputs = len(message.values) - len(contract.estimator_fields(0))
        if outputs < 0:
            self.rejected += 1
            return
        self.estimator = dict(zip(contract.estimator_fields(outputs), message.values.tolist()))
        self.estimator["sample"] = message.sample

    # -- what the page shows -----------------------------------------------------------------------------
    @property
    def e2(self) -> float | None:
        """Σ ||L y_k - z_ref,k||² / N over the samples the console saw both of (None before the first)."""
        return self.e2_sum / self.e2_samples if self.e2_samples else None

    def controller_health(self) -> dict[str, str]:
        """law, status, fallback, watchdog, solve time, iterations, changes: the newest controller sample."""
        c = self.controller
        if not c:
            return {}
        return {"sample": f"{int(c['sample'])}", "law": LAWS.get(int(c["law"]), f"{c['law']:g}"),
                "status": STATUSES.get(int(c["status"]), f"{c['status']:g}"),
                "fallback": "yes" if c["fallback"] else "no", "watchdog": "engaged" if c["watchdog"] else "off",
                "solve time": f"{1e3 * c['solve_time']:.2f} ms", "QP iterations": f"{c['iterations']:g}",
                "changes applied": f"{c['changes']:g}"}

    def estimator_health(self) -> dict[str, str]:
        """innovations, covariance trace, resets, warming up, changes: the newest estimator sample."""
        e = self.estimator
        if not e:
            return {}
        innovations = [f"{v:.3g}" for k, v in e.items() if k.startswith("innovation_")]
        return {"sample": f"{int(e['sample'])}", "innovations": ", ".join(innovations),
                "covariance trace": f"{e['covariance_trace']:.4g}", "resets": f"{e['resets']:g}",
                "warming up": "yes" if e["warming_up"] else "no", "changes applied": f"{e['changes']:g}"}

    def soft_bounds(self) -> list[tuple[str, int, float, float]]:
        """(name, output index, upper, lower) of each soft bound the controller declares."""
        out = []
        for name in self.parameters.get("soft_bound_names") or []:
            prefix = f"soft_bounds.{name}."
            try:
                output = int(self.parameters[prefix + "output"])
                upper = float(self.parameters.get(prefix + "upper", math.inf))
                lower = float(self.parameters.get(prefix + "lower", -math.inf))
            except (KeyError, TypeError, ValueError):
                continue
            out.append((name, output, upper, lower))
        return out

    # -- internals ---------------------------------------------------------------------------------------
    def _read(self, spec, dims, data_offset, data) -> contract.ArrayMessage | None:
        try:
            message = _values(spec, dims, data_offset, data)
        except ContractError:
            self.rejected += 1
            return None
        self.sample = max(self.sample, message.sample)
        return message

    def _error(self, sample: int) -> None:
        """Count e_k once both y_k and z_ref,k are in (L from the controller's ``selection``)."""
        if sample not in self.levels or sample not in self.references:
            self._forget(sample)
            return
        levels, reference = self.levels.pop(sample), self.references.pop(sample)
        selection = self.parameters.get("selection")
        if selection is None or len(selection) != len(reference) * len(levels):
            return  # L not known (yet): the sample is not counted
        error = np.asarray(selection, dtype=float).reshape(len(reference), len(levels)) @ levels - reference
        self.e2_sum += float(error @ error)
        self.e2_samples += 1

    def _forget(self, sample: int, keep: int = 50) -> None:
        """Drop half-matched samples older than ``keep`` samples (one of the pair was lost)."""
        for held in (self.levels, self.references):
            for old in [k for k in held if k < sample - keep]:
                del held[old]


def _per_input(value, inputs: int) -> list[float]:
    """One value per input from a parameter that gives one for all or one each ([]/None: none)."""
    if not value:
        return []
    values = [float(v) for v in value]
    return values * inputs if len(values) == 1 else values if len(values) == inputs else []
