"""Cyclone DDS configuration: loopback only unless the user says otherwise.

Like ROS 2 Jazzy with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, discovery and
data stay on the loopback interface with unicast to 127.0.0.1, unless

* ``CYCLONEDDS_URI`` is set (the user's own configuration wins), or
* ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` opts into Cyclone's network default
  (for several hosts on one domain; add static peers through CYCLONEDDS_URI).
"""

from __future__ import annotations

import os

LOOPBACK_XML = (
    "<CycloneDDS><Domain id=\"any\"><General>"
    "<Interfaces><NetworkInterface name=\"lo\"/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General>"
    # ask for 4 MiB socket receive buffers and take what the kernel allows (net.core.rmem_max); Cyclone asks
    # for 1 MiB by default, and the SEDP bursts of a container of 1000 nodes overflowed it
    "<Internal><SocketReceiveBufferSize max=\"4MiB\"/></Internal>"
    "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<MaxAutoParticipantIndex>100</MaxAutoParticipantIndex>"
    "<Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery></Domain></CycloneDDS>"
)


def domain_id(environ=None) -> int:
    environ = os.environ if environ is None else environ
    text = environ.get("ROS_DOMAIN_ID", "0") or "0"
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"ROS_DOMAIN_ID={text!r} is invalid: an integer in [0, 232]") from None
    if not 0 <= value <= 232:
        raise ValueError(f"ROS_DOMAIN_ID={value} is invalid: valid range is [0, 232]")
    return value


def effective_config(environ=None) -> str | None:
    """The XML to create the domain with, or None to let Cyclone read CYCLONEDDS_URI / its default."""
    environ = os.environ if environ is None else environ
    if environ.get("CYCLONEDDS_URI"):
        return None
    if environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").upper() == "SUBNET":
        return None
    return LOOPBACK_XML
