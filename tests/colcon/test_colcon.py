"""ros2_ws builds with colcon (from PyPI) and the installed executables close the loop."""

import dataclasses
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.metrics import compute_metrics
from ddpc_experiment.loop.paper import scenario_for
from tests.nodes.stack import run_processes

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
COLCON = Path(sys.executable).parent / "colcon"
PACKAGES = ("ddpc_common", "ddpc_plant", "ddpc_quadruple_tank", "ddpc_estimator", "ddpc_controller", "ddpc_experiment")


@pytest.fixture(scope="module")
def install(tmp_path_factory):
    base = tmp_path_factory.mktemp("colcon")
    workspace = base / "ros2_ws"
    shutil.copytree(ROOT / "ros2_ws", workspace, symlinks=True)
    (workspace / "src").unlink()
    shutil.copytree(ROOT / "src", workspace / "src", ignore=shutil.ignore_patterns("*.egg-info", "__pycache__"))
    run = subprocess.run([str(COLCON), "build"], cwd=workspace, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    return workspace / "install"


def _in_workspace(install: Path):
    def command(executable, arguments):
        package = {"plant_node": "ddpc_plant", "estimator_node": "ddpc_estimator",
                   "controller_node": "ddpc_controller", "quadruple_tank_node": "ddpc_quadruple_tank"}[executable]
        exe = install / package / "lib" / package / executable
        line = f"source {shlex.quote(str(install / 'setup.bash'))} && exec {shlex.quote(str(exe))} "
        return ["bash", "-c", line + " ".join(shlex.quote(a) for a in arguments)]
    return command


def test_colcon_installs_every_package_the_ros_way(install):
    for package in PACKAGES:
        assert (install / package / "share" / package / "package.xml").is_file()
        assert (install / package / "share" / "ament_index" / "resource_index" / "packages" / package).is_file()
    for package, executable in (("ddpc_plant", "plant_node"), ("ddpc_estimator", "estimator_node"),
                                ("ddpc_controller", "controller_node"), ("ddpc_quadruple_tank", "quadruple_tank_node")):
        assert (install / package / "lib" / package / executable).is_file()
    assert (install / "ddpc_experiment" / "lib" / "ddpc_experiment" / "ddpc").is_file()  # ros2 run ddpc_experiment ddpc
    config = install / "ddpc_experiment" / "share" / "ddpc_experiment" / "config"  # the scenarios as params files
    assert sorted(p.name for p in config.glob("*.yaml")) == ["paper.yaml", "quadruple_tank_mp.yaml",
                                                             "quadruple_tank_nmp.yaml"]


@pytest.mark.parametrize("executable", ["plant_node", "estimator_node", "controller_node", "quadruple_tank_node"])
def test_installed_executables_answer_help(install, executable):
    run = subprocess.run(_in_workspace(install)(executable, ["--help"]), capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert "parameters (read at start-up):" in run.stdout and "samples" in run.stdout


def test_installed_executables_close_a_short_loop(install):
    scenario = dataclasses.replace(scenario_for("mpc", 10), duration=100.0)  # training + 100 s of control
    collector, codes, outputs = run_processes(scenario, command=_in_workspace(install))
    assert codes == [0, 0, 0], outputs
    _, core = simulate(scenario)
    live = compute_metrics(collector.trajectory(), scenario)
    assert live.samples == core.samples == 41
    assert live.e2 == pytest.approx(core.e2, rel=1e-12) and live.u2 == pytest.approx(core.u2, rel=1e-12)
