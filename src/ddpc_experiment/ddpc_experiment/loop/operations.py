"""A scenario's operator actions (issue 17): ``operations: [{at: 600.0, node: controller, set: {control_mode: manual}}]``.

Each sets live parameters of one node at the first sample at or after ``at`` (s on the run's clock, as the
events'), exactly as ``ros2 param set`` would: the node stack passes each node its own operations (the node
parameter ``operations``) and the node applies them through its live parameters; the in-process loop applies
them with the same functions (``apply_parameter_changes``, ``FilterSettings``), so both give the same run.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field

from ddpc_common.errors import ParameterError
from ddpc_common.live_parameters import validate_change
from ddpc_common.parameters import declared
from ddpc_controller.controller import AdaptiveController, ControllerSettings
from ddpc_controller.controller_parameters import PARAMETERS as CONTROLLER_PARAMETERS
from ddpc_controller.controller_parameters import apply_parameter_changes
from ddpc_estimator.estimator_parameters import PARAMETERS as ESTIMATOR_PARAMETERS
from ddpc_estimator.kalman import FilterSettings
from ddpc_experiment.errors import ScenarioError

NODES = {"controller": CONTROLLER_PARAMETERS, "estimator": ESTIMATOR_PARAMETERS}


@dataclass(frozen=True)
class Operation:
    at: float  # s, on the run's clock
    node: str  # controller or estimator
    changes: dict = field(default_factory=dict)  # live parameter -> value, checked against its spec

    def to_dict(self) -> dict:
        return {"at": self.at, "node": self.node, "set": dict(self.changes)}


def live_specs(node: str, values: dict) -> dict:
    """The live parameters of ``node`` with its parameter ``values`` (a soft bound group's by its name)."""
    return {spec.name: spec for spec in declared(NODES[node], dict(values)) if spec.live}


def operations_from_dicts(items, node_values: dict) -> tuple[Operation, ...]:
    """Checked operations, by time; ``node_values``: each node's parameters (node_parameters), for the names."""
    operations = []
    for index, item in enumerate(items or ()):
        where = f"operations[{index}]"
        if not isinstance(item, dict) or set(item) - {"at", "node", "set"} or not {"at", "node", "set"} <= set(item):
            raise ScenarioError(f"scenario field '{where}' = {item!r} is invalid: valid is {{at: s, node: "
                                f"{'|'.join(NODES)}, set: {{parameter: value}}}}")
        if item["node"] not in NODES:
            raise ScenarioError(f"scenario field '{where}.node' = {item['node']!r} is invalid: valid is one of "
                                f"{list(NODES)}")
        try:
            at = float(item["at"])
            specs = {spec.name: spec for spec in declared(NODES[item["node"]], dict(node_values[item["node"]]))}
            changes = validate_change(specs, dict(item["set"] or {}))
        except (TypeError, ValueError, ParameterError) as error:
            raise ScenarioError(f"scenario field '{where}' is invalid: {error}") from None
        operations.append(Operation(at, item["node"], changes))
    return tuple(sorted(operations, key=lambda op: op.at))


def check_consistent(operations, dims, controller: ControllerSettings, estimator: FilterSettings) -> None:
    """Apply ``operations`` in order to the scenario's settings, as the nodes will: an inconsistent one
    (flow_max below flow_min, a control horizon past the horizon) raises ScenarioError naming it."""
    for index, op in enumerate(operations):
        try:
            if op.node == "controller":
                controller = apply_parameter_changes(controller, op.changes)
                AdaptiveController.build_law(dims, controller)
            else:
                changes = {k: v for k, v in op.changes.items() if k not in ("adapt", "reset_model")}
                estimator = dataclasses.replace(estimator, **changes)
        except (ValueError, ParameterError) as error:
            raise ScenarioError(f"scenario field 'operations[{index}]' (at {op.at:g} s) is invalid: {error}") from None


def operations_json(operations, node: str) -> str:
    """The node parameter ``operations`` of ``node``: its own operations, JSON ('' for none)."""
    own = [{"at": op.at, "set": op.changes} for op in operations if op.node == node]
    return json.dumps(own) if own else ""


class InProcessOperations:
    """Applies the operations to the in-process blocks, before the estimator and the controller step at each
    sample, as the nodes do."""

    def __init__(self, operations):
        self.pending = list(operations)

    def apply(self, time: float, estimator, controller) -> list[Operation]:
        due = [op for op in self.pending if op.at <= time + 1e-9]
        self.pending = [op for op in self.pending if op.at > time + 1e-9]
        for op in due:
            if op.node == "controller":
                controller.retune(apply_parameter_changes(controller.settings, op.changes))
            else:
                estimator.apply_changes(op.changes)
        return due
