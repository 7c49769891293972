"""Which scenario-file field is which node parameter.

Each node setting is declared as the ParameterSpec of the node that uses it (type, default, range, unit,
meaning); this table maps the scenario file's fields onto those specs, the file's values are checked
against them, and docs/parameters.md lists the field beside each parameter. The scenario dataclasses and
``node_parameters`` still declare each setting a second and a third time (issue 16 has the count);
tests/experiment/test_scenario_parity.py checks that every field of the file reaches the nodes.
"""

from __future__ import annotations

from ddpc_quadruple_tank.quadruple_tank import QuadrupleTankParameters

from ddpc_common.errors import ParameterError
from ddpc_common.settings import setting_names
from ddpc_estimator.kalman import FilterSettings
from ddpc_experiment.errors import ScenarioError
from ddpc_plant.three_tank import ThreeTankParameters

_SAME = {"estimator": (*setting_names(FilterSettings), "filter"),  # FilterSettings declares its node parameters
         "controller": ("law", "horizon", "qp_backend", "rank_tolerance", "flow_min", "flow_max", "output_weights",
                        "input_weights", "selection", "move_weights", "steady_state_weight")}
_TRAINING = ("duration", "amplitude", "offset", "period", "phases", "seed", "hold", "harmonics")
_PLANTS = {executable: (*setting_names(kind), "sample_time")  # declared by the plant parameter classes
           for executable, kind in (("plant_node", ThreeTankParameters), ("quadruple_tank_node", QuadrupleTankParameters))}

# scenario field -> (node executable, parameter)
FIELDS: dict[str, tuple[str, str]] = {
    "network.output_lags": ("estimator_node", "output_lags"), "network.input_lags": ("estimator_node", "input_lags"),
    **{f"estimator.{name}": ("estimator_node", name) for name in _SAME["estimator"]},
    **{f"controller.{name}": ("controller_node", name) for name in _SAME["controller"]},
    **{f"training.{name}": ("controller_node", f"training_{name}") for name in _TRAINING},
    "controller.dither.hold": ("controller_node", "dither_hold"),
    "controller.dither.seed": ("controller_node", "dither_seed"),
    "references.timing": ("controller_node", "reference_timing"),
    "references.preview": ("controller_node", "reference_preview"),
}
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
    by_name = {(node, spec.name): spec for node, node_specs in specs.items() for spec in node_specs}
    for path, (node, name) in {**FIELDS, **PLANT_FIELDS.get(plant_executable, {})}.items():
        value, present = _lookup(data, path)
        if not present or value is None:
            continue
        if name == "selection" and isinstance(value, (list, tuple)):
            value = [v for row in value for v in (row if isinstance(row, (list, tuple)) else [row])]
        try:
            by_name[(node, name)].coerce(value)
        except ParameterError:
            raise ScenarioError(f"scenario field '{path}' = {value!r} is invalid: valid is "
                                f"{by_name[(node, name)].valid_range()} (node parameter {node} {name})") from None


def field_names() -> dict[tuple[str, str], str]:
    """(node executable, parameter) -> its scenario field, for the docs table."""
    names = {target: path for path, target in FIELDS.items()}
    for fields in PLANT_FIELDS.values():
        names.update({target: path for path, target in fields.items()})
    return names
