"""Nothing leaves the host: a run of the three nodes and the recorder, on the project's default (no discovery
range or DDS configuration of the user), sends not one packet out of the only interface it has besides
loopback. A network namespace of the test's own with a veth pair to a second one; IPv6 is off on both, so the
kernel's own neighbour discovery does not count. The same run with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (a
user's opt-in, docs/deployment.md) does send on it, into the test's second namespace: the count can fail.

Needs root and iproute2 (``ip netns``); skipped with the reason where it cannot create the namespaces.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HOST, PEER = f"ddpcl{os.getpid()}", f"ddpcp{os.getpid()}"


def _ip(*args, check=True):
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check)


@pytest.fixture
def veth_host():
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("needs root and iproute2 (ip netns) to create network namespaces")
    if _ip("netns", "add", HOST, check=False).returncode != 0:
        pytest.skip("cannot create a network namespace here")
    try:
        _ip("netns", "add", PEER)
        _ip("link", "add", "veth0", "netns", HOST, "type", "veth", "peer", "name", "veth1", "netns", PEER)
        for namespace in (HOST, PEER):
            _ip("netns", "exec", namespace, "sysctl", "-q", "-w", "net.ipv6.conf.all.disable_ipv6=1")
        _ip("-n", HOST, "addr", "add", "10.203.9.1/24", "dev", "veth0")  # the test's own addresses
        _ip("-n", PEER, "addr", "add", "10.203.9.2/24", "dev", "veth1")
        for namespace, device in ((HOST, "lo"), (HOST, "veth0"), (PEER, "veth1")):
            _ip("-n", namespace, "link", "set", device, "up")
        _ip("-n", HOST, "route", "add", "default", "dev", "veth0")  # multicast and the rest would leave here
        yield HOST
    finally:
        _ip("netns", "del", PEER, check=False)
        _ip("netns", "del", HOST, check=False)


def _sent(namespace: str) -> int:
    return int(_ip("netns", "exec", namespace, "cat", "/sys/class/net/veth0/statistics/tx_packets").stdout)


def _run(namespace: str, bag: Path, **env) -> None:
    environ = {k: v for k, v in os.environ.items() if k != "ROS_AUTOMATIC_DISCOVERY_RANGE"}
    run = subprocess.run(["ip", "netns", "exec", namespace, sys.executable, str(ROOT / "scripts" / "ddpc.py"), "run",
                          "--controller", "minls", "--bag", str(bag)], env={**environ, **env}, capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr


def test_a_run_on_the_default_configuration_sends_nothing_beyond_loopback(veth_host, tmp_path):
    before = _sent(veth_host)
    _run(veth_host, tmp_path / "default")
    assert _sent(veth_host) - before == 0
    before = _sent(veth_host)
    _run(veth_host, tmp_path / "subnet", ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET")
    assert _sent(veth_host) - before > 0  # the count sees traffic where there is some
