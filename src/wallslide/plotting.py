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


HOVER_COLOR = "#dbe8f4"
JOIN_COLOR = "0.6"


def joins(scenario: Any) -> list[float]:
    """Times inside the run where the desired trajectory has a join or mu0 switches, s."""
    s = scenario
    traj = s.trajectory
    # a blended piecewise trajectory: its joins' centres, not both ends of every blend
    tj = traj.joins() if getattr(traj, "blend", 0.0) else traj.breakpoints()
    times = sorted(set(tj) | set(s.plant.mu0.switch_times))
    return [float(tb) for tb in times if 0 < tb < s.duration]


def hover_windows(scenario: Any) -> list[tuple[float, float]]:
    """The intervals of the run where the desired height is constant (a hover), s."""
    from .trajectories import AMP, C1, C2, C3, T_END, T_START

    out: list[tuple[float, float]] = []
    for row in scenario.trajectory.table():
        if row[C1] == 0.0 and row[C2] == 0.0 and row[C3] == 0.0 and row[AMP] == 0.0:
            t0, t1 = float(row[T_START]), min(float(row[T_END]), scenario.duration)
            if t1 > t0:
                if out and abs(out[-1][1] - t0) < 1e-12:
                    out[-1] = (out[-1][0], t1)
                else:
                    out.append((t0, t1))
    return out


def shade_phases(ax: Axes, scenario: Any) -> list[Any]:
    """Shade the hovers and mark the joins (and switches of mu0) of a run on ``ax``; returns the artists."""
    drawn: list[Any] = [ax.axvspan(t0, t1, color=HOVER_COLOR, lw=0, zorder=0) for t0, t1 in hover_windows(scenario)]
    drawn += [ax.axvline(tb, color=JOIN_COLOR, lw=0.8, ls="--", zorder=0.5) for tb in joins(scenario)]
    return drawn


def phase_legend_handles(scenario: Any) -> list[tuple[Any, str]]:
    """Legend entries (handle, text) for what :func:`shade_phases` draws for this scenario."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    out: list[tuple[Any, str]] = []
    if hover_windows(scenario):
        out.append((Patch(color=HOVER_COLOR, lw=0), "hover"))
    if joins(scenario):
        what = ("join / mu0 change" if scenario.plant.mu0.switch_times and scenario.trajectory.breakpoints()
                else "mu0 change" if scenario.plant.mu0.switch_times else "join")
        out.append((Line2D([], [], color=JOIN_COLOR, lw=0.8, ls="--"), what))
    return out


def legend_with_phases(ax: Axes, scenario: Any) -> Any:
    """``ax``'s legend: its labelled artists, then the entries of :func:`phase_legend_handles` for what
    :func:`shade_phases` drew (the report's figures put the same entries in their figure legend).
    Returns the legend (None when there is nothing to name)."""
    handles, labels = ax.get_legend_handles_labels()
    for h, text in phase_legend_handles(scenario):
        handles.append(h)
        labels.append(text)
    return ax.legend(handles, labels, loc="best", fontsize=8) if handles else None


def _breakpoints(ax: Axes, result: SimulationResult) -> None:
    shade_phases(ax, result.scenario)


def annotate_status(fig: Figure, result: SimulationResult) -> None:
    """Write the run's status on the figure when it is not ``completed``."""
    st = result.status
    if not st.ok:
        fig.suptitle(f"WARNING: {st.message}", color="#b00000", fontsize=10)


def _finish(fig: Figure, axs: list[Axes], result: SimulationResult, axes: Sequence[Axes] | None,
            title_always: bool = False) -> tuple[Figure, list[Axes]]:
    """The time axis's label on the last panel; on a figure of our own (``axes`` None) the run's title
    and its status note (the title also on given axes when ``title_always``)."""
    axs[-1].set_xlabel("time t [s]")
    if title_always or axes is None:
        axs[0].set_title(_title(result), fontsize=10)
    if axes is None:
        annotate_status(fig, result)
    return fig, axs


def plot_states(result: SimulationResult, axes: Sequence[Axes] | None = None, *,
                legend: bool = True) -> tuple[Figure, list[Axes]]:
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
    guard = result.scenario.controller.tilt_guard
    if guard is not None:  # the limits the tilt saturation keeps theta in (docs/tilt-and-joins.md)
        for k, value in enumerate((guard.theta_min, guard.theta_max)):
            axs[2].axhline(value, color=COLORS["bound"], lw=1.0, ls=":",
                           label=r"tilt limits $\theta_{min}$, $\theta_{max}$" if k == 0 else None)
        if legend:
            axs[2].legend(loc="best", fontsize=8)
    if legend:
        legend_with_phases(axs[0], result.scenario)
    return _finish(fig, axs, result, axes, title_always=True)


def plot_estimates(result: SimulationResult, ax: Axes | None = None, *, which: Sequence[str] | None = None,
                   labels: Sequence[str] | None = None, show_bounds: bool = True,
                   legend: bool = True) -> tuple[Figure, Axes]:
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
    _breakpoints(ax, result)
    if legend:
        legend_with_phases(ax, result.scenario)
    ax.set_title(_title(result), fontsize=10)
    if created:
        annotate_status(fig, result)
    return fig, ax  # type: ignore[return-value]


def plot_tracking_errors(result: SimulationResult, axes: Sequence[Axes] | None = None, *,
                         legend: bool = True) -> tuple[Figure, list[Axes]]:
    """Tracking errors y - y_d and theta - theta_d (the legend names the joins and mu0 changes marked)."""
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
    if legend:
        legend_with_phases(axs[0], result.scenario)
    return _finish(fig, axs, result, axes, title_always=True)


def plot_abs_errors(result: SimulationResult, axes: Sequence[Axes] | None = None, *, color: str | None = None,
                    label: str | None = None) -> tuple[Figure, list[Axes]]:
    """abs(y - y_d) and abs(theta - theta_d) on a log scale (exact zeros are not drawn), hovers shaded."""
    fig, axs = _axes(2, axes, (7.0, 4.2))
    t = result.t
    for ax, (name, ref, ylabel) in zip(axs, (("y", "y_d", r"$|y - y_d|$ [m]"),
                                             ("theta", "theta_d", r"$|\theta - \theta_d|$ [rad]"))):
        err = np.abs(result.channel(name) - result.channel(ref))
        ax.plot(t, np.where(err > 0, err, np.nan), color=color or COLORS["actual"], lw=1.0, label=label)
        ax.set_yscale("log")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="major", lw=0.4, alpha=0.6)
        _breakpoints(ax, result)
    return _finish(fig, axs, result, axes)


def plot_inputs(result: SimulationResult, axes: Sequence[Axes] | None = None, *,
                color: str | None = None) -> tuple[Figure, list[Axes]]:
    """The inputs u1 (thrust, N) and u2 (torque, N m) and the wall's normal force N = u1 sin(theta)."""
    fig, axs = _axes(3, axes, (7.0, 5.4))
    t = result.t
    for ax, (name, ylabel) in zip(axs, (("u1", "thrust $u_1$ [N]"), ("u2", "torque $u_2$ [N m]"),
                                        ("normal_force", "normal force $N$ [N]"))):
        ax.plot(t, result.channel(name), color=color or COLORS["actual"], lw=1.0)
        ax.set_ylabel(ylabel)
        ax.grid(True, lw=0.4, alpha=0.6)
        _breakpoints(ax, result)
    return _finish(fig, axs, result, axes)


def plot_rotor_forces(result: SimulationResult, axes: Sequence[Axes] | None = None) -> tuple[Figure, list[Axes]]:
    """The applied rotor forces f1, f2 (N) with the actuator's limits f_min, f_max, the time the
    command was cut to them shaded; below, the commanded thrust u1 (N) against the applied f1 + f2.
    See docs/actuators.md."""
    fig, axs = _axes(2, axes, (7.0, 5.0))
    t = result.t
    valid = result.valid
    saturated = np.where(valid, result.rotor_saturated, 0.0) > 0.5
    ax = axs[0]
    ax.plot(t, result.f1, color=COLORS["actual"], lw=1.0, label="$f_1$ (wall side)")
    ax.plot(t, result.f2, color=COLORS["mu2"], lw=1.0, label="$f_2$ (far side)")
    limits = result.scenario.plant.actuator.limits()
    if limits is not None:
        for value, label in zip(limits, ("$f_{min}$", "$f_{max}$")):
            ax.axhline(value, color=COLORS["bound"], lw=1.0, ls="--")
            ax.annotate(label, (1.0, value), xycoords=("axes fraction", "data"), xytext=(-28, 3),
                        textcoords="offset points", fontsize=8, color=COLORS["bound"])
    for a in axs:
        if saturated.any():
            a.fill_between(t, 0, 1, where=saturated, transform=a.get_xaxis_transform(), color="#f4c7c3",
                           alpha=0.6, lw=0, label="rotor saturated" if a is ax else None)
        a.grid(True, lw=0.4, alpha=0.6)
    ax.set_ylabel("rotor force [N]")
    ax.legend(loc="best", fontsize=8)
    axs[1].plot(t, result.u1, color=COLORS["desired"], lw=1.0, ls="--", label="commanded $u_1$")
    axs[1].plot(t, result.f1 + result.f2, color=COLORS["actual"], lw=1.0, label="applied $f_1 + f_2$")
    axs[1].set_ylabel("thrust [N]")
    axs[1].legend(loc="best", fontsize=8)
    return _finish(fig, axs, result, axes)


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
    if type(result.scenario.plant.actuator).limited:
        figs["rotor_forces"] = plot_rotor_forces(result)[0]
    return figs


def plot_envelope(t: np.ndarray, envelope: dict[str, np.ndarray], n_runs: int, title: str,
                  ax: Axes | None = None, ylabel: str = r"$y - y_d$ [m]") -> tuple[Figure, Axes]:
    """Median and 5-95 % band over runs of the tracking error (``ylabel``: y - y_d, or a run in space's b - b_d)
    against time (Monte Carlo)."""
    fig, ax = _single_axes(ax)
    ax.fill_between(t, envelope["q05"], envelope["q95"], color=COLORS["actual"], alpha=0.25, lw=0,
                    label="5-95 % of runs")
    ax.plot(t, envelope["q50"], color=COLORS["actual"], lw=1.2, label="median")
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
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
