"""Parameters that several nodes take, declared once here (name, default, meaning, range, unit).

The estimator and the controller must agree on the network's sizes, every
node on the sample time and timing; each node's PARAMETERS list takes these
objects instead of declaring its own copy. ``signal_topics`` gives the levels
and flows topic specs with the configured labels, units and ranges, so a
user's plant in other units (K, bar, %) passes the same checks.
"""

from __future__ import annotations

import dataclasses

from . import contract
from .errors import ParameterError
from .parameters import ParameterSpec

SAMPLE_TIME = ParameterSpec("sample_time", 5.0, "Ts, the sampling period", 1e-3, 3600.0, unit="s")
MODE = ParameterSpec("mode", "lockstep", "Timing: lockstep (each sample completes before the next) or realtime",
                     choices=("lockstep", "realtime"))
SAMPLES = ParameterSpec("samples", 0, "Stop after this many samples (0: run until stopped)", 0, 2**31)
HEALTH_PERIOD = ParameterSpec(
    "health_period", 1.0, "The node's status goes to /diagnostics every this many seconds, also while it waits "
    "(then saying for what, and since when), and at once when its level changes (0: never)", 0.0, 3600.0, unit="s")
OPERATIONS = ParameterSpec(
    "operations", "", "A scenario's timed operator actions for this node, JSON: [{\"at\": s, \"set\": {name: "
    "value}}] ('' : none), applied at the first sample at or after each time (README, \"Operating the loop\")")
LIVE = [OPERATIONS]  # every node that has live settings declares these
MAX_AHEAD = ParameterSpec("max_ahead", 1000, "Reject samples more than this ahead of the one expected", 1, 10**9)

OUTPUTS = ParameterSpec("outputs", 3, "r, measured outputs on the levels topic (the paper: 3 tanks)", 1, 1000)
INPUTS = ParameterSpec("inputs", 2, "m, inputs on the flows topic (the paper: 2 pumps)", 1, 1000)
OUTPUT_LAGS = ParameterSpec("output_lags", 5, "n_y, past outputs in the regressor (eq. 5)", 1, 100)
INPUT_LAGS = ParameterSpec("input_lags", 5, "n_u, past inputs in the regressor (eq. 5)", 1, 100)
NETWORK = [OUTPUTS, INPUTS, OUTPUT_LAGS, INPUT_LAGS]  # estimator and controller must agree on these
CLOCK_TOLERANCE = ParameterSpec(
    "clock_tolerance", 0.0, "Causality: a message of sample k written more than this before the levels of k were "
    "written is refused (raise it for hosts whose clocks differ)", 0.0, 3600.0, unit="s")

SIGNALS = [
    ParameterSpec("output_label", contract.LEVELS.labels[0], "layout.dim[0].label of the levels messages"),
    ParameterSpec("output_unit", contract.LEVELS.unit, "Unit of the measured outputs (for messages and logs)"),
    ParameterSpec("output_range", [contract.LEVELS.minimum, contract.LEVELS.maximum],
                  "[min, max] a measured output may take; outside it a levels message is rejected"),
    ParameterSpec("input_label", contract.FLOWS.labels[0], "layout.dim[0].label of the flows messages"),
    ParameterSpec("input_unit", contract.FLOWS.unit, "Unit of the inputs (for messages and logs)"),
    ParameterSpec("input_range", [contract.FLOWS.minimum, contract.FLOWS.maximum],
                  "[min, max] an input may take; outside it a flows message is rejected"),
]


def _topic(spec: contract.TopicSpec, values: dict, side: str) -> contract.TopicSpec:
    span = values[f"{side}_range"]
    if len(span) != 2 or not span[0] < span[1]:
        raise ParameterError(f"parameter '{side}_range' = {span} is invalid: valid is [min, max] with min < max")
    label = values[f"{side}_label"]
    if not label:
        raise ParameterError(f"parameter '{side}_label' is empty: valid is a non-empty label")
    return dataclasses.replace(spec, labels=(label,), unit=values[f"{side}_unit"], minimum=span[0], maximum=span[1])


def signal_topics(values: dict) -> tuple[contract.TopicSpec, contract.TopicSpec]:
    """(levels, flows) topic specs with the node's configured labels, units and ranges."""
    return _topic(contract.LEVELS, values, "output"), _topic(contract.FLOWS, values, "input")
