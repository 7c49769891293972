"""The recorder under SIGTERM, Ctrl-C and SIGKILL: what is left is readable (or recoverable)."""

import signal
import subprocess
import sys
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from ddpc_experiment.bags.bag import CHUNK_SIZE
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.stack.in_process import run_stack_in_process
from tests.nodes.stack import fresh_namespace

ROOT = Path(__file__).resolve().parents[2]
CLI = [sys.executable, str(ROOT / "scripts" / "ddpc.py")]
SCENARIO = scenario_for("minls")  # 321 samples
PUBLISHED = 322 + 6 * 321  # levels 0..321 and six topics of 321 samples


def _record_then_signal(bag: Path, how: int) -> subprocess.CompletedProcess:
    namespace = fresh_namespace()
    recorder = subprocess.Popen([*CLI, "record", str(bag), "--namespace", namespace],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert recorder.stdout.readline().startswith("recording into")
        collector = run_stack_in_process(SCENARIO, namespace, extra_readers=1)  # the plant waits for the recorder
        assert collector.complete()  # and the recorder acknowledged every message: it holds them all
        recorder.send_signal(how)
        out, err = recorder.communicate(timeout=30)
    finally:
        if recorder.poll() is None:
            recorder.kill()
            recorder.wait()
    return subprocess.CompletedProcess(recorder.args, recorder.returncode, out, err)


def _count(bag: Path) -> int:
    with AnyReader([bag]) as reader:
        return sum(1 for _ in reader.messages())


def _samples_and_sizes(bag: Path) -> tuple[dict, dict]:
    """Per topic: the sample indices in the bag, and the serialized sizes of its messages."""
    samples, sizes = {}, {}
    with AnyReader([bag]) as reader:
        for connection, _, raw in reader.messages(connections=_arrays(reader)):
            samples.setdefault(connection.topic, set()).add(int(reader.deserialize(raw, connection.msgtype).data[0]))
            sizes.setdefault(connection.topic, []).append(len(raw))
    return samples, sizes


def _unique(bag: Path) -> int:
    """Distinct (topic, sample) pairs: a lockstep re-send repeats a sample, it adds none."""
    with AnyReader([bag]) as reader:
        return len({(c.topic, int(reader.deserialize(raw, c.msgtype).data[0]))
                    for c, _, raw in reader.messages(connections=_arrays(reader))})


def _arrays(reader) -> list:
    """The ddpc topics' connections (not /parameter_events, the audit trail)."""
    return [c for c in reader.connections if c.msgtype == "std_msgs/msg/Float64MultiArray"]


@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGINT])
def test_sigterm_and_ctrl_c_leave_a_complete_bag(tmp_path, how):
    bag = tmp_path / "bag"
    run = _record_then_signal(bag, how)
    assert run.returncode == 0, run.stderr
    assert "bag closed" in run.stdout
    assert (bag / "metadata.yaml").is_file()
    assert _unique(bag) == PUBLISHED  # every message of the run
    assert f"bag closed: {_count(bag)} messages" in run.stdout


def test_after_sigkill_the_complete_chunks_are_recovered(tmp_path):
    bag = tmp_path / "bag"
    run = _record_then_signal(bag, signal.SIGKILL)
    assert run.returncode == -9
    assert not (bag / "metadata.yaml").exists()  # nothing was closed
    with pytest.raises(FileNotFoundError):
        _count(bag)  # no metadata.yaml: not a bag the readers accept as it is
    recovered = subprocess.run([*CLI, "recover", str(bag)], capture_output=True, text=True, timeout=60, check=True)
    fixed = Path(str(bag) + "-recovered")
    count = _count(fixed)
    assert f"recovered {count} messages" in recovered.stdout
    # only the chunk being written can be lost: the newest messages, at most CHUNK_SIZE bytes of them
    samples, sizes = _samples_and_sizes(fixed)
    assert _unique(fixed) < PUBLISHED
    lost_bytes = 0
    for topic, kept in samples.items():
        expected = 322 if topic.endswith("/levels") else 321
        assert kept == set(range(len(kept))), topic  # what is kept is every sample from the first on
        lost_bytes += (expected - len(kept)) * max(sizes[topic])
    assert 0 < lost_bytes <= CHUNK_SIZE
