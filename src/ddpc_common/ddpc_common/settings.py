"""Settings declared once: a settings dataclass's field carries its node parameter's description, unit and
valid range (``dataclasses.field(metadata=...)``, as do-mpc documents every settings field), and the node
parameters, their rclpy descriptors, ``--help``, docs/parameters.md and the scenario file's plant section are
derived from it (issue 16). No middleware.

    @dataclass(frozen=True)
    class ThreeTankParameters:
        tank_area: float = setting(0.0154, "S_A, tank cross-section (Table 1)", unit="m^2", minimum=1e-9)

``parameter_specs(ThreeTankParameters)`` gives the ParameterSpecs, ``parameter_values(p)`` a node's
parameters for an instance, ``from_parameters(ThreeTankParameters, values)`` the instance back.
"""

from __future__ import annotations

import dataclasses

from .parameters import ParameterSpec

KEY = "ddpc_setting"


def setting(default, description: str, *, unit: str = "", minimum: float | None = None,
            maximum: float | None = None, choices: tuple = ()):
    """A dataclass field with ``default`` that is also a node parameter of the same name (a tuple default is
    a list parameter)."""
    metadata = {KEY: {"description": description, "unit": unit, "minimum": minimum, "maximum": maximum,
                      "choices": tuple(choices)}}
    if isinstance(default, (list, tuple)):
        value = tuple(default)
        return dataclasses.field(default_factory=lambda: value, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def _settings(cls):
    return [f for f in dataclasses.fields(cls) if KEY in f.metadata]


def _default(item: dataclasses.Field):
    return item.default_factory() if item.default is dataclasses.MISSING else item.default


def parameter_specs(cls, exclude: tuple[str, ...] = ()) -> list[ParameterSpec]:
    """The node parameters of ``cls``'s settings fields, in field order (those in ``exclude`` left out)."""
    specs = []
    for item in _settings(cls):
        if item.name in exclude:
            continue
        meta, default = item.metadata[KEY], _default(item)
        specs.append(ParameterSpec(item.name, list(default) if isinstance(default, tuple) else default,
                                   meta["description"], meta["minimum"], meta["maximum"], meta["choices"],
                                   meta["unit"]))
    return specs


def setting_names(cls) -> tuple[str, ...]:
    return tuple(item.name for item in _settings(cls))


def parameter_values(instance, exclude: tuple[str, ...] = ()) -> dict:
    """``instance``'s settings as node parameter values (tuples as lists)."""
    values = {}
    for item in _settings(type(instance)):
        if item.name not in exclude:
            value = getattr(instance, item.name)
            values[item.name] = list(value) if isinstance(value, tuple) else value
    return values


def from_parameters(cls, values: dict, **extra):
    """``cls`` built from node parameter ``values`` (lists back to tuples) and ``extra`` fields."""
    arguments = dict(extra)
    for item in _settings(cls):
        value = values[item.name]
        arguments[item.name] = tuple(value) if isinstance(_default(item), tuple) else value
    return cls(**arguments)
