"""Loops split across three "hosts": plants in one network namespace, estimators in a second, controllers
(with the fleet's monitor and recorders) in a third, each joined to a bridge in a fourth (the "switch") by a
veth pair, with addresses of the test's own; discovery over that network as docs/deployment.md says
(ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET and ROS_STATIC_PEERS naming the three hosts).

Two outages of 30 s each: first the estimators' link (the controllers get levels but no weights: their
watchdog holds the flows, or stops the pumps once a level reaches pumps_off_level, and the plants apply
them), then the plants' link (nothing crosses: the plants hold their inputs). After each, every loop
resumes: every node writes every sample again. How well the adapted loop tracks after the outages is not
a property of the network and is not asserted here (Σe²/N 0.076 and 0.112 on one run on Fast DDS).

Needs root and iproute2 (``ip netns``); skipped with the reason where it cannot create the namespaces.
"""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ddpc_experiment.bags.bag import read_bag

ROOT = Path(__file__).resolve().parents[2]
PLANTS, ESTIMATORS, CONTROL, SWITCH = (f"ddpc{role}{os.getpid()}" for role in "pecs")
HOSTS = (PLANTS, ESTIMATORS, CONTROL)
ADDRESSES = {PLANTS: "10.203.0.1", ESTIMATORS: "10.203.0.2", CONTROL: "10.203.0.3"}  # the test's own /24
PEERS = ";".join(ADDRESSES.values())  # ROS_STATIC_PEERS
SAMPLES = 180  # rate 5: one sample per second of wall time
ESTIMATOR_OUTAGE, PLANT_OUTAGE, OUTAGE = 30.0, 100.0, 30.0  # s after the start, and how long
WATCHDOG_SAMPLES = 3  # the controller's default watchdog_samples
PUMPS_OFF_LEVEL = 0.55  # m, the controller's default pumps_off_level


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
def three_hosts():
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("needs root and iproute2 (ip netns) to create network namespaces")
    made = _ip("netns", "add", SWITCH, check=False)
    if made.returncode != 0:
        pytest.skip(f"cannot create a network namespace here: {made.stderr.strip()}")
    try:
        _ip("-n", SWITCH, "link", "add", "br0", "type", "bridge")
        _ip("-n", SWITCH, "link", "set", "br0", "up")
        for number, namespace in enumerate(HOSTS):
            _ip("netns", "add", namespace)
            host_end, switch_end = f"dvh{number}x{os.getpid() % 10**5}", f"dvs{number}x{os.getpid() % 10**5}"
            _ip("link", "add", host_end, "type", "veth", "peer", "name", switch_end)
            _ip("link", "set", switch_end, "netns", SWITCH)
            _ip("-n", SWITCH, "link", "set", switch_end, "master", "br0")
            _ip("-n", SWITCH, "link", "set", switch_end, "up")
            _ip("link", "set", host_end, "netns", namespace)
            _ip("-n", namespace, "link", "set", host_end, "name", "ddpc0")
            _ip("-n", namespace, "addr", "add", f"{ADDRESSES[namespace]}/24", "dev", "ddpc0")
            _ip("-n", namespace, "link", "set", "ddpc0", "up")
            _ip("-n", namespace, "link", "set", "lo", "up")
        yield
    finally:
        for namespace in (*HOSTS, SWITCH):
            _ip("netns", "del", namespace, check=False)  # deletes the veth pairs with it


def _outage(namespace: str, start: float, began: float) -> None:
    time.sleep(max(0.0, began + start - time.monotonic()))
    _ip("-n", namespace, "link", "set", "ddpc0", "down")
    time.sleep(OUTAGE)
    _ip("-n", namespace, "link", "set", "ddpc0", "up")


def _runs(samples) -> list[list[int]]:
    """``samples`` (sorted) as runs of consecutive indices."""
    runs = []
    for k in samples:
        if runs and k == runs[-1][-1] + 1:
            runs[-1].append(k)
        else:
            runs.append([k])
    return runs


@pytest.mark.slow
def test_loops_over_three_hosts_survive_an_estimator_and_a_plant_link_outage(three_hosts, tmp_path):
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_STATIC_PEERS": PEERS}
    out = tmp_path / "fleet"
    before = {namespace: _counters(namespace) for namespace in HOSTS}
    began = time.monotonic()
    fleet = subprocess.Popen(
        ["ip", "netns", "exec", CONTROL, sys.executable, str(ROOT / "scripts" / "ddpc.py"), "fleet", "--loops", "2",
         "--controller", "minls", "--rate", "5", "--duration", str(SAMPLES), "--record", "all", "--out", str(out),
         "--plant-prefix", f"ip netns exec {PLANTS}", "--estimator-prefix", f"ip netns exec {ESTIMATORS}",
         "--json", str(tmp_path / "fleet.json")],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        _outage(ESTIMATORS, ESTIMATOR_OUTAGE, began)
        _outage(PLANTS, PLANT_OUTAGE, began)
        output, _ = fleet.communicate(timeout=SAMPLES + 180)
    finally:
        if fleet.poll() is None:
            fleet.kill()
    assert fleet.returncode == 0, output[-3000:]
    result = json.loads((tmp_path / "fleet.json").read_text())
    assert result["samples"] == SAMPLES
    for loop in result["loops"]:
        assert not loop["failed"] and np.isfinite(loop["e2"]), loop
        # the estimators' outage: the controllers' watchdog, in one episode, the outage and rediscovery long
        (watchdog,) = _runs(loop["watchdog_samples"])
        assert 20 <= len(watchdog) <= 30 + 25, loop
        # the plants' outage, later: the plants stepped on, their inputs held (late), and the fleet counted every
        # sample, once each, when their worker's tally crossed the link again (it keeps what it sent)
        assert loop["samples"] == SAMPLES and not loop["unseen"], loop
        late = _runs(loop["late_samples"])
        assert all(len(run) <= WATCHDOG_SAMPLES for run in late if run[0] <= watchdog[-1]), loop  # flows held on
        # time by the watchdog, after the samples it waits for weights
        outage = [run for run in late if run[0] > watchdog[-1]]
        assert outage and 20 <= len(max(outage, key=len)) <= 30 + 25, (loop, output[-2000:])
        assert late[-1][-1] < SAMPLES - 30, loop  # every loop is on time again long before the end
        bag = read_bag(out / f"bag_loop{loop['namespace'][-4:]}", loop["namespace"])
        by_topic = {}
        for topic, message, _ in bag.messages:
            by_topic.setdefault(topic, {})[message.sample] = message.values
        # the watchdog acted for samples without weights. At its end, while rediscovery completes, the weights of
        # the last samples may come just after the controller's deadline: only there, for a few samples
        came = sorted(set(watchdog) & set(by_topic["weights"]))
        assert came == watchdog[len(watchdog) - len(came):] and len(came) <= WATCHDOG_SAMPLES, (watchdog, came)
        held = np.array([by_topic["flows"][k] for k in watchdog])
        high = [i for i, k in enumerate(watchdog) if np.any(by_topic["levels"][k] >= PUMPS_OFF_LEVEL)]
        off = high[0] if high else len(watchdog)  # held the flows, and stopped the pumps from a level near H_max
        assert np.all(held[:off] == held[0]) and np.all(held[off:] == 0.0), (held, high)
        levels = sorted(by_topic["levels"])
        assert levels[0] == 0 and levels[-1] == SAMPLES  # y_0 .. y_N
        (gap,) = _runs(sorted(set(range(SAMPLES + 1)) - set(levels)))  # one gap: the plants' outage, no other
        assert len(gap) <= 30 + 25 and gap[0] > watchdog[-1]
        diagnostics = {m.sample for t, m, _ in bag.messages if t == "plant/diagnostics"}
        (unrecorded,) = _runs(sorted(set(range(SAMPLES)) - diagnostics))  # the recorder's reader crosses the link
        assert unrecorded[0] > watchdog[-1] and len(unrecorded) <= 30 + 25
    after = {namespace: _counters(namespace) for namespace in HOSTS}
    for namespace in HOSTS:
        assert set(after[namespace]) == {"lo", "ddpc0"}  # the namespaces have no other way out
        rx, tx = (after[namespace]["ddpc0"][i] - before[namespace]["ddpc0"][i] for i in (0, 1))
        assert rx > 10_000 and tx > 10_000, (namespace, rx, tx)  # the loops' traffic crossed the link
