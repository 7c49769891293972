"""Node parameters: declared with type, description and valid range, set from the
ROS 2 command line (``--ros-args -p name:=value``, ``--params-file``) and
validated the same way on both runtimes.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, field

import yaml

from .errors import ParameterError

EXIT_BAD_PARAMETER = 2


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
        what = {bool: "true or false", int: "an integer", float: "a number", str: "a string", list: "a list of numbers"}
        text = what[self.kind]
        return f"{text} in [{low}, {high}]" if self.kind in (int, float, list) else text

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
            if isinstance(value, str):
                try:
                    value = yaml.safe_load(value)
                except yaml.YAMLError:
                    raise bad from None
            if not isinstance(value, (list, tuple)):
                raise bad
            try:
                value = [float(v) for v in value]
            except (TypeError, ValueError):
                raise bad from None
            if any(math.isnan(v) for v in value):
                raise bad
        else:
            value = str(value)
        numbers = value if kind is list else [value] if kind in (int, float) else []
        for number in numbers:
            if (self.minimum is not None and number < self.minimum) or (
                    self.maximum is not None and number > self.maximum):
                raise bad
        if self.choices and value not in self.choices:
            raise bad
        return value


@dataclass
class RosArguments:
    """What the ROS 2 command line says: parameter overrides, namespace, node name."""

    parameters: dict = field(default_factory=dict)
    namespace: str = ""
    node_name: str | None = None
    params_files: list[str] = field(default_factory=list)
    remaps: dict = field(default_factory=dict)  # topic name -> new name (-r levels:=/my_plant/measurements)
    enclave: str | None = None  # --enclave (SROS2): honoured by rclpy; the Cyclone runtime has no DDS Security


def _yaml_value(text: str):
    """A -p value as ROS reads it: YAML, with 1e-4 style numbers (YAML 1.1 strings) taken as doubles."""
    if not text:
        return ""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text

    def number(item):
        if isinstance(item, str):
            try:
                return float(item)
            except ValueError:
                return item
        return item

    return [number(v) for v in value] if isinstance(value, list) else number(value)


def parse_ros_arguments(argv: list[str]) -> RosArguments:
    """Parse ``--ros-args [-p n:=v] [-r __ns:=/x] [-r __node:=n] [--params-file f] [--]``."""
    args = RosArguments()
    i, in_ros = 0, False
    while i < len(argv):
        token = argv[i]
        if token == "--ros-args":
            in_ros = True
        elif token == "--" and in_ros:
            in_ros = False
        elif in_ros and token in ("-p", "--param", "-r", "--remap", "--params-file", "-e", "--enclave"):
            if i + 1 >= len(argv):
                raise ParameterError(f"{token} needs a value")
            value = argv[i + 1]
            i += 1
            if token in ("-e", "--enclave"):
                args.enclave = value
            elif token == "--params-file":
                args.params_files.append(value)
            elif ":=" not in value:
                raise ParameterError(f"{token} {value!r}: expected name:=value")
            else:
                name, _, text = value.partition(":=")
                if token in ("-p", "--param"):
                    args.parameters[name] = _yaml_value(text)
                elif name == "__ns":
                    args.namespace = text
                elif name == "__node" or name == "__name":
                    args.node_name = text
                elif name.startswith("__") or not name.strip("/") or not text.strip("/"):
                    raise ParameterError(f"remapping {value!r} is not supported: use __ns:=, __node:= or "
                                         "topic:=new_topic")
                else:
                    args.remaps[name] = text
        elif in_ros and token.startswith("-"):
            raise ParameterError(f"unsupported ROS argument {token!r}")
        i += 1  # arguments outside --ros-args are the executable's own (ros2 run passes none)
    if args.namespace and not args.namespace.startswith("/"):
        args.namespace = "/" + args.namespace
    return args


@functools.lru_cache(maxsize=16)
def _params_yaml(path: str, modified: float):
    """A params file parsed once per version (a container builds hundreds of nodes from one file)."""
    with open(path, encoding="utf-8") as handle:
        return yaml.safe_load(handle) or {}


def load_params_file(path: str, full_name: str) -> dict:
    """Parameters for node ``full_name`` (e.g. /tank1/plant_node) from a ROS 2 params YAML."""
    content = _params_yaml(path, os.path.getmtime(path))
    if not isinstance(content, dict):
        raise ParameterError(f"params file {path}: top level must be a mapping of node names")
    merged: dict = {}
    short = full_name.rsplit("/", 1)[-1]
    for key in ("/**", "**", short, full_name, full_name.lstrip("/")):
        section = content.get(key)
        if section is None:
            continue
        if not isinstance(section, dict) or "ros__parameters" not in section:
            raise ParameterError(f"params file {path}: section {key!r} needs a 'ros__parameters' mapping")
        merged.update(section["ros__parameters"] or {})
    return merged


def resolve_parameters(specs: list[ParameterSpec], args: RosArguments, full_name: str) -> dict:
    """Defaults, then params files, then -p overrides, each checked against its spec."""
    by_name = {spec.name: spec for spec in specs}
    values = {spec.name: (list(spec.default) if spec.kind is list else spec.default) for spec in specs}
    overrides: dict = {}
    for path in args.params_files:
        overrides.update(load_params_file(path, full_name))
    overrides.update(args.parameters)
    for name, value in overrides.items():
        if name not in by_name:
            raise ParameterError(f"unknown parameter '{name}': valid names are {sorted(by_name)}")
        values[name] = by_name[name].coerce(value)
    return values
