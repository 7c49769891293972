"""Figures 2 and 3 of the paper from recorded runs (PNG, matplotlib)."""

from __future__ import annotations

import matplotlib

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
