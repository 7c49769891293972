"""Which scenario-file field is which node parameter.

Each setting is declared once, as a field of its settings dataclass (ddpc_common.settings: description,
unit, range, default); the nodes' ParameterSpecs are made from those fields, and this table, made from the
same fields, maps the scenario file's keys onto them: the file's values are checked against the node's own
spec, and docs/parameters.md lists the field beside each parameter. tests/experiment/test_scenario_parity.py
checks that every field of the file reaches the nodes.
"""

from __future__ import annotations

from ddpc_quadruple_tank.quadruple_tank import QuadrupleTankParameters

from ddpc_common.errors import ParameterError
from ddpc_common.parameters import documented
from ddpc_common.settings import setting_names
from ddpc_controller.controller import ControllerSettings
from ddpc_controller.excitation import Dither, TrainingExcitation
from ddpc_controller.tracking_qp import SoftOutputBound
from ddpc_estimator.kalman import FilterSettings
from ddpc_experiment.errors import ScenarioError
from ddpc_plant.three_tank import ThreeTankParameters

_PLANTS = {executable: (*setting_names(kind), "sample_time")  # declared by the plant parameter classes
           for executable, kind in (("plant_node", ThreeTankParameters), ("quadruple_tank_node", QuadrupleTankParameters))}
SOFT_BOUND_FIELD = "controller.soft_bounds.<name>"  # a mapping of named bounds

# scenario field -> (node executable, parameter)
FIELDS: dict[str, tuple[str, str]] = {
    "network.output_lags": ("estimator_node", "output_lags"), "network.input_lags": ("estimator_node", "input_lags"),
    **{f"estimator.{name}": ("estimator_node", name) for name in (*setting_names(FilterSettings), "filter")},
    **{f"controller.{name}": ("controller_node", name) for name in (*setting_names(ControllerSettings), "selection")},
    **{f"training.{name}": ("controller_node", f"training.{name}") for name in setting_names(TrainingExcitation)},
    **{f"controller.dither.{name}": ("controller_node", f"dither.{name}") for name in setting_names(Dither)},
}
# documented only: the bounds' names are the file's own
BOUND_FIELDS = {f"{SOFT_BOUND_FIELD}.{name}": ("controller_node", f"soft_bounds.<name>.{name}")
                for name in setting_names(SoftOutputBound)}
PLANT_FIELDS = {executable: {f"plant.{name}": (executable, name) for name in names}
                for executable, names in _PLANTS.items()}


def _lookup(data: dict, path: str):
    node = data
    for key in path.split("."):
        if not isinstance(node, dict) or key not in node:
            return None, False
        node = node[key]
    return node, True


def check_fields(data: dict, plant_executable: str, specs: dict[str, list]) -> None:
    """Check every mapped field present in ``data`` with its node parameter's spec; raise ScenarioError."""
    by_name = {(node, spec.name): spec for node, node_specs in specs.items()
               for spec in documented(node_specs)}
    for path, (node, name) in {**FIELDS, **PLANT_FIELDS.get(plant_executable, {})}.items():
        value, present = _lookup(data, path)
        if not present or value is None:
            continue
        if name == "selection" and isinstance(value, (list, tuple)):
            value = [v for row in value for v in (row if isinstance(row, (list, tuple)) else [row])]
        spec = by_name[(node, name)]
        if spec.kind is list and isinstance(value, (int, float, str)) and not isinstance(value, bool):
            value = [value]  # one value for all
        try:
            by_name[(node, name)].coerce(value)
        except ParameterError:
            raise ScenarioError(f"scenario field '{path}' = {value!r} is invalid: valid is "
                                f"{by_name[(node, name)].valid_range()} (node parameter {node} {name})") from None


def field_names() -> dict[tuple[str, str], str]:
    """(node executable, parameter) -> its scenario field, for the docs table."""
    names = {target: path for path, target in {**FIELDS, **BOUND_FIELDS}.items()}
    for fields in PLANT_FIELDS.values():
        names.update({target: path for path, target in fields.items()})
    return names
