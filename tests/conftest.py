"""Test-wide set-up: DDS stays on loopback (make test also runs the suite in a private network namespace,
tests/isolated.sh), on a domain of this run's own."""

import os

# Before any participant exists: a private domain, and the project's loopback-only default (ddpc_common.dds).
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def paper_run(tmp_path_factory):
    """(bag, stdout, stderr) of one ``ddpc.py run --controller mpc --np 20`` (the paper's MPC n_p = 20)."""
    bag = tmp_path_factory.mktemp("paper") / "pc20"
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "ddpc.py"), "run", "--controller", "mpc", "--np", "20",
                          "--bag", str(bag)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    return bag, run.stdout, run.stderr


@pytest.fixture(scope="session")
def paper_bag(paper_run):
    return paper_run[0]


@pytest.fixture(autouse=True)
def destroy_probed_nodes():
    """The nodes tests/nodes/fake_context.py built for a test, destroyed after it."""
    from tests.nodes import fake_context

    yield
    while fake_context.NODES:
        fake_context.NODES.pop().destroy_node()


@pytest.fixture(scope="session")
def in_process_e2():
    """``e2(law, horizon)``: Σe²/N of the paper scenario in the in-process loop, as ``report`` prints it
    (%.6e). A lockstep run and its bag must give the same on this machine; a figure written down on another
    machine would be another draw of the round-off (results/ensemble.py)."""
    from ddpc_experiment.loop.closed_loop import simulate
    from ddpc_experiment.loop.paper import scenario_for

    cache = {}

    def e2(law: str = "mpc", horizon: int | None = 20) -> str:
        if (law, horizon) not in cache:
            cache[law, horizon] = f"{simulate(scenario_for(law, horizon))[1].e2:.6e}"
        return cache[law, horizon]

    return e2


LEFT_BEHIND = []  # (test, command line) of the node processes a test left running, stopped after it


def _node_processes() -> dict:
    """pid -> command line of this process's descendants that are ROS nodes or ddpc commands."""
    import psutil

    found = {}
    for child in psutil.Process().children(recursive=True):
        try:
            cmdline = " ".join(child.cmdline())
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
        if "--ros-args" in cmdline or "ddpc" in cmdline:
            found[child.pid] = cmdline
    return found


@pytest.fixture(autouse=True)
def stop_node_processes_left_behind(request):
    """A node a test left running writes into the next tests' topics (the root namespace is everyone's):
    wait for it a while (a finished node lingers for its readers' acknowledgements), then stop it, and list
    it at the end of the session."""
    import psutil

    before = set(_node_processes())
    yield
    left = {pid: cmdline for pid, cmdline in _node_processes().items() if pid not in before}
    if not left:
        return
    procs = []
    for pid in left:
        try:
            procs.append(psutil.Process(pid))
        except psutil.NoSuchProcess:
            pass
    _, alive = psutil.wait_procs(procs, timeout=15)
    for proc in alive:
        LEFT_BEHIND.append((request.node.nodeid, left[proc.pid]))
        proc.terminate()
    _, alive = psutil.wait_procs(alive, timeout=10)
    for proc in alive:
        proc.kill()


def pytest_terminal_summary(terminalreporter):
    if LEFT_BEHIND:
        terminalreporter.section("node processes left running by a test (stopped after it)")
        for test, cmdline in LEFT_BEHIND:
            terminalreporter.write_line(f"{test}: {cmdline[:300]}")
