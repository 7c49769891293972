"""Intruders in a running lockstep loop over DDS (issue 14): ``ddpc.py run``'s three node processes, a fourth
process writing well-formed messages, the recorder here.

A writer the nodes do not expect is refused: the loop's metrics equal the nominal run to 1e-12, the bag
keeps every message, and the run fails loudly. An impersonator (a second ``controller_node`` in the
namespace) cannot be told apart by name: its messages conflict with the controller's, every node takes its
safe action, and the run fails loudly.
"""

import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from ddpc_experiment.bags.bag import read_bag
from ddpc_experiment.bags.report import load_run
from ddpc_experiment.errors import RunError
from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.stack.orchestrator import run_scenario
from tests.nodes.stack import fresh_namespace

from .harness import RESULTS

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = scenario_for("mpc", 10)  # 321 samples: training, then 1500 s


@pytest.fixture(scope="module")
def nominal():
    return simulate(SCENARIO)[1]


def _run_with_intruder(tmp_path, mode: str, *options: str):
    namespace = fresh_namespace()
    intruder = subprocess.Popen([sys.executable, "-m", "tests.faults.intruder", mode, namespace, *options,
                                 "--until", str(SCENARIO.samples)],
                                cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    RESULTS["intruders"] = RESULTS.get("intruders", 0) + 1
    try:
        assert intruder.stdout.readline().strip() == "intruder ready"
        result = run_scenario(SCENARIO, str(tmp_path / "bag"), namespace=namespace, label=f"intruder {mode}")
    except RunError as error:  # a failed run counts as detected only if it names what it saw
        detected = "conflict" in str(error) or "unexpected writer" in str(error)
        RESULTS["intruders_detected"] = RESULTS.get("intruders_detected", 0) + int(detected)
        raise
    finally:
        intruder.send_signal(signal.SIGINT)
        out, _ = intruder.communicate(timeout=30)
    written = int(out.rsplit("intruder wrote ", 1)[1].split()[0])
    RESULTS["intruders_detected"] = RESULTS.get("intruders_detected", 0) + int(result.failed)
    return result, written


def _bag_count(result, topic: str) -> int:
    return sum(1 for name, _, _ in read_bag(result.bag).messages if name == topic)


@pytest.mark.parametrize("mode, options, topic", [
    ("ahead", (), "flows"),  # flows for k+1..k+3 at Q_max on every levels k (the first run)
    ("race", (), "flows"),  # flows for k at Q_max, racing the controller
    ("weights", (), "weights"),  # a second estimator
    ("race", ("--start", "5", "--after-reported"), "flows"),  # appears mid-run, writes once the plant reported it
])
def test_an_unexpected_writer_is_refused_and_the_run_fails_loudly(tmp_path, nominal, mode, options, topic):
    result, written = _run_with_intruder(tmp_path, mode, *options)
    assert written > 0
    assert result.metrics.e2 == pytest.approx(nominal.e2, rel=1e-12)  # the intruder changed nothing
    assert result.metrics.u2 == pytest.approx(nominal.u2, rel=1e-12)
    assert result.failed and any("unexpected writer" in line for line in result.incidents), result.incidents
    assert any("refused" in line for line in result.incidents), result.incidents
    assert _bag_count(result, topic) >= SCENARIO.samples + written  # the bag kept every message, the intruder's too
    replay = load_run(result.bag)  # the bag cannot say who wrote what: conflicting flows -> the plant's applied ones
    assert replay.metrics.e2 == pytest.approx(nominal.e2, rel=1e-12)
    assert replay.metrics.u2 == pytest.approx(nominal.u2, rel=1e-12)
    if options:  # the mid-run writer was reported when discovered, before its first message
        log = (tmp_path / "bag" / "plant_node.log").read_text()
        assert log.index("unexpected writer on flows") < log.index("rejected message (intruder")


def test_an_impersonated_controller_is_a_conflict_and_every_node_takes_its_safe_action(tmp_path, nominal):
    """The impersonator answers faster than the controller, so the lockstep plant runs at its pace and the
    recorder may fall behind: the run then ends in a RunError, which must name the conflict as well."""
    try:
        result, written = _run_with_intruder(tmp_path, "race", "--name", "controller_node", "--start", "40")
        assert written > 0 and result.failed
        assert result.metrics.e2 != pytest.approx(nominal.e2, rel=1e-6)  # the loop held: not the nominal run
        report = "\n".join(result.incidents)
    except RunError as error:
        report = str(error)
    assert "conflict" in report, report
    log = (tmp_path / "bag" / "plant_node.log").read_text()
    assert "safe action for the rest of the run" in log and "Traceback" not in log


def test_ddpc_run_exits_3_with_a_clear_message_when_an_intruder_was_seen(tmp_path):
    namespace = fresh_namespace()
    intruder = subprocess.Popen([sys.executable, "-m", "tests.faults.intruder", "ahead", namespace], cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert intruder.stdout.readline().strip() == "intruder ready"
        run = subprocess.run([sys.executable, str(ROOT / "scripts" / "ddpc.py"), "run", "--controller", "minls",
                              "--namespace", namespace, "--bag", str(tmp_path / "bag")],
                             capture_output=True, text=True, timeout=300)
    finally:
        intruder.send_signal(signal.SIGINT)
        intruder.communicate(timeout=30)
    assert run.returncode == 3, run.stdout + run.stderr
    assert "ddpc.py run failed: someone other than the run's nodes wrote to its topics" in run.stderr
    assert "unexpected writer" in run.stdout and "Traceback" not in run.stderr
    # the nodes' own error lines name the writer: its node and gid
    assert re.search(r"plant_node: \[ERROR\].*unexpected writer on flows: /\S+/intruder \(gid [0-9a-f.]+\)",
                     run.stderr), run.stderr
