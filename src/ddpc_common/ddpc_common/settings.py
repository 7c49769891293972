"""Settings declared once: a settings dataclass's field carries its node parameter's description, unit and
valid range (``dataclasses.field(metadata=...)``, as do-mpc documents every settings field), and the node
parameters, their rclpy descriptors, ``--help``, docs/parameters.md and the scenario file's plant section are
derived from it (issue 16). No middleware.

    @dataclass(frozen=True)
    class ThreeTankParameters:
        tank_area: float = setting(0.0154, "S_A, tank cross-section (Table 1)", unit="m^2", minimum=1e-9)

``parameter_specs(ThreeTankParameters)`` gives the ParameterSpecs, ``parameter_values(p)`` a node's
parameters for an instance, ``from_parameters(ThreeTankParameters, values)`` the instance back. A settings
class nested in another is declared under a prefix: ``parameter_specs(TrainingExcitation, "training.")``
gives ``training.duration`` and so on (dotted names, which a ``ros__parameters`` file nests natively).
A field marked ``live`` may be changed while the node runs (issue 17).
"""

from __future__ import annotations

import dataclasses

from .parameters import ParameterSpec

KEY = "ddpc_setting"


def setting(default, description: str, *, unit: str = "", minimum: float | None = None,
            maximum: float | None = None, choices: tuple = (), live: bool = False, element: type = float):
    """A dataclass field with ``default`` that is also a node parameter of the same name (a tuple default is
    a list parameter of ``element`` items); ``live``: writable while the node runs."""
    metadata = {KEY: {"description": description, "unit": unit, "minimum": minimum, "maximum": maximum,
                      "choices": tuple(choices), "live": live, "element": element}}
    if isinstance(default, (list, tuple)):
        value = tuple(default)
        return dataclasses.field(default_factory=lambda: value, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def _settings(cls):
    return [f for f in dataclasses.fields(cls) if KEY in f.metadata]


def _default(item: dataclasses.Field):
    return item.default_factory() if item.default is dataclasses.MISSING else item.default


def parameter_specs(cls, prefix: str = "", exclude: tuple[str, ...] = (),
                    include: tuple[str, ...] | None = None) -> list[ParameterSpec]:
    """The node parameters of ``cls``'s settings fields, in field order, named ``prefix + field`` (only
    those in ``include`` if given; those in ``exclude`` left out)."""
    specs = []
    for item in _settings(cls):
        if item.name in exclude or (include is not None and item.name not in include):
            continue
        meta, default = item.metadata[KEY], _default(item)
        specs.append(ParameterSpec(prefix + item.name, list(default) if isinstance(default, tuple) else default,
                                   meta["description"], meta["minimum"], meta["maximum"], meta["choices"],
                                   meta["unit"], meta["live"], meta["element"]))
    return specs


def default_of(cls, name: str):
    """The declared default of setting ``name`` of ``cls`` (what a function that takes the setting as an
    argument defaults to, instead of a copy of the value)."""
    return _default(next(item for item in _settings(cls) if item.name == name))


def setting_names(cls) -> tuple[str, ...]:
    return tuple(item.name for item in _settings(cls))


def live_names(cls, prefix: str = "") -> tuple[str, ...]:
    """The node parameters of ``cls`` that may change while the node runs."""
    return tuple(prefix + item.name for item in _settings(cls) if item.metadata[KEY]["live"])


def parameter_values(instance, prefix: str = "", exclude: tuple[str, ...] = ()) -> dict:
    """``instance``'s settings as node parameter values named ``prefix + field`` (tuples as lists)."""
    values = {}
    for item in _settings(type(instance)):
        if item.name not in exclude:
            value = getattr(instance, item.name)
            values[prefix + item.name] = list(value) if isinstance(value, tuple) else value
    return values


def from_parameters(cls, values: dict, prefix: str = "", **extra):
    """``cls`` built from the node parameter ``values`` named ``prefix + field`` (lists back to tuples) and
    ``extra`` fields."""
    arguments = dict(extra)
    for item in _settings(cls):
        if item.name in extra:
            continue
        value = values[prefix + item.name]
        arguments[item.name] = tuple(value) if isinstance(_default(item), tuple) else value
    return cls(**arguments)
