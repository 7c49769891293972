"""A tuning study in process (``ddpc sweep``): one scenario, a grid of controller and estimator settings, held
reference and preview, every metric ``compare`` prints, and optionally the control phase split at a time.

The controller's settings are the controller node's parameters by name and parsed as ``ros2 param set`` parses
them (``horizon``, ``move_weights``, ``training.phases``, ``soft_bounds.h3.relative_degree``, ...), applied by
the same function the node applies a live change with (``controller_parameters.apply_parameter_changes``), so a
point of the grid is what the node would run with those parameters. The estimator's filter settings (eqs. 9-12)
are its node's parameters of the same name with ``estimator.`` in front (``estimator.alpha``,
``estimator.initial_covariance``, ...). docs/control-quality.md was measured so.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math

import numpy as np

from ddpc_common.parameters import ParameterSpec, documented
from ddpc_common.settings import parameter_specs, setting_names
from ddpc_controller.controller import ControllerSettings
from ddpc_controller.controller_parameters import PARAMETERS, apply_parameter_changes
from ddpc_estimator.kalman import FilterSettings
from ddpc_experiment.errors import ScenarioError
from ddpc_experiment.loop.metrics import Metrics, compute_metrics, sample_errors
from ddpc_experiment.loop.scenario import Scenario
from ddpc_experiment.results.compare import format_offsets, run_law, true_model_nmpc
from ddpc_experiment.results.ensemble import Spread, format_value, perturbed, run_members, spreads

_GROUP = "<name>"  # the soft-bound groups' placeholder in the documented names: soft_bounds.<name>.upper
_NESTED = ("training.", "dither.")
ESTIMATOR = "estimator."  # the estimator node's filter settings: estimator.alpha, estimator.beta, ...


@dataclasses.dataclass
class SweepRow:
    """One run: the grid point's ``settings`` (parameter name -> value), the reference ``preview`` flag, the
    ``metrics`` (loop.metrics.Metrics) and, with a split time T, the control phase's Σe²/N before T and from T
    on (``e2_before + e2_after == metrics.e2_control``, both divided by the run's N); with the oracle, ``nmpc``:
    the true-model NMPC's metrics with the same information (horizon, training, dither, bounds, reference)."""

    settings: dict
    preview: bool
    metrics: Metrics
    e2_before: float | None = None
    e2_after: float | None = None
    nmpc: Metrics | None = None
    nmpc_before: float | None = None  # the NMPC's e2_before and e2_after, with the oracle and a split
    nmpc_after: float | None = None


def sweepable(scenario: Scenario) -> dict[str, ParameterSpec]:
    """The parameters a sweep on ``scenario`` takes, by name, with their specs: the controller's settings,
    ``training.*``, ``dither.*`` and ``soft_bounds.<name>.*`` of the scenario's named soft bounds, and the
    estimator's filter settings as ``estimator.*``."""
    own = set(setting_names(ControllerSettings)) - {"reference_preview"}  # every point runs held and preview
    specs = documented(PARAMETERS)
    valid = {spec.name: spec for spec in specs if spec.name in own or spec.name.startswith(_NESTED)}
    for bound in scenario.controller.soft_bounds:
        valid.update({spec.name.replace(_GROUP, bound.name): spec for spec in specs
                      if spec.name.startswith(f"soft_bounds.{_GROUP}.")})
    valid.update({spec.name: spec for spec in parameter_specs(FilterSettings, prefix=ESTIMATOR)})
    return valid


def coerce_grid(scenario: Scenario, grid: dict[str, list]) -> dict[str, list]:
    """``grid`` (name -> values, e.g. strings from the command line) checked and converted by each
    parameter's spec; ScenarioError names what is wrong and what is valid."""
    valid, coerced = sweepable(scenario), {}
    for name, values in grid.items():
        spec = valid.get(name)
        if spec is None:
            raise ScenarioError(f"'{name}' is not a controller or estimator setting of this scenario: valid are "
                                f"{list(valid)}")
        if not values:
            raise ScenarioError(f"'{name}' has no values")
        try:
            coerced[name] = [spec.coerce(value) for value in values]
        except ValueError as error:
            raise ScenarioError(str(error)) from None
    return coerced


def grid_points(grid: dict[str, list]) -> list[dict]:
    """Every combination of the grid's values, the first name varying slowest."""
    names = list(grid)
    return [dict(zip(names, values)) for values in itertools.product(*(grid[name] for name in names))]


def _with_settings(scenario: Scenario, changes: dict) -> Scenario:
    """``scenario`` with the grid point's ``changes``: the controller's as its node applies them, the
    ``estimator.*`` ones on the filter settings; ScenarioError for settings that do not fit together."""
    filter_changes = {name[len(ESTIMATOR):]: value for name, value in changes.items() if name.startswith(ESTIMATOR)}
    try:
        controller = apply_parameter_changes(scenario.controller, {name: value for name, value in changes.items()
                                                                   if not name.startswith(ESTIMATOR)})
        estimator = dataclasses.replace(scenario.estimator, **filter_changes)
    except ValueError as error:
        raise ScenarioError(f"{changes}: {error}") from None
    return dataclasses.replace(scenario, controller=controller, estimator=estimator)


# the MPC law's own settings (its cost, free moves and solver), which the true-model NMPC in its place ignores
_MPC_OWN = ("law", "control_horizon", "qp_backend", "rank_tolerance", "output_weights", "input_weights",
            "move_weights", "steady_state_weight")


def _information(scenario: Scenario) -> str:
    """What the true-model NMPC's run depends on: every controller setting but the MPC law's own (the horizon,
    training, dither, bounds, references, and what the controller does to any law's flows: move_max, the mode).
    Not the estimator's settings: the NMPC has the plant's model and no network."""
    defaults = ControllerSettings()
    return repr(dataclasses.replace(scenario.controller, **{name: getattr(defaults, name) for name in _MPC_OWN}))


def _split(trajectory, scenario: Scenario, metrics: Metrics, split: float | None) -> tuple:
    """The control phase's Σe²/N over t_i < split and t_i >= split (both / the run's N), or (None, None)."""
    if split is None:
        return None, None
    errors, counted = sample_errors(trajectory, scenario)
    control = ~np.asarray(trajectory.training)[counted]
    early = np.asarray(trajectory.times)[counted] < split
    squared = np.sum(errors**2, axis=1)
    return (float(np.sum(squared[control & early]) / metrics.samples),
            float(np.sum(squared[control & ~early]) / metrics.samples))


def sweep_rows(scenario: Scenario, grid: dict[str, list], previews=(False, True), split: float | None = None,
               travel_window: tuple[float, float] | None = None, progress=None, oracle: bool = False) -> list[SweepRow]:
    """One :class:`SweepRow` per grid point and reference mode, in process (``compare.run_law``); ``grid`` as
    :func:`coerce_grid` returns it; ``split`` (s of the run's clock) splits the control phase's Σe²/N at
    t_i < split; ``progress(done, total)`` after each run. ``oracle``: each row also gets the true-model NMPC
    (``compare.true_model_nmpc``, do-mpc), run once per distinct :func:`_information`."""
    points = grid_points(grid)  # an empty grid is one point: the scenario's own settings
    rows, total, oracles = [], len(points) * len(previews), {}
    for point in points:
        for preview in previews:
            changed = _with_settings(scenario, dict(point, reference_preview=preview))
            trajectory, _ = run_law(changed)
            metrics = compute_metrics(trajectory, changed, travel_window=travel_window)
            row = SweepRow(point, preview, metrics, *_split(trajectory, changed, metrics, split))
            if oracle:
                key = _information(changed)
                if key not in oracles:
                    run, law = true_model_nmpc(changed, changed.controller.horizon, preview)
                    run_trajectory = run_law(run, law)[0]
                    run_metrics = compute_metrics(run_trajectory, run, travel_window=travel_window)
                    oracles[key] = (run_metrics, *_split(run_trajectory, run, run_metrics, split))
                row.nmpc, row.nmpc_before, row.nmpc_after = oracles[key]
            rows.append(row)
            if progress:
                progress(len(rows), total)
    return rows


def _member_rows(scenario: Scenario, grid: dict[str, list], previews, split, travel_window, oracle: bool,
                 member: int) -> list[SweepRow]:
    return sweep_rows(perturbed(scenario, member), grid, previews, split, travel_window, oracle=oracle)


def sweep_ensemble(scenario: Scenario, grid: dict[str, list], members: int, previews=(False, True),
                   split: float | None = None, travel_window: tuple[float, float] | None = None, progress=None,
                   oracle: bool = False, workers: int | None = None) -> list[SweepRow]:
    """``sweep_rows`` over an ensemble of ``members`` (member k: P_0 moved by k units in the last place): every figure of a row
    a Spread (results/ensemble.py); ``progress(done, total)`` after each member."""
    runs = run_members(functools.partial(_member_rows, scenario, grid, previews, split, travel_window, oracle),
                       members, workers, progress and (lambda done: progress(done, members)))

    def metrics(items):
        return None if items[0] is None else Metrics(**spreads(items))

    rows = []
    for index, row in enumerate(runs[0]):
        member_rows = [run[index] for run in runs]
        rows.append(SweepRow(row.settings, row.preview, metrics([r.metrics for r in member_rows]),
                             spreads([r.e2_before for r in member_rows]), spreads([r.e2_after for r in member_rows]),
                             metrics([r.nmpc for r in member_rows]), spreads([r.nmpc_before for r in member_rows]),
                             spreads([r.nmpc_after for r in member_rows])))
    return rows


def ranks(rows: list[SweepRow]) -> list[int]:
    """Each row's rank by its (median) control-phase Σe²/N among the rows of its reference mode, 1 the best."""
    def median(value):
        return value.median if isinstance(value, Spread) else value

    order = {}
    for preview in {row.preview for row in rows}:
        chosen = sorted((median(row.metrics.e2_control), index) for index, row in enumerate(rows) if row.preview == preview)
        order.update({index: rank for rank, (_, index) in enumerate(chosen, 1)})
    return [order[index] for index in range(len(rows))]


def _value(value) -> str:
    return "[" + ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in value) + "]" \
        if isinstance(value, (list, tuple)) else f"{value:g}" if isinstance(value, float) else str(value)


def format_sweep(rows: list[SweepRow], split: float | None = None, bounded: bool = False) -> str:
    """A markdown table: the grid's names as columns, then the reference, the rank by (median) control-phase
    Σe²/N within the reference mode, and the metrics (ensemble figures as median [min, max]); ``bounded``
    adds the bounded output's maximum."""
    names = list(rows[0].settings) if rows else []
    head = names + ["reference", "rank", "Σe²/N control", "Σe²/N run", "final offset (mm)", "Σ\\|Δu\\| control"]
    window = rows and rows[0].metrics.input_travel_window is not None
    head += ["Σ\\|Δu\\| window"] if window else []
    head += ["max h3 (m)"] if bounded else []
    head += [f"control, t < {split:g} s", f"control, t ≥ {split:g} s"] if split is not None else []
    oracle = rows and rows[0].nmpc is not None
    head += ["NMPC Σe²/N control", "÷ NMPC", "NMPC final offset (mm)"] if oracle else []
    head += [f"NMPC, t < {split:g} s", f"NMPC, t ≥ {split:g} s"] if oracle and split is not None else []
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row, rank in zip(rows, ranks(rows)):
        m = row.metrics
        cells = [_value(row.settings[name]) for name in names]
        cells += ["preview" if row.preview else "held", str(rank), format_value(m.e2_control), format_value(m.e2),
                  format_offsets(m.final_offset), format_value(m.input_travel, ".2f")]
        cells += [format_value(m.input_travel_window, ".2f")] if window else []
        cells += [format_value(m.h3_max, ".4f")] if bounded else []
        cells += [format_value(row.e2_before), format_value(row.e2_after)] if split is not None else []
        if oracle:
            cells += [format_value(row.nmpc.e2_control), _ratio(m.e2_control, row.nmpc.e2_control),
                      format_offsets(row.nmpc.final_offset)]
            cells += [format_value(row.nmpc_before), format_value(row.nmpc_after)] if split is not None else []
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _ratio(ours, nmpc) -> str:
    """ours / the NMPC's, the medians' for an ensemble (inf where the NMPC has no error)."""
    def median(value):
        return value.median if isinstance(value, Spread) else value

    return f"{median(ours) / median(nmpc):.2f}" if median(nmpc) > 0 else f"{math.inf:.2f}"
