#!/usr/bin/env bash
# Run a command (`make test`: pytest) in a private network namespace that has only loopback, so no DDS packet
# can leave this host whatever the middleware's discovery does. The project's own default keeps DDS on loopback
# as well (ddpc_common/dds.py; tests/nodes/test_loopback.py checks it); the namespace is the second fence.
# Where it cannot be created (not root, no user namespaces), the command runs on that default alone, saying so.
set -euo pipefail
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
if unshare -n true 2>/dev/null; then
  exec unshare -n bash -c 'ip link set lo up && exec "$@"' isolated "$@"
fi
echo "tests/isolated.sh: no private network namespace here (unshare -n failed: needs root or user namespaces);" \
  "running on the project's loopback-only default (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)" >&2
exec "$@"
