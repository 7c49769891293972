"""rcl_interfaces (ROS 2 Jazzy) as Cyclone DDS IDL types, named and laid out as rmw_cyclonedds_cpp puts them
on the wire: the parameter messages, ``ParameterEvent``, and the six parameter services' requests and replies.

A service in rmw_cyclonedds_cpp is two topics, ``rq/<node>/<service>Request`` and ``rr/<node>/<service>Reply``,
of types ``rcl_interfaces::srv::dds_::<Service>_Request_`` / ``_Response_``; rmw prepends to every request and
reply a header of two 64-bit integers (``cdds_request_header_t``, serdata.hpp; written by
``serialize_top_level(cursor, cdds_request_wrapper_t)`` in Serialization.cpp just after the CDR encapsulation,
in the host's byte order, which is the little-endian CDR rmw writes on x86 and ARM):

* ``client_guid``: uint64, the client's request writer's instance handle (``rmw_send_request``:
  ``header.guid = client.pub->pubiid``); a client takes only the replies carrying its own;
* ``sequence_number``: int64, the client's number for the request, copied into the reply.

So each request and response struct here starts with those two fields, then the service's own fields, and is
``final`` (XCDR1, no DHEADER), as rmw_cyclonedds_cpp serializes them. Constants of the .msg/.srv files
(``ParameterType``'s, ``ListParameters.Request.DEPTH_RECURSIVE``) are module constants.

``get_type_description`` (type_description_interfaces) is not provided. No ``from __future__ import
annotations``: cyclonedds resolves the field types from the live annotations.
"""

from dataclasses import dataclass, field

import cyclonedds.idl.annotations as annotate
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int64, sequence, uint8, uint64

from .ros_types import Time

# rcl_interfaces/msg/ParameterType
PARAMETER_NOT_SET = 0
PARAMETER_BOOL = 1
PARAMETER_INTEGER = 2
PARAMETER_DOUBLE = 3
PARAMETER_STRING = 4
PARAMETER_BYTE_ARRAY = 5
PARAMETER_BOOL_ARRAY = 6
PARAMETER_INTEGER_ARRAY = 7
PARAMETER_DOUBLE_ARRAY = 8
PARAMETER_STRING_ARRAY = 9

DEPTH_RECURSIVE = 0  # rcl_interfaces/srv/ListParameters: Request.DEPTH_RECURSIVE


@dataclass
@annotate.final
class ParameterValue(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterValue_"):
    type: uint8 = PARAMETER_NOT_SET
    bool_value: bool = False
    integer_value: int64 = 0
    double_value: float64 = 0.0
    string_value: str = ""
    byte_array_value: sequence[uint8] = field(default_factory=list)  # ROS byte[]: octets, as uint8 on the wire
    bool_array_value: sequence[bool] = field(default_factory=list)
    integer_array_value: sequence[int64] = field(default_factory=list)
    double_array_value: sequence[float64] = field(default_factory=list)
    string_array_value: sequence[str] = field(default_factory=list)


@dataclass
@annotate.final
class Parameter(IdlStruct, typename="rcl_interfaces::msg::dds_::Parameter_"):
    name: str = ""
    value: ParameterValue = field(default_factory=ParameterValue)


@dataclass
@annotate.final
class FloatingPointRange(IdlStruct, typename="rcl_interfaces::msg::dds_::FloatingPointRange_"):
    from_value: float64 = 0.0
    to_value: float64 = 0.0
    step: float64 = 0.0


@dataclass
@annotate.final
class IntegerRange(IdlStruct, typename="rcl_interfaces::msg::dds_::IntegerRange_"):
    from_value: int64 = 0
    to_value: int64 = 0
    step: uint64 = 0


@dataclass
@annotate.final
class ParameterDescriptor(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterDescriptor_"):
    name: str = ""
    type: uint8 = PARAMETER_NOT_SET
    description: str = ""
    additional_constraints: str = ""
    read_only: bool = False
    dynamic_typing: bool = False
    floating_point_range: sequence[FloatingPointRange, 1] = field(default_factory=list)
    integer_range: sequence[IntegerRange, 1] = field(default_factory=list)


@dataclass
@annotate.final
class SetParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::SetParametersResult_"):
    successful: bool = False
    reason: str = ""


@dataclass
@annotate.final
class ListParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::ListParametersResult_"):
    names: sequence[str] = field(default_factory=list)
    prefixes: sequence[str] = field(default_factory=list)


@dataclass
@annotate.final
class ParameterEvent(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterEvent_"):
    stamp: Time = field(default_factory=lambda: Time(0, 0))
    node: str = ""
    new_parameters: sequence[Parameter] = field(default_factory=list)
    changed_parameters: sequence[Parameter] = field(default_factory=list)
    deleted_parameters: sequence[Parameter] = field(default_factory=list)


# The services: each struct begins with rmw_cyclonedds_cpp's request header (see the module's docstring).


@dataclass
@annotate.final
class ListParameters_Request(IdlStruct, typename="rcl_interfaces::srv::dds_::ListParameters_Request_"):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    prefixes: sequence[str] = field(default_factory=list)
    depth: uint64 = DEPTH_RECURSIVE


@dataclass
@annotate.final
class ListParameters_Response(IdlStruct, typename="rcl_interfaces::srv::dds_::ListParameters_Response_"):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    result: ListParametersResult = field(default_factory=ListParametersResult)


@dataclass
@annotate.final
class GetParameters_Request(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Request_"):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    names: sequence[str] = field(default_factory=list)


@dataclass
@annotate.final
class GetParameters_Response(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Response_"):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    values: sequence[ParameterValue] = field(default_factory=list)


@dataclass
@annotate.final
class SetParameters_Request(IdlStruct, typename="rcl_interfaces::srv::dds_::SetParameters_Request_"):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    parameters: sequence[Parameter] = field(default_factory=list)


@dataclass
@annotate.final
class SetParameters_Response(IdlStruct, typename="rcl_interfaces::srv::dds_::SetParameters_Response_"):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    results: sequence[SetParametersResult] = field(default_factory=list)


@dataclass
@annotate.final
class SetParametersAtomically_Request(
        IdlStruct, typename="rcl_interfaces::srv::dds_::SetParametersAtomically_Request_"):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    parameters: sequence[Parameter] = field(default_factory=list)


@dataclass
@annotate.final
class SetParametersAtomically_Response(
        IdlStruct, typename="rcl_interfaces::srv::dds_::SetParametersAtomically_Response_"):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    result: SetParametersResult = field(default_factory=SetParametersResult)


@dataclass
@annotate.final
class DescribeParameters_Request(
        IdlStruct, typename="rcl_interfaces::srv::dds_::DescribeParameters_Request_"):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    names: sequence[str] = field(default_factory=list)


@dataclass
@annotate.final
class DescribeParameters_Response(
        IdlStruct, typename="rcl_interfaces::srv::dds_::DescribeParameters_Response_"):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    descriptors: sequence[ParameterDescriptor] = field(default_factory=list)


@dataclass
@annotate.final
class GetParameterTypes_Request(
        IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameterTypes_Request_"):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    names: sequence[str] = field(default_factory=list)


@dataclass
@annotate.final
class GetParameterTypes_Response(
        IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameterTypes_Response_"):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    types: sequence[uint8] = field(default_factory=list)


@dataclass(frozen=True)
class Service:
    """One parameter service: its name under the node, its request and reply types, and their ROS 2 Jazzy
    type hashes (RIHS01, from rcl_interfaces' type description files), which rmw puts in USER_DATA."""

    name: str
    request: type
    response: type
    request_hash: str
    response_hash: str


SERVICES = {service.name: service for service in (
    Service("describe_parameters", DescribeParameters_Request, DescribeParameters_Response,
            "RIHS01_05dd1c2bc87dec2627105c8070d6f9725c781a4f2ab852975bf105462b82b644",
            "RIHS01_ad6747319613c6131589e062e095b469a46cc764f7d0f12a001a49e6cd893995"),
    Service("get_parameters", GetParameters_Request, GetParameters_Response,
            "RIHS01_135a9e1c3d7cebef792f6687d7ddf99949b21a0bd9a320d863a9110a3f5cf4d6",
            "RIHS01_9fa773b46e39cc5d02db6224d8fd520bb9caeeffc2b27c96c1e59431baba9f2a"),
    Service("get_parameter_types", GetParameterTypes_Request, GetParameterTypes_Response,
            "RIHS01_87d7ec5ef545d4daa289d500025d31fb2437bc8b8365ca367161c4dac4be33fd",
            "RIHS01_ac1335dce67c478e669434f6ac2fbff34fcd529580f272d3006785ba8b54e47f"),
    Service("list_parameters", ListParameters_Request, ListParameters_Response,
            "RIHS01_a1b0b5d6b967a5b8ac5bc8563c3ea678f349e312a6a4967227c5a96bc5ce38df",
            "RIHS01_31b937b82de3612426be79f231e386259f97e8dc843e3f2845288b4bfa296bdd"),
    Service("set_parameters", SetParameters_Request, SetParameters_Response,
            "RIHS01_130d46386b7e84ea9ecf60608a4d83cbe5e5cb7c6cc5b712b7a4e3a6c254e932",
            "RIHS01_7a0e8140a0b8d98308fa81a5403a766e610af29a239caf54b7553227906fc266"),
    Service("set_parameters_atomically", SetParametersAtomically_Request, SetParametersAtomically_Response,
            "RIHS01_db0bd950ed5ed867a0e90b225e44dea382d762c0762ff3e0ee842190042a59e5",
            "RIHS01_31b1a38c5b0b9d893ee24da45f69638f4561c78461d82d52750f429b534502b8"),
)}

PARAMETER_EVENT_TYPEHASH = "RIHS01_043e627780fcad87a22d225bc2a037361dba713fca6a6b9f4b869a5aa0393204"
PARAMETER_EVENTS_TOPIC = "/parameter_events"
