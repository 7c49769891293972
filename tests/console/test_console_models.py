"""The console's pure part (ddpc_experiment.console): no DDS, no browser."""

import math

import numpy as np

from ddpc_common import contract
from ddpc_common.parameter_callers import WINDOW_NS, RequestLog, node_of
from ddpc_experiment.console.audit import OWN, AuditTrail
from ddpc_experiment.console.fleet_table import STALE_PERIODS, FleetTable, loop_of
from ddpc_experiment.console.loop_view import LoopView
from ddpc_experiment.console.settings_form import (
    BOOL,
    DOUBLE,
    DOUBLE_ARRAY,
    INTEGER,
    INTEGER_ARRAY,
    STRING,
    choices_of,
    fields,
    parse_value,
    split_unit,
)
from ddpc_experiment.console.trends import Trend


def _message(spec, sample, values):
    return contract.encode(spec, sample, 5.0 * sample, values)


def test_a_trend_hands_a_page_only_what_it_has_not_drawn():
    trend = Trend(capacity=5)
    for k in range(4):
        trend.add("outputs", "tank 1", k, 5.0 * k, 0.1 * k)
    assert [p.sample for p in trend.since(0)] == [0, 1, 2, 3]
    assert [p.sample for p in trend.since(2)] == [2, 3]
    assert trend.since(trend.serial) == []
    for k in range(4, 8):
        trend.add("outputs", "tank 1", k, 5.0 * k, 0.1 * k)
    assert [p.sample for p in trend.since(0)] == [3, 4, 5, 6, 7]  # capacity 5: the oldest went
    assert [p.sample for p in trend.window(10.0)] == [5, 6, 7]
    trend.add("outputs", "tank 1", 8, 40.0, math.nan)
    assert trend.points[-1].sample == 7  # a non-finite value is not drawn


def test_the_loop_view_draws_outputs_references_bounds_and_moves():
    view = LoopView("/tank1")
    view.parameters.update({"selection": [1, 0, 0, 0, 1, 0], "flow_min": [0.0, 0.0], "flow_max": [1e-4, 1e-4],
                            "move_max": [4e-6], "soft_bound_names": ["h3"], "soft_bounds.h3.output": 2,
                            "soft_bounds.h3.upper": 0.3, "soft_bounds.h3.lower": -math.inf})
    view.on_levels(*_message(contract.LEVELS, 0, [0.1, 0.2, 0.25]))
    view.on_reference(*_message(contract.REFERENCE, 0, [0.15, 0.2]))
    view.on_flows(*_message(contract.FLOWS, 0, [1e-5, 2e-5]))
    view.on_flows(*_message(contract.FLOWS, 1, [1.2e-5, 2e-5]))
    series = set(view.trend.panels)
    assert {"tank 1", "tank 3", "reference 2", "h3 upper", "pump 1", "flow_max 2", "move limit 1 +"} <= series
    assert "h3 lower" not in series  # -inf: no bound to draw
    move = [p for p in view.trend.points if p.series == "move limit 1 +"]
    assert [(p.sample, p.value) for p in move] == [(1, 1e-5 + 4e-6)]  # around the flow in force before
    assert view.e2 == (0.1 - 0.15) ** 2 + (0.2 - 0.2) ** 2


def test_the_loop_view_counts_late_samples_and_reads_the_health_fields():
    view = LoopView("/")
    fields_ = contract.plant_fields(3, 2)
    for k, age in enumerate([0, 1, 2, 0]):
        values = np.zeros(len(fields_))
        values[fields_.index("flows_age")] = age
        view.on_plant_diagnostics(*_message(contract.PLANT_DIAGNOSTICS, k, values))
    assert (view.late, view.plant_samples) == (2, 4)
    controller = np.zeros(len(contract.CONTROLLER_FIELDS))
    controller[contract.CONTROLLER_FIELDS.index("law")] = contract.LAW_CODES["mpc"]
    controller[contract.CONTROLLER_FIELDS.index("watchdog")] = 1
    controller[contract.CONTROLLER_FIELDS.index("solve_time")] = 0.002
    view.on_controller_diagnostics(*_message(contract.CONTROLLER_DIAGNOSTICS, 7, controller))
    health = view.controller_health()
    assert (health["law"], health["watchdog"], health["solve time"], health["sample"]) == ("mpc", "engaged",
                                                                                           "2.00 ms", "7")
    estimator = np.arange(len(contract.estimator_fields(3)), dtype=float)
    view.on_estimator_diagnostics(*_message(contract.ESTIMATOR_DIAGNOSTICS, 7, estimator))
    assert view.estimator_health()["covariance trace"] == "3"  # after the three innovations
    view.on_levels([("tank", 2, 2)], 2, [1.0, 5.0, 0.1])  # data too short for its layout: counted, ignored
    assert view.rejected == 1


def test_the_fleet_table_shows_a_loop_stale_after_three_of_its_periods():
    table = FleetTable()
    for t in (0.0, 1.0, 2.0):
        table.on_status("/f/loop1/controller_node", 0, "ok", {"control_mode": "auto"}, t)
        table.on_status("/f/loop1/plant_node", 0, "ok", {}, t)
        table.on_status("/f/loop2/controller_node", 1, "control_mode manual: the operator's flows",
                        {"control_mode": "manual"}, t)
    table.on_status("/f/loop1/plant_node", 0, "ok", {}, 10.0)
    rows = {row.loop: row for row in table.rows(2.0 + STALE_PERIODS * 0.9)}
    assert (rows["/f/loop1"].state, rows["/f/loop1"].mode) == ("OK", "auto")
    assert (rows["/f/loop2"].state, rows["/f/loop2"].mode) == ("WARN", "manual")
    rows = {row.loop: row for row in table.rows(10.5)}
    assert rows["/f/loop1"].state == "STALE" and "controller_node: no status for 8 s" in rows["/f/loop1"].alarms
    assert [row.loop for row in table.rows(10.5, "MANUAL")] == ["/f/loop2"]
    assert loop_of("/controller_node") == "/" and loop_of("/a/b/plant_node") == "/a/b"


def test_the_form_is_what_the_node_declares():
    descriptors = {"horizon": {"description": "n_p, prediction horizon [samples]", "read_only": False,
                               "integer_range": [(2, 500)], "additional_constraints": ""},
                   "control_mode": {"description": "auto: the law", "read_only": False,
                                    "additional_constraints": "one of ['auto', 'manual', 'hold']"},
                   "move_max": {"description": "Move limit [input unit]", "read_only": False,
                                "additional_constraints": "a list of numbers in [0, 1e+12]"},
                   "outputs": {"description": "r", "read_only": True}}
    values = {"horizon": (INTEGER, 20), "control_mode": (STRING, "auto"), "move_max": (DOUBLE_ARRAY, []),
              "outputs": (INTEGER, 3), "input_unit": (STRING, "m^3/s")}
    form = {f.name: f for f in fields("/controller_node", ["horizon", "control_mode", "move_max", "outputs"],
                                      descriptors, values)}
    assert list(form) == ["horizon", "control_mode", "move_max", "outputs"]
    assert (form["horizon"].unit, form["horizon"].valid, form["horizon"].live) == ("samples", "[2, 500]", True)
    assert form["control_mode"].choices == ("auto", "manual", "hold")
    assert form["move_max"].unit == "m^3/s" and form["move_max"].text == "[]"
    assert not form["outputs"].live
    assert split_unit("Ts, the sampling period [s]") == ("Ts, the sampling period", "s")
    assert choices_of("a number in [0, 1]") == ()


def test_typed_values_are_read_as_ros2_param_set_reads_them():
    assert parse_value("40") == (INTEGER, 40)
    assert parse_value("20.0") == (DOUBLE, 20.0)
    assert parse_value("true") == (BOOL, True)
    assert parse_value("manual") == (STRING, "manual")
    assert parse_value("[4.0e-5, 5.5e-5]") == (DOUBLE_ARRAY, [4.0e-5, 5.5e-5])
    assert parse_value("[1, 2]") == (INTEGER_ARRAY, [1, 2])
    assert parse_value("[1, 2.5]") == (STRING, "[1, 2.5]")  # mixed: ros2param sends the text
    assert parse_value("[") == (STRING, "[")


def test_the_audit_trail_says_who_what_from_what_and_at_which_sample():
    audit = AuditTrail()
    audit.know("/controller_node", {"horizon": 20})
    audit.on_changes_count("/controller_node", 10, 0)
    audit.introspected.add("/controller_node")
    audit.on_request("/controller_node", 1_000, "/ddpc_console")
    audit.on_parameter_event("/controller_node", 1_500, {"horizon": 40})
    audit.on_parameter_event("/controller_node", 5 * WINDOW_NS, {"control_mode": "manual"})  # no request
    assert audit.on_parameter_event("/controller_node", 9_000, {"use_sim_time": True}) is None
    audit.on_changes_count("/controller_node", 11, 1)
    newest, oldest = audit.entries()
    assert (oldest.caller, oldest.values, oldest.sample) == ("/ddpc_console", {"horizon": (20, 40)}, 11)
    assert (newest.caller, newest.sample) == (OWN, None)
    audit.on_changes_count("/controller_node", 12, 2)
    assert audit.entries()[0].sample == 12


def test_a_change_belongs_to_the_newest_request_before_it():
    log = RequestLog()
    log.received(100, "/a")
    log.received(200, "/b")
    assert log.caller_at(150) == "/a" and log.caller_at(250) == "/b" and log.caller_at(50) is None
    assert log.caller_at(200 + 2 * WINDOW_NS) is None
    endpoints = [(b"\x01" * 16, "/", "ddpc_console"), (b"\x02" * 16, "/ops", "operator")]
    assert node_of(b"\x02" * 16, endpoints) == "/ops/operator"
    assert node_of(b"\x03" * 16, endpoints) is None
