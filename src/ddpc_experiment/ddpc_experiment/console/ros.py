"""The console's rclpy node: standard ROS 2 interfaces only, so it runs beside any rclpy or rmw.

It reads ``/diagnostics`` (every loop's state), each loop's ``levels``, ``reference`` and
``plant/diagnostics`` (late samples, Σe²/N), and for a loop whose faceplate is open also ``flows``, the
estimator's and the controller's diagnostics, ``/parameter_events``, ``/rosout`` (the nodes' own words on a
refused setpoint) and the nodes' service introspection events (who changed a setting). It changes nothing
itself: a setting goes through the node's ``set_parameters`` service, a setpoint onto the ``setpoint`` topic,
as ``ros2 param set`` and ``ros2 topic pub`` do; the node checks, refuses with its reason or applies it at its
next sample.

Threads: the executor spins in its own thread, in bursts (``batch`` s apart), on rclpy's EventsExecutor: the
SingleThreadedExecutor builds its wait set from every entity at each callback, and with a thousand loops'
3000 subscriptions the console spent a core on that and found 160 loops in 110 s (all 1000 in 20 s now); the web pages
call :meth:`ConsoleNode.submit` and :meth:`ConsoleNode.call`, which run in that thread, and read the models
under ``lock``.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import queue
import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Log, Parameter, ParameterEvent, ParameterType, ParameterValue
from rcl_interfaces.srv import (
    DescribeParameters,
    GetParameters,
    ListParameters,
    SetParameters,
    SetParameters_Event,
    SetParametersAtomically_Event,
)
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_parameter_events
from std_msgs.msg import Float64MultiArray

from ddpc_common import contract
from ddpc_common.parameter_callers import REQUEST_RECEIVED, node_of
from ddpc_experiment.console.audit import AuditTrail
from ddpc_experiment.console.fleet_table import FleetTable
from ddpc_experiment.console.loop_view import LoopView
from ddpc_experiment.console.settings_form import Field, fields

NAME = "ddpc_console"
DISCOVERY_PERIOD = 2.0  # s between looks at the ROS graph for new loops
SET_SERVICES = ("set_parameters", "set_parameters_atomically")
LOOP_TOPICS = ("levels", "reference", "plant/diagnostics")  # every loop: the fleet table's figures
FACEPLATE_TOPICS = ("flows", "controller/diagnostics", "estimator/diagnostics")  # an open faceplate's too
# the controller's parameters the trend draws (bounds, L) and the faceplate's mode buttons read
TREND_PARAMETERS = ("selection", "flow_min", "flow_max", "move_max", "soft_bound_names", "control_mode",
                    "output_unit", "input_unit")


def _qos(depth: int = 50) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def parameter_value(value: ParameterValue):
    """The Python value of an rcl_interfaces ParameterValue."""
    return {ParameterType.PARAMETER_BOOL: lambda v: v.bool_value,
            ParameterType.PARAMETER_INTEGER: lambda v: v.integer_value,
            ParameterType.PARAMETER_DOUBLE: lambda v: v.double_value,
            ParameterType.PARAMETER_STRING: lambda v: v.string_value,
            ParameterType.PARAMETER_BYTE_ARRAY: lambda v: list(v.byte_array_value),
            ParameterType.PARAMETER_BOOL_ARRAY: lambda v: list(v.bool_array_value),
            ParameterType.PARAMETER_INTEGER_ARRAY: lambda v: list(v.integer_array_value),
            ParameterType.PARAMETER_DOUBLE_ARRAY: lambda v: list(v.double_array_value),
            ParameterType.PARAMETER_STRING_ARRAY: lambda v: list(v.string_array_value),
            }.get(value.type, lambda v: None)(value)


def to_parameter_value(kind: int, value) -> ParameterValue:
    out = ParameterValue(type=kind)
    attribute = {ParameterType.PARAMETER_BOOL: "bool_value", ParameterType.PARAMETER_INTEGER: "integer_value",
                 ParameterType.PARAMETER_DOUBLE: "double_value", ParameterType.PARAMETER_STRING: "string_value",
                 ParameterType.PARAMETER_BOOL_ARRAY: "bool_array_value",
                 ParameterType.PARAMETER_INTEGER_ARRAY: "integer_array_value",
                 ParameterType.PARAMETER_DOUBLE_ARRAY: "double_array_value",
                 ParameterType.PARAMETER_STRING_ARRAY: "string_array_value"}[kind]
    setattr(out, attribute, value)
    return out


def _descriptor(d) -> dict:
    return {"description": d.description, "read_only": d.read_only,
            "additional_constraints": d.additional_constraints,
            "integer_range": [(r.from_value, r.to_value) for r in d.integer_range],
            "floating_point_range": [(r.from_value, r.to_value) for r in d.floating_point_range]}


def _settle(future, result: concurrent.futures.Future) -> None:
    """``result`` gets what the rclpy ``future`` ended with."""
    if future.exception() is not None:
        result.set_exception(future.exception())
    else:
        result.set_result(future.result())


def _forward_failure(done: concurrent.futures.Future, result: concurrent.futures.Future) -> None:
    if done.exception() is not None and not result.done():
        result.set_exception(done.exception())


class ConsoleNode(Node):
    """See the module. ``loops``: namespaces to follow from the start (more are found on the graph)."""

    def __init__(self, name: str = NAME, batch: float = 0.2):
        super().__init__(name)
        self.lock = threading.RLock()
        self.batch = batch
        self.views: dict[str, LoopView] = {}
        self.fleet = FleetTable(self._figures)
        self.audit = AuditTrail()
        self.forms: dict[str, list[Field]] = {}  # node -> its settings form
        self.roles: dict[str, dict[str, str]] = {}  # loop -> {"plant"|"estimator"|"controller": node}
        self.opened: set[str] = set()  # loops with a faceplate open (their full set of subscriptions)
        self._service_clients: dict[tuple[str, str], object] = {}
        self._event_readers: dict[str, list] = {}  # node -> the console's readers of its service events
        self._setpoints: dict[str, object] = {}
        self._tasks: queue.SimpleQueue = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.callbacks = 0  # messages handled: a burst ends when a pass handles none
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, _qos(1000))
        self.create_subscription(ParameterEvent, "/parameter_events", self._on_parameter_event,
                                 qos_profile_parameter_events)
        self.create_subscription(Log, "/rosout", self._on_log, _qos(1000))
        self.create_timer(DISCOVERY_PERIOD, self.discover)

    # -- the ROS thread ----------------------------------------------------------------------------------
    def start(self) -> None:
        self._thread = threading.Thread(target=self._spin, name="ddpc_console ROS", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def _spin(self) -> None:
        """Bursts: the pages' tasks, then every message that is in, for at most ``batch`` s (a busy domain must
        not starve the pages' requests), then a pause of ``batch`` s unless messages are still waiting."""
        executor = EventsExecutor()
        executor.add_node(self)
        try:
            while not self._stop.is_set() and rclpy.ok():
                self._run_tasks()
                deadline, busy = time.monotonic() + self.batch, False
                while not self._stop.is_set() and time.monotonic() < deadline:
                    before = self.callbacks
                    executor.spin_once(timeout_sec=0.0)
                    if self.callbacks == before:
                        break
                    busy = True
                if not busy:
                    self._stop.wait(self.batch)
        finally:
            executor.remove_node(self)

    def _run_tasks(self) -> None:
        """The tasks submitted before this burst; one a task submits (a call waiting for its service to be
        discovered tries again) waits for the next, after the executor spun: run at once, it would loop here."""
        for _ in range(self._tasks.qsize()):
            try:
                task, result = self._tasks.get_nowait()
            except queue.Empty:
                return
            try:
                result.set_result(task())
            except Exception as error:  # handed to the page that asked, which shows it
                result.set_exception(error)

    def submit(self, task) -> concurrent.futures.Future:
        """Run ``task()`` in the ROS thread at its next burst; its result as a future."""
        result: concurrent.futures.Future = concurrent.futures.Future()
        self._tasks.put((task, result))
        return result

    def call(self, service_type, service: str, request, wait: float = 10.0) -> concurrent.futures.Future:
        """The response of ``service`` (fully qualified) to ``request``, as a future (any thread); the service
        may take ``wait`` s to be discovered."""
        result: concurrent.futures.Future = concurrent.futures.Future()
        deadline = time.monotonic() + wait

        def send() -> None:
            key = (service, service_type.__name__)
            client = self._service_clients.get(key)
            if client is None:
                client = self._service_clients[key] = self.create_client(service_type, service)
            if not client.service_is_ready():
                if time.monotonic() > deadline:
                    raise TimeoutError(f"{service} is not offered (no such node, or it serves no parameters)")
                self.submit(send).add_done_callback(lambda f: _forward_failure(f, result))
                return
            future = client.call_async(request)
            future.add_done_callback(lambda f: _settle(f, result))

        self.submit(send).add_done_callback(lambda f: _forward_failure(f, result))
        return result

    # -- loops found on the graph ------------------------------------------------------------------------
    def discover(self) -> None:
        """Follow every namespace with a ``levels`` topic of Float64MultiArray (a ddpc loop or any like it)."""
        for topic, types in self.get_topic_names_and_types():
            if topic.endswith("/levels") and "std_msgs/msg/Float64MultiArray" in types:
                self.follow(topic[:-len("/levels")] or "/")
        for loop in [loop for loop in self.views if loop in self.opened or len(self.roles.get(loop, {})) < 3]:
            roles = {}  # a loop's nodes once found stay; an open faceplate's are looked up again each time
            for role, topic in (("plant", "levels"), ("estimator", "weights"), ("controller", "flows")):
                writers = self.get_publishers_info_by_topic(self._topic(loop, topic))
                if writers:
                    roles[role] = f"{writers[0].node_namespace.rstrip('/')}/{writers[0].node_name}"
            with self.lock:
                changed = roles.get("controller") != self.roles.get(loop, {}).get("controller")
                self.roles[loop] = roles
            if changed and "controller" in roles:
                self._read_trend_parameters(loop, roles["controller"])
            if loop in self.opened:
                self._note_introspection(roles.values())

    @staticmethod
    def _topic(loop: str, topic: str) -> str:
        return f"{loop.rstrip('/')}/{topic}"

    def follow(self, loop: str, topics=LOOP_TOPICS) -> LoopView:
        with self.lock:
            view = self.views.get(loop)
            if view is None:
                view = self.views[loop] = LoopView(loop)
        handlers = {"levels": view.on_levels, "reference": view.on_reference, "flows": view.on_flows,
                    "plant/diagnostics": view.on_plant_diagnostics,
                    "controller/diagnostics": self._diagnostics_handler(loop, view, "controller"),
                    "estimator/diagnostics": self._diagnostics_handler(loop, view, "estimator")}
        for topic in topics:
            if topic not in view.subscribed:
                view.subscribed.add(topic)
                self.create_subscription(Float64MultiArray, self._topic(loop, topic), self._handler(handlers[topic]),
                                         _qos())
        return view

    def _handler(self, handle):
        def on_message(msg: Float64MultiArray) -> None:
            self.callbacks += 1
            with self.lock:
                handle(*contract.unpack(msg))
        return on_message

    def _diagnostics_handler(self, loop: str, view: LoopView, role: str):
        """The controller's or estimator's diagnostics into ``view``, and their ``changes`` count into the audit."""
        on_diagnostics = getattr(view, f"on_{role}_diagnostics")

        def handle(dims, offset, data) -> None:
            on_diagnostics(dims, offset, data)
            node, latest = self.roles.get(loop, {}).get(role), getattr(view, role)
            if node and latest:
                self.audit.on_changes_count(node, int(latest["sample"]), int(latest["changes"]))
        return handle

    def _figures(self, loop: str):
        view = self.views.get(loop)
        if view is None:
            return None, None, -1
        return (view.late if view.plant_samples else None), view.e2, view.sample

    # -- a faceplate -------------------------------------------------------------------------------------
    def open(self, loop: str) -> None:
        """Everything a faceplate shows of ``loop``: its remaining topics, its nodes' forms, who calls them."""
        self.follow(loop, (*LOOP_TOPICS, *FACEPLATE_TOPICS))
        if loop in self.opened:
            return
        self.opened.add(loop)
        self.discover()  # reads who calls the loop's nodes from now on (_note_introspection)

    def _introspect(self, node: str) -> None:
        """Who calls ``node``'s set-parameters services: its REQUEST_RECEIVED events, the caller's GID named by
        the graph (its request writer or response reader)."""
        if node in self._event_readers:
            return
        self._event_readers[node] = []
        for service, event_type in zip(SET_SERVICES, (SetParameters_Event, SetParametersAtomically_Event)):
            name = f"{node}/{service}"

            def on_event(event, name=name) -> None:
                self.callbacks += 1
                if event.info.event_type != REQUEST_RECEIVED:
                    return
                gid = bytes(event.info.client_gid)
                caller = node_of(gid, self._client_endpoints(name)) or f"a client of GID {gid.hex()}"
                stamp = event.info.stamp.sec * 1_000_000_000 + event.info.stamp.nanosec
                with self.lock:
                    self.audit.on_request(node, stamp, caller)
                    self.audit.introspected.add(node)

            self._event_readers[node].append(
                self.create_subscription(event_type, f"{name}/_service_event", on_event, _qos(100)))

    def _note_introspection(self, nodes) -> None:
        """Read who calls each of ``nodes`` (a node found after its faceplate opened too); once the console's
        readers matched a node's event writers, a change of its that no request asked for is its own, not one
        the console cannot attribute (before, a request could go unseen)."""
        for node in nodes:
            self._introspect(node)
            if node not in self.audit.introspected and any(
                    reader.get_publisher_count() for reader in self._event_readers[node]):
                with self.lock:
                    self.audit.introspected.add(node)

    def _client_endpoints(self, service: str) -> list[tuple[bytes, str, str]]:
        """(GID, namespace, node) of every client of ``service``: the DDS topics rmw_fastrtps_cpp and
        rmw_cyclonedds_cpp name a service by (``rq<service>Request``, ``rr<service>Reply``)."""
        endpoints = [*self.get_publishers_info_by_topic(f"rq{service}Request", no_mangle=True),
                     *self.get_subscriptions_info_by_topic(f"rr{service}Reply", no_mangle=True)]
        return [(bytes(e.endpoint_gid), e.node_namespace, e.node_name) for e in endpoints]

    def _read_trend_parameters(self, loop: str, controller: str) -> None:
        request = GetParameters.Request(names=list(TREND_PARAMETERS))

        def got(future) -> None:
            if future.exception() is not None:
                return
            values = {name: parameter_value(v) for name, v in zip(TREND_PARAMETERS, future.result().values)}
            with self.lock:
                self.views[loop].parameters.update(values)
                self.audit.know(controller, values)
            names = [f"soft_bounds.{n}.{k}" for n in values.get("soft_bound_names") or []
                     for k in ("output", "upper", "lower")]
            if names:
                self.call(GetParameters, f"{controller}/get_parameters",
                          GetParameters.Request(names=names)).add_done_callback(
                    lambda f: f.exception() is None and self._know(loop, controller, names, f.result().values))

        self.call(GetParameters, f"{controller}/get_parameters", request).add_done_callback(got)

    def _know(self, loop: str, node: str, names, values) -> None:
        values = {name: parameter_value(v) for name, v in zip(names, values)}
        with self.lock:
            self.views[loop].parameters.update(values)
            self.audit.know(node, values)

    def read_form(self, node: str) -> concurrent.futures.Future:
        """The settings form of ``node`` (ListParameters, DescribeParameters, GetParameters), as a future."""
        result: concurrent.futures.Future = concurrent.futures.Future()

        def listed(future) -> None:
            if future.exception() is not None:
                result.set_exception(future.exception())
                return
            names = list(future.result().result.names)
            described = self.call(DescribeParameters, f"{node}/describe_parameters",
                                  DescribeParameters.Request(names=names))
            got = self.call(GetParameters, f"{node}/get_parameters", GetParameters.Request(names=names))

            def both(_) -> None:
                if not (described.done() and got.done()):
                    return
                if described.exception() or got.exception():
                    result.set_exception(described.exception() or got.exception())
                    return
                descriptors = {d.name: _descriptor(d) for d in described.result().descriptors}
                values = {n: (v.type, parameter_value(v)) for n, v in zip(names, got.result().values)}
                form = fields(node, names, descriptors, values)
                with self.lock:
                    self.forms[node] = form
                    self.audit.know(node, {n: v for n, (_, v) in values.items()})
                if not result.done():
                    result.set_result(form)

            described.add_done_callback(both)
            got.add_done_callback(both)

        self.call(ListParameters, f"{node}/list_parameters", ListParameters.Request()).add_done_callback(listed)
        return result

    def set_parameter(self, node: str, name: str, kind: int, value) -> concurrent.futures.Future:
        """(successful, reason) of ``node``'s set_parameters for one parameter, as ``ros2 param set`` asks."""
        request = SetParameters.Request(parameters=[Parameter(name=name, value=to_parameter_value(kind, value))])
        result: concurrent.futures.Future = concurrent.futures.Future()

        def answered(future) -> None:
            if future.exception() is not None:
                result.set_exception(future.exception())
            else:
                answer = future.result().results[0]
                result.set_result((answer.successful, answer.reason))

        self.call(SetParameters, f"{node}/set_parameters", request).add_done_callback(answered)
        return result

    def publish_setpoint(self, loop: str, values: list[float]) -> concurrent.futures.Future:
        """New references on the loop's ``setpoint`` topic, in force at once (data[0] = 0, a past sample);
        the time the console sent them, as a future."""
        def send() -> float:
            publisher = self._setpoints.get(loop)
            if publisher is None:
                publisher = self._setpoints[loop] = self.create_publisher(Float64MultiArray,
                                                                          self._topic(loop, "setpoint"), _qos(10))
            from std_msgs.msg import MultiArrayDimension

            msg = Float64MultiArray()
            msg.layout.dim = [MultiArrayDimension(label="controlled_output", size=len(values), stride=len(values))]
            msg.layout.data_offset = 2
            msg.data = [0.0, 0.0, *[float(v) for v in values]]
            if publisher.get_subscription_count() < 1:
                raise TimeoutError(f"no reader of {self._topic(loop, 'setpoint')} (is the controller running?)")
            publisher.publish(msg)
            return time.time()

        return self.submit(send)

    # -- the system-wide topics --------------------------------------------------------------------------
    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        self.callbacks += 1
        now = time.monotonic()
        with self.lock:
            for status in msg.status:
                level = status.level[0] if isinstance(status.level, (bytes, bytearray)) else int(status.level)
                self.fleet.on_status(status.name, level, status.message, {kv.key: kv.value for kv in status.values},
                                     now)

    def _on_parameter_event(self, msg: ParameterEvent) -> None:
        self.callbacks += 1
        changed = {p.name: parameter_value(p.value) for p in msg.changed_parameters}  # new ones: declarations
        stamp = msg.stamp.sec * 1_000_000_000 + msg.stamp.nanosec
        with self.lock:
            if self.audit.on_parameter_event(msg.node, stamp, changed) is None:
                return
            for loop, roles in self.roles.items():
                if roles.get("controller") == msg.node:
                    self.views[loop].parameters.update(changed)
            if msg.node in self.forms:
                self.forms[msg.node] = [dataclasses.replace(field, value=changed[field.name])
                                        if field.name in changed else field for field in self.forms[msg.node]]

    def _on_log(self, msg: Log) -> None:
        self.callbacks += 1
        node = "/" + msg.name.replace(".", "/")
        with self.lock:
            for loop in self.opened:
                if node in self.roles.get(loop, {}).values():
                    self.views[loop].log.append((msg.stamp.sec + 1e-9 * msg.stamp.nanosec, int(msg.level), node,
                                                 msg.msg))
