"""The loop under ROS 2 security (SROS2, Enforce): a keystore made from security/ddpc.policy.xml, one enclave
per node; only the controller may publish flows (docs/security.md). Runs where ROS 2 with sros2 exists."""

import os
import subprocess
import sys

import pytest

from .ros2_env import CLI, ROOT, env, require_rclpy, require_ros2_cli

rclpy = require_rclpy()
POLICY = ROOT / "security" / "ddpc.policy.xml"

INTRUDER = """
import sys, rclpy
from std_msgs.msg import Float64MultiArray
rclpy.init(args=["intruder", "--ros-args", "--enclave", "/ddpc/operator"])
node = rclpy.create_node("intruder")
try:
    node.create_publisher(Float64MultiArray, "flows", 10)
except Exception as error:
    print(f"refused: {error}")
    sys.exit(3)
print("publisher created")
"""


def _require_sros2():
    require_ros2_cli()
    return pytest.importorskip("sros2", reason="sros2 is not installed: apt install ros-jazzy-sros2")


def test_the_policy_is_valid_for_sros2():
    sros2_policy = _require_sros2().policy
    tree = sros2_policy.load_policy(POLICY)  # validates against sros2's policy schema
    paths = {enclave.get("path") for enclave in tree.find("enclaves")}
    assert {"/ddpc/plant_node", "/ddpc/estimator_node", "/ddpc/controller_node", "/ddpc/recorder"} <= paths


@pytest.fixture(scope="module")
def keystore(tmp_path_factory):
    _require_sros2()
    path = tmp_path_factory.mktemp("keystore") / "ddpc_keystore"
    result = subprocess.run(["ros2", "security", "generate_artifacts", "-k", str(path), "-p", str(POLICY)],
                            env=env("rclpy"), capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    return path


def _secure(keystore) -> dict:
    return env("rclpy", ROS_SECURITY_KEYSTORE=str(keystore), ROS_SECURITY_ENABLE="true",
               ROS_SECURITY_STRATEGY="Enforce")


def test_the_run_is_unchanged_under_enforced_security(keystore, tmp_path):
    run = subprocess.run([*CLI, "run", "--controller", "minls", "--bag", str(tmp_path / "bag")],
                         env=_secure(keystore), capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "Σe²/N = 3.789325e-03" in run.stdout  # Table 2's min-LS row, as without security


def test_an_enclave_without_permission_cannot_publish_flows(keystore):
    result = subprocess.run([sys.executable, "-c", INTRUDER], env=_secure(keystore), capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 3, result.stdout + result.stderr
    assert "refused" in result.stdout


def test_a_node_without_an_enclave_does_not_start_under_enforce(keystore):
    environ = _secure(keystore)
    environ.pop("ROS_SECURITY_ENCLAVE_OVERRIDE", None)
    result = subprocess.run([sys.executable, "-m", "ddpc_plant.plant_node", "--ros-args", "--enclave",
                             "/ddpc/nobody", "-p", "samples:=1"], env=environ, capture_output=True, text=True,
                            timeout=120, cwd=os.getcwd())
    assert result.returncode != 0, result.stdout + result.stderr
