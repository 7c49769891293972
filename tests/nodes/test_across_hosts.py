"""Loops split across two "hosts": plants in one network namespace, estimators and controllers (and the
fleet's monitor and recorders) in another, joined by a veth pair with addresses of the test's own, DDS with
a peers list and no multicast (docs/deployment.md). Then the link goes down for 30 s and comes back.

Needs root and iproute2 (``ip netns``); skipped with the reason where it cannot create the namespaces.
"""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ddpc_experiment.bags.bag import read_bag

ROOT = Path(__file__).resolve().parents[2]
PLANTS, CONTROL = f"ddpcp{os.getpid()}", f"ddpcc{os.getpid()}"
VETH = (f"dvp{os.getpid() % 10**6}", f"dvc{os.getpid() % 10**6}")  # the pair's ends before they move
ADDRESSES = {PLANTS: "10.203.0.1", CONTROL: "10.203.0.2"}  # the test's own link-local /24
CYCLONE = ("<CycloneDDS><Domain id=\"any\"><General><Interfaces><NetworkInterface name=\"ddpc0\"/></Interfaces>"
           "<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
           "<MaxAutoParticipantIndex>20</MaxAutoParticipantIndex><Peers><Peer address=\"10.203.0.1\"/>"
           "<Peer address=\"10.203.0.2\"/></Peers></Discovery></Domain></CycloneDDS>")
SAMPLES, OUTAGE_START, OUTAGE = 120, 30.0, 30.0  # rate 5: one sample per second of wall time


def _ip(*args, check=True):
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check)


def _counters(namespace: str) -> dict[str, tuple[int, int]]:
    """rx, tx bytes of every interface of ``namespace``."""
    text = subprocess.run(["ip", "netns", "exec", namespace, "cat", "/proc/net/dev"], capture_output=True,
                          text=True, check=True).stdout
    out = {}
    for line in text.splitlines()[2:]:
        name, _, numbers = line.partition(":")
        fields = numbers.split()
        out[name.strip()] = (int(fields[0]), int(fields[8]))
    return out


@pytest.fixture
def two_hosts():
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("needs root and iproute2 (ip netns) to create network namespaces")
    made = _ip("netns", "add", PLANTS, check=False)
    if made.returncode != 0:
        pytest.skip(f"cannot create a network namespace here: {made.stderr.strip()}")
    try:
        _ip("netns", "add", CONTROL)
        _ip("link", "add", VETH[0], "type", "veth", "peer", "name", VETH[1])
        for namespace, end in ((PLANTS, VETH[0]), (CONTROL, VETH[1])):
            _ip("link", "set", end, "netns", namespace)
            _ip("-n", namespace, "link", "set", end, "name", "ddpc0")
            _ip("-n", namespace, "addr", "add", f"{ADDRESSES[namespace]}/24", "dev", "ddpc0")
            _ip("-n", namespace, "link", "set", "ddpc0", "up")
            _ip("-n", namespace, "link", "set", "lo", "up")
        yield
    finally:
        for namespace in (PLANTS, CONTROL):
            _ip("netns", "del", namespace, check=False)  # deletes the veth pair with it


@pytest.mark.slow
def test_loops_split_over_two_hosts_survive_a_30_s_link_outage(two_hosts, tmp_path):
    config = tmp_path / "cyclone.xml"
    config.write_text(CYCLONE, encoding="utf-8")
    env = {**os.environ, "CYCLONEDDS_URI": config.as_uri()}
    out = tmp_path / "fleet"
    before = {namespace: _counters(namespace) for namespace in (PLANTS, CONTROL)}
    fleet = subprocess.Popen(
        ["ip", "netns", "exec", CONTROL, sys.executable, str(ROOT / "scripts" / "ddpc.py"), "fleet", "--loops", "2",
         "--controller", "minls", "--rate", "5", "--duration", str(SAMPLES), "--record", "all", "--out", str(out),
         "--plant-prefix", f"ip netns exec {PLANTS}", "--json", str(tmp_path / "fleet.json")],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(OUTAGE_START)
        _ip("-n", PLANTS, "link", "set", "ddpc0", "down")
        time.sleep(OUTAGE)
        _ip("-n", PLANTS, "link", "set", "ddpc0", "up")
        output, _ = fleet.communicate(timeout=SAMPLES + 180)
    finally:
        if fleet.poll() is None:
            fleet.kill()
    assert fleet.returncode == 0, output[-3000:]
    result = json.loads((tmp_path / "fleet.json").read_text())
    assert result["samples"] == SAMPLES
    for loop in result["loops"]:
        missing = SAMPLES - loop["samples"]  # plant diagnostics that never crossed the link
        assert 20 <= missing <= 30 + 25, (loop, output[-2000:])  # the outage, and rediscovery within ~20 s
        assert loop["late_samples"], loop  # the outage shows in the diagnostics: flows held late
        assert max(loop["late_samples"]) < SAMPLES - 30, loop  # and then every loop ran on time again
        assert not loop["failed"] and loop["e2"] is not None and loop["e2"] < 0.1, loop
        bag = read_bag(out / f"bag_loop{loop['namespace'][-4:]}", loop["namespace"])
        levels = sorted(m.sample for topic, m, _ in bag.messages if topic == "levels")
        diagnostics = [m.sample for topic, m, _ in bag.messages if topic == "plant/diagnostics"]
        assert len(levels) == len(set(levels)) and levels[0] == 0 and levels[-1] == SAMPLES  # y_0 .. y_N
        gap = sorted(set(range(SAMPLES + 1)) - set(levels))
        assert gap == list(range(gap[0], gap[0] + len(gap))), gap  # one contiguous gap: the outage, nothing else
        assert len(gap) <= missing + 1 and len(diagnostics) == loop["samples"]
    after = {namespace: _counters(namespace) for namespace in (PLANTS, CONTROL)}
    for namespace in (PLANTS, CONTROL):
        assert set(after[namespace]) == {"lo", "ddpc0"}  # the namespaces have no other way out
        rx, tx = (after[namespace]["ddpc0"][i] - before[namespace]["ddpc0"][i] for i in (0, 1))
        assert rx > 10_000 and tx > 10_000, (namespace, rx, tx)  # the loops' traffic crossed the link
