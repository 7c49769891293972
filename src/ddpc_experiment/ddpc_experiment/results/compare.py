"""The paper's controllers beside other controllers on one scenario (``ddpc.py compare``).

Every row runs the same plant, excitation (the scenario's training phase),
references and metrics in the in-process loop (closed_loop.py); only the law
that acts after the training differs. Figures: Σe²/N and its control-phase
part (Metrics.e2_control), Σu²/N, max of the bounded output and its violation,
the input travel Σ|Δu| (in input ranges) over the control phase and, if asked, a window,
the final offset per controlled output, the data each law used, and the time per control step (median and p99 of the
law's ``make_step``, measured in this process).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass

import numpy as np

from ddpc_experiment.loop.closed_loop import build_plant, simulate
from ddpc_experiment.loop.metrics import compute_metrics
from ddpc_experiment.loop.scenario import Scenario, plant_model
from ddpc_experiment.loop.trajectory import Trajectory
from ddpc_experiment.peers import nmpc
from ddpc_experiment.peers.deepc import DeepcLaw, DeepcTuning
from ddpc_experiment.peers.mfac import MfacLaw, MfacTuning
from ddpc_experiment.results.ensemble import Spread, format_value, perturbed, run_members, spreads

# The MPC options recommended per plant kind (docs/control-quality.md, "Recommended settings", measured on
# ensembles): ControllerSettings changes and a move weight for every input. For the three tanks the defaults
# are the recommendation (a soft bound brings its own move weight, controller.BOUNDED_MOVE_WEIGHT): no move
# weight tracked better than none on the ensemble's median.
RECOMMENDED = {
    "three_tank": {},
    # n_p = 40 (2.4 x the P+ zero's 78 s), n_c = 15 free moves (the held tail of 25 samples acts as a terminal
    # condition), no move weight once the training excites Q1 - Q2 (the scenarios' PRBS): the same at P- and P+
    "quadruple_tank": {"horizon": 40, "control_horizon": 15, "move_weight": 0.0, "steady_state_weight": 0.0},
}
# After a training that drives every input alike (the paper's (41); TrainingExcitation.in_phase) the network knows
# nothing of Q1 - Q2, and the quadruple tank needs a light move weight and fewer free moves (the setting before)
RECOMMENDED_IN_PHASE = {
    "quadruple_tank": {"horizon": 40, "control_horizon": 10, "move_weight": 5e-4, "steady_state_weight": 0.0},
}
DEEPC_SAMPLES = (100, 200, 400, 800)  # offline data lengths shown; 400 is the row the issue's DeePC used
NMPC_MISSING = ("do-mpc is not installed (make peers, or pip install 'src/ddpc_experiment[peers]'); the true-model "
                "NMPC rows are not run")


@dataclass
class CompareRow:
    """One controller's run; in an ensemble (``compare_ensemble``) every figure is a Spread and the trajectory
    member 0's."""

    controller: str
    e2: float
    e2_control: float
    u2: float
    bounded_max: float
    violation: float
    data: str
    step_median_ms: float
    step_p99_ms: float
    trajectory: Trajectory | None = None
    input_travel: float = 0.0  # Σ|Δu| / input range over the control phase (Metrics.input_travel)
    input_travel_window: float | None = None  # the same over ``travel_window`` (t0 < t_k <= t1)
    final_offset: tuple[float, ...] = ()  # L y_N - z_ref per controlled output, m


def offline_data(scenario: Scenario, samples: int, seed: int = 0, hold: float = 20.0, high: float = 0.7):
    """An open-loop experiment for DeePC: each input an independent random level in [lower, lower + high range],
    held ``hold`` s, from the scenario's initial levels. Returns (inputs u_i (T, m), outputs y_i+1 (T, r))."""
    plant = build_plant(scenario)  # the data come from the nominal plant: no events
    ctl = scenario.controller
    lower, upper = np.asarray(ctl.flow_min), np.asarray(ctl.flow_max)
    rng = np.random.default_rng(seed)
    per_level = max(1, int(round(hold / scenario.sample_time)))
    levels = rng.uniform(0.0, high, size=(samples // per_level + 1, lower.size))
    inputs = (lower + (upper - lower) * np.repeat(levels, per_level, axis=0))[:samples]
    outputs = np.empty((samples, plant.levels.size))
    for i, flows in enumerate(inputs):
        plant.make_step(flows)
        outputs[i] = plant.levels
    return inputs, outputs


class _Timed:
    """A law whose ``make_step`` calls are timed (wall time, s)."""

    def __init__(self, law):
        self.law, self.seconds = law, []

    def make_step(self, *args):
        start = time.perf_counter()
        result = self.law.make_step(*args)
        self.seconds.append(time.perf_counter() - start)
        return result


def run_law(scenario: Scenario, law=None) -> tuple[Trajectory, list[float]]:
    """``simulate`` with the controller's law replaced by ``law`` (None: the scenario's); the law's step times.

    A law with ``observe(levels, flows)`` (DeePC) also sees every sample, the training's included."""
    r = scenario.dims.outputs
    timed = _Timed(law)

    def observe(k, controller, result):
        if hasattr(law, "observe"):
            law.observe(controller.history.outputs[:r], result.flows)

    def wrap(default):
        if law is None:  # time the scenario's own law
            timed.law = default
        return timed

    trajectory, _ = simulate(scenario, observe, wrap)
    return trajectory, timed.seconds


def _row(name: str, scenario: Scenario, law, data: str, travel_window=None) -> CompareRow:
    trajectory, steps = run_law(scenario, law)
    metrics = compute_metrics(trajectory, scenario, travel_window=travel_window)
    steps_ms = np.asarray(steps) * 1e3
    return CompareRow(name, metrics.e2, metrics.e2_control, metrics.u2, metrics.h3_max, metrics.h3_violation, data,
                      float(np.median(steps_ms)), float(np.percentile(steps_ms, 99)), trajectory,
                      metrics.input_travel, metrics.input_travel_window, metrics.final_offset)


def _with(scenario: Scenario, **controller_changes) -> Scenario:
    return dataclasses.replace(scenario, controller=dataclasses.replace(scenario.controller, **controller_changes))


def recommended(scenario: Scenario) -> tuple[Scenario, str]:
    """``scenario`` with the MPC options of RECOMMENDED for its plant (RECOMMENDED_IN_PHASE's, where it has the
    plant, after an in-phase training), and a label that says them; the scenario itself where the
    recommendation is the defaults."""
    ctl = scenario.controller
    plant = plant_model(scenario.plant)
    in_phase = ctl.training.in_phase and plant in RECOMMENDED_IN_PHASE
    options = dict((RECOMMENDED_IN_PHASE if in_phase else RECOMMENDED)[plant])
    if not options:
        return scenario, "PC recommended: the defaults"
    horizon = options.pop("horizon", ctl.horizon)
    free_moves = options.pop("control_horizon", 0 if horizon != ctl.horizon else ctl.control_horizon)
    move = options.pop("move_weight")
    changes = dict(law="mpc", horizon=horizon, control_horizon=free_moves, move_weights=(move,) * len(ctl.flow_min),
                   **options)
    label = (f"PC recommended, n_p = {horizon}{f', n_c = {free_moves}' if free_moves else ''}, move_weights {move:g}, "
             f"steady_state_weight {options['steady_state_weight']:g}{', for an in-phase training' if in_phase else ''}")
    return _with(scenario, **changes), label


def true_model_nmpc(scenario: Scenario, horizon: int, preview: bool):
    """(the scenario its run takes, the law) of the true-model NMPC (do-mpc, ``make peers``) at ``horizon``: the
    scenario's plant, selection, flow limits and soft bounds, after the scenario's own training and dither."""
    ctl = scenario.controller
    law = nmpc.NmpcLaw(scenario.plant, ctl.selection, ctl.flow_min, ctl.flow_max, horizon, ctl.soft_bounds)
    return _with(scenario, law="mpc", reference_preview=preview, horizon=horizon, control_horizon=0), law


def compare_rows(scenario: Scenario, deepc_samples=DEEPC_SAMPLES, deepc_seed: int = 0,
                 mfac: MfacTuning | None = None, deepc: DeepcTuning | None = None,
                 travel_window: tuple[float, float] | None = None) -> tuple[list[CompareRow], list[str]]:
    """One row per controller, and notes on rows that could not run; ``travel_window`` (t0, t1), s, adds
    each row's input travel over t0 < t_k <= t1."""
    training = scenario.controller.training
    trained = f"{int(round(training.duration / scenario.sample_time))} training samples (online)"
    if scenario.output_lags < 2 or scenario.input_lags < 3:
        raise ValueError("compare needs n_y >= 2 and n_u >= 3 (MFAC reads y_k-1 and u_k-2 from the history)")

    def row(name, changed, law, data):
        return _row(name, changed, law, data, travel_window)

    rows = [
        row("min-LS (eq. 28)", _with(scenario, law="minls", reference_preview=False), None, trained),
        row(f"PC n_p = {scenario.controller.horizon} (eq. 32), held reference", _with(scenario, law="mpc",
                                                                                    reference_preview=False), None, trained),
        row(f"PC n_p = {scenario.controller.horizon}, reference preview", _with(scenario, law="mpc", reference_preview=True),
            None, trained),
    ]
    better, label = recommended(scenario)
    if better is scenario:  # the rows above are the recommended setting's
        rows[1].controller += f" ({label})"
        rows[2].controller += f" ({label})"
    else:
        for preview in (False, True):
            rows.append(row(f"{label}, {'preview' if preview else 'held'}", _with(better, reference_preview=preview),
                            None, trained))
    ctl = scenario.controller
    rows.append(row("CFDL-MFAC (Hou & Jin 2011)", _with(scenario, law="minls", reference_preview=False),
                    MfacLaw(ctl.selection, ctl.flow_min, ctl.flow_max, mfac), "the loop's last two samples"))
    notes = []
    for samples in deepc_samples:
        for preview in (False, True):
            try:
                inputs, outputs = offline_data(scenario, samples, deepc_seed)
                law = DeepcLaw(inputs, outputs, ctl.selection, ctl.flow_min, ctl.flow_max, ctl.soft_bounds, deepc,
                               backend=ctl.qp_backend)
            except ValueError as error:
                notes.append(f"DeePC, {samples} offline samples: {error}")
                break
            t = law.tuning
            rows.append(row(f"DeePC T_ini = {t.past}, N = {t.horizon}, T = {samples}, "
                            f"{'preview' if preview else 'held'}",
                            _with(scenario, law="mpc", reference_preview=preview), law,
                            f"{samples} offline samples (random levels, seed {deepc_seed}) + training"))
    if not nmpc.available():
        notes.append(NMPC_MISSING)
    else:
        for horizon in dict.fromkeys((ctl.horizon, better.controller.horizon)):  # and the recommended one's
            for preview in (False, True):
                rows.append(row(f"true-model NMPC n_p = {horizon} (do-mpc/IPOPT), {'preview' if preview else 'held'}",
                                *true_model_nmpc(scenario, horizon, preview), "the plant's own equations"))
    return rows, notes


FIGURES = ("e2", "e2_control", "u2", "bounded_max", "violation", "step_median_ms", "step_p99_ms", "input_travel",
           "input_travel_window", "final_offset")  # what an ensemble spreads; the rest is member 0's


def _member_rows(scenario: Scenario, deepc_samples, deepc_seed, mfac, deepc, travel_window, member: int):
    rows, notes = compare_rows(perturbed(scenario, member), deepc_samples, deepc_seed, mfac, deepc, travel_window)
    if member:  # only member 0's trajectories are drawn
        rows = [dataclasses.replace(row, trajectory=None) for row in rows]
    return rows, notes


def compare_ensemble(scenario: Scenario, members: int, deepc_samples=DEEPC_SAMPLES, deepc_seed: int = 0,
                     mfac: MfacTuning | None = None, deepc: DeepcTuning | None = None,
                     travel_window: tuple[float, float] | None = None,
                     workers: int | None = None) -> tuple[list[CompareRow], list[str]]:
    """``compare_rows`` over an ensemble of ``members`` (member k: P_0 moved by k units in the last place): every figure of a row
    as a Spread (results/ensemble.py), the trajectory and notes member 0's."""
    runs = run_members(functools.partial(_member_rows, scenario, deepc_samples, deepc_seed, mfac, deepc,
                                         travel_window), members, workers)
    rows = []
    for index, row in enumerate(runs[0][0]):
        members_rows = [run[0][index] for run in runs]
        figures = {name: getattr(row, name) for name in FIGURES}
        if row.input_travel_window is None:
            figures.pop("input_travel_window")
        figures = spreads([{name: getattr(member, name) for name in figures} for member in members_rows])
        rows.append(dataclasses.replace(row, **figures))
    return rows, runs[0][1]


def format_offsets(offsets) -> str:
    """Final offsets (m, one per controlled output) as a table cell in mm: "+0.03 / -0.04" (Spreads as
    median [min, max])."""
    def millimetres(value):
        return Spread(tuple(1e3 * v for v in value.values)) if isinstance(value, Spread) else 1e3 * value

    return " / ".join(format_value(millimetres(value), "+.2f") for value in offsets)


def format_rows(rows: list[CompareRow], bounded: str, travel_window: tuple[float, float] | None = None) -> str:
    window = "" if travel_window is None else f" Σ\\|Δu\\| {travel_window[0]:g}–{travel_window[1]:g} s |"
    lines = [f"| controller | Σe²/N (m²) | control phase | Σu²/N | max {bounded} | violation | Σ\\|Δu\\| (control) |"
             f"{window} final offset (mm) | data used | step median / p99 (ms) |",
             "|---|---|---|---|---|---|---|" + ("---|" if window else "") + "---|---|---|"]
    for row in rows:
        travel = f" {format_value(row.input_travel, '.2f')} |"
        if window:
            travel += f" {format_value(row.input_travel_window, '.2f')} |"
        lines.append(f"| {row.controller} | {format_value(row.e2)} | {format_value(row.e2_control)} | "
                     f"{format_value(row.u2)} | {format_value(row.bounded_max, '.4f')} | "
                     f"{format_value(row.violation, '.4f')} |{travel} {format_offsets(row.final_offset)} | "
                     f"{row.data} | {format_value(row.step_median_ms, '.2f')} / {format_value(row.step_p99_ms, '.2f')} |")
    return "\n".join(lines)


def plot_rows(rows: list[CompareRow], path, labels, bounds=()) -> None:
    """One overlay figure: every level, per controller (DeePC with 400 offline samples), with the reference."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lengths = sorted({int(r.data.split()[0]) for r in rows if r.controller.startswith("DeePC")})
    shown_length = 400 if 400 in lengths else (lengths[-1] if lengths else None)  # one DeePC data length
    shown = [r for r in rows if r.trajectory is not None and (not r.controller.startswith("DeePC")
                                                               or r.data.startswith(f"{shown_length} "))]
    outputs = shown[0].trajectory.levels.shape[1]
    figure, axes = plt.subplots(outputs, 1, figsize=(10, 2.6 * outputs), sharex=True)
    for index, axis in enumerate(np.atleast_1d(axes)):
        for number, row in enumerate(shown):
            style = "--" if "NMPC" in row.controller else "-." if row.controller.startswith("DeePC") else "-"
            axis.plot(row.trajectory.times, row.trajectory.levels[:, index], style, lw=1.0, label=row.controller,
                      color=f"C{number % 10}")
        for bound in bounds:
            if bound.output == index and bound.has_upper:
                axis.axhline(bound.upper, color="r", ls=":", lw=0.8, label=f"soft bound {bound.upper:g}")
        refs = shown[0].trajectory.references
        if index < refs.shape[1]:
            axis.plot(shown[0].trajectory.times, refs[:, index], "k--", lw=0.8, label="reference")
        axis.set_ylabel(labels[index] if index < len(labels) else f"y{index + 1}")
        axis.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=7, ncol=2)
    np.atleast_1d(axes)[-1].set_xlabel("t (s)")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


MFAC_GRID = {"rho": (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0), "lam": (3e-5, 1e-4, 3e-4, 1e-3),
             "eta": (0.1, 0.5, 1.0), "mu": (1e-2, 1e-1, 1.0, 10.0)}


def mfac_search(scenario: Scenario, grid=None) -> tuple[MfacTuning, list[tuple[float, MfacTuning]]]:
    """The documented search for the CFDL-MFAC tuning: every point of ``grid`` (default MFAC_GRID, 336 runs) on
    ``scenario``, ranked by Σe²/N. Returns the best tuning and every (Σe²/N, tuning), best first."""
    import itertools

    grid = grid or MFAC_GRID
    ctl = scenario.controller
    base = _with(scenario, law="minls", reference_preview=False)
    results = []
    for values in itertools.product(*grid.values()):
        tuning = MfacTuning(**dict(zip(grid, values)))
        trajectory, _ = run_law(base, MfacLaw(ctl.selection, ctl.flow_min, ctl.flow_max, tuning))
        e2 = compute_metrics(trajectory, base).e2
        results.append((e2 if np.isfinite(e2) else np.inf, tuning))
    results.sort(key=lambda item: item[0])
    return results[0][1], results
