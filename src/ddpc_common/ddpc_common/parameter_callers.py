"""Who changed a node's parameters, by standard ROS 2 means only (no middleware here).

rclpy does not tell a service callback who called. A node that turns on service introspection (METADATA) for
its set-parameters services publishes, for every request it takes, a ``service_msgs/ServiceEventInfo``
(REQUEST_RECEIVED, the client's GID and when) on ``<service>/_service_event``; the ROS graph names the node of
every endpoint GID (a client's request writer and response reader). Taken and handled in one executor turn, a
change belongs to the newest request received at or before it: :class:`RequestLog`. ``ros2 service echo``
shows the same events.
"""

from __future__ import annotations

import collections

REQUEST_RECEIVED = 1  # service_msgs/ServiceEventInfo.event_type
WINDOW_NS = 1_000_000_000  # a change is handled within a second of its request, or was not asked for by one
UNKNOWN = "a ROS 2 parameter client"  # what the audit says when no request names the caller


def node_of(gid: bytes, endpoints) -> str | None:
    """The fully qualified node of the endpoint ``gid`` among ``endpoints`` [(gid bytes, namespace, node)]."""
    for endpoint_gid, namespace, node in endpoints:
        if bytes(endpoint_gid)[:len(gid)] == bytes(gid)[:len(endpoint_gid)]:
            return f"{namespace.rstrip('/')}/{node}"
    return None


class RequestLog:
    """The newest requests a node received: (stamp ns, caller)."""

    def __init__(self, length: int = 64):
        self.requests: collections.deque[tuple[int, str]] = collections.deque(maxlen=length)

    def received(self, stamp_ns: int, caller: str) -> None:
        self.requests.append((stamp_ns, caller))

    def caller_at(self, stamp_ns: int) -> str | None:
        """The caller of the newest request received at or before ``stamp_ns`` and at most WINDOW_NS before."""
        found = None
        for received, caller in self.requests:
            if stamp_ns - WINDOW_NS <= received <= stamp_ns:
                found = caller
        return found
