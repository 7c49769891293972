"""A node's parameters on rclpy, declared from their one declaration (ParameterSpec, ``settings.setting()``):
rclpy reads the command line and params files (``-p``, ``--params-file``, in rcl's order), serves the parameter
services and announces on ``/parameter_events``; this module gives it each parameter's descriptor (description
with the unit, range, read-only unless live) and checks the value rclpy resolved against the spec.

Numbers and lists of numbers are declared with dynamic typing, so ``-p rate:=10`` is read as 10.0, and then
checked by :meth:`ParameterSpec.coerce` (a bad value or type: :class:`ParameterError`, exit status 2).
"""

from __future__ import annotations

import dataclasses

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter

from .errors import ParameterError
from .parameters import ParameterSpec, Renamed, declared, renamed_overrides


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """The spec's description and range, read-only unless the spec is ``live`` (what ``ros2 param describe``
    shows)."""
    result = ParameterDescriptor(description=spec.text, read_only=not spec.live,
                                 dynamic_typing=spec.kind in (float, list))
    if spec.kind is list:  # what `ros2 param describe` shows, also for an empty default (rclpy: a byte array)
        result.type = _array_type(spec)
    if spec.minimum is not None and spec.maximum is not None and spec.kind is int:
        result.integer_range = [IntegerRange(from_value=int(spec.minimum), to_value=int(spec.maximum), step=1)]
    elif spec.minimum is not None and spec.maximum is not None and spec.kind is float:
        result.floating_point_range = [FloatingPointRange(from_value=float(spec.minimum),
                                                          to_value=float(spec.maximum), step=0.0)]
    if spec.kind in (float, list) or spec.choices:
        result.additional_constraints = spec.valid_range()
    return result


def _array_type(spec: ParameterSpec) -> int:
    return ParameterType.PARAMETER_STRING_ARRAY if spec.element is str else ParameterType.PARAMETER_DOUBLE_ARRAY


def parameter(spec: ParameterSpec, value) -> Parameter:
    """``value`` as an rclpy Parameter of ``spec``'s type (a list typed by its elements, also when empty)."""
    if spec.kind is list:
        kind = Parameter.Type.STRING_ARRAY if spec.element is str else Parameter.Type.DOUBLE_ARRAY
        return Parameter(spec.name, kind, [str(v) for v in value] if spec.element is str else [float(v) for v in value])
    return Parameter(spec.name, value=value)


def overrides(items, values: dict) -> list[Parameter]:
    """``values`` (by name, plain Python) as the ``parameter_overrides`` of a node declaring ``items``; a name
    it does not declare is refused with the valid ones (a test's or a tool's misspelt key)."""
    specs = {spec.name: spec for spec in _every_spec(items, values)}
    unknown = sorted(set(values) - set(specs))
    if unknown:
        raise ParameterError(f"unknown parameter(s) {unknown}: valid names are {sorted(specs)}")
    return [parameter(specs[name], value) for name, value in values.items()]


def _every_spec(items, values: dict) -> list[ParameterSpec]:
    """The specs ``items`` declares for ``values`` (a group's from its names in ``values`` or its default),
    the deprecated names included."""
    known = {}
    result = []
    for spec in declared(list(items), known):
        known[spec.name] = values.get(spec.name, spec.default)
        result.append(spec)
    return result + [item.spec for item in items if isinstance(item, Renamed)]


def _declare(node, spec: ParameterSpec):
    """Declare ``spec`` on ``node``; its value as the command line, params files or overrides set it.

    rcl has no type for an empty list (``-p x:=[]``, a params file's ``x: []``, what ``ros2 param dump``
    writes for one): rclpy declares such an override unset, and it is taken here as the empty list, so a
    dump loads back."""
    if spec.kind is not list:
        return node.declare_parameter(spec.name, spec.default, descriptor(spec)).value
    override = node._parameter_overrides.get(spec.name)  # rclpy's overrides from the command line and files
    unset = override is not None and override.type_ == Parameter.Type.NOT_SET
    if unset or (override is None and not spec.default):
        # declare_parameter types any empty list a byte array, and rclpy has no public way to declare an
        # empty double array: declare it typed, as declare_parameters does internally
        node._declare_parameter_common([parameter(spec, [])], {spec.name: descriptor(spec)})
        return []
    return node.declare_parameter(spec.name, parameter(spec, spec.default).value, descriptor(spec)).value


def declare_all(node, items) -> dict:
    """Declare every parameter of ``items`` on ``node`` in order (a group's after its names) and return the
    checked values by name; deprecated names set on the command line are mapped onto the new ones, with a
    warning. Raises ParameterError for a bad value or type."""
    items = list(items)
    given = {name: p.value for name, p in node._parameter_overrides.items()}
    renamed = renamed_overrides(items, given, node.get_logger())
    values: dict = {}
    try:
        for spec in declared(items, values):
            if spec.name in renamed:
                spec = dataclasses.replace(spec, default=spec.coerce(renamed[spec.name]))
            values[spec.name] = spec.coerce(_declare(node, spec))
    except ParameterException as error:  # a value of the wrong type for its declaration
        raise ParameterError(str(error)) from None
    return values
