"""rcl_interfaces as the Cyclone runtime puts it on the wire, byte for byte against an independent serializer
(rosbags' ROS 2 Jazzy definitions, each service side with rmw_cyclonedds_cpp's request header first)."""

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from ddpc_common.runtime import rcl_interfaces_types as rcl

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
HEADER = "uint64 client_guid\nint64 sequence_number\n"  # rmw_cyclonedds_cpp's cdds_request_header_t
SERVICE_MSGS = {  # rcl_interfaces/srv/*.srv of Jazzy, each side after the request header
    "SetParameters_Request": "rcl_interfaces/Parameter[] parameters\n",
    "SetParameters_Response": "rcl_interfaces/SetParametersResult[] results\n",
    "SetParametersAtomically_Request": "rcl_interfaces/Parameter[] parameters\n",
    "SetParametersAtomically_Response": "rcl_interfaces/SetParametersResult result\n",
    "DescribeParameters_Request": "string[] names\n",
    "DescribeParameters_Response": "rcl_interfaces/ParameterDescriptor[] descriptors\n",
    "GetParameters_Request": "string[] names\n",
    "GetParameters_Response": "rcl_interfaces/ParameterValue[] values\n",
    "GetParameterTypes_Request": "string[] names\n",
    "GetParameterTypes_Response": "uint8[] types\n",
    "ListParameters_Request": "string[] prefixes\nuint64 depth\n",
    "ListParameters_Response": "rcl_interfaces/ListParametersResult result\n",
}
for _name, _text in SERVICE_MSGS.items():  # registered as msgs: rosbags would name a .srv's sides .../srv/msg/...
    TYPESTORE.register(get_types_from_msg(HEADER + _text, f"rcl_interfaces/msg/{_name}"))
T = TYPESTORE.types


def their_value(**fields):
    """rosbags' rcl_interfaces/msg/ParameterValue, empty but for ``fields``."""
    values = dict(type=0, bool_value=False, integer_value=0, double_value=0.0, string_value="",
                  byte_array_value=np.array([], dtype=np.uint8), bool_array_value=np.array([], dtype=bool),
                  integer_array_value=np.array([], dtype=np.int64), double_array_value=np.array([]),
                  string_array_value=[])
    values.update(fields)
    return T["rcl_interfaces/msg/ParameterValue"](**values)


def test_a_set_request_is_rmw_cyclonedds_cpps_bytes_header_first():
    ours = rcl.SetParameters_Request(0x0102030405060708, 42, [
        rcl.Parameter("horizon", rcl.ParameterValue(type=rcl.PARAMETER_INTEGER, integer_value=40)),
        rcl.Parameter("flow_max", rcl.ParameterValue(type=rcl.PARAMETER_DOUBLE_ARRAY, double_array_value=[2e-4, 1e-4])),
        rcl.Parameter("labels", rcl.ParameterValue(type=rcl.PARAMETER_STRING_ARRAY, string_array_value=["a", "bc"])),
        rcl.Parameter("adapt", rcl.ParameterValue(type=rcl.PARAMETER_BOOL_ARRAY, bool_array_value=[True, False])),
        rcl.Parameter("mode", rcl.ParameterValue(type=rcl.PARAMETER_STRING, string_value="manual")),
        rcl.Parameter("raw", rcl.ParameterValue(type=rcl.PARAMETER_BYTE_ARRAY, byte_array_value=[0, 255]))]).serialize()
    theirs = T["rcl_interfaces/msg/SetParameters_Request"](
        client_guid=0x0102030405060708, sequence_number=42, parameters=[
            T["rcl_interfaces/msg/Parameter"](name="horizon", value=their_value(type=2, integer_value=40)),
            T["rcl_interfaces/msg/Parameter"](name="flow_max", value=their_value(
                type=8, double_array_value=np.array([2e-4, 1e-4]))),
            T["rcl_interfaces/msg/Parameter"](name="labels", value=their_value(type=9, string_array_value=["a", "bc"])),
            T["rcl_interfaces/msg/Parameter"](name="adapt", value=their_value(
                type=6, bool_array_value=np.array([True, False]))),
            T["rcl_interfaces/msg/Parameter"](name="mode", value=their_value(type=4, string_value="manual")),
            T["rcl_interfaces/msg/Parameter"](name="raw", value=their_value(
                type=5, byte_array_value=np.array([0, 255], dtype=np.uint8)))])
    assert ours == bytes(TYPESTORE.serialize_cdr(theirs, "rcl_interfaces/msg/SetParameters_Request"))
    # XCDR1 little endian, then rmw's cdds_request_header_t (guid, seq) in the host's (little-endian) order
    assert ours[:4] == b"\x00\x01\x00\x00"
    assert ours[4:20] == (0x0102030405060708).to_bytes(8, "little") + (42).to_bytes(8, "little")
    assert rcl.SetParameters_Request.deserialize(ours).parameters[5].value.byte_array_value == [0, 255]


def test_a_describe_reply_is_the_ros_message_to_the_byte():
    alpha = rcl.ParameterDescriptor("alpha", rcl.PARAMETER_DOUBLE, "forgetting [s]", "a number in [0, 1]", False,
                                    True, [rcl.FloatingPointRange(0.0, 1.0, 0.0)], [])
    horizon = rcl.ParameterDescriptor("horizon", rcl.PARAMETER_INTEGER, "n_p", "", True, False, [],
                                      [rcl.IntegerRange(-2, 2**63 - 1, 0)])
    ours = rcl.DescribeParameters_Response(9, 3, [alpha, horizon]).serialize()
    t = T
    theirs = t["rcl_interfaces/msg/DescribeParameters_Response"](client_guid=9, sequence_number=3, descriptors=[
        t["rcl_interfaces/msg/ParameterDescriptor"](
            name="alpha", type=3, description="forgetting [s]", additional_constraints="a number in [0, 1]",
            read_only=False, dynamic_typing=True, integer_range=[], floating_point_range=[
                t["rcl_interfaces/msg/FloatingPointRange"](from_value=0.0, to_value=1.0, step=0.0)]),
        t["rcl_interfaces/msg/ParameterDescriptor"](
            name="horizon", type=2, description="n_p", additional_constraints="", read_only=True,
            dynamic_typing=False, floating_point_range=[], integer_range=[
                t["rcl_interfaces/msg/IntegerRange"](from_value=-2, to_value=2**63 - 1, step=0)])])
    assert ours == bytes(TYPESTORE.serialize_cdr(theirs, "rcl_interfaces/msg/DescribeParameters_Response"))


def test_a_parameter_event_is_the_ros_message_to_the_byte():
    ours = rcl.ParameterEvent(rcl.Time(12, 500_000_000), "/tank1/controller_node", [], [
        rcl.Parameter("horizon", rcl.ParameterValue(type=rcl.PARAMETER_INTEGER, integer_value=40))], []).serialize()
    theirs = T["rcl_interfaces/msg/ParameterEvent"](
        stamp=T["builtin_interfaces/msg/Time"](sec=12, nanosec=500_000_000), node="/tank1/controller_node",
        new_parameters=[], deleted_parameters=[], changed_parameters=[
            T["rcl_interfaces/msg/Parameter"](name="horizon", value=their_value(type=2, integer_value=40))])
    assert ours == bytes(TYPESTORE.serialize_cdr(theirs, "rcl_interfaces/msg/ParameterEvent"))
    assert rcl.ParameterEvent.__idl_typename__ == "rcl_interfaces::msg::dds_::ParameterEvent_"


def test_every_service_side_is_named_as_rmw_names_it_and_decodes_with_the_ros_definition():
    assert sorted(rcl.SERVICES) == ["describe_parameters", "get_parameter_types", "get_parameters",
                                    "list_parameters", "set_parameters", "set_parameters_atomically"]
    for service in rcl.SERVICES.values():
        for kind, side in ((service.request, "Request"), (service.response, "Response")):
            # ServiceTypeSupport_impl.hpp: <package>::srv::dds_::<Service>_Request_ / _Response_
            assert kind.__idl_typename__ == f"rcl_interfaces::srv::dds_::{kind.__name__}_"
            assert kind.__idl_typename__.endswith(f"_{side}_")
            decoded = TYPESTORE.deserialize_cdr(kind(client_guid=5, sequence_number=-6).serialize(),
                                                f"rcl_interfaces/msg/{kind.__name__}")
            assert (decoded.client_guid, decoded.sequence_number) == (5, -6)
        assert service.request_hash.startswith("RIHS01_") and len(service.request_hash) == 71
        assert service.response_hash.startswith("RIHS01_") and len(service.response_hash) == 71
