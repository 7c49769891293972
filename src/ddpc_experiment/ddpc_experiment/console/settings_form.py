"""The settings form of a node, generated from what the node declares: ListParameters gives the names,
DescribeParameters each one's description (with its unit, ``[m]``, as ParameterSpec.text writes it), range
and whether it is read-only while the node runs, GetParameters the values. Nothing is listed here by name:
a setting a node declares tomorrow appears in the form by itself.

Nothing here decides what is valid either: the text an operator types is turned into a parameter value the
way ``ros2 param set`` turns its argument into one (YAML, then the type YAML gives it), and the node checks
it and says why it refuses.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import yaml

# rcl_interfaces/msg/ParameterType
NOT_SET, BOOL, INTEGER, DOUBLE, STRING = 0, 1, 2, 3, 4
BYTE_ARRAY, BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, STRING_ARRAY = 5, 6, 7, 8, 9
TYPE_NAMES = {NOT_SET: "not set", BOOL: "bool", INTEGER: "integer", DOUBLE: "double", STRING: "string",
              BYTE_ARRAY: "byte array", BOOL_ARRAY: "bool array", INTEGER_ARRAY: "integer array",
              DOUBLE_ARRAY: "double array", STRING_ARRAY: "string array"}
UNIT = re.compile(r"^(?P<text>.*?)\s*\[(?P<unit>[^\[\]]+)\]$", re.S)
# ParameterSpec's placeholders for the plant's own units: the node's output_unit and input_unit parameters
UNIT_PARAMETERS = {"output unit": "output_unit", "input unit": "input_unit"}


@dataclass(frozen=True)
class Field:
    """One setting as the form shows it."""

    node: str
    name: str
    description: str  # without the unit
    unit: str
    live: bool  # not read_only: writable while the node runs
    type: int  # the value's ParameterType
    value: object
    valid: str  # the node's own words: its additional_constraints, else its declared range
    choices: tuple[str, ...] = ()  # "one of [...]" in additional_constraints: shown as a choice

    @property
    def text(self) -> str:
        """The value as an operator types it (``ros2 param get`` style: YAML)."""
        return format_value(self.value)


def format_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return ".inf" if value == math.inf else "-.inf" if value == -math.inf else f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    return str(value)


def split_unit(description: str) -> tuple[str, str]:
    """("what", "unit") of a description written as ``what [unit]``; no unit: ""."""
    match = UNIT.match(description.strip())
    return (match["text"], match["unit"]) if match else (description, "")


def _range(descriptor) -> str:
    for ranges in (descriptor.get("integer_range"), descriptor.get("floating_point_range")):
        if ranges:
            low, high = ranges[0]
            return f"[{format_value(low)}, {format_value(high)}]"
    return ""


def choices_of(constraints: str) -> tuple[str, ...]:
    """The names of ``one of ['auto', 'manual', 'hold']`` (what ParameterSpec.valid_range writes), else ()."""
    if not constraints.startswith("one of "):
        return ()
    try:
        names = yaml.safe_load(constraints[len("one of "):])
    except yaml.YAMLError:
        return ()
    return tuple(str(n) for n in names) if isinstance(names, list) else ()


def fields(node: str, names: list[str], descriptors: dict[str, dict], values: dict[str, tuple[int, object]]
           ) -> list[Field]:
    """The form of ``node``: one field per declared name, in the node's order. ``descriptors``: by name,
    {"description", "read_only", "additional_constraints", "integer_range", "floating_point_range"} (ranges as
    [(from, to)]); ``values``: by name, (ParameterType, value)."""
    units = {placeholder: str(values[name][1]) for placeholder, name in UNIT_PARAMETERS.items() if name in values}
    out = []
    for name in names:
        descriptor = descriptors.get(name, {})
        text, unit = split_unit(descriptor.get("description", ""))
        kind, value = values.get(name, (NOT_SET, None))
        constraints = descriptor.get("additional_constraints", "")
        out.append(Field(node, name, text, units.get(unit, unit), not descriptor.get("read_only", False), kind,
                         value, constraints or _range(descriptor), choices_of(constraints)))
    return out


def parse_value(text: str) -> tuple[int, object]:
    """(ParameterType, value) of what an operator typed, as ``ros2 param set`` reads its argument
    (ros2param's get_parameter_value): YAML, then bool, integer, double, or an array whose items are all
    bools, all integers, all doubles or all strings (an empty one is a bool array); anything else is the
    text itself, a string."""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return STRING, text
    if isinstance(value, bool):
        return BOOL, value
    if isinstance(value, int):
        return INTEGER, value
    if isinstance(value, float):
        return DOUBLE, value
    if isinstance(value, list):
        for kind, accepted in ((BOOL_ARRAY, bool), (INTEGER_ARRAY, int), (DOUBLE_ARRAY, float),
                               (STRING_ARRAY, str)):
            if all(isinstance(v, accepted) for v in value):
                return kind, value
    return STRING, text
