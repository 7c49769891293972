"""Figures 2 and 3 of the paper (`ddpc.py demo`) and a figure of any recorded runs (`ddpc.py plot`), PNG."""

from __future__ import annotations

import math

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def figure2(runs, path: str) -> str:
    """h1, h2 with their references and Q1, Q2, every unconstrained run overlaid.

    ``runs``: list of (label, trajectory).
    """
    fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    for i, name in enumerate(("h_1", "h_2")):
        ax = axes[0, i]
        first = runs[0][1]
        ax.step(first.times, first.references[:, i], where="post", color="k", linestyle="--", label="reference")
        for label, trajectory in runs:
            ax.plot(trajectory.times, trajectory.levels[:, i], label=label)
        ax.set_ylabel(f"${name}$ (m)")
        ax.set_title(f"(a) Water level ${name}$" if i == 0 else f"Water level ${name}$")
        ax.legend(loc="best", fontsize=8)
        ax.grid(True, alpha=0.3)
        flow = axes[1, i]
        for label, trajectory in runs:
            flow.step(trajectory.times, trajectory.flows[:, i] * 1e3, where="post", label=label)
        flow.set_ylabel(f"$Q_{i + 1}$ (L/s)")
        flow.set_xlabel("t (s)")
        flow.set_title(f"(b) Supply flow $Q_{i + 1}$")
        flow.legend(loc="best", fontsize=8)
        flow.grid(True, alpha=0.3)
    fig.suptitle("Figure 2: min-LS and predictive control (MPC)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def figure3(runs, bound: float, path: str) -> str:
    """h3 without and with the constraint h3 <= bound (eq. 44); ``runs``: list of (label, trajectory)."""
    fig, axes = plt.subplots(1, len(runs), figsize=(6 * len(runs), 4.5), sharey=True, squeeze=False)
    for ax, (label, trajectory) in zip(axes[0], runs):
        for i, name in enumerate(("h_1", "h_2", "h_3")):
            ax.plot(trajectory.times, trajectory.levels[:, i], label=f"${name}$")
        ax.axhline(bound, color="r", linestyle=":", label=f"$h_3$ bound {bound:g} m")
        ax.set_title(label)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("level (m)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle("Figure 3: predictive control with and without the $h_3$ constraint")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def runs_figure(runs, path: str, changes=None) -> str:
    """Any recorded runs overlaid: one panel per measured output (with the reference of the controlled
    outputs that L takes alone, and each run's soft bounds) and one per input (with its bounds, eq. 40).

    ``runs``: list of (label, scenario, trajectory); titles and legends say what the bags hold. ``changes``:
    per run, [(time s, what)] parameter changes (the bag's /parameter_events), marked on every panel.
    """
    scenario = runs[0][1]
    outputs, inputs = runs[0][2].levels.shape[1], runs[0][2].flows.shape[1]
    fig, axes = plt.subplots(outputs + inputs, 1, figsize=(11, 2.2 * (outputs + inputs)), sharex=True,
                             squeeze=False)
    for number, (label, run_scenario, trajectory) in enumerate(runs):
        color = f"C{number % 10}"
        selection = np.asarray(run_scenario.controller.selection)
        for i in range(outputs):
            ax = axes[i, 0]
            ax.plot(trajectory.times, trajectory.levels[:, i], color=color, label=label)
            rows = [row for row in range(len(selection))
                    if np.count_nonzero(selection[row]) == 1 and selection[row, i] == 1.0]
            for row in rows:
                ax.step(trajectory.times, trajectory.references[:, row], where="post", color=color, linestyle="--",
                        linewidth=0.8, label=f"{label}: reference")
            for bound in run_scenario.controller.soft_bounds:
                for value, kind in ((bound.upper, "upper"), (bound.lower, "lower")):
                    if bound.output == i and math.isfinite(value):
                        ax.axhline(value, color=color, linestyle=":", label=f"{label}: soft {kind} bound {value:g}")
        for j in range(inputs):
            ax = axes[outputs + j, 0]
            ax.step(trajectory.times, trajectory.flows[:, j], where="post", color=color, label=label)
            for value in (run_scenario.controller.flow_min[j], run_scenario.controller.flow_max[j]):
                ax.axhline(value, color=color, linestyle=":", linewidth=0.8)
    for i in range(outputs):
        axes[i, 0].set_ylabel(f"output {i + 1}\n(level, m)")
    for j in range(inputs):
        axes[outputs + j, 0].set_ylabel(f"input {j + 1}\n(flow, m³/s)")
    for number, marks in enumerate(changes or ()):
        for time_s, what in marks:
            for ax in axes[:, 0]:
                ax.axvline(time_s, color=f"C{number % 10}", linestyle="-.", linewidth=0.8, alpha=0.7)
            axes[0, 0].annotate(what, (time_s, 1.0), xycoords=("data", "axes fraction"), rotation=90, fontsize=6,
                                va="top", ha="right")
    for ax in axes[:, 0]:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    axes[-1, 0].set_xlabel("t (s)")
    samples = ", ".join(f"{t.levels.shape[0]}" for _, _, t in runs)
    title = f"{' | '.join(label for label, _, _ in runs)}  ({samples} samples, Ts = {scenario.sample_time:g} s)"
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100, metadata={"Title": title})
    plt.close(fig)
    return path
