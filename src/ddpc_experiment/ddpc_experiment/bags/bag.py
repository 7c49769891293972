"""rosbag2 bags in MCAP: what ``ros2 bag info/play``, Foxglove, PlotJuggler and rosbags need.

A bag is a directory with ``metadata.yaml`` and ``<name>_0.mcap``. The MCAP file
has profile ``ros2``, one schema ``std_msgs/msg/Float64MultiArray`` (encoding
``ros2msg``, the full definition with its dependencies appended after lines of
80 ``=`` as rosbag2 writes it), one channel per topic (message encoding ``cdr``,
metadata ``offered_qos_profiles``), a summary with Statistics, and a metadata
record ``ddpc`` holding the scenario YAML. Message times are the sample times:
``log_time = start + t_k`` (a simulated clock, like recording with use_sim_time),
so a lockstep run that took one second still plots over its 1605 s.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from rosbags.typesys import Stores, get_typestore

from ddpc_common import contract
from ddpc_common.contract import full_topic
from ddpc_common.qos import FLOAT64_MULTI_ARRAY_TYPEHASH, PARAMETER_EVENT_TYPEHASH, QUEUE_DEPTH

SCHEMA_NAME = "std_msgs/msg/Float64MultiArray"
SEPARATOR = "=" * 80
MESSAGE_DEFINITION = "\n".join([
    "MultiArrayLayout layout",
    "float64[] data",
    SEPARATOR,
    "MSG: std_msgs/msg/MultiArrayLayout",
    "MultiArrayDimension[] dim",
    "uint32 data_offset",
    SEPARATOR,
    "MSG: std_msgs/msg/MultiArrayDimension",
    "string label",
    "uint32 size",
    "uint32 stride",
]) + "\n"
QOS_PROFILE = [{
    "history": "keep_last", "depth": QUEUE_DEPTH, "reliability": "reliable", "durability": "volatile",
    "deadline": {"sec": 0, "nsec": 0}, "lifespan": {"sec": 0, "nsec": 0}, "liveliness": "automatic",
    "liveliness_lease_duration": {"sec": 0, "nsec": 0}, "avoid_ros_namespace_conventions": False,
}]
CHUNK_SIZE = 64 * 1024  # bytes: a crash loses at most the chunk being written
# the audit trail of parameter changes (issue 17): /parameter_events as rclpy publishes it
PARAMETER_EVENTS = "/parameter_events"
PARAMETER_EVENT_TYPE = "rcl_interfaces/msg/ParameterEvent"
EVENTS_QOS_PROFILE = [{**QOS_PROFILE[0], "depth": 1000}]
# CDR without middleware (rosbags), so a bag is written and read the same way on either runtime
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
_TYPES = TYPESTORE.types


def serialize(dims, data_offset: int, data) -> bytes:
    """One Float64MultiArray as CDR (little endian, XCDR1, with its 4-byte header), as rmw writes it."""
    layout = _TYPES["std_msgs/msg/MultiArrayLayout"](
        dim=[_TYPES["std_msgs/msg/MultiArrayDimension"](label=label, size=size, stride=stride)
             for label, size, stride in dims], data_offset=data_offset)
    message = _TYPES[SCHEMA_NAME](layout=layout, data=np.asarray(data, dtype=np.float64))
    return bytes(TYPESTORE.serialize_cdr(message, SCHEMA_NAME))


def deserialize(payload: bytes):
    """(dims, data_offset, data) of one CDR Float64MultiArray."""
    return contract.unpack(TYPESTORE.deserialize_cdr(payload, SCHEMA_NAME))


class BagWriter:
    """Writes one rosbag2 MCAP bag directory; ``close()`` writes the summary and metadata.yaml."""

    def __init__(self, directory: str | os.PathLike, namespace: str = "", scenario_yaml: str = "",
                 start_ns: int | None = None):
        self.directory = Path(directory)
        if self.directory.exists() and any(self.directory.iterdir()):
            raise FileExistsError(f"bag directory {self.directory} exists and is not empty: choose a new --bag")
        self.directory.mkdir(parents=True, exist_ok=True)
        self.file_name = f"{self.directory.name}_0.mcap"
        self._stream = open(self.directory / self.file_name, "wb")
        self._writer = Writer(self._stream, chunk_size=CHUNK_SIZE, compression=CompressionType.NONE)
        self._writer.start(profile="ros2", library="ddpc")
        self._schema = self._writer.register_schema(SCHEMA_NAME, "ros2msg", MESSAGE_DEFINITION.encode())
        self.start_ns = time.time_ns() if start_ns is None else start_ns
        self.namespace = namespace
        self.scenario_yaml = scenario_yaml
        self._writer.add_metadata("ddpc", {"scenario": scenario_yaml, "namespace": namespace})
        self._channels: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self.first_ns: int | None = None
        self.last_ns: int | None = None
        self.closed = False
        for spec in contract.ALL_TOPICS:
            name = full_topic(namespace, spec.name)
            self._channels[spec.name] = self._writer.register_channel(
                name, "cdr", self._schema, {"offered_qos_profiles": yaml.safe_dump(QOS_PROFILE, sort_keys=False)})
            self.counts[spec.name] = 0
        definition, _ = TYPESTORE.generate_msgdef(PARAMETER_EVENT_TYPE, ros_version=2)
        events_schema = self._writer.register_schema(PARAMETER_EVENT_TYPE, "ros2msg", definition.encode())
        self._channels[PARAMETER_EVENTS] = self._writer.register_channel(
            PARAMETER_EVENTS, "cdr", events_schema,
            {"offered_qos_profiles": yaml.safe_dump(EVENTS_QOS_PROFILE, sort_keys=False)})
        self.counts[PARAMETER_EVENTS] = 0

    def write(self, topic: str, dims, data_offset: int, data, sample_time: float) -> None:
        stamp = self.start_ns + int(round(sample_time * 1e9))
        self.write_serialized(topic, serialize(dims, data_offset, data), stamp)

    def write_serialized(self, topic: str, payload: bytes, stamp: int) -> None:
        """One CDR message at log time ``stamp`` (ns); ``topic`` relative (``levels``)."""
        self._writer.add_message(self._channels[topic], log_time=stamp, publish_time=stamp, data=payload,
                                 sequence=self.counts[topic])
        self.counts[topic] += 1
        self.first_ns = stamp if self.first_ns is None else min(self.first_ns, stamp)
        self.last_ns = stamp if self.last_ns is None else max(self.last_ns, stamp)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self._writer.finish()
        self._stream.close()
        start = self.first_ns or self.start_ns
        duration = (self.last_ns or start) - start
        total = sum(self.counts.values())
        info = {
            "version": 9,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": total,
            "topics_with_message_count": [
                {"topic_metadata": {"name": full_topic(self.namespace, name), "type": SCHEMA_NAME,
                                    "serialization_format": "cdr", "offered_qos_profiles": QOS_PROFILE,
                                    "type_description_hash": FLOAT64_MULTI_ARRAY_TYPEHASH},
                 "message_count": count}
                for name, count in self.counts.items() if name != PARAMETER_EVENTS
            ] + [{"topic_metadata": {"name": PARAMETER_EVENTS, "type": PARAMETER_EVENT_TYPE,
                                     "serialization_format": "cdr", "offered_qos_profiles": EVENTS_QOS_PROFILE,
                                     "type_description_hash": PARAMETER_EVENT_TYPEHASH},
                  "message_count": self.counts[PARAMETER_EVENTS]}],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [{"path": self.file_name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": total}],
            "custom_data": {"ddpc_scenario": self.scenario_yaml},
            "ros_distro": "jazzy",
        }
        text = yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)
        (self.directory / "metadata.yaml").write_text(text, encoding="utf-8")


def recover_bag(source: str | os.PathLike, target: str | os.PathLike) -> int:
    """Rewrite what a killed recorder left (an MCAP file without summary) as a complete bag.

    Every message of every complete chunk is kept; the chunk being written when the
    process died (at most CHUNK_SIZE bytes) is lost. Returns the messages recovered.
    """
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Metadata
    from mcap.stream_reader import StreamReader

    path = find_mcap(source)
    channels: dict[int, str] = {}
    scenario_yaml, namespace = "", ""
    pending = []
    with open(path, "rb") as handle:
        try:
            for record in StreamReader(handle).records:
                if isinstance(record, Metadata) and record.name == "ddpc":
                    scenario_yaml = record.metadata.get("scenario", "")
                    namespace = record.metadata.get("namespace", "")
                elif isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message):
                    pending.append((channels[record.channel_id], record.data, record.log_time))
        except (McapError, EOFError, ValueError):
            pass  # the tail the process did not finish
    writer = BagWriter(target, namespace, scenario_yaml)
    prefix = full_topic(namespace, "")
    kept = 0
    for topic, payload, stamp in pending:
        relative = topic if topic == PARAMETER_EVENTS else topic[len(prefix):] if topic.startswith(prefix) else topic
        if relative in writer.counts:
            writer.write_serialized(relative, payload, stamp)
            kept += 1
    writer.close()
    return kept


def find_mcap(bag: str | os.PathLike) -> Path:
    """The first MCAP file of a bag (a file, or a bag directory)."""
    return bag_files(bag)[0]


def bag_files(bag: str | os.PathLike) -> list[Path]:
    """A bag's MCAP files in recording order: metadata.yaml's list if there is one (rosbag2 may split a
    bag), else every ``*.mcap`` in the directory; or the file itself."""
    path = Path(bag)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise FileNotFoundError(f"no bag at {path}: give a bag directory or an .mcap file")
    metadata = path / "metadata.yaml"
    if metadata.is_file():
        info = (yaml.safe_load(metadata.read_text(encoding="utf-8")) or {}).get("rosbag2_bagfile_information", {})
        listed = [path / name for name in info.get("relative_file_paths", [])]
        if listed and all(p.is_file() for p in listed):
            return listed
    files = sorted(path.glob("*.mcap"))
    if not files:
        raise FileNotFoundError(f"no .mcap file in {path}: is it a rosbag2 bag in MCAP storage?")
    return files


def _namespace_of(topics: set[str]) -> str:
    """The namespace of the ddpc loop in a bag without a ddpc record, from where its levels topic is."""
    spaces = sorted(topic[: -len("/levels")] for topic in topics if topic.endswith("/levels"))
    if len(spaces) > 1:
        raise ValueError(f"the bag holds several levels topics {[s + '/levels' for s in spaces]}: "
                         "pick the loop with --namespace")
    return spaces[0] if spaces else ""


@dataclass
class BagContents:
    scenario_yaml: str  # the ddpc scenario record, "" for a bag that other tools recorded
    namespace: str
    messages: list  # (topic relative to the namespace, ArrayMessage, log time in ns), by log time per file
    rejected: int  # messages on ddpc topics that break the contract (not in ``messages``)
    parameter_events: list  # (CDR payload, log time ns) on /parameter_events (rcl_interfaces/msg/ParameterEvent)


def read_bag(bag: str | os.PathLike, namespace: str | None = None) -> BagContents:
    """The ddpc topics of any rosbag2 MCAP bag (ddpc.py run or record, ros2 bag record, ...), checked
    against the contract. ``namespace`` picks the loop; by default the bag's ddpc record says, or the
    one namespace that has a levels topic."""
    specs = {spec.name: spec for spec in contract.ALL_TOPICS}
    scenario_yaml, recorded_namespace, messages, rejected, events = "", None, [], 0, []
    files = bag_files(bag)
    for path in files:
        with open(path, "rb") as handle:
            for record in make_reader(handle).iter_metadata():
                if record.name == "ddpc":
                    scenario_yaml = record.metadata.get("scenario", "")
                    recorded_namespace = record.metadata.get("namespace", "")
    for path in files:
        with open(path, "rb") as handle:
            summary = make_reader(handle).get_summary()
            topics = {c.topic for c in summary.channels.values()} if summary else set()
            if namespace is None:
                namespace = recorded_namespace if recorded_namespace is not None else _namespace_of(topics)
            prefix = full_topic(namespace, "")
            handle.seek(0)
            for schema, channel, message in make_reader(handle).iter_messages(log_time_order=True):
                if channel.topic == PARAMETER_EVENTS:  # the audit trail (ours, or a ros2 bag record -a bag's)
                    if schema is not None and schema.name == PARAMETER_EVENT_TYPE:
                        events.append((message.data, message.log_time))
                    continue
                topic = channel.topic[len(prefix):] if channel.topic.startswith(prefix) else None
                if topic not in specs or schema is None or schema.name != SCHEMA_NAME:
                    continue
                try:
                    messages.append((topic, contract.decode(specs[topic], *deserialize(message.data)),
                                     message.log_time))
                except contract.ContractError:
                    rejected += 1
    return BagContents(scenario_yaml, namespace or "", messages, rejected, events)
