"""Node parameters, declared once with type, description, unit and valid range (no middleware): rclpy reads
them from the ROS 2 command line and params files (ros_parameters.py declares them with descriptors made
from these), the same specs give ``--help``, docs/parameters.md and the scenario files' checks, and
:func:`ros_arguments` writes a node's values as the ``-p`` arguments rcl reads back with their types.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import re
from collections.abc import Callable
from dataclasses import dataclass

import yaml

from .errors import ParameterError

EXIT_BAD_PARAMETER = 2
LOG = logging.getLogger("ddpc.parameters")


def _number(value, bad: ParameterError) -> float:
    """``value`` as a float that is not NaN (bools are not numbers here), else raise ``bad``."""
    if isinstance(value, bool):
        raise bad
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise bad from None
    if math.isnan(number):
        raise bad
    return number


@dataclass(frozen=True)
class ParameterSpec:
    name: str
    default: object  # bool, int, float, str, or a list of float
    description: str
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple = ()
    unit: str = ""  # SI unit of the value ("" for counts, names and dimensionless numbers)
    live: bool = False  # writable while the node runs (ros2 param set, ddpc param set, a scenario's operations)
    element: type = float  # a list's items: float (DOUBLE_ARRAY) or str (STRING_ARRAY)

    @property
    def text(self) -> str:
        """The description with the unit, as --help, ros2 param describe and the docs show it."""
        return f"{self.description} [{self.unit}]" if self.unit else self.description

    @property
    def kind(self) -> type:
        return list if isinstance(self.default, (list, tuple)) else type(self.default)

    def valid_range(self) -> str:
        if self.choices:
            return f"one of {list(self.choices)}"
        def bound(value, infinite):
            if value is None or math.isinf(value):
                return infinite
            return str(int(value)) if self.kind is int else f"{value:g}"

        low, high = bound(self.minimum, "-inf"), bound(self.maximum, "inf")
        what = {bool: "true or false", int: "an integer", float: "a number", str: "a string",
                list: "a list of strings" if self.element is str else "a list of numbers"}
        text = what[self.kind]
        numeric = self.kind in (int, float) or (self.kind is list and self.element is float)
        return f"{text} in [{low}, {high}]" if numeric else text

    def coerce(self, value):
        """Convert and check ``value``; raise :class:`ParameterError` naming the range."""
        kind = self.kind
        bad = ParameterError(f"parameter '{self.name}' = {value!r} is invalid: valid is {self.valid_range()}")
        if kind is bool:
            if isinstance(value, str) and value.lower() in ("true", "false"):
                value = value.lower() == "true"
            if not isinstance(value, bool):
                raise bad
        elif kind is int:
            as_float = _number(value, bad)
            if not as_float.is_integer():
                raise bad
            value = int(as_float)
        elif kind is float:
            value = _number(value, bad)
        elif kind is list:
            if value is None:  # rcl has no type for [] (-p x:=[], a params file's x: []): rclpy declares it unset
                value = []
            if isinstance(value, str):
                try:
                    value = yaml.safe_load(value)
                except yaml.YAMLError:
                    raise bad from None
            if not isinstance(value, (list, tuple)):
                raise bad
            if self.element is str:
                if not all(isinstance(v, str) for v in value):
                    raise bad
                value = list(value)
            else:
                try:
                    value = [float(v) for v in value]
                except (TypeError, ValueError):
                    raise bad from None
                if any(math.isnan(v) for v in value):
                    raise bad
        else:
            value = str(value)
        numbers = value if kind is list and self.element is float else [value] if kind in (int, float) else []
        for number in numbers:
            if (self.minimum is not None and number < self.minimum) or (
                    self.maximum is not None and number > self.maximum):
                raise bad
        if self.choices and value not in self.choices:
            raise bad
        return value


NAME_TOKEN = re.compile(r"[A-Za-z][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class ParameterGroup:
    """Parameters declared once per name in the string-list parameter ``names``, after it (as an rclpy node
    declares what depends on a parameter it has read, nav2's ``plugins`` style): ``soft_bound_names: ['h3']``
    gives ``soft_bounds.h3.upper`` and the rest of ``template`` (whose names are relative: ``upper``) under
    ``prefix`` (a params file nests them: ``soft_bounds: {h3: {upper: 0.3}}``)."""

    names: str
    prefix: str
    template: tuple[ParameterSpec, ...]

    def specs(self, values: dict) -> list[ParameterSpec]:
        for name in values[self.names]:
            if not NAME_TOKEN.match(name):
                raise ParameterError(f"parameter '{self.names}' has the name {name!r}: valid is a letter, then "
                                     "letters, digits or _ (it becomes part of parameter names)")
        if len(set(values[self.names])) != len(values[self.names]):
            raise ParameterError(f"parameter '{self.names}' = {values[self.names]} names one group twice")
        return [dataclasses.replace(spec, name=f"{self.prefix}.{name}.{spec.name}")
                for name in values[self.names] for spec in self.template]


@dataclass(frozen=True)
class Renamed:
    """A deprecated parameter, still taken for one release: ``spec`` is its old declaration, ``convert``
    maps its (checked) value onto the new parameters, {new name: value}. A new name set as well wins."""

    spec: ParameterSpec
    convert: Callable[[object], dict]
    instead: str  # what to write instead, for the warning

    def warning(self) -> str:
        return (f"parameter '{self.spec.name}' is deprecated and will be removed in the next release: "
                f"use {self.instead}")


def declared(items, values: dict | None = None):
    """The ParameterSpecs of ``items`` in declaration order: a ParameterGroup's from the values already
    resolved (``values``, filled by the caller as it goes); Renamed items are not declared."""
    values = {} if values is None else values
    for item in items:
        if isinstance(item, ParameterGroup):
            yield from item.specs(values)
        elif isinstance(item, ParameterSpec):
            yield item


def renamed_overrides(items, overrides: dict, logger=LOG) -> dict:
    """{new name: value} from the deprecated names ``overrides`` holds (each warned about once), for new
    names ``overrides`` does not set itself."""
    result = {}
    for item in items:
        if isinstance(item, Renamed) and item.spec.name in overrides:
            logger.warning(item.warning())
            for name, value in item.convert(item.spec.coerce(overrides[item.spec.name])).items():
                if name not in overrides:
                    result[name] = value
    return result


def documented(items) -> list[ParameterSpec]:
    """Every parameter ``items`` may declare, a group's as ``<names>.<name>.<field>`` (for --help, the docs
    and checks; the deprecated names left out)."""
    specs = []
    for item in items:
        if isinstance(item, ParameterGroup):
            specs += [dataclasses.replace(spec, name=f"{item.prefix}.<name>.{spec.name}") for spec in item.template]
        elif isinstance(item, ParameterSpec):
            specs.append(item)
    return specs


def nested(values: dict) -> dict:
    """Dotted parameter names as the nested mappings of a ``ros__parameters`` section (rcl reads them back
    dotted): ``{"training.duration": 100.0}`` -> ``{"training": {"duration": 100.0}}``."""
    result: dict = {}
    for name, value in values.items():
        *parents, leaf = name.split(".")
        node = result
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ParameterError(f"parameter '{name}' nests under '{part}', which is itself a parameter")
        node[leaf] = value
    return result


def deprecated(items) -> list[Renamed]:
    return [item for item in items if isinstance(item, Renamed)]


def deprecated_names(items) -> set[str]:
    return {item.spec.name for item in items if isinstance(item, Renamed)}


def rcl_text(value) -> str:
    """``value`` written so that rcl's ``-p name:=value`` parser gives it back with its type.

    rcl refuses an empty value (``-p events:=``), reads ``'1.5'`` as a string but ``1.5`` as a double,
    and has no type for ``[]`` (rclpy declares it unset; ``ParameterSpec.coerce`` takes that as []).
    Strings are always single-quoted (YAML doubles a quote inside), numbers keep their type.
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(rcl_text(float(v) if isinstance(v, int) and not isinstance(v, bool) else v)
                              for v in value) + "]"
    text = str(value)
    return "'" + text.replace("'", "''") + "'"


def ros_arguments(parameters: dict) -> list[str]:
    """``--ros-args -p name:=value ...`` for one node's parameters, as rcl parses them (:func:`rcl_text`)."""
    args = ["--ros-args"]
    for name, value in parameters.items():
        args += ["-p", f"{name}:={rcl_text(value)}"]
    return args
