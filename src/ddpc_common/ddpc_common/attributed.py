"""A subscription that says which writer sent each message: what a ddpc node needs to refuse a second plant
or controller message by message.

rclpy 9 (Kilted) puts ``publisher_gid`` into a subscription callback's MessageInfo; Jazzy's rclpy 7.1 takes
the same ``rmw_message_info_t`` from rcl and drops the gid on the way to Python. So on Jazzy a ddpc
subscription is an rclpy :class:`~rclpy.waitable.Waitable` around an ordinary rcl subscription of the node
(same topic remapping, QoS, graph entry and SROS2 permissions as ``Node.create_subscription``) that takes
each message itself with ``rcl_take_serialized_message``, which returns the message info with the writer's
gid. The gid is the one ``Node.get_publishers_info_by_topic`` lists as ``endpoint_gid``, which names the
writer's node. rclpy's SingleThreadedExecutor runs it like any Waitable. (Jazzy's EventsExecutor, rclpy
7.1.6, does not run it safely: node processes with these Waitables, fed from other processes, died of
SIGSEGV in most of a dozen lockstep runs here, inside the executor's spin, in Python's allocator called
without the GIL; and its callbacks with MessageInfo fail with "SystemError: null argument to internal
routine". ros.NodeExecutor therefore spins these nodes on the
SingleThreadedExecutor, and containers of many nodes, on the EventsExecutor, subscribe without
attribution: node_base.DdpcNode, ``attributed``.)
"""

from __future__ import annotations

import ctypes

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.serialization import deserialize_message
from rclpy.type_support import check_for_type_support
from rclpy.waitable import NumberOfEntities, Waitable

RCL_RET_OK = 0
GID_SIZE = 16  # RMW_GID_STORAGE_SIZE since Iron; Node.get_publishers_info_by_topic's endpoint_gid has as many


def _library(name: str) -> ctypes.CDLL:
    """A ROS library rclpy has already loaded (by its soname; else by the path this process mapped it from)."""
    try:
        return ctypes.CDLL(name)
    except OSError:
        with open("/proc/self/maps", encoding="utf-8") as maps:
            paths = {line.split()[-1] for line in maps if line.rstrip().endswith("/" + name)}
        if not paths:
            raise
        return ctypes.CDLL(paths.pop())


class _Allocator(ctypes.Structure):  # rcutils_allocator_t
    _fields_ = [("allocate", ctypes.c_void_p), ("deallocate", ctypes.c_void_p), ("reallocate", ctypes.c_void_p),
                ("zero_allocate", ctypes.c_void_p), ("state", ctypes.c_void_p)]


class _Bytes(ctypes.Structure):  # rcutils_uint8_array_t, i.e. rmw_serialized_message_t
    _fields_ = [("buffer", ctypes.POINTER(ctypes.c_uint8)), ("buffer_length", ctypes.c_size_t),
                ("buffer_capacity", ctypes.c_size_t), ("allocator", _Allocator)]


class _Gid(ctypes.Structure):  # rmw_gid_t
    _fields_ = [("implementation_identifier", ctypes.c_char_p), ("data", ctypes.c_uint8 * GID_SIZE)]


class _MessageInfo(ctypes.Structure):  # rmw_message_info_t, with room to spare should a later rmw grow it
    _fields_ = [("source_timestamp", ctypes.c_int64), ("received_timestamp", ctypes.c_int64),
                ("publication_sequence_number", ctypes.c_uint64), ("reception_sequence_number", ctypes.c_uint64),
                ("publisher_gid", _Gid), ("from_intra_process", ctypes.c_bool), ("_spare", ctypes.c_uint8 * 64)]


_rcl = _library("librcl.so")
_rcutils = _library("librcutils.so")
_rcutils.rcutils_get_default_allocator.restype = _Allocator
_rcutils.rcutils_uint8_array_init.argtypes = [ctypes.POINTER(_Bytes), ctypes.c_size_t, ctypes.POINTER(_Allocator)]
_rcutils.rcutils_uint8_array_fini.argtypes = [ctypes.POINTER(_Bytes)]
_rcl.rcl_take_serialized_message.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Bytes), ctypes.POINTER(_MessageInfo),
                                             ctypes.c_void_p]


class Received:
    """One message as taken: the decoded message, the writer's gid (hex), the source stamp (s)."""

    __slots__ = ("message", "gid", "stamp")

    def __init__(self, message, gid: str, stamp: float):
        self.message, self.gid, self.stamp = message, gid, stamp


class AttributedSubscription(Waitable):
    """``callback(Received)`` for every message of ``msg_type`` on ``topic`` (a name the node resolves and
    remaps as for ``create_subscription``). Add it with ``node.add_waitable``; :meth:`destroy` before the node."""

    def __init__(self, node, msg_type, topic: str, qos_profile, callback):
        super().__init__(MutuallyExclusiveCallbackGroup())
        check_for_type_support(msg_type)
        with node.handle:
            self.handle = _rclpy.Subscription(node.handle, msg_type, topic, qos_profile.get_c_qos_profile())
        self.msg_type = msg_type
        self.qos_profile = qos_profile
        self.topic_name = self.handle.get_topic_name()  # fully qualified and remapped
        self.callback = callback
        self._index = None
        self._buffer = _Bytes()
        allocator = _rcutils.rcutils_get_default_allocator()
        if _rcutils.rcutils_uint8_array_init(ctypes.byref(self._buffer), 4096, ctypes.byref(allocator)) != RCL_RET_OK:
            raise MemoryError(f"no buffer for the messages of {self.topic_name}")
        self._info = _MessageInfo()

    def __enter__(self):
        self.handle.__enter__()

    def __exit__(self, kind, value, traceback):
        self.handle.__exit__(kind, value, traceback)

    def get_num_entities(self) -> NumberOfEntities:
        return NumberOfEntities(num_subs=1)

    def add_to_wait_set(self, wait_set) -> None:
        self._index = wait_set.add_subscription(self.handle)

    def is_ready(self, wait_set) -> bool:
        return wait_set.is_ready("subscription", self._index)

    def take_data(self) -> list[Received]:
        """Every message the reader holds, oldest first, as :class:`Received` (one wake of the executor takes
        them all: a recorder that fell behind catches up at once)."""
        taken = []
        pointer, buffer, info = self.handle.pointer, ctypes.byref(self._buffer), ctypes.byref(self._info)
        while _rcl.rcl_take_serialized_message(pointer, buffer, info, None) == RCL_RET_OK:
            payload = ctypes.string_at(self._buffer.buffer, self._buffer.buffer_length)
            taken.append(Received(deserialize_message(payload, self.msg_type), bytes(self._info.publisher_gid.data).hex(),
                                  self._info.source_timestamp * 1e-9))
        return taken

    async def execute(self, taken: list[Received]) -> None:
        for received in taken:
            self.callback(received)

    def get_publisher_count(self) -> int:
        return self.handle.get_publisher_count()

    def destroy(self) -> None:
        self.handle.destroy_when_not_in_use()
        _rcutils.rcutils_uint8_array_fini(ctypes.byref(self._buffer))

