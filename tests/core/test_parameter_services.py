"""The ROS 2 parameter services of the Cyclone runtime without DDS: the ParameterSpec <-> rcl_interfaces mapping,
rmw_cyclonedds_cpp's names, ids and QoS, rclpy's list/get/describe semantics, separate vs atomic sets, refusals
with their reasons, the callers' policy and the /parameter_events messages."""

import math

import pytest

from ddpc_common.errors import ParameterError
from ddpc_common.parameters import ParameterSpec
from ddpc_common.runtime import rcl_interfaces_types as rcl
from ddpc_common.runtime.parameter_services import (
    PARAMETER_CLIENTS,
    DictParameterStore,
    ParameterServer,
    descriptor,
    id_text,
    list_result,
    parameter_type,
    parameter_value,
    python_value,
    service_qos,
    service_topics,
    user_data_key,
    validate_change,
    wire_value,
)
from ddpc_common.writers import Writer

from .test_rcl_interfaces_types import TYPESTORE

SPECS = [
    ParameterSpec("horizon", 20, "n_p, the prediction horizon", 2, 200, live=True),
    ParameterSpec("alpha", 0.5, "forgetting", 0.0, 1.0, unit="s", live=True),
    ParameterSpec("outputs", 3, "r, measured outputs", 1, 1000),
    ParameterSpec("mode", "auto", "the mode", choices=("auto", "manual", "hold"), live=True),
    ParameterSpec("flow_max", [1e-4, 1e-4], "input bounds", 0.0, None, unit="m^3/s", live=True),
    ParameterSpec("labels", ["tank"], "labels", element=str, live=True),
    ParameterSpec("adapt", True, "adapt the model", live=True),
    ParameterSpec("gain", 1.0, "a gain with a lower bound only", 0.0, live=True),
    ParameterSpec("qp.backend", "daqp", "QP backend", choices=("daqp", "osqp"), live=True),
    ParameterSpec("qp.tolerances.abs", 1e-9, "absolute tolerance", 0.0, live=True),
]
NODE = "/tank1/controller_node"

class Store(DictParameterStore):
    """The dict store, also keeping who called and what it was asked (the node side implements its own)."""

    def __init__(self, check=None):
        super().__init__(SPECS, {spec.name: spec.default for spec in SPECS}, check)
        self.calls = []

    def set_parameters(self, changes, caller):
        self.calls.append((dict(changes), caller))
        return super().set_parameters(changes, caller)


def server(clients="*", check=None) -> ParameterServer:
    return ParameterServer(Store(check), NODE, clients, "/tank1")


def request(service, **fields):
    return rcl.SERVICES[service].request(client_guid=0x1234, sequence_number=7, **fields)


def parameter(name, value, declared=None):
    return rcl.Parameter(name, wire_value(value, declared))


# ------------------------------------------------------------------------------------------ the wire


def test_describe_and_list_replies_decode_with_the_ros_definitions():
    ours = rcl.DescribeParameters_Response(9, 3, [descriptor(SPECS[1]), descriptor(SPECS[0])]).serialize()
    theirs = TYPESTORE.deserialize_cdr(ours, "rcl_interfaces/msg/DescribeParameters_Response")
    assert (theirs.client_guid, theirs.sequence_number) == (9, 3)
    alpha, horizon = theirs.descriptors
    assert alpha.name == "alpha" and alpha.type == 3 and alpha.description == "forgetting [s]"
    assert alpha.floating_point_range[0].to_value == 1.0 and not alpha.read_only
    assert horizon.integer_range[0].from_value == 2 and horizon.integer_range[0].to_value == 200
    listed = rcl.ListParameters_Response(1, 2, list_result(["a.b", "c"])).serialize()
    decoded = TYPESTORE.deserialize_cdr(listed, "rcl_interfaces/msg/ListParameters_Response")
    assert decoded.result.names == ["a.b", "c"] and decoded.result.prefixes == ["a"]


def test_a_parameter_event_is_the_ros_message_to_the_byte():
    event = server().declared_event(12.5)
    theirs = TYPESTORE.deserialize_cdr(event.serialize(), "rcl_interfaces/msg/ParameterEvent")
    assert theirs.node == NODE and (theirs.stamp.sec, theirs.stamp.nanosec) == (12, 500_000_000)
    assert [p.name for p in theirs.new_parameters] == [spec.name for spec in SPECS]
    assert theirs.new_parameters[0].value.integer_value == 20 and not theirs.changed_parameters
    assert bytes(TYPESTORE.serialize_cdr(theirs, "rcl_interfaces/msg/ParameterEvent")) == event.serialize()
    assert rcl.ParameterEvent.__idl_typename__ == "rcl_interfaces::msg::dds_::ParameterEvent_"


def test_topic_names_ids_and_qos_are_rmw_cyclonedds_cpps():
    assert service_topics("/tank1/controller_node", "set_parameters") == (
        "rq/tank1/controller_node/set_parametersRequest", "rr/tank1/controller_node/set_parametersReply")
    assert service_topics("/plant_node", "list_parameters")[0] == "rq/plant_node/list_parametersRequest"
    # csid_to_string: std::hex, the first byte in std::setw(2) (space-padded), then ".%x" for each other byte
    assert id_text(bytes([1, 0x0f, 0xa5, 0, 0x10]) + bytes(11)) == " 1.f.a5.0.10" + ".0" * 11
    qos = service_qos("RIHS01_" + "0" * 64, "serviceid", " 1.2", 1000)
    assert user_data_key(qos, "serviceid") == " 1.2" and user_data_key(qos, "typehash") == "RIHS01_" + "0" * 64
    assert user_data_key(qos, "clientid") is None
    text = str(qos)
    assert "Reliable" in text and "Volatile" in text and "KeepLast(depth=1000)" in text
    assert "autodispose=False" in text and "use_cdrv0_representation=True" in text


# ------------------------------------------------------------------------------------------ the types


@pytest.mark.parametrize("spec, kind, field, wire", [
    (SPECS[6], rcl.PARAMETER_BOOL, "bool_value", True),
    (SPECS[0], rcl.PARAMETER_INTEGER, "integer_value", 20),
    (SPECS[1], rcl.PARAMETER_DOUBLE, "double_value", 0.5),
    (SPECS[3], rcl.PARAMETER_STRING, "string_value", "auto"),
    (SPECS[4], rcl.PARAMETER_DOUBLE_ARRAY, "double_array_value", [1e-4, 1e-4]),
    (SPECS[5], rcl.PARAMETER_STRING_ARRAY, "string_array_value", ["tank"]),
])
def test_each_kind_of_spec_has_its_ros_type_and_value(spec, kind, field, wire):
    assert parameter_type(spec) == kind
    value = parameter_value(spec, spec.default)
    assert value.type == kind and getattr(value, field) == wire
    assert python_value(value) == spec.default
    assert wire_value(spec.default).type == kind  # the client sends each kind as that type


def test_the_client_sends_what_the_declared_type_asks():
    assert wire_value(3, rcl.PARAMETER_DOUBLE) == rcl.ParameterValue(type=rcl.PARAMETER_DOUBLE, double_value=3.0)
    assert wire_value(3).type == rcl.PARAMETER_INTEGER
    assert wire_value([1, 2]).double_array_value == [1.0, 2.0]
    assert wire_value([], rcl.PARAMETER_STRING_ARRAY).type == rcl.PARAMETER_STRING_ARRAY
    assert wire_value([], rcl.PARAMETER_DOUBLE_ARRAY).type == rcl.PARAMETER_DOUBLE_ARRAY
    assert wire_value([True, False]).type == rcl.PARAMETER_BOOL_ARRAY
    with pytest.raises(ParameterError, match=r"\{'a': 1\} has no ROS 2 parameter type: valid are a bool"):
        wire_value({"a": 1})
    with pytest.raises(ParameterError, match="parameter type 12 is invalid: valid are"):
        python_value(rcl.ParameterValue(type=12))


def test_describe_says_type_text_read_only_range_and_choices():
    horizon, alpha, outputs, mode, flow_max, labels, adapt, gain = (descriptor(spec) for spec in SPECS[:8])
    assert horizon.name == "horizon" and horizon.type == rcl.PARAMETER_INTEGER
    assert horizon.description == "n_p, the prediction horizon" and not horizon.read_only
    assert horizon.integer_range == [rcl.IntegerRange(2, 200, 0)] and horizon.floating_point_range == []
    assert not horizon.dynamic_typing and horizon.additional_constraints == ""
    assert alpha.description == "forgetting [s]" and alpha.dynamic_typing
    assert alpha.floating_point_range == [rcl.FloatingPointRange(0.0, 1.0, 0.0)] and alpha.integer_range == []
    assert alpha.additional_constraints == "a number in [0, 1]"
    assert outputs.read_only and outputs.integer_range == [rcl.IntegerRange(1, 1000, 0)]
    assert mode.type == rcl.PARAMETER_STRING and mode.additional_constraints == "one of ['auto', 'manual', 'hold']"
    assert mode.floating_point_range == [] and mode.integer_range == []
    assert flow_max.type == rcl.PARAMETER_DOUBLE_ARRAY and flow_max.description == "input bounds [m^3/s]"
    assert flow_max.additional_constraints == "a list of numbers in [0, inf]" and flow_max.floating_point_range == []
    assert labels.type == rcl.PARAMETER_STRING_ARRAY and labels.additional_constraints == "a list of strings"
    assert adapt.type == rcl.PARAMETER_BOOL and adapt.floating_point_range == adapt.integer_range == []
    assert gain.floating_point_range == [rcl.FloatingPointRange(0.0, math.inf, 0.0)]  # one bound: the other open


def test_list_follows_rclpys_prefixes_and_depth():
    names = [spec.name for spec in SPECS]
    everything = list_result(names)
    assert everything.names == names and everything.prefixes == ["qp", "qp.tolerances"]
    top = list_result(names, depth=1)
    assert "qp.backend" not in top.names and "horizon" in top.names and top.prefixes == []
    qp = list_result(names, ["qp"], depth=1)
    assert qp.names == ["qp.backend"] and qp.prefixes == ["qp"]
    assert list_result(names, ["qp"]).names == ["qp.backend", "qp.tolerances.abs"]
    assert list_result(names, ["qp.tolerances"], 1).names == ["qp.tolerances.abs"]
    assert list_result(names, ["horizon"]).names == ["horizon"]
    assert list_result(names, ["hor"]).names == []  # a prefix is whole name parts, not characters


# ------------------------------------------------------------------------------------------ the server


def test_get_describe_and_types_answer_every_name_or_none_as_rclpy():
    served = server()
    values, _ = served.respond("get_parameters", request("get_parameters", names=["mode", "flow_max"]), "/op")
    assert [python_value(v) for v in values.values] == ["auto", [1e-4, 1e-4]]
    assert (values.client_guid, values.sequence_number) == (0x1234, 7)  # the header goes back as it came
    for service, field in (("get_parameters", "values"), ("describe_parameters", "descriptors"),
                           ("get_parameter_types", "types")):
        response, changed = served.respond(service, request(service, names=["mode", "nope"]), "/op")
        assert getattr(response, field) == [] and changed == []
    types, _ = served.respond("get_parameter_types", request("get_parameter_types", names=["adapt", "labels"]), "/o")
    assert types.types == [rcl.PARAMETER_BOOL, rcl.PARAMETER_STRING_ARRAY]
    listed, _ = served.respond("list_parameters", request("list_parameters", prefixes=["qp"], depth=1), "/op")
    assert listed.result.names == ["qp.backend"]


def test_set_parameters_applies_each_on_its_own_with_a_result_each():
    served = server()
    response, changed = served.respond("set_parameters", request("set_parameters", parameters=[
        parameter("horizon", 40), parameter("outputs", 4), parameter("mode", "banana"), parameter("alpha", 1)]),
        "/operator")
    assert [r.successful for r in response.results] == [True, False, False, True]
    assert response.results[1].reason == ("parameter 'outputs' is read-only while the node runs: the live ones are "
                                          "['adapt', 'alpha', 'flow_max', 'gain', 'horizon', 'labels', 'mode', "
                                          "'qp.backend', 'qp.tolerances.abs']")
    assert response.results[2].reason == "parameter 'mode' = 'banana' is invalid: valid is one of ['auto', " \
                                         "'manual', 'hold']"
    assert changed == [["horizon"], ["alpha"]]  # two changes: rclpy publishes a ParameterEvent for each
    values = served.store.values
    assert values["horizon"] == 40 and values["alpha"] == 1.0 and isinstance(values["alpha"], float)
    assert values["outputs"] == 3 and values["mode"] == "auto"
    assert [call[0] for call in served.store.calls] == [{"horizon": 40}, {"outputs": 4}, {"mode": "banana"},
                                                        {"alpha": 1}]
    assert {call[1] for call in served.store.calls} == {"/operator"}  # the caller's name reaches the store


def test_set_parameters_atomically_applies_all_or_none():
    served = server()
    response, changed = served.respond("set_parameters_atomically", request("set_parameters_atomically", parameters=[
        parameter("horizon", 40), parameter("alpha", 1.5)]), "/operator")
    assert not response.result.successful and changed == []
    assert response.result.reason == "parameter 'alpha' = 1.5 is invalid: valid is a number in [0, 1]"
    assert served.store.values["horizon"] == 20  # the valid part is not applied either
    response, changed = served.respond("set_parameters_atomically", request("set_parameters_atomically", parameters=[
        parameter("horizon", 40), parameter("alpha", 0.25)]), "/operator")
    assert response.result.successful and response.result.reason == "" and changed == [["horizon", "alpha"]]
    assert served.store.values["horizon"] == 40 and served.store.values["alpha"] == 0.25


def test_out_of_range_wrong_type_unset_and_undeclared_are_refused_with_the_reason():
    served = server()

    def refusal(*parameters):
        response, changed = served.respond("set_parameters_atomically", request(
            "set_parameters_atomically", parameters=list(parameters)), "/operator")
        assert not response.result.successful and changed == []
        return response.result.reason

    assert refusal(parameter("horizon", 1)) == "parameter 'horizon' = 1 is invalid: valid is an integer in [2, 200]"
    assert refusal(parameter("flow_max", [1e-4, -1.0])) == ("parameter 'flow_max' = [0.0001, -1.0] is invalid: "
                                                            "valid is a list of numbers in [0, inf]")
    assert refusal(parameter("horizon", "forty")) == ("parameter 'horizon' = 'forty' (string) is invalid: valid is "
                                                      "an integer in [2, 200] (integer)")
    assert refusal(parameter("horizon", 40.0)) == ("parameter 'horizon' = 40.0 (double) is invalid: valid is an "
                                                   "integer in [2, 200] (integer)")
    assert refusal(rcl.Parameter("mode", rcl.ParameterValue())) == ("parameter 'mode' cannot be unset (deleted): "
                                                                    "valid is one of ['auto', 'manual', 'hold']")
    assert refusal(parameter("horizon", 40), parameter("nope", 1)).startswith(
        f"parameter 'nope' is not declared by {NODE}: valid names are ['adapt', 'alpha',")
    # ranges are the store's to check (spec.coerce); types, unset and undeclared names never reach it
    assert [call[0] for call in served.store.calls] == [{"horizon": 1}, {"flow_max": [1e-4, -1.0]}]
    assert served.store.values["horizon"] == 20


def test_a_store_check_across_parameters_refuses_the_whole_change():
    def check(values):
        if values["alpha"] > values["gain"]:
            raise ParameterError(f"alpha = {values['alpha']} above gain = {values['gain']}: valid is alpha <= gain")

    served = server(check=check)
    response, _ = served.respond("set_parameters", request("set_parameters", parameters=[
        parameter("gain", 0.25), parameter("alpha", 0.75)]), "/operator")
    assert response.results[0].reason == "alpha = 0.5 above gain = 0.25: valid is alpha <= gain"
    assert response.results[1].successful and served.store.values["gain"] == 1.0


def test_a_caller_the_policy_does_not_name_is_refused_with_the_reason():
    served = server(clients="operator_*,/_ros2cli_*")
    intruder = Writer(gid="01ab", node="/tank1/controller_node")
    response, changed = served.respond("set_parameters", request("set_parameters", parameters=[
        parameter("horizon", 40)]), intruder)
    assert changed == [] and not response.results[0].successful and served.store.values["horizon"] == 20
    assert response.results[0].reason == ("/tank1/controller_node may not call the parameter services of "
                                          f"{NODE}: parameter_clients allows /tank1/operator_*, /_ros2cli_*")
    response, _ = served.respond("set_parameters_atomically", request("set_parameters_atomically", parameters=[
        parameter("horizon", 40)]), Writer(gid="02cd", node=None))
    assert response.result.reason.startswith("a writer of no ROS node (gid 02cd) may not call")
    read, _ = served.respond("get_parameters", request("get_parameters", names=["horizon"]), intruder)
    assert read.values == []  # a refused read is answered empty
    for allowed in (Writer(gid="03", node="/tank1/operator_ui"), Writer(gid="04", node="/_ros2cli_4711")):
        response, changed = served.respond("set_parameters", request("set_parameters", parameters=[
            parameter("horizon", 41)]), allowed)
        assert response.results[0].successful and changed == [["horizon"]]
    assert served.store.calls[-1][1] == "/_ros2cli_4711"  # the caller's node, as the graph names it
    assert PARAMETER_CLIENTS.default == "*" and not PARAMETER_CLIENTS.live


def test_events_announce_the_declared_then_the_changed_values():
    served = server()
    declared = served.declared_event(100.0)
    assert declared.node == NODE and len(declared.new_parameters) == len(SPECS)
    assert declared.changed_parameters == [] and declared.deleted_parameters == []
    _, changed = served.respond("set_parameters_atomically", request("set_parameters_atomically", parameters=[
        parameter("alpha", 1), parameter("labels", ["t1", "t2"])]), "/operator")
    event = served.changed_event(*changed, 100.25)
    assert [p.name for p in event.changed_parameters] == ["alpha", "labels"] and event.new_parameters == []
    assert event.changed_parameters[0].value == rcl.ParameterValue(type=rcl.PARAMETER_DOUBLE, double_value=1.0)
    assert event.changed_parameters[1].value.string_array_value == ["t1", "t2"]
    assert (event.stamp.sec, event.stamp.nanosec) == (100, 250_000_000)


def test_validate_change_names_what_is_wrong_and_what_is_valid():
    specs = {spec.name: spec for spec in SPECS}
    assert validate_change(specs, {"horizon": "40", "alpha": 1}) == {"horizon": 40, "alpha": 1.0}
    with pytest.raises(ParameterError, match=r"parameter 'outputs' is read-only while the node runs"):
        validate_change(specs, {"horizon": 40, "outputs": 4})
    with pytest.raises(ParameterError, match=r"parameter 'x' is not declared: valid names are \['adapt'"):
        validate_change(specs, {"x": 1})
    with pytest.raises(ParameterError, match="none is live"):
        validate_change({"outputs": SPECS[2]}, {"outputs": 4})
    with pytest.raises(ParameterError, match="service 'get_type_description' is invalid: valid are"):
        server().respond("get_type_description", request("get_parameters"), "/op")
