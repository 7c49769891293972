"""The node stack over DDS reproduces the in-process core, in one process and in three."""

import pytest

from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.metrics import compute_metrics
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.stack.in_process import run_stack_in_process

from .stack import fresh_namespace, run_processes


def _assert_same(live, core):
    for name in ("u2", "e2", "h3_max", "h3_violation"):
        assert getattr(live, name) == pytest.approx(getattr(core, name), rel=1e-12, abs=1e-300), name
    assert live.samples == core.samples


@pytest.mark.parametrize("law, constrained", [("minls", False), ("mpc", False), ("mpc", True)])
def test_three_nodes_in_one_process_match_the_core(law, constrained):
    scenario = scenario_for(law, 20, constrained)
    collector = run_stack_in_process(scenario, fresh_namespace())
    assert collector.complete()
    trajectory = collector.trajectory()
    _, core = simulate(scenario)
    _assert_same(compute_metrics(trajectory, scenario), core)
    assert collector.rejected_total == 0


def test_three_processes_match_the_core():
    scenario = scenario_for("mpc", 20)
    collector, codes, outputs = run_processes(scenario)
    assert collector.complete(), (collector.store.missing(), outputs)
    assert codes == [0, 0, 0], outputs
    _, core = simulate(scenario)
    _assert_same(compute_metrics(collector.trajectory(), scenario), core)


def test_realtime_mode_samples_on_the_plant_timer_and_tracks():
    import dataclasses

    scenario = dataclasses.replace(scenario_for("minls"), duration=100.0)  # 41 samples
    # the pace itself (one sample per Ts / rate timer tick) is tested without a clock in test_node_logic.py
    collector = run_stack_in_process(scenario, fresh_namespace(), mode="realtime", rate=100.0)  # Ts / rate = 0.05 s
    assert collector.complete()
    trajectory = collector.trajectory()
    _, core = simulate(scenario)
    live = compute_metrics(trajectory, scenario)
    assert live.samples == core.samples
    assert live.e2 < 2 * core.e2  # late flows are held, so the run may differ a little, but it tracks


@pytest.mark.parametrize("config", ["quadruple_tank_mp", "quadruple_tank_nmp"])
def test_the_quadruple_tank_runs_from_its_scenario_file_and_matches_the_core(config):
    from pathlib import Path

    from ddpc_experiment.loop.scenario_file import load_scenario

    scenario = load_scenario(str(Path(__file__).resolve().parents[2] / "scenarios" / f"{config}.yaml"))
    assert scenario.dims.outputs == 4 and len(scenario.initial_levels) == 4
    collector = run_stack_in_process(scenario, fresh_namespace())
    assert collector.complete() and collector.store.levels.shape == (scenario.samples + 1, 4)
    _, core = simulate(scenario)
    _assert_same(compute_metrics(collector.trajectory(), scenario), core)


def test_scenario_events_are_applied_by_the_plant_node_as_in_process():
    """Noise, a valve change, a leak, a sensor bias and a sticking pump (README, "Scenario events"): the plant
    node applies them, and the live run equals the in-process one."""
    import dataclasses

    from ddpc_experiment.loop.scenario_file import scenario_from_dict, scenario_to_dict
    from ddpc_plant.events import events_from_dicts

    events = events_from_dicts([
        {"kind": "noise", "at": 200.0, "sigma": [1e-3, 1e-3, 1e-3], "seed": 7},  # (empty tanks would read < 0)
        {"kind": "parameter", "at": 800.0, "name": "gamma_1", "factor": 0.7},
        {"kind": "leak", "at": 1000.0, "tank": 2, "area": 5e-6},
        {"kind": "bias", "at": 600.0, "offset": [0.0, 0.005, 0.0]},
        {"kind": "stuck", "at": 1200.0, "until": 1300.0, "input": 0},
    ])
    scenario = dataclasses.replace(scenario_for("mpc", 20), events=events)
    assert scenario_from_dict(scenario_to_dict(scenario)).events == events  # what the bag's scenario record holds
    collector = run_stack_in_process(scenario, fresh_namespace())
    assert collector.complete() and collector.rejected_total == 0
    _, core = simulate(scenario)
    _assert_same(compute_metrics(collector.trajectory(), scenario), core)
    _, nominal = simulate(scenario_for("mpc", 20))
    assert abs(core.e2 - nominal.e2) > 0.01 * nominal.e2  # the events did something (metrics of what was measured)
