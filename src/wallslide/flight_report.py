"""A flight's metrics, files and figures: ``trajectory.csv`` (with the mode), ``summary.json`` (with
every transition), ``config.toml`` (the full resolved configuration) and ``path.png``, ``states.png``.

Plotting functions take ``ax=None`` / ``axes=None``, draw, and return what they drew.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from ._jit import backend_name
from ._outdir import Reservation, atomic_dir
from ._version import __version__
from .controllers import controller_spec
from .flight import FlightResult
from .layout import MODE_CONTACT, MODE_NAMES, PHASE_NAMES
from .metrics import SLIDE_TRANSIENT, flight_end_time, flight_metrics  # noqa: F401 (re-exported)

CSV_FORMAT = "%.12g"
MODE_COLORS = {"free": "#1f77b4", "contact": "#d62728"}
CONTACT_SHADE = "#f6d5d5"


def flight_summary(result: FlightResult, run: int = 0) -> dict[str, Any]:
    from .outputs import jsonable

    s = result.scenarios[run]
    m = flight_metrics(result, run)
    ok = m["reached_end"] and m["min_gap"] >= -1e-9
    return jsonable({
        "status": result.stop_reason[run],
        "message": ("completed" if ok else f"stopped at t = {result.t_stop[run]:g} s ({result.stop_reason[run]})"),
        "end_time": flight_end_time(result, run),
        "scenario": s.name,
        "controller": controller_spec(type(s.controller)),
        "gains": s.controller.preset,
        "seed": s.initial.seed,
        "initial_state": dict(zip(result.columns, [float(v) for v in result.rows[run, 0, :len(result.columns) - 8]])),
        "metrics": m,
        "transitions": result.transitions[run],
        "transitions_dropped": int(result.transitions_dropped[run]),
        "flight": {"start": s.flight.start, "x_wall": s.flight.x_wall, "restitution": s.flight.restitution,
                   "plastic_speed": s.flight.plastic_speed, "phases": [p.kind for p in s.flight.phases]},
        "engine": {"backend": backend_name(), "mode": s.engine.mode.value,
                   **({"rate": s.engine.rate, "plant_substep": s.engine.plant_substep} if s.engine.mode.value == "digital"
                      else {"rtol": s.engine.rtol, "atol": s.engine.atol})},
        "wallslide_version": __version__,
    })


def write_flight_csv(path: Path, result: FlightResult, run: int = 0) -> None:
    """trajectory.csv: t, the columns of the result (mode and phase as names), and the gap."""
    rows = result.rows[run]
    valid = np.isfinite(rows[:, 0])
    names = list(result.columns)
    i_mode, i_phase = names.index("mode"), names.index("phase")
    gap = result.gap(run)
    lines = [",".join(["t", *names, "gap"])]
    for k in np.flatnonzero(valid):
        cells = [CSV_FORMAT % result.t[k]]
        for j, v in enumerate(rows[k]):
            if j == i_mode:
                cells.append(MODE_NAMES[int(v)])
            elif j == i_phase:
                cells.append(PHASE_NAMES[int(v)])
            else:
                cells.append(CSV_FORMAT % v)
        cells.append(CSV_FORMAT % gap[k])
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _contact_spans(t: np.ndarray, mode: np.ndarray) -> list[tuple[float, float]]:
    spans, start = [], None
    for k in range(len(t)):
        on = mode[k] == MODE_CONTACT
        if on and start is None:
            start = t[k]
        if not on and start is not None:
            spans.append((start, t[k]))
            start = None
    if start is not None:
        spans.append((start, t[-1]))
    return spans


def plot_path(result: FlightResult, run: int = 0, ax: Axes | None = None, *, instants: int = 7) -> tuple[Figure, Axes]:
    """The x-y path of the cage centre coloured by mode, the wall, and the cage outline (with the thrust
    axis) at ``instants`` times spread over the run."""
    s = result.scenarios[run]
    if ax is None:
        fig = Figure(figsize=(6.0, 6.0))
        ax = fig.subplots()
        fig.subplots_adjust(left=0.12, right=0.97, top=0.92, bottom=0.1)
    else:
        fig = ax.figure  # type: ignore[assignment]
    valid = np.isfinite(result.rows[run, :, 0])
    x, y = result.column("x", run)[valid], result.column("y", run)[valid]
    theta, mode = result.column("theta", run)[valid], result.column("mode", run)[valid]
    r = s.plant.vehicle.r
    for name, code in (("free", 0), ("contact", 1)):
        xm = np.where(mode == code, x, np.nan)
        ym = np.where(mode == code, y, np.nan)
        ax.plot(xm, ym, color=MODE_COLORS[name], lw=1.5, label=f"cage centre, {name}")
    xw = s.flight.x_wall
    ylo, yhi = float(np.min(y)) - 2 * r, float(np.max(y)) + 2 * r
    ax.fill_betweenx([ylo, yhi], xw - 0.15, xw, color="0.75", hatch="///", edgecolor="0.5", lw=0)
    ax.axvline(xw, color="k", lw=1.2)
    ax.text(xw - 0.02, yhi, "wall", ha="right", va="top", rotation=90)
    # outlines at the start, the first impact, each phase switch, the end, then evenly spread times, each drawn
    # only if it does not overlap one already drawn
    tv = result.t[valid]
    moments = [0.0] + [d["t"] for d in result.transitions[run] if d["kind"].startswith("impact")][:1]
    moments += [d["t"] for d in result.transitions[run] if d["kind"] == "phase"] + [float(tv[-1])]
    moments += list(np.linspace(0.0, float(tv[-1]), 4 * instants))
    drawn: list[int] = []
    for tm in moments:
        k = min(int(np.searchsorted(tv, tm)), len(tv) - 1)
        if len(drawn) < instants and all(math.hypot(x[k] - x[j], y[k] - y[j]) > 1.3 * r for j in drawn):
            drawn.append(k)
    cages = []
    for k in drawn:
        cages.append(ax.add_patch(Circle((x[k], y[k]), r, fill=False, color="0.35", lw=0.8)))
        ax.plot([x[k], x[k] - r * math.sin(theta[k])], [y[k], y[k] + r * math.cos(theta[k])], color="0.35", lw=0.8)
    for d in result.transitions[run]:
        if d["kind"].startswith("impact"):
            ax.plot(xw + r, d["y"], marker="x", color="k", ms=6, ls="")
    ax.set_aspect("equal")
    ax.set_xlim(xw - 0.15, max(float(np.max(x)) + 1.5 * r, xw + 1.0))
    ax.set_ylim(ylo, yhi)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{s.name}: path (x: impacts; outlines with the thrust axis)")
    ax.legend(loc="lower right", fontsize=8)
    _time_labels(ax, cages, [float(tv[k]) for k in drawn], r)
    return fig, ax


def _time_labels(ax: Axes, cages: list[Circle], times: list[float], r: float) -> list[Any]:
    """Each cage outline's time, beside it: below, above, right or left of the outline, the first place
    whose box overlaps no outline and no label placed before (below if none is free). Placed after the
    axes' limits are final (the boxes are measured on the figure)."""
    renderer = ax.figure._get_renderer()  # type: ignore[union-attr]
    boxes = [c.get_window_extent(renderer) for c in cages]
    placed: list[Any] = []
    for cage, tm in zip(cages, times):
        cx, cy = cage.center
        text = None
        for dx, dy, ha, va in ((0.0, -1.08, "center", "top"), (0.0, 1.08, "center", "bottom"),
                               (1.08, 0.0, "left", "center"), (-1.08, 0.0, "right", "center")):
            if text is not None:
                text.remove()
            text = ax.annotate(f"{tm:.1f} s", (cx + dx * r, cy + dy * r), ha=ha, va=va, fontsize=7)
            box = text.get_window_extent(renderer)
            if not any(box.overlaps(b) for b in boxes) and not any(box.overlaps(p.get_window_extent(renderer))
                                                                   for p in placed):
                break
        else:  # no free side: below, as before
            text.remove()
            text = ax.annotate(f"{tm:.1f} s", (cx, cy - 1.08 * r), ha="center", va="top", fontsize=7)
        placed.append(text)
    return placed


def plot_flight_states(result: FlightResult, run: int = 0, axes: Any = None) -> tuple[Figure, list[Axes]]:
    """Gap, height and tilt over time, with their references, contact shaded."""
    if axes is None:
        fig = Figure(figsize=(7.0, 7.0))
        axs = list(fig.subplots(4, 1, sharex=True))
        fig.subplots_adjust(left=0.12, right=0.97, top=0.94, bottom=0.07, hspace=0.12)
    else:
        axs = list(axes)
        fig = axs[0].figure
    s = result.scenarios[run]
    valid = np.isfinite(result.rows[run, :, 0])
    t = result.t[valid]
    col = {name: result.column(name, run)[valid] for name in ("x", "y", "y_d", "x_d", "theta", "theta_ref",
                                                             "normal_force", "mode")}
    gap = result.gap(run)[valid]
    r = s.plant.vehicle.r
    axs[0].plot(t, gap, label="gap x - r - x_wall")
    axs[0].plot(t, col["x_d"] - r - s.flight.x_wall, "--", label="reference")
    axs[0].set_ylabel("gap (m)")
    axs[1].plot(t, col["y"], label="y")
    axs[1].plot(t, col["y_d"], "--", label="y_d")
    axs[1].set_ylabel("y (m)")
    axs[2].plot(t, col["theta"], label="theta")
    axs[2].plot(t, col["theta_ref"], "--", label="theta reference")
    axs[2].set_ylabel("theta (rad)")
    axs[3].plot(t, col["normal_force"], label="N = u1 sin(theta) (contact)")
    axs[3].set_ylabel("N (N)")
    axs[3].set_xlabel("t (s)")
    for ax in axs:
        for a, b in _contact_spans(t, col["mode"]):
            ax.axvspan(a, b, color=CONTACT_SHADE, lw=0)
        ax.legend(loc="upper right", fontsize=7)
    axs[0].set_title(f"{s.name}: states (contact shaded)")
    return fig, axs


def write_flight(out: Path, result: FlightResult, *, figures: bool = True,
                 reservation: Reservation | None = None) -> dict[str, Any]:
    """trajectory.csv, summary.json, config.toml and figures of run 0, atomically. Returns the summary."""
    from .outputs import dumps_json, write_run_config

    summary = flight_summary(result, 0)
    with atomic_dir(out, reservation=reservation) as tmp:
        write_flight_csv(tmp / "trajectory.csv", result, 0)
        write_run_config(tmp, out, result.scenarios[0])
        (tmp / "summary.json").write_text(dumps_json(summary), encoding="utf-8")
        if figures:
            fig, _ = plot_path(result)
            fig.savefig(tmp / "path.png", dpi=130)
            fig, _ = plot_flight_states(result)
            fig.savefig(tmp / "states.png", dpi=130)
    return summary
