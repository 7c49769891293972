"""The parameter services of a Cyclone-runtime node over DDS (loopback, one process): a ParameterClient lists,
gets, sets and describes them; the server answers from its node's executor, knows its caller from
ros_discovery_info, refuses one its parameter_clients does not name, and announces on /parameter_events."""

import logging
import threading
import time

import pytest
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from ddpc_common.errors import ParameterError, ServiceError
from ddpc_common.node_base import ContextNode
from ddpc_common.parameters import ParameterSpec
from ddpc_common.runtime import parameter_services
from ddpc_common.runtime import rcl_interfaces_types as rcl
from ddpc_common.runtime.cyclone_participant import gid, participant, ros_graph
from ddpc_common.runtime.cyclone_runtime import CycloneExecutor, CycloneNodeContext
from ddpc_common.runtime.parameter_services import (
    DictParameterStore,
    ParameterClient,
    events_qos,
    service_qos,
    service_topics,
)

from .stack import fresh_namespace

SPECS = [ParameterSpec("horizon", 20, "n_p", 2, 200, live=True),
         ParameterSpec("alpha", 0.5, "forgetting", 0.0, 1.0, unit="s", live=True),
         ParameterSpec("outputs", 3, "r", 1, 1000),
         ParameterSpec("flow_max", [1e-4, 1e-4], "input bounds", 0.0, None, live=True)]


class Store(DictParameterStore):
    """Keeps each call's caller and thread."""

    def __init__(self):
        super().__init__(SPECS, {spec.name: spec.default for spec in SPECS})
        self.calls = []

    def set_parameters(self, changes, caller):
        self.calls.append((dict(changes), caller, threading.current_thread()))
        return super().set_parameters(changes, caller)


def served(clients=None):
    """(store, server context, tool context, executor of both, client of the server from the tool)."""
    namespace = fresh_namespace()
    store = Store()
    node = CycloneNodeContext("controller_node", namespace, {})
    tool = CycloneNodeContext("ddpc_param", namespace, {})
    events = DataReader(participant(), Topic(participant(), "rt/parameter_events", rcl.ParameterEvent),
                        qos=events_qos())
    node.serve_parameters(store, clients)
    executor = CycloneExecutor(ContextNode(node), ContextNode(tool))
    client = ParameterClient(tool, f"{namespace}/controller_node", timeout=10.0, spin=executor.spin_once)
    return store, node, tool, executor, client, events


def events_of(reader, node):
    return [sample for sample in reader.take(N=1000) if sample.node == node]


def test_a_client_lists_gets_sets_and_describes_a_served_node():
    store, node, tool, executor, client, events = served()
    name = f"{node.namespace}/controller_node"
    try:
        declared = events_of(events, name)
        assert len(declared) == 1 and [p.name for p in declared[0].new_parameters] == [s.name for s in SPECS]
        assert client.list() == ["horizon", "alpha", "outputs", "flow_max"]
        assert client.get(["horizon", "flow_max"]) == {"horizon": 20, "flow_max": [1e-4, 1e-4]}
        results = client.set({"horizon": 40, "outputs": 4, "alpha": 1})  # alpha sent as the double it is
        assert results["horizon"] == (True, "") and results["alpha"] == (True, "")
        assert results["outputs"] == (False, "parameter 'outputs' is read-only while the node runs: the live ones "
                                             "are ['alpha', 'flow_max', 'horizon']")
        assert client.set_atomically({"horizon": 50, "alpha": 2.0}) == (
            False, "parameter 'alpha' = 2.0 is invalid: valid is a number in [0, 1]")
        assert client.get(["horizon", "alpha", "outputs"]) == {"horizon": 40, "alpha": 1.0, "outputs": 3}
        described = client.describe(["alpha", "outputs"])
        assert described["alpha"].description == "forgetting [s]" and not described["alpha"].read_only
        assert described["outputs"].read_only and described["outputs"].integer_range[0].to_value == 1000
        assert client.types(["flow_max"]) == {"flow_max": rcl.PARAMETER_DOUBLE_ARRAY}
        callers = {caller for _, caller, _ in store.calls}
        assert callers == {f"{node.namespace}/ddpc_param"}  # the request's writer, traced to its ROS node
        assert {thread for _, _, thread in store.calls} == {threading.main_thread()}  # from the executor's loop
        changed = [[(p.name, p.value.type) for p in e.changed_parameters] for e in events_of(events, name)]
        assert changed == [[("horizon", rcl.PARAMETER_INTEGER)], [("alpha", rcl.PARAMETER_DOUBLE)]]
        with pytest.raises(ParameterError) as error:
            client.get(["horizon", "nope"])
        assert str(error.value) == (f"{name} has no parameter(s) ['nope']: valid names are ['alpha', 'flow_max', "
                                    "'horizon', 'outputs']")
    finally:
        client.close()
        executor.shutdown()


def test_the_services_are_in_the_nodes_ros_discovery_info():
    store, node, tool, executor, client, events = served()
    try:
        client.list()
        entries = {(info.node_namespace, info.node_name): info for info in ros_graph().message().node_entities_info_seq}
        server = entries[(node.namespace, "controller_node")]
        readers = {bytes(g.data) for g in server.reader_gid_seq}
        writers = {bytes(g.data) for g in server.writer_gid_seq}
        requests = [reader for reader, _, _ in node.readers]
        assert len(requests) == 6 and {gid(r).data for r in requests} <= readers
        names = {reader.topic.name for reader in requests}
        assert names == {service_topics(f"{node.namespace}/controller_node", s)[0] for s in rcl.SERVICES}
        replies = node.parameter_services.writers.values()
        assert {gid(w).data for w in replies} <= writers and len(replies) == 6
        assert gid(parameter_services._events[0]).data in writers  # the process's /parameter_events writer
        caller = entries[(tool.namespace, "ddpc_param")]
        writer, reader, _ = client._endpoints["list_parameters"]
        assert gid(writer).data in {bytes(g.data) for g in caller.writer_gid_seq}
        assert gid(reader).data in {bytes(g.data) for g in caller.reader_gid_seq}
    finally:
        client.close()
        executor.shutdown()


def test_a_caller_parameter_clients_does_not_name_is_refused_with_the_reason():
    store, node, tool, executor, client, events = served(clients="operator_*")
    try:
        results = client.set({"horizon": 40})
        assert results == {"horizon": (False, f"{tool.namespace}/ddpc_param may not call the parameter services of "
                                              f"{node.namespace}/controller_node: parameter_clients allows "
                                              f"{node.namespace}/operator_*")}
        assert store.calls == [] and store.values["horizon"] == 20
        with pytest.raises(ParameterError) as error:  # a refused read is answered empty, its list too
            client.get(["horizon"])
        assert str(error.value) == (f"{node.namespace}/controller_node has no parameter(s) ['horizon']: valid names "
                                    "are []")
    finally:
        client.close()
        executor.shutdown()


def test_a_request_whose_reply_cannot_reach_its_client_is_applied_once_and_logged(monkeypatch, caplog):
    """rmw's check_for_response_reader: the reply waits for the client's reply reader; here the request waits in
    the executor's queue (REPLY_ROUTE_WAIT), then is applied unanswered, once."""
    monkeypatch.setattr(parameter_services, "REPLY_ROUTE_WAIT", 0.2)
    store, node, tool, executor, client, events = served()
    request_topic, _ = service_topics(f"{node.namespace}/controller_node", "set_parameters")
    service = rcl.SERVICES["set_parameters"]
    lone = DataWriter(participant(), Topic(participant(), request_topic, service.request),
                      qos=service_qos(service.request_hash, "clientid", " 1.2.3", 10))  # no reply reader of its own
    try:
        deadline = time.monotonic() + 10.0
        while not lone.get_publication_matched_status().current_count and time.monotonic() < deadline:
            executor.spin_once(0.01)
        with caplog.at_level(logging.WARNING):
            lone.write(service.request(client_guid=1, sequence_number=1, parameters=[
                rcl.Parameter("horizon", rcl.ParameterValue(type=rcl.PARAMETER_INTEGER, integer_value=30))]))
            while not store.calls and time.monotonic() < deadline:
                executor.spin_once(0.01)
            for _ in range(20):
                executor.spin_once(0.01)
        assert [call[0] for call in store.calls] == [{"horizon": 30}] and store.values["horizon"] == 30
        assert "set_parameters request 1 of" in caplog.text and "client's reply reader is not matched" in caplog.text
    finally:
        lone.__del__()
        client.close()
        executor.shutdown()


def test_no_server_is_a_service_error_naming_the_node_and_service():
    tool = CycloneNodeContext("ddpc_param", fresh_namespace(), {})
    client = ParameterClient(tool, "/nowhere/controller_node", timeout=0.3)
    try:
        with pytest.raises(ServiceError) as error:
            client.list()
        assert str(error.value) == ("/nowhere/controller_node offers no list_parameters service (none found within "
                                    "0.3 s): valid is a running node with parameter services on this ROS_DOMAIN_ID")
    finally:
        client.close()
        tool.close()
