"""Test-wide set-up: DDS stays on loopback on a domain of this run's own."""

import os

# Before any participant exists: a private domain, and Cyclone's loopback-only default from ddpc_common.
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
os.environ.pop("CYCLONEDDS_URI", None)
os.environ.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
os.environ["DDPC_RUNTIME"] = "cyclonedds"
