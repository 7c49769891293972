"""The excitation study of the README (``ddpc.py excitation``): what a decorrelated training does to the QP."""

import pytest

from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.results.excitation import study


def test_a_prbs_training_conditions_the_first_qp_where_eq_41_does_not():
    paper = study("cosine, Q1 = Q2 (eq. 41, the paper)")
    prbs = study("PRBS, hold 10 s, offset 4.3e-5 m³/s (the mean flow of eq. 41)")
    # the paper's case is Table 2's MPC n_p = 20 row with OSQP (for its iteration counts)
    assert paper["e2"] == pytest.approx(simulate(scenario_for("mpc", 20, qp_backend="osqp"))[1].e2, rel=1e-12)
    assert paper["condition_first"] > 1e5 and prbs["condition_first"] < 1e3
    assert prbs["osqp_iterations_max"] < paper["osqp_iterations_max"]
    assert prbs["e2"] < paper["e2"]
