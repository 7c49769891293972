"""Ensembles of runs (``--ensemble N``): a closed-loop figure as a distribution, not one run's last digits.

The adaptive loop amplifies round-off: the training (41) drives Q1 = Q2, so the filter's covariance stays
at P_0 = 1e10 in the Q1 - Q2 direction, and a difference in the last bit of a flow grows to a percent of
Σe²/N within a few samples (docs/control-quality.md, "Figures as distributions"). One run's figure is one
draw of a distribution; another CPU, numpy build or BLAS draws another.

Member k of an ensemble runs the scenario with the filter's initial covariance P_0 (eq. 10's P_0|0)
moved up by k units in the last place: a change of about 2e-16 k of a design constant, which changes the
last bits of what the filter computes from its first update on, as another machine's summation order
does, and nothing a user could see otherwise. Member 0 is the scenario itself. Measured on the same commit
under each OpenBLAS kernel this CPU runs and on a CPU of another kind (the loop's products were kernel-
dependent then), every MPC figure of every one of them lies inside the range of 32 members; moving h1(0)
by picometres, as ``ddpc sensitivity`` once did, missed two of them (docs/control-quality.md has both
tables). Min-LS is the exception: round-off on any CPU leaves it where it is, and a perturbation of a
setting moves it, so its ensemble overstates how far it may differ across machines.

The members run in worker processes, one per core. A figure is reported as ``median [min, max]``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import statistics
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass

import numpy as np

from ddpc_experiment.loop.scenario import Scenario


def perturbed(scenario: Scenario, member: int) -> Scenario:
    """``scenario`` with P_0 (``initial_covariance``) moved up by ``member`` units in the last place
    (member 0: the scenario itself)."""
    if member == 0:
        return scenario
    covariance = scenario.estimator.initial_covariance
    for _ in range(member):
        covariance = float(np.nextafter(covariance, math.inf))
    return dataclasses.replace(scenario, estimator=dataclasses.replace(scenario.estimator,
                                                                       initial_covariance=covariance))


def run_members(function, members: int, workers: int | None = None, progress=None) -> list:
    """``[function(k) for k in range(members)]``, the members spread over ``workers`` processes (default:
    one per core); ``progress(done)`` after each member. ``function`` must be picklable: a module-level
    function or a ``functools.partial`` of one."""
    if members < 1:
        raise ValueError(f"an ensemble of {members} members: valid is 1 or more")
    workers = min(members, workers or os.cpu_count() or 1)
    results = {}
    if workers == 1:
        for k in range(members):
            results[k] = function(k)
            if progress:
                progress(len(results))
        return [results[k] for k in range(members)]
    with ProcessPoolExecutor(workers) as pool:
        futures = {pool.submit(function, k): k for k in range(members)}
        for future in as_completed(futures):
            results[futures[future]] = future.result()
            if progress:
                progress(len(results))
    return [results[k] for k in range(members)]


@dataclass(frozen=True)
class Spread:
    """One figure over an ensemble's members (member 0 first)."""

    values: tuple[float, ...]

    @property
    def median(self) -> float:
        return statistics.median(self.values)

    @property
    def low(self) -> float:
        return min(self.values)

    @property
    def high(self) -> float:
        return max(self.values)

    @property
    def relative_width(self) -> float:
        """(max - min) / |median|: how far apart two runs of the figure may end (0 for an exact zero)."""
        return (self.high - self.low) / abs(self.median) if self.median else 0.0

    def format(self, spec: str = ".4e") -> str:
        """``median [min, max]``; one value alone where the members agree to the digits shown."""
        low, high = f"{self.low:{spec}}", f"{self.high:{spec}}"
        if low == high:
            return low
        return f"{self.median:{spec}} [{low}, {high}]"


def spreads(records: list):
    """The members' ``records`` (numbers, or dicts, tuples and dataclasses of them, all of one shape) as
    the same shape with a :class:`Spread` for every number; other values are taken from member 0."""
    first = records[0]
    if isinstance(first, bool) or first is None or isinstance(first, str):
        return first
    if isinstance(first, (int, float)):
        return Spread(tuple(float(r) for r in records))
    if isinstance(first, dict):
        return {key: spreads([r[key] for r in records]) for key in first}
    if isinstance(first, (tuple, list)):
        return type(first)(spreads([r[i] for r in records]) for i in range(len(first)))
    if dataclasses.is_dataclass(first):
        return {field.name: spreads([getattr(r, field.name) for r in records]) for field in dataclasses.fields(first)}
    return first


def format_value(value, spec: str = ".4e") -> str:
    """A number, or a :class:`Spread` as ``median [min, max]``."""
    if isinstance(value, Spread):
        return value.format(spec)
    return "nan" if isinstance(value, float) and math.isnan(value) else f"{value:{spec}}"
