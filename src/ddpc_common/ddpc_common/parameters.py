"""Node parameters: declared with type, description and valid range, set from the
ROS 2 command line (``--ros-args -p name:=value``, ``--params-file``) and
validated the same way on both runtimes.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import math
import os
import re
from collections.abc import Callable
from dataclasses import dataclass, field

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
    """Dotted parameter names as the nested mappings of a ``ros__parameters`` section (what :func:`_flatten`
    reads back): ``{"training.duration": 100.0}`` -> ``{"training": {"duration": 100.0}}``."""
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


@dataclass
class RosArguments:
    """What the ROS 2 command line says: parameter overrides, namespace, node name."""

    parameters: dict = field(default_factory=dict)
    namespace: str = ""
    node_name: str | None = None
    params_files: list[str] = field(default_factory=list)
    # -p rules and params files in command-line order, as rcl applies them: ("param", node, name) or ("file", path)
    sources: list[tuple] = field(default_factory=list)
    node_parameters: dict = field(default_factory=dict)  # -p node:name:=value, by node name
    remaps: dict = field(default_factory=dict)  # topic name -> new name (-r levels:=/my_plant/measurements)
    enclave: str | None = None  # --enclave (SROS2): honoured by rclpy; the Cyclone runtime has no DDS Security


def _plain_number(node) -> bool:
    """A plain (unquoted) YAML scalar that rcl reads as a double although YAML 1.1 says string (``1e-4``)."""
    if node.style is not None or node.tag != "tag:yaml.org,2002:str":
        return False
    try:
        float(node.value)
    except ValueError:
        return False
    return True


def _yaml_value(text: str):
    """A -p value as rcl reads it: YAML where a plain scalar is typed by its content (``1e-4`` is a
    double, as rcl's strtod reads it) and a quoted one is a string (``'1.5'``, ``''``)."""
    if not text:
        return ""
    try:
        node = yaml.compose(text)
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    if node is None:
        return ""
    if isinstance(node, yaml.SequenceNode) and isinstance(value, list):
        return [float(item.value) if _plain_number(item) else v for item, v in zip(node.value, value)]
    return float(node.value) if _plain_number(node) else value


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
                args.sources.append(("file", value))
            elif ":=" not in value:
                raise ParameterError(f"{token} {value!r}: expected name:=value")
            else:
                name, _, text = value.partition(":=")
                if token in ("-p", "--param"):
                    node, _, name = name.rpartition(":")  # rcl's optional node prefix: -p node:name:=value
                    if node:
                        args.node_parameters.setdefault(node, {})[name] = _yaml_value(text)
                    else:
                        args.parameters[name] = _yaml_value(text)
                    args.sources.append(("param", node or "/**", name))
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


def _sections(content, path: str, prefix: str = ""):
    """(node name, parameters) of a params file's mapping: nested keys are namespaces, as rcl reads them."""
    if not isinstance(content, dict):
        raise ParameterError(f"params file {path}: {prefix or 'the top level'} must be a mapping of node names")
    for key, value in content.items():
        if key == "ros__parameters":
            if not prefix:
                raise ParameterError(f"params file {path}: 'ros__parameters' needs a node name above it")
            if value is not None and not isinstance(value, dict):
                raise ParameterError(f"params file {path}: {prefix}: 'ros__parameters' must be a mapping")
            yield prefix, _flatten(value or {})
        else:
            yield from _sections(value, path, f"{prefix}/{str(key).strip('/')}")


def _flatten(parameters: dict, prefix: str = "") -> dict:
    """Nested parameter mappings as rcl names them: ``a: {b: 1}`` is ``a.b``."""
    flat = {}
    for name, value in parameters.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{name}."))
        else:
            flat[f"{prefix}{name}"] = value
    return flat


def node_name_matches(pattern: str, full_name: str) -> bool:
    """rclpy's rule for a params-file node name: a leading ``/`` is implied, ``/*`` is one namespace part
    or the name, ``/**`` any number of them (``/**``, ``/**/controller_node``, ``/tank1/*``)."""
    return _matcher(pattern if pattern.startswith("/") else "/" + pattern).fullmatch(full_name) is not None


@functools.lru_cache(maxsize=4096)
def _matcher(pattern: str) -> re.Pattern:
    return re.compile(pattern.replace("/*", r"(/\w+)"))


@dataclass(frozen=True)
class _FileIndex:
    """A params file's sections, by node name (leading ``/``), each at its first appearance in the file."""

    exact: dict  # node name -> (position, {parameter: value}) for names without a wildcard
    wildcards: tuple  # (position, node name, {parameter: value}) for names with one


@functools.lru_cache(maxsize=16)
def _file_index(path: str, modified: float) -> _FileIndex:
    """Parsed and indexed once per version of the file: a container of a thousand nodes reads a params file
    of three thousand sections, and each node then looks up its own in O(1) plus the wildcard sections."""
    positions: dict[str, int] = {}
    merged: dict[str, dict] = {}
    for node, parameters in _sections(_params_yaml(path, modified), path):
        node = node if node.startswith("/") else "/" + node
        positions.setdefault(node, len(positions))
        merged.setdefault(node, {}).update(parameters)
    exact = {node: (positions[node], values) for node, values in merged.items() if "*" not in node}
    wildcards = tuple((positions[node], node, values) for node, values in merged.items() if "*" in node)
    return _FileIndex(exact, wildcards)


def _rcl_overrides(args: RosArguments, full_name: str) -> list[tuple[str, object, str]]:
    """(name, value, where) for ``full_name`` in the order rcl applies them.

    rcl keeps one list of node names across every ``-p`` (node ``/**``, or the ``node:`` prefix) and params
    file, in the order each name first appears on the command line; a node's parameters are then taken
    from every matching name in that order, a later one overriding. So ``-p`` overrides a params file's
    ``/**`` section but not its ``/controller_node`` one (upstream's known order, docs/parameters.md)."""
    sources = args.sources or ([("file", path) for path in args.params_files]
                               + [("param", "/**", name) for name in args.parameters]
                               + [("param", node, name) for node, values in args.node_parameters.items()
                                  for name in values])
    first: dict[str, tuple[int, int]] = {}  # matching node name -> (source, position) of its first appearance
    merged: dict[str, dict] = {}  # matching node name -> {parameter: (value, where)}, in source order
    for number, source in enumerate(sources):
        if source[0] == "file":
            path = source[1]
            index = _file_index(path, os.path.getmtime(path))
            found = [(index.exact[full_name][0], full_name, index.exact[full_name][1])] if full_name in index.exact \
                else []
            found += [entry for entry in index.wildcards if node_name_matches(entry[1], full_name)]
            for position, node, values in found:
                first.setdefault(node, (number, position))
                merged.setdefault(node, {}).update({name: (value, f"params file {path}") for name, value in values.items()})
        else:
            _, node, name = source
            node = node if node.startswith("/") else "/" + node
            if node_name_matches(node, full_name):
                value = args.parameters[name] if node == "/**" else args.node_parameters[source[1]][name]
                first.setdefault(node, (number, 0))
                merged.setdefault(node, {})[name] = (value, "-p")
    result = {}
    for node in sorted(merged, key=first.__getitem__):
        result.update(merged[node])
    return [(name, value, where) for name, (value, where) in result.items()]


def resolve_parameters(items, args: RosArguments, full_name: str, logger=LOG) -> dict:
    """Defaults, then the params files and ``-p`` overrides in rcl's order, each checked against its spec.

    ``items`` are ParameterSpecs, ParameterGroups (declared from the values before them) and Renamed
    (deprecated names, mapped onto the new ones with a warning). As rcl, a params file may hold parameters
    the node does not declare (a ``/**`` section shared by several nodes): they are ignored, logged at
    DEBUG. An unknown ``-p`` is refused (rclpy ignores it silently; a misspelt name would otherwise pass
    unnoticed)."""
    items = list(items)
    overrides = {name: (value, where) for name, value, where in _rcl_overrides(args, full_name)}
    for name, value in renamed_overrides(items, {k: v for k, (v, _) in overrides.items()}, logger).items():
        overrides[name] = (value, "a deprecated parameter")
    values: dict = {}
    for spec in declared(items, values):
        if spec.name in overrides:
            values[spec.name] = spec.coerce(overrides[spec.name][0])
        else:
            values[spec.name] = list(spec.default) if spec.kind is list else spec.default
    old = deprecated_names(items)
    for name, (_, where) in overrides.items():
        if name in values or name in old:
            continue
        if where == "-p":
            raise ParameterError(f"unknown parameter '{name}': valid names are {sorted(values)}")
        LOG.debug("%s: %s sets '%s', which %s does not declare: ignored", full_name, where, name, full_name)
    return values
