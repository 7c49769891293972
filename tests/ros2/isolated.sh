#!/usr/bin/env bash
# Run a command (`make test`: pytest tests/ros2 on PyPI's rclpy) in a private network namespace that has
# only loopback, so no DDS packet can leave this host whatever the rmw's discovery does (Fast DDS
# multicasts by default). Fast DDS on UDPv4 only: its shared-memory transport leaves files in /dev/shm.
# Where the namespace cannot be created (not root, no user namespaces), the tests are skipped with the reason.
set -euo pipefail
export DDPC_RUNTIME=rclpy RMW_IMPLEMENTATION=rmw_fastrtps_cpp FASTDDS_BUILTIN_TRANSPORTS=UDPv4
if unshare -n true 2>/dev/null; then
  exec unshare -n bash -c 'ip link set lo up && exec "$@"' isolated "$@"
fi
export DDPC_ROS2_SKIP="no private network namespace here (unshare -n failed: needs root or user namespaces), so \
rclpy on Fast DDS could discover beyond loopback; run tests/ros2 as root or on a sourced ROS 2 (make test-ros2)"
echo "tests/ros2: $DDPC_ROS2_SKIP" >&2
exec "$@"
