"""Scenario events a plant goes through: measurement noise, sensor bias, a valve that changes, a leak, an
actuator that sticks (issue 11, "robustness").

:class:`PlantEvents` wraps any plant with ``levels``, ``parameters`` (a dataclass) and
``make_step(flows)``; the plant node and the in-process loop both call
``make_step(time, flows)`` and ``measure(time)``, so they go through the same events.
Times are the sample times t_k in s, as the nodes stamp them.

- ``noise``: y_measured = y + N(0, sigma_i^2) per output, seeded (the state is not touched);
- ``bias``: y_measured = y + offset_i from ``at`` on;
- ``parameter``: ``name`` of the plant's parameters times ``factor`` from ``at`` on (e.g. gamma_1 x 0.7);
- ``leak``: from ``at`` on, tank ``tank`` also drains through an orifice of ``area`` m^2,
  dh = -Ts area sqrt(2 g h) / A_tank after each sample (operator splitting);
- ``stuck``: input ``input`` keeps the value it had at ``at`` until ``until`` (s; inf: to the end).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from .errors import PlantParameterError

KINDS = ("noise", "bias", "parameter", "leak", "stuck")


@dataclass(frozen=True)
class PlantEvent:
    kind: str
    at: float = 0.0  # s
    until: float = math.inf  # s (stuck only)
    sigma: tuple[float, ...] = ()  # noise: per output, output unit
    seed: int = 0  # noise
    offset: tuple[float, ...] = ()  # bias: per output, output unit
    name: str = ""  # parameter
    factor: float = 1.0  # parameter
    tank: int = 0  # leak
    area: float = 0.0  # leak, m^2
    input: int = 0  # stuck

    def check(self, outputs: int, inputs: int, parameters) -> None:
        """Raise PlantParameterError unless the event fits a plant of r = ``outputs`` levels, m = ``inputs`` flows
        and ``parameters`` (its kind, time, indices and values)."""
        where = f"event {self.kind!r}"
        if self.kind not in KINDS:
            raise PlantParameterError(f"event kind {self.kind!r} is invalid: valid is one of {list(KINDS)}")
        if not (math.isfinite(self.at) and self.at >= 0 and self.until > self.at):
            raise PlantParameterError(f"{where}: at={self.at}, until={self.until} are invalid: valid is "
                                      "0 <= at < until")
        if self.kind in ("noise", "bias"):
            values = self.sigma if self.kind == "noise" else self.offset
            if len(values) != outputs or not all(math.isfinite(v) for v in values) or \
                    (self.kind == "noise" and any(v < 0 for v in values)):
                raise PlantParameterError(f"{where}: needs {outputs} finite values, one per output"
                                          f"{' (>= 0)' if self.kind == 'noise' else ''}; got {list(values)}")
        if self.kind == "parameter":
            names = [f.name for f in dataclasses.fields(parameters)]
            if self.name not in names or not isinstance(getattr(parameters, self.name), (int, float)):
                numeric = [n for n in names if isinstance(getattr(parameters, n), float)]
                raise PlantParameterError(f"{where}: name={self.name!r} is invalid: valid is one of {numeric}")
            if not (math.isfinite(self.factor) and self.factor > 0):
                raise PlantParameterError(f"{where}: factor={self.factor} is invalid: valid is a finite value > 0")
        if self.kind == "leak" and not (0 <= self.tank < outputs and math.isfinite(self.area) and self.area > 0):
            raise PlantParameterError(f"{where}: tank={self.tank}, area={self.area} are invalid: valid is a tank "
                                      f"0..{outputs - 1} and an area > 0 m^2")
        if self.kind == "stuck" and not 0 <= self.input < inputs:
            raise PlantParameterError(f"{where}: input={self.input} is invalid: valid range 0..{inputs - 1}")


def _tank_area(parameters, tank: int) -> float:
    areas = getattr(parameters, "tank_areas", None)
    return float(areas[tank]) if areas is not None else float(parameters.tank_area)


@dataclass
class PlantEvents:
    """``make_step(time, flows)`` and ``measure(time)`` around ``plant`` with ``events`` applied."""

    plant: object
    events: tuple[PlantEvent, ...] = ()
    inputs: int = 2
    _stuck: dict = field(default_factory=dict)
    _changed: set = field(default_factory=set)

    def __post_init__(self) -> None:
        outputs = np.asarray(self.plant.levels).size
        for event in self.events:
            event.check(outputs, self.inputs, self.plant.parameters)
        self._base = self.plant.parameters
        self._noise = [(event, np.random.default_rng(event.seed)) for event in self.events if event.kind == "noise"]

    def _active(self, event: PlantEvent, time: float) -> bool:
        return event.at - 1e-9 <= time < event.until - 1e-9

    def make_step(self, time: float, flows):
        """Apply ``flows`` over [t_k, t_k+1) at ``time`` = t_k; returns the plant's step (applied flows inside)."""
        flows = np.array(flows, dtype=float)
        for index, event in enumerate(self.events):
            if event.kind == "stuck":
                if self._active(event, time):
                    flows[event.input] = self._stuck.setdefault(index, float(flows[event.input]))
                else:
                    self._stuck.pop(index, None)
            elif event.kind == "parameter" and self._active(event, time) and index not in self._changed:
                self._changed.add(index)
                value = getattr(self.plant.parameters, event.name) * event.factor
                self.plant.parameters = dataclasses.replace(self.plant.parameters, **{event.name: value})
        step = self.plant.make_step(flows)
        for event in self.events:
            if event.kind == "leak" and self._active(event, time):
                p = self.plant.parameters
                level = self.plant.levels[event.tank]
                drain = p.sample_time * event.area * math.sqrt(2.0 * p.gravity * max(level, 0.0))
                self.plant.levels[event.tank] = max(0.0, level - drain / _tank_area(p, event.tank))
        return step

    def measure(self, time: float) -> np.ndarray:
        """The levels the sensors report at ``time``: the plant's, with noise and bias."""
        levels = np.array(self.plant.levels, dtype=float)
        for event, rng in self._noise:
            draw = rng.normal(0.0, 1.0, levels.size) * np.asarray(event.sigma)  # one draw per sample, always
            if self._active(event, time):
                levels = levels + draw
        for event in self.events:
            if event.kind == "bias" and self._active(event, time):
                levels = levels + np.asarray(event.offset)
        return levels


def event_to_dict(event: PlantEvent) -> dict:
    """The fields of ``event`` that differ from the defaults (what a scenario file or parameter would say)."""
    default = {f.name: f.default for f in dataclasses.fields(PlantEvent)}
    out = {"kind": event.kind}
    for name, value in dataclasses.asdict(event).items():
        if name != "kind" and value != default[name]:
            out[name] = list(value) if isinstance(value, tuple) else value
    return out


def events_from_dicts(items) -> tuple[PlantEvent, ...]:
    """Events from scenario-file or parameter dicts (lists become tuples; unknown keys are refused)."""
    known = {f.name for f in dataclasses.fields(PlantEvent)}
    out = []
    if not isinstance(items, (list, tuple)):
        raise PlantParameterError(f"events = {items!r} is invalid: valid is a list of mappings")
    for index, item in enumerate(items):
        if not isinstance(item, dict) or "kind" not in item:
            raise PlantParameterError(f"events[{index}] = {item!r} is invalid: valid is a mapping with a 'kind'")
        unknown = set(item) - known
        if unknown:
            raise PlantParameterError(f"events[{index}] has unknown keys {sorted(unknown)}: valid are {sorted(known)}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in item.items()}
        if "until" in values and values["until"] is None:
            values["until"] = math.inf
        try:
            out.append(PlantEvent(**values))
        except TypeError as error:
            raise PlantParameterError(f"events[{index}] is invalid: {error}") from None
    return tuple(out)


def events_from_json(text: str) -> tuple[PlantEvent, ...]:
    """The plant node's ``events`` parameter: a JSON list of event mappings ("" or "[]": none)."""
    import json

    try:
        items = json.loads(text) if text.strip() else []
    except json.JSONDecodeError as error:
        raise PlantParameterError(f"parameter 'events' is not valid JSON ({error}): valid is a JSON list such as "
                                  '[{"kind": "parameter", "at": 800, "name": "gamma_1", "factor": 0.7}]') from None
    return events_from_dicts(items)
