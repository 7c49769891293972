"""The ROS 2 parameter services of a Cyclone-runtime node, on the wire as rmw_cyclonedds_cpp offers them, and a
client of them (for the project's CLI), so that ``ros2 param list/get/set/describe/dump/load`` of a real ROS 2
works on a node that runs without ROS.

Three layers:

* pure (no DDS entity): the type mapping between :class:`~ddpc_common.parameters.ParameterSpec` and
  ``rcl_interfaces`` (:func:`parameter_type`, :func:`parameter_value`, :func:`python_value`,
  :func:`descriptor`, :func:`list_result`), :func:`validate_change` and :class:`DictParameterStore` (a
  store that validates and applies a change as a whole), and :class:`ParameterServer`, which answers each
  service's request from a :class:`ParameterStore` and builds the ``/parameter_events`` messages;
* :class:`CycloneParameterServices`: the DDS endpoints of one node (``CycloneNodeContext.serve_parameters``);
  requests are taken and answered by the executor that dispatches the node's topics, never by another thread;
* :class:`ParameterClient`: calls those services of any node, ours or rclpy's, from a Cyclone-runtime context.

On the wire (rmw_cyclonedds_cpp 2.2, ``rmw_init_cs`` / ``create_readwrite_qos`` in rmw_node.cpp):

* service ``/<ns>/<node>/<srv>``: a reader of ``rq/<ns>/<node>/<srv>Request`` and a writer of
  ``rr/<ns>/<node>/<srv>Reply`` (client: the other way round), types and request header in
  :mod:`.rcl_interfaces_types`;
* QoS as rmw makes it from rclpy's ``qos_profile_parameters`` (server: reliable, volatile, keep last 1000) and
  ``qos_profile_services_default`` (client: keep last 10), autodispose off, and USER_DATA
  ``serviceid=<id>;typehash=<RIHS01>;`` (client: ``clientid=``): one id on the pair of endpoints, with which
  rmw tells which reply writer belongs to which request reader (``rmw_service_server_is_available``) and which
  reply reader to a request's writer (``check_for_response_reader``: a reply waits until the writer has
  matched the client's reader, else it is lost; here the request waits, up to REPLY_ROUTE_WAIT, in the
  executor's queue instead of blocking it);
* the endpoints are in the node's ``ros_discovery_info`` entry (request reader among its readers, reply writer
  among its writers, as rmw's ``add_service_graph``), so ``ros2 service list`` and ``ros2 param`` find them;
* ``/parameter_events`` (``rcl_interfaces/msg/ParameterEvent``, reliable, volatile, keep last 1000): the
  declared parameters as ``new_parameters`` when the node starts serving, then ``changed_parameters`` of each
  accepted change, with the node's name and the time; one writer for the process (as /diagnostics), listed
  under every node that publishes through it.

Who may call: the request's writer is traced to its ROS node through ``ros_discovery_info`` (as the writers of
topics are, :mod:`ddpc_common.writers`) and checked against the node's ``parameter_clients`` patterns
(:data:`PARAMETER_CLIENTS`; default ``*``, anyone on the domain, as ROS 2 without SROS2). A refused set is
answered with the reason; a refused read (list, get, describe, types) with empty lists, as rclpy answers for
a parameter it does not have, and the refusal is logged. Not offered: ``get_type_description``
(type_description_interfaces), which ``ros2 param`` does not use.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from typing import Callable

from cyclonedds.core import DDSException, InstanceState, ReadCondition, SampleState, ViewState, WaitSet
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from .. import health
from ..errors import ParameterError, ServiceError
from ..live_parameters import DictParameterStore, ParameterStore, validate_change  # noqa: F401 (re-exported)
from ..parameters import ParameterSpec
from ..shared_parameters import PARAMETER_CLIENTS  # noqa: F401 (re-exported)
from ..writers import Writer, WriterPolicy
from . import rcl_interfaces_types as rcl
from .rcl_interfaces_types import (
    DEPTH_RECURSIVE,
    SERVICES,
    ListParametersResult,
    Parameter,
    ParameterDescriptor,
    ParameterEvent,
    ParameterValue,
    SetParametersResult,
)
from .ros_types import Time

TOPIC_KEY = "parameter services"  # the WriterPolicy's key for parameter_clients
SERVER_DEPTH = 1000  # rmw_qos_profile_parameters
CLIENT_DEPTH = 10  # rmw_qos_profile_services_default
EVENTS_DEPTH = 1000  # rmw_qos_profile_parameter_events
REPLY_ROUTE_WAIT = 1.0  # s a request waits for the reply writer to match its client's reader (rmw: 100 ms, blocking)
SEPARATOR = "."  # rclpy's PARAMETER_SEPARATOR_STRING

TYPE_NAMES = {rcl.PARAMETER_NOT_SET: "not set", rcl.PARAMETER_BOOL: "boolean", rcl.PARAMETER_INTEGER: "integer",
              rcl.PARAMETER_DOUBLE: "double", rcl.PARAMETER_STRING: "string", rcl.PARAMETER_BYTE_ARRAY: "byte array",
              rcl.PARAMETER_BOOL_ARRAY: "boolean array", rcl.PARAMETER_INTEGER_ARRAY: "integer array",
              rcl.PARAMETER_DOUBLE_ARRAY: "double array", rcl.PARAMETER_STRING_ARRAY: "string array"}
ARRAY_TYPES = (rcl.PARAMETER_BYTE_ARRAY, rcl.PARAMETER_BOOL_ARRAY, rcl.PARAMETER_INTEGER_ARRAY,
               rcl.PARAMETER_DOUBLE_ARRAY, rcl.PARAMETER_STRING_ARRAY)
# what a set may send for each kind of spec: bool, int and str ones are statically typed (as rclpy declares them);
# float and list ones dynamically (the rclpy runtime declares them so), their value then checked by spec.coerce
ACCEPTED_TYPES = {bool: (rcl.PARAMETER_BOOL,), int: (rcl.PARAMETER_INTEGER,), str: (rcl.PARAMETER_STRING,),
                  float: (rcl.PARAMETER_DOUBLE, rcl.PARAMETER_INTEGER),
                  list: (rcl.PARAMETER_STRING, *ARRAY_TYPES)}


# ---------------------------------------------------------------------------------------------- pure: types


def parameter_type(spec: ParameterSpec) -> int:
    """The ``rcl_interfaces/msg/ParameterType`` of ``spec``: bool, integer, double, string, or a double or string
    array (``spec.element``)."""
    kind = spec.kind
    if kind is list:
        return rcl.PARAMETER_STRING_ARRAY if spec.element is str else rcl.PARAMETER_DOUBLE_ARRAY
    return {bool: rcl.PARAMETER_BOOL, int: rcl.PARAMETER_INTEGER, float: rcl.PARAMETER_DOUBLE,
            str: rcl.PARAMETER_STRING}[kind]


def parameter_value(spec: ParameterSpec, value) -> ParameterValue:
    """``value`` (valid for ``spec``) as a ``ParameterValue`` of the spec's type."""
    kind = parameter_type(spec)
    if kind == rcl.PARAMETER_BOOL:
        return ParameterValue(type=kind, bool_value=bool(value))
    if kind == rcl.PARAMETER_INTEGER:
        return ParameterValue(type=kind, integer_value=int(value))
    if kind == rcl.PARAMETER_DOUBLE:
        return ParameterValue(type=kind, double_value=float(value))
    if kind == rcl.PARAMETER_STRING:
        return ParameterValue(type=kind, string_value=str(value))
    if kind == rcl.PARAMETER_STRING_ARRAY:
        return ParameterValue(type=kind, string_array_value=[str(v) for v in value])
    return ParameterValue(type=kind, double_array_value=[float(v) for v in value])


def python_value(value: ParameterValue):
    """The Python value a ``ParameterValue`` carries (None for PARAMETER_NOT_SET); arrays as lists."""
    readers = {rcl.PARAMETER_NOT_SET: lambda v: None, rcl.PARAMETER_BOOL: lambda v: bool(v.bool_value),
               rcl.PARAMETER_INTEGER: lambda v: int(v.integer_value),
               rcl.PARAMETER_DOUBLE: lambda v: float(v.double_value),
               rcl.PARAMETER_STRING: lambda v: str(v.string_value),
               rcl.PARAMETER_BYTE_ARRAY: lambda v: [int(b) for b in v.byte_array_value],
               rcl.PARAMETER_BOOL_ARRAY: lambda v: [bool(b) for b in v.bool_array_value],
               rcl.PARAMETER_INTEGER_ARRAY: lambda v: [int(i) for i in v.integer_array_value],
               rcl.PARAMETER_DOUBLE_ARRAY: lambda v: [float(x) for x in v.double_array_value],
               rcl.PARAMETER_STRING_ARRAY: lambda v: [str(s) for s in v.string_array_value]}
    if value.type not in readers:
        raise ParameterError(f"parameter type {value.type} is invalid: valid are {sorted(readers)} "
                             "(rcl_interfaces/msg/ParameterType)")
    return readers[value.type](value)


def wire_value(value, declared: int | None = None) -> ParameterValue:
    """A Python value as the ``ParameterValue`` to send; ``declared``, the parameter's type if known, decides
    an int for a double (sent as a double) and a list's type (an empty one included)."""
    if isinstance(value, bool):
        return ParameterValue(type=rcl.PARAMETER_BOOL, bool_value=value)
    if isinstance(value, int):
        if declared == rcl.PARAMETER_DOUBLE:
            return ParameterValue(type=rcl.PARAMETER_DOUBLE, double_value=float(value))
        return ParameterValue(type=rcl.PARAMETER_INTEGER, integer_value=value)
    if isinstance(value, float):
        return ParameterValue(type=rcl.PARAMETER_DOUBLE, double_value=value)
    if isinstance(value, str):
        return ParameterValue(type=rcl.PARAMETER_STRING, string_value=value)
    if isinstance(value, (list, tuple)):
        items = list(value)
        if declared == rcl.PARAMETER_STRING_ARRAY or (items and all(isinstance(v, str) for v in items)):
            return ParameterValue(type=rcl.PARAMETER_STRING_ARRAY, string_array_value=[str(v) for v in items])
        if items and all(isinstance(v, bool) for v in items):
            return ParameterValue(type=rcl.PARAMETER_BOOL_ARRAY, bool_array_value=items)
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items):
            if declared == rcl.PARAMETER_INTEGER_ARRAY and all(isinstance(v, int) for v in items):
                return ParameterValue(type=rcl.PARAMETER_INTEGER_ARRAY, integer_array_value=items)
            return ParameterValue(type=rcl.PARAMETER_DOUBLE_ARRAY, double_array_value=[float(v) for v in items])
    raise ParameterError(f"value {value!r} has no ROS 2 parameter type: valid are a bool, an int, a float, a "
                         "string, or a list of numbers, of strings or of bools")


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """What ``ros2 param describe`` shows: type, description with unit, read-only unless live, the range of a
    number (step 0: any value in it), the valid values in words (choices, lists, doubles)."""
    result = ParameterDescriptor(name=spec.name, type=parameter_type(spec), description=spec.text,
                                 read_only=not spec.live, dynamic_typing=spec.kind in (float, list))
    if spec.minimum is not None or spec.maximum is not None:
        if spec.kind is float:
            low = -math.inf if spec.minimum is None else float(spec.minimum)
            high = math.inf if spec.maximum is None else float(spec.maximum)
            result.floating_point_range = [rcl.FloatingPointRange(low, high, 0.0)]
        elif spec.kind is int:
            low = -2**63 if spec.minimum is None or math.isinf(spec.minimum) else int(spec.minimum)
            high = 2**63 - 1 if spec.maximum is None or math.isinf(spec.maximum) else int(spec.maximum)
            result.integer_range = [rcl.IntegerRange(low, high, 0)]
    if spec.choices or spec.kind in (float, list):
        result.additional_constraints = spec.valid_range()
    return result


def list_result(names, prefixes=(), depth: int = DEPTH_RECURSIVE) -> ListParametersResult:
    """rclpy's ``Node.list_parameters``: the names under ``prefixes`` (all if none) down to ``depth`` levels of
    ``.`` (0: every level), in declaration order, and the prefixes of those names."""
    prefixes = list(prefixes)
    result = ListParametersResult()

    def shallow(text: str) -> bool:
        return text.count(SEPARATOR) < depth

    recursive = not prefixes and depth == DEPTH_RECURSIVE
    for name in names:
        if not recursive and not (not prefixes and shallow(name)):
            if not any(name == prefix or (name.startswith(prefix + SEPARATOR) and (
                    depth == DEPTH_RECURSIVE or shallow(name[len(prefix) + 1:]))) for prefix in prefixes):
                continue
        result.names.append(name)
        if SEPARATOR in name:
            prefix = name[:name.rfind(SEPARATOR)]
            if prefix not in result.prefixes:
                result.prefixes.append(prefix)
    return result


def type_problem(spec: ParameterSpec, value: ParameterValue) -> str | None:
    """Why a set of ``spec`` to ``value`` is refused for its type alone, or None."""
    if value.type == rcl.PARAMETER_NOT_SET:
        return f"parameter '{spec.name}' cannot be unset (deleted): valid is {spec.valid_range()}"
    if value.type not in ACCEPTED_TYPES[spec.kind]:
        shown = python_value(value) if value.type in TYPE_NAMES else value.type
        return (f"parameter '{spec.name}' = {shown!r} ({TYPE_NAMES.get(value.type, 'unknown type')}) is invalid: "
                f"valid is {spec.valid_range()} ({TYPE_NAMES[parameter_type(spec)]})")
    return None


# ---------------------------------------------------------------------------------------------- pure: stores


# ---------------------------------------------------------------------------------------------- pure: server


def _caller_name(caller) -> str:
    if isinstance(caller, Writer):
        return caller.node or str(caller)
    return str(caller)


class ParameterServer:
    """Answers the six parameter services of node ``node`` (fully qualified) from ``store``, as rclpy does:

    * list: :func:`list_result` of the declared names; get, describe, types: one entry per name, or none at
      all if any name is not declared;
    * set_parameters: each parameter applied on its own (one result each), set_parameters_atomically: all or
      none (one result); a parameter that is not declared, of the wrong type or unset (NOT_SET) is refused
      here, the rest is the store's (``store.set_parameters``: ranges, read-only, consistency);
    * a caller (a :class:`~ddpc_common.writers.Writer` with its ROS node, or a name) not allowed by
      ``clients`` (``parameter_clients`` patterns) is refused: its sets with the reason, its reads empty.

    Every accepted change is logged at INFO (who, what, old -> new), every refused one at WARNING with the
    reason. No DDS here: :class:`CycloneParameterServices` puts it on the wire.
    """

    def __init__(self, store: ParameterStore, node: str, clients: str = "*", namespace: str = "",
                 logger: logging.Logger | None = None):
        self.store = store
        self.node = node
        self.policy = WriterPolicy(namespace, {TOPIC_KEY: clients})
        self.logger = logger or logging.getLogger(node.strip("/").replace("/", ".") or "ddpc")

    def refusal(self, caller) -> str:
        """Why ``caller`` may not call these services, or "" if it may."""
        writer = caller if isinstance(caller, Writer) else Writer(gid="(in process)", node=str(caller))
        if self.policy.permits(TOPIC_KEY, writer):
            return ""
        return (f"{_caller_name(caller)} may not call the parameter services of {self.node}: parameter_clients "
                f"allows {self.policy.expected(TOPIC_KEY)}")

    def respond(self, service: str, request, caller) -> tuple[object, list[list[str]]]:
        """(the response to ``request`` of ``service``, the changes it applied: the names of each, one change per
        accepted parameter of set_parameters, one for a set_parameters_atomically, as rclpy applies them and
        publishes one ParameterEvent for each)."""
        if service not in SERVICES:
            raise ParameterError(f"service '{service}' is invalid: valid are {sorted(SERVICES)}")
        response = SERVICES[service].response(client_guid=request.client_guid,
                                              sequence_number=request.sequence_number)
        refused = self.refusal(caller)
        if refused:
            self.logger.warning(f"refused {service} request: {refused}")
            if service == "set_parameters":
                response.results = [SetParametersResult(False, refused) for _ in request.parameters]
            elif service == "set_parameters_atomically":
                response.result = SetParametersResult(False, refused)
            return response, []
        return getattr(self, f"_{service}")(request, response, _caller_name(caller))

    def _declared(self, names) -> bool:
        return all(name in self.store.specs for name in names)

    def _list_parameters(self, request, response, caller):
        response.result = list_result(list(self.store.specs), request.prefixes, request.depth)
        return response, []

    def _get_parameters(self, request, response, caller):
        if self._declared(request.names):
            response.values = [parameter_value(self.store.specs[n], self.store.values[n]) for n in request.names]
        return response, []

    def _get_parameter_types(self, request, response, caller):
        if self._declared(request.names):
            response.types = [parameter_type(self.store.specs[n]) for n in request.names]
        return response, []

    def _describe_parameters(self, request, response, caller):
        if self._declared(request.names):
            response.descriptors = [descriptor(self.store.specs[n]) for n in request.names]
        return response, []

    def _set_parameters(self, request, response, caller):
        changed = []
        for parameter in request.parameters:
            result = self.apply([parameter], caller)
            response.results.append(result)
            if result.successful:
                changed.append([parameter.name])
        return response, changed

    def _set_parameters_atomically(self, request, response, caller):
        response.result = self.apply(list(request.parameters), caller)
        return response, [[p.name for p in request.parameters]] if response.result.successful else []

    def apply(self, parameters: list[Parameter], caller: str) -> SetParametersResult:
        """Apply ``parameters`` (rcl_interfaces Parameters) as one change through the store, or none of them."""
        changes, problem = {}, ""
        for parameter in parameters:
            spec = self.store.specs.get(parameter.name)
            if spec is None:
                problem = (f"parameter '{parameter.name}' is not declared by {self.node}: valid names are "
                           f"{sorted(self.store.specs)}")
            else:
                problem = type_problem(spec, parameter.value) or ""
            if problem:
                break
            changes[parameter.name] = python_value(parameter.value)
        old = {name: self.store.values.get(name) for name in changes}
        if not problem:
            accepted, problem = self.store.set_parameters(changes, caller)
            if accepted:
                what = ", ".join(f"{name} {old[name]!r} -> {self.store.values.get(name)!r}" for name in changes)
                self.logger.info(f"parameters set by {caller}: {what}")
                return SetParametersResult(True, "")
            problem = problem or "refused by the node (no reason given)"
        asked = ", ".join(f"{p.name} = {python_value(p.value)!r}" for p in parameters
                          if p.value.type in TYPE_NAMES)
        self.logger.warning(f"refused parameter change by {caller} ({asked}): {problem}")
        return SetParametersResult(False, problem)

    def _event(self, now: float, **lists) -> ParameterEvent:
        return ParameterEvent(Time(*health.stamp(now)), self.node, **lists)

    def declared_event(self, now: float) -> ParameterEvent:
        """``/parameter_events`` when the node starts serving: every declared parameter as new, with its value."""
        return self._event(now, new_parameters=[self._parameter(name) for name in self.store.specs])

    def changed_event(self, names, now: float) -> ParameterEvent:
        """``/parameter_events`` after a change of ``names``: their values in force, as changed."""
        return self._event(now, changed_parameters=[self._parameter(name) for name in names])

    def _parameter(self, name: str) -> Parameter:
        return Parameter(name, parameter_value(self.store.specs[name], self.store.values[name]))


# ---------------------------------------------------------------------------------------------- DDS


_service_ids = itertools.count(1)


def id_text(data: bytes) -> str:
    """A client's or service's 16-byte id as rmw_cyclonedds_cpp writes it in USER_DATA (``csid_to_string``:
    hex bytes joined by dots, the first padded to two characters with a space, as ``std::setw(2)`` does)."""
    return f"{data[0]:>2x}" + "".join(f".{byte:x}" for byte in data[1:])


def endpoint_id(participant) -> str:
    """A new id for a client or service of ``participant``, made as rmw_cyclonedds_cpp makes it
    (``get_unique_csid``: the participant's GUID prefix, then a big-endian counter)."""
    return id_text(bytes(participant.guid.bytes[:12]) + next(_service_ids).to_bytes(4, "big"))


def _keep_last_qos(depth: int, user_data: str) -> Qos:
    """Reliable, volatile, keep last ``depth``, autodispose off, with ``user_data``: what rmw_cyclonedds_cpp
    gives the parameter services and /parameter_events."""
    return Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(depth),
        Policy.WriterDataLifecycle(autodispose=False),
        Policy.Userdata(user_data.encode()),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )


def service_qos(typehash: str, role: str, ident: str, depth: int) -> Qos:
    """A service endpoint's QoS as rmw_cyclonedds_cpp makes it (``create_readwrite_qos``): reliable, volatile,
    keep last ``depth``, autodispose off, USER_DATA ``<role>=<id>;typehash=<hash>;`` (role: serviceid, clientid)."""
    return _keep_last_qos(depth, f"{role}={ident};typehash={typehash};")


def events_qos() -> Qos:
    """``/parameter_events`` as rclpy publishes it (``qos_profile_parameter_events``: reliable, volatile, keep
    last 1000), with its type hash."""
    return _keep_last_qos(EVENTS_DEPTH, f"typehash={rcl.PARAMETER_EVENT_TYPEHASH};")


def user_data_key(qos, key: str) -> str | None:
    """The value of ``key`` in an endpoint's USER_DATA ``key=value;`` pairs (rmw's ``get_user_data_key``)."""
    if qos is None or Policy.Userdata not in qos:
        return None
    for item in bytes(qos[Policy.Userdata].data).decode(errors="replace").split(";"):
        name, sep, value = item.partition("=")
        if sep and name == key:
            return value
    return None


def service_topics(node: str, service: str) -> tuple[str, str]:
    """(request topic, reply topic) of ``service`` of node ``node`` (fully qualified), as rmw names them."""
    name = f"{node.rstrip('/')}/{service}"
    return f"rq{name}Request", f"rr{name}Reply"


_events: list = []  # the process's /parameter_events writer, once made


def parameter_events_writer(context) -> DataWriter:
    """The process's writer of /parameter_events, alive as long as the process; in the ROS graph under every
    node that publishes through it (``context.shared_writers``), none of which deletes it."""
    if not _events:
        topic = Topic(context._participant, "rt" + rcl.PARAMETER_EVENTS_TOPIC, ParameterEvent)
        _events.append(DataWriter(context._participant, topic, qos=events_qos()))
    if _events[0] not in context.shared_writers:
        context.shared_writers.append(_events[0])
    return _events[0]


def fully_qualified(namespace: str, name: str) -> str:
    """``/<namespace>/<name>``, or ``/<name>`` in the root namespace."""
    return f"{'/' + namespace.strip('/') if namespace.strip('/') else ''}/{name}"


class CycloneParameterServices:
    """The parameter services of one Cyclone-runtime node on the wire, and its ``/parameter_events``.

    Made by ``CycloneNodeContext.serve_parameters``: one request reader and one reply writer per service, in
    the node's graph entry; each request is delivered by the node's executor (as a topic's sample, after its
    writer's ROS node is known or GRAPH_GRACE has passed), waits in the executor's queue while the reply
    writer has not matched the client's reply reader (up to REPLY_ROUTE_WAIT), then is applied and answered.
    """

    def __init__(self, context, server: ParameterServer):
        self.context = context
        self.server = server
        participant = context._participant
        self._events = parameter_events_writer(context)
        self._first_seen: dict[tuple, float] = {}  # (writer handle, sequence number) -> when first delivered
        self.writers: dict[str, DataWriter] = {}
        for service in SERVICES.values():
            ident = endpoint_id(participant)
            request_name, reply_name = service_topics(server.node, service.name)
            reader = DataReader(participant, Topic(participant, request_name, service.request),
                                qos=service_qos(service.request_hash, "serviceid", ident, SERVER_DEPTH))
            writer = DataWriter(participant, Topic(participant, reply_name, service.response),
                                qos=service_qos(service.response_hash, "serviceid", ident, SERVER_DEPTH))
            self.writers[service.name] = writer
            context.announced_writers.append(writer)
            context.sample_subscription(reader, self._handler(service.name, reader, writer))
        self._events.write(server.declared_event(time.time()))

    def _handler(self, service: str, reader: DataReader, writer: DataWriter):
        return lambda sample: self._on_request(service, reader, writer, sample)

    def announce(self, names) -> None:
        """``changed_parameters`` on /parameter_events for a change made another way (a scenario's operations)."""
        self._events.write(self.server.changed_event(list(names), time.time()))

    def _route(self, reader: DataReader, writer: DataWriter, handle: int) -> str:
        """rmw's ``check_for_response_reader``: "yes" (the client's reply reader is matched, or the client gives no
        id), "maybe" (not yet), "gone" (its request writer is no longer matched)."""
        try:
            request_writer = reader.get_matched_publication_data(handle)
        except (DDSException, AttributeError):
            return "gone"
        if request_writer is None:
            return "gone"
        client = user_data_key(request_writer.qos, "clientid")
        if client is None:
            return "yes"
        for subscription in writer.get_matched_subscriptions():
            try:
                found = writer.get_matched_subscription_data(subscription)
            except (DDSException, AttributeError):
                continue
            if found is not None and user_data_key(found.qos, "clientid") == client:
                return "yes"
        return "maybe"

    def _on_request(self, service: str, reader: DataReader, writer: DataWriter, sample) -> bool:
        """Answer one request; False (deliver it again later) while its reply could not reach its client yet."""
        handle = sample.sample_info.publication_handle
        key = (handle, sample.sequence_number)
        route = self._route(reader, writer, handle)
        if route == "maybe":
            first = self._first_seen.setdefault(key, time.monotonic())
            if time.monotonic() - first < REPLY_ROUTE_WAIT:
                return False
        self._first_seen.pop(key, None)
        caller = self.context.source.writer if self.context.source is not None else None
        response, changed = self.server.respond(service, sample, caller or Writer(gid=f"handle:{handle:x}"))
        if route == "yes":
            writer.write(response)
        else:
            self.context.logger.warning(f"{service} request {sample.sequence_number} of {caller}: applied, but the "
                                        f"client's reply reader is {'gone' if route == 'gone' else 'not matched'}")
        for names in changed:
            self._events.write(self.server.changed_event(names, time.time()))
        return True


class ParameterClient:
    """Calls the parameter services of node ``node`` (fully qualified; ours or any ROS 2 node's) from the
    Cyclone-runtime node ``context`` (whose graph entry lists the client's endpoints, so the server knows who
    calls). Each call waits up to ``timeout`` s for the service and then for its reply, spinning ``spin(s)``
    meanwhile if given (an executor's ``spin_once``: a server in the same executor keeps answering), else
    waiting on the reply reader. Raises :class:`~ddpc_common.errors.ServiceError` when no service or no
    reply came in time.
    """

    def __init__(self, context, node: str, timeout: float = 5.0, spin: Callable[[float], None] | None = None):
        if not node.strip("/"):
            raise ParameterError(f"node name {node!r} is invalid: valid is a node's name, e.g. /tank1/controller_node")
        self.context = context
        self.node = node if node.startswith("/") else "/" + node
        self.timeout = timeout
        self._spin = spin
        self._endpoints: dict[str, tuple] = {}  # service -> (writer, reader, waitset)
        self._sequence = itertools.count(1)

    def _endpoint(self, name: str) -> tuple:
        if name not in self._endpoints:
            service = SERVICES[name]
            participant = self.context._participant
            ident = endpoint_id(participant)
            request_name, reply_name = service_topics(self.node, name)
            writer = DataWriter(participant, Topic(participant, request_name, service.request),
                                qos=service_qos(service.request_hash, "clientid", ident, CLIENT_DEPTH))
            reader = DataReader(participant, Topic(participant, reply_name, service.response),
                                qos=service_qos(service.response_hash, "clientid", ident, CLIENT_DEPTH))
            waitset = WaitSet(participant)
            waitset.attach(ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any))
            self.context.announced_writers.append(writer)
            self.context.announced_readers.append(reader)
            self.context._publish_graph()
            self._endpoints[name] = (writer, reader, waitset)
        return self._endpoints[name]

    def _pause(self, waitset: WaitSet, deadline: float) -> None:
        from .cyclone_participant import ros_graph

        ros_graph().flush()  # our client's endpoints in ros_discovery_info: the server looks its caller up there
        seconds = max(0.0, min(0.05, deadline - time.monotonic()))
        if self._spin is not None:
            self._spin(min(seconds, 0.01))
        else:
            waitset.wait(duration(microseconds=int(seconds * 1e6)))

    @staticmethod
    def available(writer: DataWriter, reader: DataReader) -> bool:
        """rmw's ``rmw_service_server_is_available``: a reply writer matched with the id of a matched request
        reader (or, from servers that give no id, any request reader and reply writer)."""
        services = set()
        for handle in writer.get_matched_subscriptions():
            try:
                found = writer.get_matched_subscription_data(handle)
            except (DDSException, AttributeError):
                continue
            ident = user_data_key(found.qos, "serviceid") if found is not None else None
            if ident is not None:
                services.add(ident)
        replies = reader.get_matched_publications()
        if not services:
            return bool(writer.get_matched_subscriptions()) and bool(replies)
        for handle in replies:
            try:
                found = reader.get_matched_publication_data(handle)
            except (DDSException, AttributeError):
                continue
            if found is not None and user_data_key(found.qos, "serviceid") in services:
                return True
        return False

    def call(self, name: str, **fields):
        """One request of service ``name`` with ``fields``; its response."""
        writer, reader, waitset = self._endpoint(name)
        deadline = time.monotonic() + self.timeout
        while not self.available(writer, reader):
            if time.monotonic() >= deadline:
                raise ServiceError(f"{self.node} offers no {name} service (none found within {self.timeout:g} s): "
                                   "valid is a running node with parameter services on this ROS_DOMAIN_ID")
            self._pause(waitset, deadline)
        guid, sequence = writer.instance_handle & (2**64 - 1), next(self._sequence)
        writer.write(SERVICES[name].request(client_guid=guid, sequence_number=sequence, **fields))
        while True:
            for sample in reader.take(N=64):
                if sample.sample_info.valid_data and sample.client_guid == guid and \
                        sample.sequence_number == sequence:
                    return sample
            if time.monotonic() >= deadline:
                raise ServiceError(f"no reply from {self.node}'s {name} service within {self.timeout:g} s "
                                   f"(request {sequence})")
            self._pause(waitset, deadline)

    def list(self, prefixes=(), depth: int = DEPTH_RECURSIVE) -> list[str]:
        """The node's parameter names (under ``prefixes``, down to ``depth`` levels; all by default)."""
        return list(self.call("list_parameters", prefixes=list(prefixes), depth=depth).result.names)

    def _unknown(self, names) -> ParameterError:
        known = self.list()
        missing = [name for name in names if name not in known]
        return ParameterError(f"{self.node} has no parameter(s) {missing}: valid names are {sorted(known)}")

    def types(self, names) -> dict[str, int]:
        """The ``ParameterType`` of each of ``names``; ParameterError if any is not declared."""
        names = list(names)
        types = list(self.call("get_parameter_types", names=names).types)
        if len(types) != len(names):
            raise self._unknown(names)
        return dict(zip(names, types))

    def get(self, names) -> dict[str, object]:
        """The values of ``names``, as Python values; ParameterError if any is not declared."""
        names = list(names)
        values = list(self.call("get_parameters", names=names).values)
        if len(values) != len(names):
            raise self._unknown(names)
        return {name: python_value(value) for name, value in zip(names, values)}

    def describe(self, names) -> dict[str, ParameterDescriptor]:
        """The descriptors of ``names``; ParameterError if any is not declared."""
        names = list(names)
        descriptors = list(self.call("describe_parameters", names=names).descriptors)
        if len(descriptors) != len(names):
            raise self._unknown(names)
        return dict(zip(names, descriptors))

    def _parameters(self, changes: dict) -> list[Parameter]:
        try:
            declared = self.types(changes)
        except ParameterError:  # some are not declared: the server refuses those with its reason
            known = set(self.list())
            declared = self.types([name for name in changes if name in known])
        return [Parameter(name, wire_value(value, declared.get(name))) for name, value in changes.items()]

    def set(self, changes: dict) -> dict[str, tuple[bool, str]]:
        """Set each of ``changes`` on its own (``set_parameters``): (accepted, reason) for each name."""
        parameters = self._parameters(changes)
        results = list(self.call("set_parameters", parameters=parameters).results)
        return {p.name: (bool(r.successful), str(r.reason)) for p, r in zip(parameters, results)}

    def set_atomically(self, changes: dict) -> tuple[bool, str]:
        """Set ``changes`` all or none (``set_parameters_atomically``): (accepted, reason)."""
        result = self.call("set_parameters_atomically", parameters=self._parameters(changes)).result
        return bool(result.successful), str(result.reason)

    def close(self) -> None:
        """Delete the client's endpoints and take them out of the context's graph entry."""
        for writer, reader, _ in self._endpoints.values():
            self.context.announced_writers.remove(writer)
            self.context.announced_readers.remove(reader)
            reader.__del__()
            writer.__del__()
        self._endpoints = {}
        self.context._publish_graph()
