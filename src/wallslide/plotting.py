"""Figures in the spirit of the paper's Figs. 3-8. Functions draw on axes they are given (or new
ones), return what they drew, and never show or save anything.

A run that did not complete is never plotted silently: its status is written on the figure.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from .result import SimulationResult

COLORS = {"actual": "#1f77b4", "desired": "#d62728", "mu1": "#1f77b4", "mu2": "#ff7f0e", "mu0": "#2ca02c",
          "bound": "#7f7f7f"}


def _axes(n: int, axes: Sequence[Axes] | None, figsize: tuple[float, float]) -> tuple[Figure, list[Axes]]:
    if axes is not None:
        axs = list(axes)
        return axs[0].figure, axs  # type: ignore[return-value]
    fig = Figure(figsize=figsize)
    axs = list(np.atleast_1d(fig.subplots(n, 1, sharex=True)))
    # fixed margins: constrained layout would double the cost of saving
    fig.subplots_adjust(left=0.12, right=0.97, top=1.0 - 0.45 / figsize[1], bottom=0.5 / figsize[1], hspace=0.15)
    return fig, axs


def _single_axes(ax: Axes | None) -> tuple[Figure, Axes]:
    """The given axes and their figure, or one new 7 x 3.6 in figure with fixed margins."""
    if ax is not None:
        return ax.figure, ax  # type: ignore[return-value]
    fig = Figure(figsize=(7.0, 3.6))
    ax = fig.subplots()
    fig.subplots_adjust(left=0.12, right=0.97, top=0.88, bottom=0.14)
    return fig, ax


def _breakpoints(ax: Axes, result: SimulationResult) -> None:
    s = result.scenario
    times = sorted(set(s.trajectory.breakpoints()) | set(s.plant.mu0.switch_times))
    for tb in times:
        if 0 < tb < s.duration:
            ax.axvline(tb, color="0.85", lw=0.8, zorder=0)


def annotate_status(fig: Figure, result: SimulationResult) -> None:
    """Write the run's status on the figure when it is not ``completed``."""
    st = result.status
    if not st.ok:
        fig.suptitle(f"WARNING: {st.message}", color="#b00000", fontsize=10)


def plot_states(result: SimulationResult, axes: Sequence[Axes] | None = None) -> tuple[Figure, list[Axes]]:
    """Height, vertical velocity, tilt and angular velocity against their references (cf. Figs. 3, 5, 7)."""
    fig, axs = _axes(4, axes, (7.0, 7.5))
    t = result.t
    rows = [("y", "y_d", "height y [m]"), ("vy", "vy_d", "velocity $v_y$ [m/s]"),
            ("theta", "theta_d", r"tilt $\theta$ [rad]"), ("omega", None, r"$\omega$ [rad/s]")]
    for ax, (name, ref, label) in zip(axs, rows):
        if ref is not None:
            ax.plot(t, result.channel(ref), color=COLORS["desired"], lw=1.2, ls="--", label="desired")
        else:
            ax.axhline(0.0, color=COLORS["desired"], lw=1.2, ls="--", label="desired")
        ax.plot(t, result.channel(name), color=COLORS["actual"], lw=1.2, label="actual")
        ax.set_ylabel(label)
        ax.grid(True, lw=0.4, alpha=0.6)
        _breakpoints(ax, result)
    axs[0].legend(loc="best", fontsize=8)
    axs[-1].set_xlabel("time t [s]")
    axs[0].set_title(_title(result), fontsize=10)
    if axes is None:
        annotate_status(fig, result)
    return fig, axs


def plot_estimates(result: SimulationResult, ax: Axes | None = None, *, which: Sequence[str] | None = None,
                   labels: Sequence[str] | None = None, show_bounds: bool = True) -> tuple[Figure, Axes]:
    """The controller's estimates (default: all of them) against the true mu0(t), with the
    projection's bounds for a projected controller (cf. Figs. 4, 6, 8)."""
    created = ax is None
    fig, ax = _single_axes(ax)
    t = result.t
    names = {"mu1_hat": r"$\hat\mu_1$ (position channel)", "mu2_hat": r"$\hat\mu_2$ (attitude channel)"}
    palette = [COLORS["mu1"], COLORS["mu2"], "#9467bd", "#8c564b", "#e377c2", "#17becf"]
    which = tuple(result.estimate_names if which is None else which)
    for k, name in enumerate(which):
        color = COLORS["mu1"] if name == "mu1_hat" else COLORS["mu2"] if name == "mu2_hat" else palette[k % 6]
        ax.plot(t, result.channel(name), color=color, lw=1.2,
                label=(labels[k] if labels else names.get(name, name)))
    ax.step(t, result.mu0, where="post", color=COLORS["mu0"], lw=1.5, ls="--", label=r"true $\mu_0$")
    pr = result.scenario.controller.projection
    if show_bounds and pr is not None:
        ax.axhline(pr.bound, color=COLORS["bound"], lw=1.0, ls=":", label=r"bound $B+\varsigma$")
        ax.axhline(-pr.bound, color=COLORS["bound"], lw=1.0, ls=":")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("friction coefficient")
    ax.grid(True, lw=0.4, alpha=0.6)
    ax.legend(loc="best", fontsize=8)
    _breakpoints(ax, result)
    ax.set_title(_title(result), fontsize=10)
    if created:
        annotate_status(fig, result)
    return fig, ax  # type: ignore[return-value]


def plot_tracking_errors(result: SimulationResult, axes: Sequence[Axes] | None = None) -> tuple[Figure, list[Axes]]:
    """Tracking errors y - y_d and theta - theta_d."""
    fig, axs = _axes(2, axes, (7.0, 4.2))
    t = result.t
    axs[0].plot(t, result.y - result.y_d, color=COLORS["actual"], lw=1.1)
    axs[0].set_ylabel(r"$y - y_d$ [m]")
    axs[1].plot(t, result.theta - result.theta_d, color=COLORS["actual"], lw=1.1)
    axs[1].set_ylabel(r"$\theta - \theta_d$ [rad]")
    for ax in axs:
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.grid(True, lw=0.4, alpha=0.6)
        _breakpoints(ax, result)
    axs[-1].set_xlabel("time t [s]")
    axs[0].set_title(_title(result), fontsize=10)
    if axes is None:
        annotate_status(fig, result)
    return fig, axs


def _title(result: SimulationResult) -> str:
    s = result.scenario
    ctl = s.controller
    preset = f", gains '{ctl.preset}'" if ctl.preset else ""
    return f"{s.name}: {ctl.label} controller{preset}, {s.engine.mode.value} mode"


def standard_figures(result: SimulationResult) -> dict[str, Any]:
    """The figures ``wallslide run`` writes: name -> Figure."""
    figs: dict[str, Any] = {"states": plot_states(result)[0], "errors": plot_tracking_errors(result)[0]}
    if result.estimate_names:
        figs["estimates"] = plot_estimates(result, which=result.estimate_names)[0]
    return figs


def plot_envelope(t: np.ndarray, envelope: dict[str, np.ndarray], n_runs: int, title: str,
                  ax: Axes | None = None) -> tuple[Figure, Axes]:
    """Median and 5-95 % band over runs of y - y_d against time (Monte Carlo)."""
    fig, ax = _single_axes(ax)
    ax.fill_between(t, envelope["q05"], envelope["q95"], color=COLORS["actual"], alpha=0.25, lw=0,
                    label="5-95 % of runs")
    ax.plot(t, envelope["q50"], color=COLORS["actual"], lw=1.2, label="median")
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(r"$y - y_d$ [m]")
    ax.grid(True, lw=0.4, alpha=0.6)
    ax.legend(loc="best", fontsize=8)
    stopped = n_runs - int(envelope["running"].min()) if "running" in envelope else 0
    note = f"; {stopped} stopped early, the band covers the runs still running" if stopped else ""
    ax.set_title(f"{title} ({n_runs} runs{note})", fontsize=10, color="#b00000" if stopped else "black")
    return fig, ax


def plot_histograms(columns: dict[str, tuple[list[float | None], str]], title: str) -> Figure:
    """One histogram per metric; runs where the metric does not exist (e.g. never settles) are counted apart."""
    fig = Figure(figsize=(4.0 * len(columns), 3.4))
    axs = np.atleast_1d(fig.subplots(1, len(columns)))
    fig.subplots_adjust(left=0.07, right=0.98, top=0.84, bottom=0.16, wspace=0.3)
    for ax, (name, (values, unit)) in zip(axs, columns.items()):
        finite = [v for v in values if v is not None and np.isfinite(v)]
        missing = len(values) - len(finite)
        if finite:
            ax.hist(finite, bins=30, color=COLORS["actual"], alpha=0.8)
        ax.set_xlabel(f"{name} [{unit}]")
        ax.set_ylabel("runs")
        ax.grid(True, lw=0.4, alpha=0.6)
        if missing:
            ax.set_title(f"{missing} of {len(values)} runs: never / n/a", fontsize=8, color="#b00000")
    fig.suptitle(title, fontsize=10)
    return fig
