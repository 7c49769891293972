"""Wire compatibility with ROS 2: bytes, names, QoS, and the loopback default."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from rosbags.typesys import Stores, get_typestore

from ddpc_common import contract
from ddpc_common.qos import FLOAT64_MULTI_ARRAY_TYPEHASH
from ddpc_common.runtime.cyclone_participant import dds_topic_name, endpoint_qos, to_dds
from ddpc_common.runtime.dds_config import LOOPBACK_XML, domain_id, effective_config
from ddpc_common.runtime.ros_types import Float64MultiArray

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
ROS_TYPE = "std_msgs/msg/Float64MultiArray"


def _rosbags_bytes(dims, offset, data) -> bytes:
    t = TYPESTORE.types
    msg = t[ROS_TYPE](
        layout=t["std_msgs/msg/MultiArrayLayout"](
            dim=[t["std_msgs/msg/MultiArrayDimension"](label=l, size=s, stride=r) for l, s, r in dims],
            data_offset=offset,
        ),
        data=np.asarray(data, dtype=np.float64),
    )
    return bytes(TYPESTORE.serialize_cdr(msg, ROS_TYPE))


def test_weights_message_bytes_equal_the_ros2_serializer():
    dims, offset, data = contract.encode(contract.WEIGHTS, 12, 60.0, np.arange(78.0).reshape(3, 26) / 7)
    ours = to_dds(dims, offset, data).serialize()
    assert ours == _rosbags_bytes(dims, offset, data)
    assert ours[:4] == b"\x00\x01\x00\x00"  # CDR little endian, XCDR1


@settings(max_examples=50, deadline=None)
@given(labels=st.lists(st.text(min_size=0, max_size=12), min_size=0, max_size=3),
       data=st.lists(st.floats(allow_nan=False), max_size=40), offset=st.integers(0, 2**32 - 1))
def test_any_message_bytes_equal_the_ros2_serializer(labels, data, offset):
    dims = [(label, i + 1, 2 * i + 3) for i, label in enumerate(labels)]
    assert to_dds(dims, offset, data).serialize() == _rosbags_bytes(dims, offset, data)


def test_names_and_qos_match_ros2():
    assert Float64MultiArray.__idl_typename__ == "std_msgs::msg::dds_::Float64MultiArray_"
    assert dds_topic_name("/tank1", "levels") == "rt/tank1/levels"
    assert dds_topic_name("", "flows") == "rt/flows"
    qos = endpoint_qos()
    text = str(qos)
    assert "Reliable" in text and "Volatile" in text and "KeepLast(depth=10)" in text
    assert f"Userdata(data=b'typehash={FLOAT64_MULTI_ARRAY_TYPEHASH};')" in text
    assert "use_cdrv0_representation=True, use_xcdrv2_representation=False" in text


def test_default_config_is_loopback_only():
    config = effective_config({})
    assert config == LOOPBACK_XML
    assert '<NetworkInterface name="lo"/>' in config
    assert "<AllowMulticast>false</AllowMulticast>" in config
    assert '<Peer address="127.0.0.1"/>' in config


def test_user_configuration_and_subnet_opt_in_are_respected():
    assert effective_config({"CYCLONEDDS_URI": "file:///etc/cyclone.xml"}) is None
    assert effective_config({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}) is None
    assert effective_config({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}) == LOOPBACK_XML


def test_domain_id_from_environment():
    assert domain_id({}) == 0
    assert domain_id({"ROS_DOMAIN_ID": "42"}) == 42
    try:
        domain_id({"ROS_DOMAIN_ID": "999"})
    except ValueError as error:
        assert "ROS_DOMAIN_ID" in str(error)
    else:
        raise AssertionError("an out-of-range domain id was accepted")


def test_invalid_samples_of_a_disposed_writer_are_ignored():
    import time

    from cyclonedds.pub import DataWriter

    from .stack import listener

    context, received, executor = listener(contract.LEVELS)
    writer = DataWriter(context._participant, context._topic("levels"), qos=endpoint_qos())
    deadline = time.monotonic() + 10
    while writer.get_publication_matched_status().current_count < 1 and time.monotonic() < deadline:
        executor.spin_once(0.05)
    sample = to_dds(*contract.encode(contract.LEVELS, 0, 0.0, [0.1, 0.2, 0.3]))

    def spin_until(condition, what):
        deadline = time.monotonic() + 10
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError(f"not within 10 s: {what}")
            executor.spin_once(0.05)

    reader = context.readers[0][0]
    writer.write(sample)
    spin_until(lambda: len(received) == 1, "the first sample")  # taken: an invalid one is only added after
    writer.dispose(sample)  # NOT_ALIVE_DISPOSED: an invalid sample, ahead of the next write from this writer
    writer.write(sample)
    spin_until(lambda: len(received) == 2, "the sample after the dispose")
    writer.__del__()  # NOT_ALIVE_NO_WRITERS: another invalid sample, once the reader sees the writer go
    spin_until(lambda: reader.get_subscription_matched_status().current_count == 0, "the writer leaving")
    executor.spin_once(0.05)  # take what the writer's departure left in the reader
    assert reader.take(N=64) == []  # nothing was left behind unread
    executor.shutdown()
    assert received == [[0.0, 0.0, 0.1, 0.2, 0.3]] * 2


def _type_hash_as_rmw_reads_it(user_data: bytes | None) -> str:
    """rmw_dds_common::parse_type_hash_from_user_data (Jazzy): ``key=value;`` pairs; rmw_cyclonedds_cpp
    warns "Failed to parse type hash" where USER_DATA is missing (NULL) or its typehash is not
    ``RIHS01_`` and 64 hex digits (rosidl_parse_type_hash_string)."""
    import re

    assert user_data is not None, "no USER_DATA: rmw_cyclonedds_cpp warns 'Failed to parse type hash'"
    pairs = dict(item.split(b"=", 1) for item in user_data.split(b";") if b"=" in item)
    value = pairs[b"typehash"].decode()
    assert re.fullmatch(r"RIHS01_[0-9a-f]{64}", value), value
    return value


def test_every_endpoint_carries_the_type_hash_rmw_cyclonedds_cpp_writes():
    """What a remote participant (a real rmw_cyclonedds_cpp) sees of a Cyclone-runtime node's endpoints:
    ``typehash=RIHS01_...;`` on every reader and writer, ros_discovery_info's reader included (issue 15:
    without it, rmw_cyclonedds_cpp warned for every Cyclone-runtime process)."""
    import time

    from cyclonedds.core import Policy
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from ddpc_common.qos import PARTICIPANT_ENTITIES_INFO_TYPEHASH
    from ddpc_common.runtime import cyclone_participant, cyclone_runtime
    from ddpc_common.runtime.dds_config import domain_id
    from ddpc_common.runtime.ros_types import ParticipantEntitiesInfo

    context = cyclone_runtime.node_context("wire_probe_node", "/wire_probe")
    context.publisher(contract.LEVELS)
    context.subscription(contract.FLOWS, lambda *_: None)
    ours = cyclone_participant.participant().guid
    remote = DomainParticipant(domain_id())
    expected = {"ros_discovery_info": PARTICIPANT_ENTITIES_INFO_TYPEHASH, "rt/wire_probe/levels":
                FLOAT64_MULTI_ARRAY_TYPEHASH, "rt/wire_probe/flows": FLOAT64_MULTI_ARRAY_TYPEHASH}
    probes = []
    for name, kind in (("ros_discovery_info", ParticipantEntitiesInfo), ("rt/wire_probe/levels", Float64MultiArray),
                       ("rt/wire_probe/flows", Float64MultiArray)):
        qos = cyclone_participant.discovery_qos() if kind is ParticipantEntitiesInfo else endpoint_qos()
        topic = Topic(remote, name, kind)
        probes.append((DataReader(remote, topic, qos=qos), DataWriter(remote, topic, qos=qos)))
    seen = {}
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and len(seen) < 4:  # discovery's writer and reader, levels', flows'
        for reader, writer in probes:
            for handle in reader.get_matched_publications():
                data = reader.get_matched_publication_data(handle)
                if data.participant_key == ours:
                    seen[("writer", data.topic_name)] = data.qos
            for handle in writer.get_matched_subscriptions():
                data = writer.get_matched_subscription_data(handle)
                if data.participant_key == ours:
                    seen[("reader", data.topic_name)] = data.qos
        time.sleep(0.05)
    assert set(seen) == {("writer", "ros_discovery_info"), ("reader", "ros_discovery_info"),
                         ("writer", "rt/wire_probe/levels"), ("reader", "rt/wire_probe/flows")}
    for (role, topic), qos in seen.items():
        user_data = qos[Policy.Userdata].data if Policy.Userdata in qos else None
        assert _type_hash_as_rmw_reads_it(user_data) == expected[topic], (role, topic)
        assert user_data == f"typehash={expected[topic]};".encode(), "byte for byte what rmw_cyclonedds_cpp writes"
    context.close()


def test_diagnostics_bytes_equal_the_ros2_serializer():
    """/diagnostics as the Cyclone runtime writes it is diagnostic_msgs/msg/DiagnosticArray to the byte."""
    from ddpc_common.runtime.ros_types import DiagnosticArray, DiagnosticStatus, Header, KeyValue, Time

    ours = DiagnosticArray(Header(Time(12, 500_000_000), ""), [DiagnosticStatus(
        1, "/tank1/controller_node", "fallback: QP failed", "controller",
        [KeyValue("law", "2"), KeyValue("watchdog", "0")])]).serialize()
    t = TYPESTORE.types
    theirs = t["diagnostic_msgs/msg/DiagnosticArray"](
        header=t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=12, nanosec=500_000_000),
                                        frame_id=""),
        status=[t["diagnostic_msgs/msg/DiagnosticStatus"](
            level=1, name="/tank1/controller_node", message="fallback: QP failed", hardware_id="controller",
            values=[t["diagnostic_msgs/msg/KeyValue"](key="law", value="2"),
                    t["diagnostic_msgs/msg/KeyValue"](key="watchdog", value="0")])])
    assert ours == bytes(TYPESTORE.serialize_cdr(theirs, "diagnostic_msgs/msg/DiagnosticArray"))
    decoded = TYPESTORE.deserialize_cdr(ours, "diagnostic_msgs/msg/DiagnosticArray")
    assert decoded.status[0].level == 1 and decoded.status[0].values[1].key == "watchdog"


def test_a_diagnostics_stamp_carries_into_the_seconds():
    """A time whose fraction rounds up to a whole second is (sec + 1, 0), not (sec, 0)."""
    from ddpc_common import health

    assert health.stamp(12.5) == (12, 500_000_000)
    assert health.stamp(0.9999999999) == (1, 0)
    assert health.stamp(1605.0) == (1605, 0)
