"""The topic contract (docs/interfaces.md) as code, free of any middleware.

Every topic carries ``std_msgs/msg/Float64MultiArray``. ``layout.data_offset``
is 2: ``data[0]`` is the sample index k, ``data[1]`` the sample time t_k in s;
the payload follows, described by ``layout.dim`` (row-major, labelled).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .errors import ContractError

HEADER = 2  # data_offset: [sample index, sample time]
MAX_SAMPLE = 2**53  # sample indices are exact in a float64 up to here


@dataclass(frozen=True)
class TopicSpec:
    """A topic: relative name, dimension labels, sizes (None: set by parameters), unit, valid range."""

    name: str
    labels: tuple[str, ...]
    unit: str
    minimum: float = -math.inf
    maximum: float = math.inf
    sizes: tuple[int | None, ...] | None = None


@dataclass
class ArrayMessage:
    """The middleware-free form of one Float64MultiArray message."""

    sample: int
    time: float  # s
    values: np.ndarray  # payload, shape given by the dims
    labels: tuple[str, ...]


# Kinds of rejected message; every diagnostics payload ends with one count per kind.
# causality: flows (or weights) sent before the levels of their sample; intruder: from a writer this node does
# not expect (writers.py); conflict: a second, different message for a sample already received.
REJECT_KINDS = ("layout", "shape", "non_finite", "range", "sample", "duplicate", "stale", "causality", "intruder",
                "conflict")
# the tail of every diagnostics payload: one running count per reject kind, then the writers discovered on this
# node's subscriptions that it does not expect
REJECT_FIELDS = tuple(f"rejected_{kind}" for kind in REJECT_KINDS) + ("unexpected_writers",)

# Field order of the diagnostics payloads (cached: the nodes name their fields at every sample)
@functools.cache
def plant_fields(outputs: int, inputs: int) -> tuple[str, ...]:
    """plant/diagnostics of a simulated plant with r = ``outputs`` levels and m = ``inputs`` flows."""
    return (tuple(f"applied_{i + 1}" for i in range(inputs)) + ("flows_saturated",)
            + tuple(f"overflow_{i + 1}" for i in range(outputs)) + tuple(f"empty_{i + 1}" for i in range(outputs))
            + PLANT_TIMING_FIELDS + REJECT_FIELDS)


# flows_age: samples between the flows applied over [t_k, t_k+1) and sample k (0 on time, >= 1 held late flows,
# -1 none yet); latency: s from writing levels_k to receiving flows_k (-1: not received before the step)
PLANT_TIMING_FIELDS = ("flows_age", "latency")



@functools.cache
def estimator_fields(outputs: int) -> tuple[str, ...]:
    """estimator/diagnostics for r = ``outputs``: one innovation per output, then the fixed fields."""
    return tuple(f"innovation_{i + 1}" for i in range(outputs)) + ("covariance_trace", "updated", "resets",
                                                                   "warming_up", "changes") + REJECT_FIELDS


# Diagnostics fields read off the wall clock (s): two runs of one scenario differ in these and only these
WALL_CLOCK_FIELDS = ("latency", "solve_time")
# changes: live parameter changes applied so far (issue 17): the sample where it steps is where one took effect
CONTROLLER_FIELDS = ("law", "status", "rank", "iterations", "solve_time", "slack", "saturated", "fallback",
                     "watchdog", "changes") + REJECT_FIELDS
# Sizes None: set by the receiving node's parameters (outputs r, inputs m, controlled outputs l, lags)
LEVELS = TopicSpec("levels", ("tank",), "m", 0.0, 10.0)  # r measured outputs
FLOWS = TopicSpec("flows", ("pump",), "m^3/s", 0.0, 1.0)  # m inputs
WEIGHTS = TopicSpec("weights", ("output", "regressor"), "1")  # r x n, n = r n_y + m n_u + 1
REFERENCE = TopicSpec("reference", ("controlled_output",), "m")  # l references in force
SETPOINT = TopicSpec("setpoint", ("controlled_output",), "m")  # l values, holding from sample data[0]
PLANT_DIAGNOSTICS = TopicSpec("plant/diagnostics", ("field",), "mixed")  # plant_fields(r, m)
ESTIMATOR_DIAGNOSTICS = TopicSpec("estimator/diagnostics", ("field",), "mixed")  # estimator_fields(r)
CONTROLLER_DIAGNOSTICS = TopicSpec("controller/diagnostics", ("field",), "mixed", sizes=(len(CONTROLLER_FIELDS),))
ALL_TOPICS = (LEVELS, FLOWS, WEIGHTS, REFERENCE, PLANT_DIAGNOSTICS, ESTIMATOR_DIAGNOSTICS, CONTROLLER_DIAGNOSTICS,
              SETPOINT)
OPTIONAL_TOPICS = (SETPOINT,)  # a run needs no publisher on these
LAW_CODES = {"training": 0, "minls": 1, "mpc": 2, "hold": 3, "pumps_off": 4, "manual": 5}
STATUS_CODES = {"ok": 0, "solved": 0, "unconstrained": 1, "rank_deficient": 2, "fallback": 3, "hold": 4,
                "watchdog": 5, "warming_up": 6, "conflict": 7, "manual": 8}


def full_topic(namespace: str, topic: str) -> str:
    """The fully qualified ROS name ``/<namespace>/<topic>`` of a relative topic name."""
    namespace = namespace.strip("/")
    return f"/{namespace}/{topic}" if namespace else f"/{topic}"


def encode(spec: TopicSpec, sample: int, time: float, values) -> tuple[list[tuple[str, int, int]], int, list[float]]:
    """(dims as (label, size, stride), data_offset, data) for a Float64MultiArray."""
    values = np.asarray(values, dtype=float)
    if values.ndim != len(spec.labels):
        raise ContractError("shape", f"{spec.name}: payload has {values.ndim} dimensions, contract has {spec.labels}")
    dims = []
    stride = int(values.size)
    for label, size in zip(spec.labels, values.shape):
        dims.append((label, int(size), stride))
        stride = stride // size if size else 0
    return dims, HEADER, [float(sample), float(time), *values.reshape(-1).tolist()]


def unpack(message) -> tuple[list[tuple[str, int, int]], int, object]:
    """(dims, data_offset, data) of a ``std_msgs/Float64MultiArray`` (rclpy's message, or a bag reader's): what
    :func:`decode` takes."""
    return [(d.label, d.size, d.stride) for d in message.layout.dim], message.layout.data_offset, message.data


def decode(spec: TopicSpec, dims, data_offset: int, data, shape: tuple[int, ...] | None = None) -> ArrayMessage:
    """Validate a received message against ``spec`` (and the expected ``shape``) and unpack it.

    Raises :class:`ContractError` with ``kind`` one of: layout, shape, non_finite, range, sample.
    """
    labels = tuple(str(d[0]) for d in dims)
    sizes = tuple(int(d[1]) for d in dims)
    if labels != spec.labels:
        raise ContractError("layout", f"{spec.name}: dimension labels {labels} != contract {spec.labels}")
    if data_offset != HEADER:
        raise ContractError("layout", f"{spec.name}: data_offset {data_offset} != {HEADER}")
    if shape is not None and sizes != tuple(shape):
        raise ContractError("shape", f"{spec.name}: the publisher sends sizes {sizes}, this node is configured "
                                     f"for {tuple(shape)} (parameters outputs, inputs, output_lags, input_lags, "
                                     "selection): configure both sides alike")
    if spec.sizes is not None and any(want is not None and got != want for got, want in zip(sizes, spec.sizes)):
        raise ContractError("shape", f"{spec.name}: sizes {sizes} != contract {spec.sizes}")
    expected_len = HEADER + math.prod(sizes)
    if len(data) != expected_len:
        raise ContractError("shape", f"{spec.name}: {len(data)} data values, layout needs {expected_len}")
    array = np.asarray(data, dtype=float)
    if not np.isfinite(array).all():
        raise ContractError("non_finite", f"{spec.name}: NaN or Inf in the message")
    sample, time = float(array[0]), float(array[1])
    if sample < 0 or sample != math.floor(sample) or sample > MAX_SAMPLE or time < 0:
        raise ContractError("sample", f"{spec.name}: sample index {sample} / time {time} invalid")
    values = array[HEADER:].reshape(sizes)
    bounded = spec.minimum > -math.inf or spec.maximum < math.inf  # most topics have no range to check
    if bounded and values.size and (values.min() < spec.minimum or values.max() > spec.maximum):
        raise ContractError("range", f"{spec.name}: values outside [{spec.minimum}, {spec.maximum}] {spec.unit}")
    return ArrayMessage(int(sample), time, values, labels)
