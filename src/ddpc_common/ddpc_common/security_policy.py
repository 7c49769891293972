"""The SROS2 policy of a ddpc loop (``security/ddpc.policy.xml``, written by ``ddpc.py docs``).

One enclave per node kind; each enclave's profiles name the ROS nodes that run in it, because SROS2
expands ``~/`` (a node's private names: its parameter services) with the profile's node name. Every
profile allows what rclpy itself creates for a node in Jazzy (``/rosout``, ``/parameter_events``, the
parameter services and ``~/get_type_description``); then the node's own topics, relative to the
profile's namespace. Only the operator enclave may call the parameter services of the nodes with live
settings (the controller's and the estimator's: ros2 param set from an operator's node, ddpc param).
tests/ros2 checks these against what the nodes really create on rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

from . import health

# What rclpy (Jazzy) creates on every node: topics published, and ~/ services (start_parameter_services and
# start_type_description_service default to true; the logger services are off by default)
RCLPY_PUBLISHES = ("/rosout", "/parameter_events")
RCLPY_SUBSCRIBES = ("/parameter_events", "/clock")  # /clock: use_sim_time
RCLPY_SERVICES = ("~/describe_parameters", "~/get_parameter_types", "~/get_parameters", "~/list_parameters",
                  "~/set_parameters", "~/set_parameters_atomically", "~/get_type_description")
PARAMETER_SERVICES = tuple(name[2:] for name in RCLPY_SERVICES if "parameter" in name)
# the loop's nodes with live settings (issue 17): only the operator enclave may call their parameter services
LIVE_NODES = ("controller_node", "estimator_node")
OPERATOR_CALLS = tuple(f"{node}/{service}" for node in LIVE_NODES for service in PARAMETER_SERVICES)

# the nodes with live settings announce every set-parameters request they take (service introspection: who
# changed what, ddpc_common.parameter_callers); the console reads them
SET_SERVICE_EVENTS = tuple(f"{service}/_service_event" for service in PARAMETER_SERVICES if service.startswith("set_"))
DIAGNOSTICS = ("plant/diagnostics", "estimator/diagnostics", "controller/diagnostics")
HEALTH = health.TOPIC  # /diagnostics: diagnostic_msgs/DiagnosticArray, every ddpc node (health.py)


@dataclass(frozen=True)
class Enclave:
    path: str  # relative to the enclave root (``/ddpc``)
    nodes: tuple[str, ...]  # the ROS node names that run with this enclave
    publishes: tuple[str, ...]
    subscribes: tuple[str, ...]
    what: str
    calls: tuple[str, ...] = ()  # other nodes' services it may call (request), relative to the namespace


ENCLAVES = (
    Enclave("plant_node", ("plant_node",), ("levels", "plant/diagnostics", HEALTH), ("flows",),
            "the three-tank plant"),
    Enclave("quadruple_tank_node", ("quadruple_tank_node",), ("levels", "plant/diagnostics", HEALTH), ("flows",),
            "the quadruple-tank plant"),
    Enclave("estimator_node", ("estimator_node",), ("weights", "estimator/diagnostics", HEALTH,
                                                    *(f"~/{event}" for event in SET_SERVICE_EVENTS)),
            ("levels", "flows"), "the estimator"),
    Enclave("controller_node", ("controller_node",), ("flows", "reference", "controller/diagnostics", HEALTH,
                                                      *(f"~/{event}" for event in SET_SERVICE_EVENTS)),
            ("levels", "weights", "plant/diagnostics", "setpoint"), "the controller"),
    Enclave("recorder", ("ddpc_recorder", "ddpc_echo"), (),
            ("levels", "flows", "weights", "reference", "setpoint", *DIAGNOSTICS, HEALTH),
            "ddpc.py run's and record's recorder, ddpc.py echo: read every topic, write none"),
    Enclave("operator", ("ddpc_setpoint", "ddpc_param", "operator"), ("setpoint",),
            ("reference", "controller/diagnostics"), "whoever may change setpoints and live settings: ddpc.py "
            "setpoint and param, or an rclpy node of yours named 'operator'", OPERATOR_CALLS),
    Enclave("console", ("ddpc_console",), ("setpoint",),
            ("levels", "flows", "reference", *DIAGNOSTICS, HEALTH, "/rosout",
             *(f"{node}/{event}" for node in LIVE_NODES for event in SET_SERVICE_EVENTS)),
            "ddpc console: the operator's rights (setpoints, the live settings), and reads what its pages show",
            (*OPERATOR_CALLS, *(f"plant_node/{service}" for service in PARAMETER_SERVICES
                                if not service.startswith("set_")))),
)


def _topics(kind: str, names) -> list[str]:
    if not names:
        return []
    return [f'          <topics {kind}="ALLOW">', *(f"            <topic>{name}</topic>" for name in names),
            "          </topics>"]


def policy_xml(namespace: str = "/", root: str = "/ddpc") -> str:
    """The policy for a loop in ``namespace`` with enclaves under ``root``."""
    # no comments inside <enclaves>: sros2 takes every child for an enclave ("failed to validate namespace")
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             "<!-- SROS2 policy of a ddpc loop (docs/security.md); generated by `ddpc.py docs` from",
             "     ddpc_common/security_policy.py: do not edit by hand.",
             "     ros2 security generate_artifacts -k KEYSTORE -p security/ddpc.policy.xml",
             "     Only controller_node may publish flows, only the plant nodes levels, only estimator_node weights.",
             *(f"     {root}/{enclave.path}: {enclave.what}" for enclave in ENCLAVES),
             "     A namespaced loop: ddpc_common.security_policy.policy_xml('/tank1'). -->",
             '<policy version="0.2.0">', "  <enclaves>"]
    for enclave in ENCLAVES:
        lines += [f"    <enclave path={quoteattr(f'{root}/{enclave.path}')}>", "      <profiles>"]
        for node in enclave.nodes:
            lines += [f"        <profile ns={quoteattr(namespace)} node={quoteattr(node)}>",
                      *_topics("publish", (*RCLPY_PUBLISHES, *enclave.publishes)),
                      *_topics("subscribe", (*RCLPY_SUBSCRIBES, *enclave.subscribes)),
                      '          <services reply="ALLOW" request="ALLOW">',
                      *(f"            <service>{name}</service>" for name in RCLPY_SERVICES),
                      "          </services>",
                      *(['          <services request="ALLOW">',
                         *(f"            <service>{name}</service>" for name in enclave.calls),
                         "          </services>"] if enclave.calls else []), "        </profile>"]
        lines += ["      </profiles>", "    </enclave>"]
    lines += ["  </enclaves>", "</policy>", ""]
    return "\n".join(lines)


def allowed(enclave_path: str, node: str, namespace: str = "/") -> dict[str, set[str]]:
    """{"publish": topics, "subscribe": topics, "services": names}: what ``node`` may use, fully qualified
    as SROS2 expands the profile (relative names under ``namespace``, ``~/`` under the node)."""
    enclave = next(e for e in ENCLAVES if e.path == enclave_path.rsplit("/", 1)[-1])
    if node not in enclave.nodes:
        raise KeyError(f"enclave {enclave_path} has no profile for node {node!r}: valid are {list(enclave.nodes)}")
    base = namespace.rstrip("/")

    def qualify(name: str) -> str:
        if name.startswith("~/"):
            return f"{base}/{node}/{name[2:]}"
        return name if name.startswith("/") else f"{base}/{name}"

    return {"publish": {qualify(n) for n in (*RCLPY_PUBLISHES, *enclave.publishes)},
            "subscribe": {qualify(n) for n in (*RCLPY_SUBSCRIBES, *enclave.subscribes)},
            "services": {qualify(n) for n in RCLPY_SERVICES}, "calls": {qualify(n) for n in enclave.calls}}
