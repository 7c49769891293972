"""Faults met by the node logic, its callbacks driven by hand: health resets, fallbacks, watchdog, gaps, checkpoints."""

import numpy as np
import pytest

from ddpc_common import contract, health
from ddpc_common.errors import ParameterError
from ddpc_controller.controller import AdaptiveController, ControllerSettings
from ddpc_controller.controller_node import ControllerNode
from ddpc_estimator.estimator import NetworkEstimator
from ddpc_estimator.estimator_node import EstimatorNode
from ddpc_estimator.kalman import FilterSettings
from ddpc_estimator.network import NetworkDimensions
from tests.nodes.fake_context import probe

DIMS = NetworkDimensions(3, 2, 5, 5)
LEVELS = np.array([0.1, 0.2, 0.15])
LAW = {v: k for k, v in contract.LAW_CODES.items()}
STATUS = {v: k for k, v in contract.STATUS_CODES.items() if k != "ok"}


def _diag(ctx, topic, fields):
    return dict(zip(fields, ctx.last(topic).values))


def test_estimator_resets_on_a_covariance_that_is_not_positive_definite():
    estimator = NetworkEstimator(DIMS, FilterSettings())
    estimator.make_step(LEVELS, None)
    estimator.make_step(LEVELS, np.array([1e-4, 1e-4]))
    healthy = estimator.filter.weights
    estimator.filter.pi[0, 0] = -1.0  # corrupt P
    step = estimator.make_step(LEVELS, np.array([1e-4, 1e-4]))
    assert step.reset_reason == "covariance not positive definite" and not step.updated
    assert estimator.resets == 1
    np.testing.assert_array_equal(estimator.filter.weights, healthy)
    np.testing.assert_array_equal(estimator.filter.pi, 1e10 * np.eye(26))  # back to P0


def test_estimator_resets_on_non_finite_weights():
    estimator = NetworkEstimator(DIMS, FilterSettings())
    estimator.make_step(LEVELS, None)
    estimator.filter._weights[0, 0] = np.nan
    step = estimator.make_step(LEVELS, np.array([1e-4, 1e-4]))
    assert "non-finite" in step.reset_reason and np.all(np.isfinite(step.weights))


def test_controller_holds_when_weights_are_not_finite_or_the_model_has_rank_zero():
    settings = ControllerSettings(law="minls")
    controller = AdaptiveController(DIMS, settings)
    first = controller.make_step(0.0, LEVELS, np.zeros((3, 26)))  # training
    held = controller.make_step(500.0, LEVELS, np.full((3, 26), np.nan))
    assert held.law == "hold" and "not finite" in held.fallback_reason
    np.testing.assert_array_equal(held.flows, first.flows)
    zero = controller.make_step(505.0, LEVELS, np.zeros((3, 26)))  # N = 0: rank 0
    assert zero.law == "hold" and "rank 0" in zero.fallback_reason


def test_pc_falls_back_to_min_ls_then_hold():
    from ddpc_controller.errors import QpError
    from ddpc_controller.tracking_qp import SoftOutputBound

    class Broken:
        exact = False  # the law tries the unconstrained minimiser first

        def solve(self, *_):
            raise QpError("solver exploded")

    settings = ControllerSettings(law="mpc", horizon=5, soft_bounds=(SoftOutputBound(output=2, upper=0.1),))
    controller = AdaptiveController(DIMS, settings)
    controller.law.backend = Broken()
    first = controller.make_step(0.0, LEVELS, np.zeros((3, 26)))  # training
    weights = np.zeros((3, 26))
    weights[:, -1] = [0.0, 0.0, 0.2]  # h3 predicted at 0.2 m > 0.1 m: the bound is active, the QP is needed
    result = controller.make_step(500.0, LEVELS, weights)
    assert result.law == "hold"
    assert "solver exploded" in result.fallback_reason and "rank 0" in result.fallback_reason
    np.testing.assert_array_equal(result.flows, first.flows)


def _controller(**parameters):
    node, ctx = probe(ControllerNode, **parameters)
    return ctx, node


def test_watchdog_holds_then_resumes_when_weights_return():
    ctx, node = _controller(watchdog_samples=2)
    weights = np.zeros((3, 26))
    for k in range(3):  # normal samples
        ctx.deliver(contract.WEIGHTS, k, 5.0 * k, weights)
        ctx.deliver(contract.LEVELS, k, 5.0 * k, LEVELS)
    assert ctx.last("flows").sample == 2
    assert node.status().level == health.OK and node.status().message == "ok"
    ctx.deliver(contract.LEVELS, 3, 15.0, LEVELS)  # estimator silent from here
    ctx.deliver(contract.LEVELS, 4, 20.0, LEVELS)
    assert ctx.last("flows").sample == 2  # still waiting
    ctx.deliver(contract.LEVELS, 5, 25.0, LEVELS)  # 2 samples behind: watchdog
    diag = _diag(ctx, "controller/diagnostics", contract.CONTROLLER_FIELDS)
    assert ctx.last("flows").sample == 5 and LAW[diag["law"]] == "hold" and diag["watchdog"] == 1.0
    status = node.status()  # /diagnostics: the loop runs, degraded
    assert status.level == health.WARN and "watchdog" in status.message and ("watchdog", "1") in status.values
    ctx.deliver(contract.LEVELS, 6, 30.0, LEVELS)  # engaged: acts at once
    assert ctx.last("flows").sample == 6
    ctx.deliver(contract.WEIGHTS, 6, 30.0, weights)  # the estimator is back
    ctx.deliver(contract.LEVELS, 7, 35.0, LEVELS)
    assert ctx.last("flows").sample == 6  # waits for weights_7 again
    ctx.deliver(contract.WEIGHTS, 7, 35.0, weights)
    diag = _diag(ctx, "controller/diagnostics", contract.CONTROLLER_FIELDS)
    assert ctx.last("flows").sample == 7 and diag["watchdog"] == 0.0 and LAW[diag["law"]] == "training"
    assert node.status().level == health.OK and node.status().name == "/fake"


def test_watchdog_shuts_the_pumps_near_h_max():
    ctx, node = _controller(watchdog_samples=1, pumps_off_level=0.5)
    ctx.deliver(contract.WEIGHTS, 0, 0.0, np.zeros((3, 26)))
    ctx.deliver(contract.LEVELS, 0, 0.0, LEVELS)
    ctx.deliver(contract.LEVELS, 1, 5.0, np.array([0.58, 0.2, 0.3]))
    ctx.deliver(contract.LEVELS, 2, 10.0, np.array([0.58, 0.2, 0.3]))
    diag = _diag(ctx, "controller/diagnostics", contract.CONTROLLER_FIELDS)
    assert LAW[diag["law"]] == "pumps_off"
    np.testing.assert_array_equal(ctx.last("flows").values, [0.0, 0.0])


def test_controller_warms_up_after_starting_in_the_middle_of_a_run():
    ctx, node = _controller()
    ctx.deliver(contract.PLANT_DIAGNOSTICS, 99, 495.0, [3e-5, 4e-5] + [0.0] * (len(contract.plant_fields(3, 2)) - 2))
    for k in range(100, 106):
        ctx.deliver(contract.WEIGHTS, k, 5.0 * k, np.zeros((3, 26)))
        ctx.deliver(contract.LEVELS, k, 5.0 * k, LEVELS)
        diag = _diag(ctx, "controller/diagnostics", contract.CONTROLLER_FIELDS)
        if k < 105:
            assert STATUS[diag["status"]] == "warming_up"
            np.testing.assert_allclose(ctx.last("flows").values, [3e-5, 4e-5])  # what the plant applied
    assert STATUS.get(diag["status"]) != "warming_up"  # sample 105: the law again


def test_estimator_resyncs_after_a_gap_in_realtime():
    node, ctx = probe(EstimatorNode, mode="realtime")
    ctx.deliver(contract.LEVELS, 0, 0.0, LEVELS)
    ctx.deliver(contract.FLOWS, 0, 0.0, [1e-4, 1e-4])
    ctx.deliver(contract.LEVELS, 1, 5.0, LEVELS)
    ctx.deliver(contract.LEVELS, 40, 200.0, LEVELS)  # samples 2..39 missed
    assert ctx.last("weights").sample == 40
    diag = _diag(ctx, "estimator/diagnostics", contract.estimator_fields(3))
    assert diag["updated"] == 0.0 and diag["warming_up"] == 5.0
    for k in range(41, 47):
        ctx.deliver(contract.FLOWS, k - 1, 5.0 * (k - 1), [1e-4, 1e-4])
        ctx.deliver(contract.LEVELS, k, 5.0 * k, LEVELS)
    assert _diag(ctx, "estimator/diagnostics", contract.estimator_fields(3))["updated"] == 1.0
    assert node.next_sample == 47


@pytest.mark.parametrize("implementation", ["fast", "full"])
def test_estimator_checkpoint_resumes_the_learned_weights(tmp_path, implementation):
    path = str(tmp_path / "estimator.npz")
    node, ctx = probe(EstimatorNode, checkpoint=path, mode="realtime", filter=implementation)
    rng = np.random.default_rng(0)
    for k in range(20):
        if k:
            ctx.deliver(contract.FLOWS, k - 1, 5.0 * (k - 1), rng.uniform(0, 1e-4, 2))
        ctx.deliver(contract.LEVELS, k, 5.0 * k, rng.uniform(0, 0.3, 3))
    learned = node.estimator.filter.weights
    covariance = node.estimator.filter.covariance
    resumed, again = probe(EstimatorNode, checkpoint=path, mode="realtime", filter=implementation)  # a restart after SIGKILL
    np.testing.assert_array_equal(resumed.estimator.filter.weights, learned)
    np.testing.assert_array_equal(resumed.estimator.filter.covariance, covariance)
    assert resumed.next_sample == 20
    again.deliver(contract.LEVELS, 31, 155.0, LEVELS)
    np.testing.assert_array_equal(again.last("weights").values, learned)


def test_a_checkpoint_of_the_other_filter_or_a_broken_file_is_a_parameter_error(tmp_path):
    path = str(tmp_path / "estimator.npz")
    _, ctx = probe(EstimatorNode, checkpoint=path)
    ctx.deliver(contract.LEVELS, 0, 0.0, LEVELS)  # checkpoint_every = 1: written
    with pytest.raises(ParameterError, match="checkpoint holds 'pi' covariance.*needs 'covariance'"):
        probe(EstimatorNode, checkpoint=path, filter="full")
    with pytest.raises(ParameterError, match=r"weights have shape \(3, 26\), expected X of shape \(3, 23\)"):
        probe(EstimatorNode, checkpoint=path, output_lags=4)
    (tmp_path / "broken.npz").write_bytes(b"not a checkpoint")
    with pytest.raises(ParameterError, match="cannot be read"):
        probe(EstimatorNode, checkpoint=str(tmp_path / "broken.npz"))


def test_the_health_limit_is_on_trace_p_for_both_filters():
    """trace(P) = r trace(Pi): the fast filter is held to the same limit as the full one."""
    for implementation in ("fast", "full"):
        estimator = NetworkEstimator(DIMS, FilterSettings(), implementation, max_covariance_trace=3 * 26 * 1e10)
        estimator.make_step(LEVELS, None)
        step = estimator.make_step(LEVELS, np.array([1e-4, 1e-4]))  # trace P just below 3 * 26 * (1e10 + alpha)
        assert step.reset_reason == "", implementation
        limit = 0.5 * estimator.filter.covariance_trace
        tight = NetworkEstimator(DIMS, FilterSettings(), implementation, max_covariance_trace=limit)
        tight.make_step(LEVELS, None)
        assert "covariance trace" in tight.make_step(LEVELS, np.array([1e-4, 1e-4])).reset_reason, implementation


def test_realtime_plant_refuses_stale_and_future_flows():
    from ddpc_plant.plant_node import PlantNode

    node, ctx = probe(PlantNode, mode="realtime", wait_for_subscribers=0, start_delay=0.0)
    tick = ctx.timers[0][1]
    tick()  # start: levels_0
    for _ in range(3):
        tick()  # samples 1..3 with zero flows
    ctx.deliver(contract.FLOWS, 3, 15.0, [5e-5, 5e-5])
    ctx.deliver(contract.FLOWS, 1, 5.0, [1e-4, 1e-4])  # older than what is held
    ctx.deliver(contract.FLOWS, 9, 45.0, [1e-4, 1e-4])  # from the future
    assert node.rejected["stale"] == 1 and node.rejected["sample"] == 1
    tick()
    np.testing.assert_allclose(ctx.last("plant/diagnostics").values[:2], [5e-5, 5e-5])


def test_health_goes_out_every_period_at_once_on_a_change_and_says_what_a_waiting_node_waits_for(monkeypatch):
    from ddpc_common import node_base

    clock = [1000.0]
    monkeypatch.setattr(node_base.time, "monotonic", lambda: clock[0])
    ctx, node = _controller(watchdog_samples=2, health_period=1.0)
    period, publish = next((p, c) for p, c in ctx.timers if c == node.publish_health)
    assert period == pytest.approx(1.0)  # as diagnostic_updater: a status every period, whatever happens
    publish()
    assert [(s.level, s.message) for s, _ in ctx.health] == [(health.OK, "ok")]
    clock[0] += 30.0  # no plant: the status says so, also before the first sample
    publish()
    assert ctx.health[-1][0].level == health.WARN
    assert ctx.health[-1][0].message == "no levels for 30 s (since it started)"
    weights = np.zeros((3, 26))
    for k in range(5):  # the first sample brings the level back to OK: published at once, the others not
        ctx.deliver(contract.WEIGHTS, k, 5.0 * k, weights)
        ctx.deliver(contract.LEVELS, k, 5.0 * k, LEVELS)
    assert [s.level for s, _ in ctx.health] == [health.OK, health.WARN, health.OK]
    for k in (5, 6, 7):  # the estimator goes silent: the watchdog's WARN goes out at once
        ctx.deliver(contract.LEVELS, k, 5.0 * k, LEVELS)
    assert [s.level for s, _ in ctx.health] == [health.OK, health.WARN, health.OK, health.WARN]
    assert "watchdog" in ctx.health[-1][0].message
    ctx.deliver(contract.LEVELS, 8, 40.0, LEVELS)
    clock[0] += 12.0  # then the levels stop too
    publish()
    assert ctx.health[-1][0].message.endswith("no levels for 12 s (since its last sample)")
    quiet, node = _controller(health_period=0.0)
    assert node.publish_health not in [c for _, c in quiet.timers]  # no /diagnostics timer at all
