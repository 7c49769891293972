"""Where DDS traffic goes: this host only, unless the user says otherwise. No middleware imported here.

Jazzy's default discovery range (SUBNET) multicasts on every interface. Before the first participant of a
process exists (``ros.init``), :func:`apply_loopback_defaults` sets ROS 2's own switch,
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, unless the user set a range: with it rmw_fastrtps_cpp (and
rmw_cyclonedds_cpp) keep discovery and data on the loopback interface and shared memory. Every process the
project starts inherits it. ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` is the user's choice of a network
(docs/deployment.md: several hosts on one domain, static peers, a discovery server).
``tests/nodes/test_loopback.py`` counts the packets that leave a network namespace's only other interface
during a run of the three nodes: none.

(A Fast DDS XML profile with a UDPv4 transport on 127.0.0.1 was tried as well: rmw_fastrtps_cpp 8.4 replaces
a profile's transports with its own under LOCALHOST, so it changed nothing, and without LOCALHOST it does
not hold rmw_cyclonedds_cpp.)
"""

from __future__ import annotations

import os

RANGE = "ROS_AUTOMATIC_DISCOVERY_RANGE"


def apply_loopback_defaults(environ=None) -> dict:
    """``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` in ``environ`` (``os.environ``: this process and what it
    starts) unless the user chose a range; returns ``environ``."""
    environ = os.environ if environ is None else environ
    if not environ.get(RANGE, "").strip():
        environ[RANGE] = "LOCALHOST"
    return environ
