"""The loop under ROS 2 security (SROS2, Enforce): a keystore made from security/ddpc.policy.xml, one enclave
per node; only the controller may publish flows (docs/security.md). Runs where ROS 2 with sros2 exists."""

import os
import subprocess
import sys

import pytest

from .ros2_env import CLI, ROOT, env, require_ros2_cli

POLICY = ROOT / "security" / "ddpc.policy.xml"

# An operator's own rclpy node (the profile's name, so its rosout and parameter services are allowed): it may
# publish setpoints, and DDS Security refuses its flows writer
INTRUDER = """
import sys, rclpy
from std_msgs.msg import Float64MultiArray
rclpy.init(args=["operator", "--ros-args", "--enclave", "/ddpc/operator"])
node = rclpy.create_node("operator")
node.create_publisher(Float64MultiArray, "setpoint", 10)
print("setpoint publisher created", flush=True)
try:
    node.create_publisher(Float64MultiArray, "flows", 10)
except Exception as error:
    print(f"refused: {error}")
    sys.exit(3)
print("flows publisher created")
"""


def _require_sros2():
    require_ros2_cli()
    return pytest.importorskip("sros2", reason="sros2 is not installed: apt install ros-jazzy-sros2")


def test_the_policy_is_valid_for_sros2():
    _require_sros2()
    from sros2.policy import load_policy  # a submodule: `import sros2` alone does not load it

    tree = load_policy(POLICY)  # validates against sros2's policy schema
    paths = {enclave.get("path") for enclave in tree.find("enclaves")}
    assert {"/ddpc/plant_node", "/ddpc/estimator_node", "/ddpc/controller_node", "/ddpc/recorder"} <= paths


@pytest.fixture(scope="module")
def keystore(tmp_path_factory):
    _require_sros2()
    path = tmp_path_factory.mktemp("keystore") / "ddpc_keystore"
    result = subprocess.run(["ros2", "security", "generate_artifacts", "-k", str(path), "-p", str(POLICY)],
                            env=env(), capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    return path


def _secure(keystore) -> dict:
    return env(ROS_SECURITY_KEYSTORE=str(keystore), ROS_SECURITY_ENABLE="true",
               ROS_SECURITY_STRATEGY="Enforce")


def test_the_run_is_unchanged_under_enforced_security(keystore, in_process_e2, tmp_path):
    run = subprocess.run([*CLI, "run", "--controller", "minls", "--bag", str(tmp_path / "bag")],
                         env=_secure(keystore), capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    assert f"Σe²/N = {in_process_e2('minls', None)}" in run.stdout  # the in-process run's, as without security


def test_an_enclave_without_permission_cannot_publish_flows(keystore):
    result = subprocess.run([sys.executable, "-c", INTRUDER], env=_secure(keystore), capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 3, result.stdout + result.stderr
    assert "setpoint publisher created" in result.stdout  # the enclave works: only flows is refused
    assert "refused" in result.stdout


def test_a_node_without_an_enclave_does_not_start_under_enforce(keystore):
    environ = _secure(keystore)
    environ.pop("ROS_SECURITY_ENCLAVE_OVERRIDE", None)
    result = subprocess.run([sys.executable, "-m", "ddpc_plant.plant_node", "--ros-args", "--enclave",
                             "/ddpc/nobody", "-p", "samples:=1"], env=environ, capture_output=True, text=True,
                            timeout=120, cwd=os.getcwd())
    assert result.returncode != 0, result.stdout + result.stderr


def test_the_policy_allows_what_each_node_creates_on_rclpy(tmp_path):
    """Every topic and service the nodes and tools create on this rclpy is in their enclave's profile
    (SROS2's expansion of the profile: ddpc_common.security_policy.allowed). Needs no sros2."""
    import time

    from ddpc_common import contract, security_policy
    from ddpc_common.node_base import DdpcNode
    from ddpc_experiment.bags.bag import BagWriter
    from ddpc_experiment.bags.recorder import RecorderNode
    from ddpc_experiment.loop.node_parameters import node_parameters, topic_shapes
    from ddpc_experiment.loop.paper import scenario_for
    from ddpc_experiment.stack.in_process import NODES, PLANTS

    namespace = f"/sros{os.getpid()}"
    scenario = scenario_for("mpc", 20, True)
    params = node_parameters(scenario)
    built = []
    for node_class, key in ((PLANTS["three_tank"], "plant"), (PLANTS["quadruple_tank"], None), *NODES):
        name = node_class.default_name
        built.append((name, name, node_class(namespace=namespace, values=params[key] if key else {})))
    bag = BagWriter(str(tmp_path / "bag"), namespace, "")
    built.append(("recorder", "ddpc_recorder", RecorderNode(None, namespace, 1, bag, shapes=topic_shapes(scenario))))
    setpoint = DdpcNode("ddpc_setpoint", namespace=namespace)
    setpoint.array_publisher(contract.SETPOINT)
    built.append(("operator", "ddpc_setpoint", setpoint))
    echo = DdpcNode("ddpc_echo", namespace=namespace)
    echo.array_subscription(contract.LEVELS, lambda *_: None)
    built.append(("recorder", "ddpc_echo", echo))
    try:
        for enclave, name, _ in built:
            rcl_node = next(c for e, n, c in built if n == name)
            allowed = security_policy.allowed(f"/ddpc/{enclave}", name, namespace)
            deadline = time.monotonic() + 10
            while True:  # the node's own entities reach its graph cache through discovery
                created = {
                    "publish": {t for t, _ in rcl_node.get_publisher_names_and_types_by_node(name, namespace)},
                    "subscribe": {t for t, _ in rcl_node.get_subscriber_names_and_types_by_node(name, namespace)},
                    "services": {t for t, _ in rcl_node.get_service_names_and_types_by_node(name, namespace)}}
                if (f"{namespace}/{name}/get_parameters" in created["services"] and created["publish"]) or \
                        time.monotonic() > deadline:
                    break
                time.sleep(0.1)
            assert f"{namespace}/{name}/get_type_description" in created["services"], (name, created)
            for kind in created:
                assert created[kind] <= allowed[kind], (name, kind, created[kind] - allowed[kind])
    finally:
        bag.close()
        for _, _, node in built:
            node.destroy_node()
