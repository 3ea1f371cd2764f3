"""The two figures of docs/tilt-and-joins.md (seed 1, continuous mode).

    python benchmarks/tilt_and_joins_figures.py      # writes docs/figures/piecewise_blend.png, tilt_guard.png
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import wallslide as ws  # noqa: E402
from wallslide import config  # noqa: E402

FIGURES = Path(__file__).resolve().parents[1] / "docs" / "figures"


def piecewise_figure() -> None:
    s = config.load("piecewise")
    fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for blend, style in ((0.0, "-"), (0.5, "-")):
        r = ws.simulate(replace(s, trajectory=replace(s.trajectory, blend=blend)))
        label = "paper's joins" if blend == 0.0 else f"blend = {blend:g} s"
        axes[0].plot(r.t, 1e3 * (r.y - r.y_d), style, lw=1, label=label)
        axes[1].plot(r.t, r.mu1_hat, style, lw=1, label=f"mu1_hat, {label}")
    axes[1].axhline(s.controller.projection.bound, color="0.4", ls=":", lw=1, label="B + varsigma")
    axes[1].axhline(s.plant.mu0.values[0], color="0.4", ls="--", lw=1, label="mu0")
    for ax in axes:
        for tj in s.trajectory.joins():
            ax.axvline(tj, color="0.7", lw=0.8, ls="--", zorder=0)
        ax.legend(fontsize=8, loc="lower right")
    axes[0].set_ylabel("y - y_d (mm)")
    axes[0].set_ylim(-200, 200)
    axes[1].set_ylabel("mu1_hat")
    axes[1].set_xlabel("t (s)")
    axes[0].set_title("piecewise, certified gains, seed 1: joins as in the paper and blended")
    fig.tight_layout()
    fig.savefig(FIGURES / "piecewise_blend.png", dpi=110)
    plt.close(fig)


def tilt_figure() -> None:
    s = config.load("tilt-guard")
    g = s.controller.tilt_guard
    fig, ax = plt.subplots(figsize=(9, 3.5))
    free = ws.simulate(replace(s, controller=replace(s.controller, tilt_guard=None)))
    sat = ws.simulate(s)
    ax.plot(free.t, free.theta, lw=1, label="unsaturated (diverges at 6.2 s)")
    ax.plot(sat.t, sat.theta, lw=1, label="tilt_limits = [0.05, 0.7]")
    ax.axhline(math.pi / 4, color="0.3", ls=":", lw=1, label="pi/4")
    for lim in (g.theta_min, g.theta_max):
        ax.axhline(lim, color="0.5", ls="--", lw=0.8)
    ax.set_ylim(0.0, 1.7)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("theta (rad)")
    ax.set_title("tilt-guard: known-friction controller believing mu0 = 0.05 on a 0.45 wall")
    ax.legend(fontsize=8, loc="upper right", ncol=3)
    fig.tight_layout()
    fig.savefig(FIGURES / "tilt_guard.png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    piecewise_figure()
    tilt_figure()
