"""A fleet's count of its loops, kept in the processes that run them (no middleware here).

A fleet watched each loop with a DDS reader per loop and diagnostics topic in its own process: four
readers a loop, which at 1000 loops multiplied the loops' own CPU per loop-sample by eight (README, "Fleet,
the floor"). Instead each container counts what its nodes publish on their diagnostics topics as they
publish it (:class:`Tally`, fed by ``DdpcNode.tap``) and sends the records of the last second on one topic
of its own; the fleet adds them up per loop (:meth:`LoopStats.count`).

A record is RECORD doubles: the node's position among the container's nodes (its command line order), its
kind (PLANT, ESTIMATOR, CONTROLLER), the sample, and two figures of the sample's diagnostics:

- plant: ``flows_age``, ``latency`` (contract.PLANT_TIMING_FIELDS);
- estimator: ``resets``, 0;
- controller: ``fallback``, ``watchdog``.
"""

from __future__ import annotations

import array
from dataclasses import dataclass, field

import numpy as np

from ddpc_common import contract

PLANT, ESTIMATOR, CONTROLLER = 0, 1, 2
RECORD = 5  # doubles a record: position, kind, sample, first figure, second figure
FIELDS = ("position", "kind", "sample", "first", "second")

_TAIL = len(contract.REJECT_FIELDS)  # the diagnostics payloads end with the reject counts
# offsets from the end of a payload: the plant's and the estimator's fields before the tail depend on r and m
_PLANT_AGE = -(_TAIL + len(contract.PLANT_TIMING_FIELDS)) + contract.PLANT_TIMING_FIELDS.index("flows_age")
_PLANT_LATENCY = _PLANT_AGE + 1
_ESTIMATOR_TAIL = contract.estimator_fields(0)
_ESTIMATOR_RESETS = _ESTIMATOR_TAIL.index("resets") - len(_ESTIMATOR_TAIL)
_FALLBACK = contract.CONTROLLER_FIELDS.index("fallback")
_WATCHDOG = contract.CONTROLLER_FIELDS.index("watchdog")

# the diagnostics topic of each kind, and the two figures of a record from its payload
TOPICS = {PLANT: contract.PLANT_DIAGNOSTICS.name, ESTIMATOR: contract.ESTIMATOR_DIAGNOSTICS.name,
          CONTROLLER: contract.CONTROLLER_DIAGNOSTICS.name}
_FIGURES = {PLANT: lambda v: (v[_PLANT_AGE], v[_PLANT_LATENCY]),
            ESTIMATOR: lambda v: (v[_ESTIMATOR_RESETS], 0.0),
            CONTROLLER: lambda v: (v[_FALLBACK], v[_WATCHDOG])}


_KINDS = (PLANT, ESTIMATOR, CONTROLLER)


class Tally:
    """The records of a container's nodes since the last :meth:`take`."""

    def __init__(self):
        self._records = array.array("d")

    def recorder(self, position: int, kind: int):
        """``record(sample, time_s, values)`` for the diagnostics the node at ``position`` (of ``kind``) publishes."""
        if kind not in _FIGURES:
            raise ValueError(f"tally kind {kind!r} is invalid: valid is one of {list(_KINDS)}")
        figures = _FIGURES[kind]

        def record(sample: int, _time_s: float, values) -> None:
            self._records.extend((position, kind, sample, *figures(values)))

        return record

    def take(self) -> array.array:
        """The records since the last call (flat, RECORD doubles each), and forget them."""
        records, self._records = self._records, array.array("d")
        return records


def records(data, nodes: int, samples: int) -> np.ndarray:
    """(k, RECORD) array of a tally message's data from a container of ``nodes`` nodes in a run of ``samples``
    samples; ValueError naming what is wrong unless it is whole records, finite, each of a node there
    (position), of a known kind, and of a sample 0..samples."""
    values = np.asarray(data, dtype=float)
    if values.size % RECORD:
        raise ValueError(f"tally of {values.size} values is invalid: valid is a multiple of {RECORD} "
                         f"({', '.join(FIELDS)} per record)")
    rows = values.reshape(-1, RECORD)
    if not np.isfinite(rows).all():
        raise ValueError("tally with a value that is not finite is invalid: valid are finite numbers")
    positions, kinds = rows[:, 0], rows[:, 1]
    if ((positions < 0) | (positions >= nodes) | (positions != np.round(positions))).any():
        raise ValueError(f"tally position {positions.min():g}..{positions.max():g} is invalid: valid is a node "
                         f"index 0..{nodes - 1}")
    if not np.isin(kinds, _KINDS).all():
        raise ValueError(f"tally kinds {sorted(set(kinds.tolist()))} are invalid: valid are {list(_KINDS)}")
    numbers = rows[:, 2]
    if ((numbers < 0) | (numbers > samples) | (numbers != np.round(numbers))).any():
        raise ValueError(f"tally sample {numbers.min():g}..{numbers.max():g} is invalid: valid is a sample "
                         f"0..{samples}")
    return rows


@dataclass
class LoopStats:
    """What the fleet counted of one loop."""

    namespace: str
    samples: int = 0  # samples the plant stepped, counted once each
    unseen: list = field(default_factory=list)  # samples with no plant record yet, found by a later one
    late: int = 0  # samples stepped with flows of an earlier sample
    late_samples: list = field(default_factory=list)  # which
    latencies: list = field(default_factory=list)  # s, levels_k -> flows_k at the plant
    fallbacks: int = 0  # controller samples that fell back (MPC -> min-LS) or held
    watchdog: int = 0  # controller samples in its watchdog (weights too old)
    watchdog_samples: list = field(default_factory=list)  # which
    resets: int = 0  # estimator resets (latest count)
    repeated: int = 0  # records of a sample already counted (a tally sent again after its link came back)
    failed: str = ""
    e2: float | None = None  # recorded loops only
    next_sample: int = 0  # the plant sample expected next
    next_controller_sample: int = 0  # the controller sample expected next

    @property
    def p99_latency(self) -> float:
        return float(np.percentile(self.latencies, 99)) if self.latencies else float("nan")

    def count(self, kind: int, sample: int, first: float, second: float) -> None:
        """Add one record of this loop (the module docstring says what ``first`` and ``second`` are)."""
        if kind == PLANT:
            if sample >= self.next_sample:  # the plant steps every sample: any skipped did not come (yet)
                self.unseen.extend(range(self.next_sample, sample))
                self.next_sample = sample + 1
            elif sample in self.unseen:
                self.unseen.remove(sample)
            else:
                self.repeated += 1
                return
            self.samples += 1
            if first >= 1:
                self.late += 1
                self.late_samples.append(sample)
            if second >= 0:
                self.latencies.append(float(second))
        elif kind == ESTIMATOR:
            self.resets = int(first)
        elif kind == CONTROLLER:
            if sample < self.next_controller_sample:  # a controller's samples come in order, each once
                self.repeated += 1
                return
            self.next_controller_sample = sample + 1
            self.fallbacks += int(first > 0)
            if second > 0:
                self.watchdog += 1
                self.watchdog_samples.append(sample)
        else:
            raise ValueError(f"tally kind {kind!r} is invalid: valid is one of {list(_KINDS)}")
