"""``wallslide animate``: a run as a movie: the wall, the cage and its rotors, the thrust, the wall's
normal and friction forces as arrows, and the controller's estimates as gauges beside the true mu0.

The run is read from its output directory (``trajectory.csv`` and ``config.toml``, see
:mod:`wallslide.rundir`) or taken from a result, and decimated to the frame rate: frame k shows
the run at ``t0 + k / fps`` (every channel interpolated linearly between the output samples), up
to the last sample, so a run of duration T gives ``floor(T * fps) + 1`` frames.

Drawing is blitted: the figure's static parts (axes, the wall, the height trace) are drawn once, and
each frame restores them and draws only the twenty or so artists that move. MP4 goes through
ffmpeg (matplotlib's :class:`~matplotlib.animation.FFMpegWriter`, H.264), GIF through Pillow
(matplotlib's :class:`~matplotlib.animation.PillowWriter`); both are fed the blitted canvas.

The camera follows the desired height y_d: the desired cage is the dashed circle at the centre of
the scene, the vehicle sits at ``y - y_d`` from it, and the marks on the wall (labelled with their
height) scroll by.

A flight (docs/flight.md) is drawn the same way, with what a flight has besides: the cage flies
in x (its gap to the wall, the dashed desired cage at the supervisor's x_d), each impact leaves a
mark on the wall at its height, the readout names the mode and the phase, and the panel below the
gauges is the x-y path (solid in contact) with the impacts marked and the cage's position now.
"""

from __future__ import annotations

import math
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
from matplotlib.animation import FFMpegWriter, PillowWriter
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, FancyArrowPatch, Rectangle
from numpy.typing import NDArray

from .config import ConfigError
from .rundir import RunOutput, as_run

FORMATS = ("mp4", "gif")
FPS_MIN, FPS_MAX = 1, 60
#: GIF frame delays are whole hundredths of a second, and viewers slow down delays under 0.02 s
GIF_MAX_FPS = 50
#: a GIF is assembled in memory (about 0.25 MB a frame at 640 x 360): 60 s at 30 fps
GIF_MAX_FRAMES = 1800
MP4_MAX_FRAMES = 200_000
FIGSIZE = (8.0, 4.5)  #: inches; 16:9
DPI = {"mp4": 120, "gif": 80}  #: 960 x 540 and 640 x 360 pixels
FRICTION_LENGTH = 1.2  #: cage radii: the length of the friction arrow at the run's largest friction force
FRICTION_X = 0.08  #: cage radii from the wall: where the friction arrow runs, along the wall at the contact point
COLORS = {"cage": "#222222", "rotor": "#555555", "thrust": "#d62728", "normal": "#2ca02c",
          "friction": "#ff7f0e", "desired": "#1f77b4", "mu0": "#2ca02c", "wall": "#d9d4c7"}
ESTIMATE_COLORS = ("#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf")


class AnimationError(ConfigError):
    """A request ``animate`` cannot carry out (bad frame rate, format, output name): one line."""


def ffmpeg_available() -> bool:
    """Whether matplotlib finds ffmpeg (``rcParams['animation.ffmpeg_path']``, on PATH by default)."""
    return bool(FFMpegWriter.isAvailable())


def default_format() -> str:
    """``mp4`` when ffmpeg is available, else ``gif``."""
    return "mp4" if ffmpeg_available() else "gif"


def format_of(path: Path) -> str:
    """The format of an output file by its extension; :class:`AnimationError` for anything else."""
    if Path(path).is_dir():
        raise AnimationError(f"--out = '{path}': is a directory; give a file name (FILE.mp4 or FILE.gif)")
    ext = Path(path).suffix.lower().lstrip(".")
    if ext not in FORMATS:
        raise AnimationError(f"--out = '{path}': unknown format '{Path(path).suffix or '(no extension)'}'; "
                             "give a file ending in .mp4 (needs ffmpeg) or .gif")
    return ext


def frame_times(t: NDArray[np.float64], fps: int) -> NDArray[np.float64]:
    """Times of the frames: ``t[0] + k / fps`` for k = 0, 1, ... up to the last sample."""
    span = float(t[-1] - t[0])
    n = int(math.floor(span * fps + 1e-9)) + 1
    return t[0] + np.arange(n) / fps


def check_request(t: NDArray[np.float64], fps: int, fmt: str, out: str | Path | None = None) -> int:
    """The number of frames of a run sampled at the times ``t`` (s), after checking the frame rate and the format
    (for the output file ``out``, named in the messages); :class:`AnimationError`."""
    if not isinstance(fps, (int, np.integer)) or isinstance(fps, bool) or not FPS_MIN <= fps <= FPS_MAX:
        raise AnimationError(f"--fps = {fps!r}: must be an integer from {FPS_MIN} to {FPS_MAX}")
    if fmt not in FORMATS:
        raise AnimationError(f"format '{fmt}': must be one of {', '.join(FORMATS)}")
    if fmt == "gif" and fps > GIF_MAX_FPS:
        raise AnimationError(f"--fps = {fps}: a GIF plays at most {GIF_MAX_FPS} frames per second (its delays are "
                             "whole hundredths of a second); use a lower --fps, or .mp4")
    n = frame_times(t, fps).size
    limit = GIF_MAX_FRAMES if fmt == "gif" else MP4_MAX_FRAMES
    if n > limit:
        raise AnimationError(f"--fps = {fps}: {n} frames for {t[-1] - t[0]:g} s; a {fmt.upper()} is "
                             f"written with at most {limit}" + ("; use a lower --fps, or .mp4" if fmt == "gif" else ""))
    if fmt == "mp4" and not ffmpeg_available():
        gif = Path(out).with_suffix(".gif") if out is not None else Path("FILE.gif")
        where = f"--out = '{out}': " if out is not None else ""
        raise AnimationError(f"{where}writing MP4 needs ffmpeg, which was not found on PATH; install it, or write a "
                             f"GIF (--out {gif})")
    return n


def decimate(run: RunOutput, times: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """Every channel of the run at ``times`` (linear interpolation between output samples)."""
    return {name: np.interp(times, run.t, values) for name, values in run.data.items()}


def _nice_step(span: float) -> float:
    raw = span / 4.0
    mag = 10.0 ** math.floor(math.log10(raw))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * mag >= raw:
            return m * mag
    return 10.0 * mag  # pragma: no cover


@dataclass
class Scene:
    """The figure of an animation and how to draw frame k on it (see :func:`build_scene`)."""

    figure: Figure
    axes: dict[str, Axes]
    frames: dict[str, NDArray[np.float64]]  #: every channel at the frame times
    artists: list[Any]  #: the artists that move, redrawn every frame
    run: RunOutput
    parts: dict[str, Any] = field(default_factory=dict)  #: the moving artists by name ("cage", "arm", "gauges", ...)
    #: the force arrows of the frame last drawn, ((x0, y0), (x1, y1)) in scene coordinates (m): "thrust" and
    #: "normal" at force_scale m per N, "friction" at friction_scale m per N
    vectors: dict[str, tuple[tuple[float, float], tuple[float, float]]] = field(default_factory=dict)
    force_scale: float = 0.0
    #: m per N of the friction arrow: the largest friction force of the run is an arrow of
    #: FRICTION_LENGTH cage radii (never less than force_scale); its legend entry gives the ratio
    friction_scale: float = 0.0
    _update: Any = None
    _background: Any = None

    @property
    def n_frames(self) -> int:
        return int(self.frames["t"].size)

    @property
    def size(self) -> tuple[int, int]:
        """Width and height of a frame, pixels."""
        w, h = self.figure.get_size_inches() * self.figure.dpi
        return int(round(w)), int(round(h))

    def update(self, k: int) -> list[Any]:
        """Move the artists to frame ``k``; returns them."""
        self._update(k)
        return self.artists

    def render(self, k: int) -> memoryview:
        """Frame ``k`` as RGBA bytes (blitted: the static parts restored, the moving ones drawn)."""
        canvas = self.figure.canvas
        if self._background is None:  # the static parts alone (again after a still)
            for a in self.artists:
                a.set_animated(True)
            canvas.draw()
            self._background = canvas.copy_from_bbox(self.figure.bbox)
        canvas.restore_region(self._background)
        self._update(k)
        for a in self.artists:
            self.figure.draw_artist(a)
        return canvas.buffer_rgba()

    def still(self, k: int) -> Figure:
        """The figure showing frame ``k`` in full (a normal draw, for savefig; :meth:`render`
        afterwards starts from the static parts again)."""
        self._update(k)
        for a in self.artists:
            a.set_animated(False)
        self._background = None
        return self.figure


def build_scene(run: Any, fps: int = 30, dpi: float = 80.0) -> Scene:
    """The animation's figure for a run (an output directory, a result or a :class:`RunOutput`),
    with its frames at ``fps``. Nothing is drawn until :meth:`Scene.render` or a savefig."""
    run = as_run(run)
    s = run.scenario
    f = decimate(run, frame_times(run.t, fps))
    fig = Figure(figsize=FIGSIZE, dpi=dpi)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.0, right=1.0, top=1.0, bottom=0.0)
    view = _wall_view(fig, run, f)
    gauges = _gauges(fig, run, f)
    height = _height_plot(fig, run, view)
    preset = f", gains '{s.controller.preset}'" if s.controller.preset else ""
    fig.text(0.5, 0.985, f"{s.name}: {s.controller.label} controller{preset}, {s.engine.mode.value} mode, seed "
             f"{s.initial.seed}", ha="center", va="top", fontsize=9)
    if run.status and run.status != "completed":
        fig.text(0.5, 0.945, f"run stopped: {run.message}", ha="center", va="top", fontsize=7, color="#b00000")
    ax = view.ax
    view.clock = ax.text(0.97, 0.975, "", transform=ax.transAxes, ha="right", va="top", fontsize=8)
    view.readout = ax.text(0.97, 0.02, "", transform=ax.transAxes, ha="right", va="bottom", fontsize=7,
                           linespacing=1.3)
    artists: list[Any] = [view.marks, *view.mark_labels, view.tilt_d, view.cage, view.arm, *view.rotors, view.thrust,
                          view.normal, view.friction, *gauges.bars, gauges.mu0_line, *gauges.value_texts,
                          height.cursor, height.dot, view.clock, view.readout]
    if view.flight:  # what moves in a flight besides: the desired cage, the impacts' marks on the wall
        artists += [view.desired, view.hit_marks]
    for a in artists:
        a.set_animated(True)
    vectors: dict[str, Any] = {}
    parts = {"cage": view.cage, "arm": view.arm, "rotors": view.rotors, "thrust": view.thrust, "normal": view.normal,
             "friction": view.friction, "gauges": gauges.bars, "mu0": gauges.mu0_line,
             "gauge_values": gauges.value_texts, "clock": view.clock, "readout": view.readout, "marks": view.marks,
             "mark_labels": view.mark_labels, "cursor": height.cursor, "desired": view.desired,
             "impacts": view.hit_marks}
    update = _frame_update(f, float(s.plant.vehicle.r), view, gauges, height, vectors, run)
    return Scene(fig, {"scene": ax, "gauges": gauges.ax, "height": height.ax}, f, artists, run, parts, vectors,
                 view.force_scale, view.friction_scale, update)


def _wall_view(fig: Figure, run: RunOutput, f: dict[str, NDArray[np.float64]]) -> SimpleNamespace:
    """The scene: camera on y_d; x: wall face at 0, cage centre at r (a flight's at x - x_wall); the cage, its
    arm and rotors, the desired tilt (and cage), the height marks on the wall (and the impacts') and the force
    arrows (not yet placed)."""
    s = run.scenario
    r = float(s.plant.vehicle.r)
    m, g = float(s.plant.vehicle.m), float(s.plant.vehicle.g)
    ax = fig.add_axes((0.085, 0.03, 0.40, 0.86))
    half_h = 3.6 * r
    flight = run.is_flight
    x_wall = float(s.flight.x_wall) if flight else 0.0
    n_frames = f["t"].size
    # a flight's cage centre is at x - x_wall from the wall's face; on the wall it is at r
    cage_x = f["x"] - x_wall if flight else np.full(n_frames, r)
    desired_x = f["x_d"] - x_wall if flight else np.full(n_frames, r)
    reach = float(np.nanmax(np.concatenate([cage_x, desired_x]))) if flight else r
    ax.set_xlim(-1.0 * r, max(3.2 * r, reach + 1.6 * r))
    ax.set_ylim(-half_h, half_h)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.add_patch(Rectangle((-2.0 * r, -10 * half_h), 2.0 * r, 20 * half_h, facecolor=COLORS["wall"],
                           edgecolor="none", zorder=0))
    ax.axvline(0.0, color="#8a8270", lw=1.5, zorder=1)
    desired = Circle((r, 0.0), r, fill=False, ls="--", lw=1.0, color=COLORS["desired"], zorder=2)
    ax.add_patch(desired)
    (hit_marks,) = ax.plot([], [], ls="", marker="x", ms=7, mew=1.6, color="#b00000", zorder=6)
    ax.text(0.02, 0.98, "wall", transform=ax.transAxes, fontsize=7, va="top", color="#5a5345")
    force_scale = 2.6 * r / (m * g)  # m per N: the hover thrust is an arrow of 2.6 r
    fr_max = float(np.max(np.abs(f["friction_force"]), initial=0.0, where=np.isfinite(f["friction_force"])))
    # friction is a few tenths of a newton against about 10 N of thrust: at the thrust's scale its arrow
    # would be a stub, so it has its own scale, the largest friction force an arrow of FRICTION_LENGTH r
    friction_scale = max(force_scale, FRICTION_LENGTH * r / fr_max) if fr_max > 0 else force_scale
    step = _nice_step(2 * half_h)
    n_marks = int(2 * half_h / step) + 3
    marks = LineCollection([], colors="#6f6757", linewidths=1.0, zorder=1)
    ax.add_collection(marks)
    mark_labels = [ax.text(-0.03, 0.0, "", transform=ax.get_yaxis_transform(), ha="right", va="center",
                           fontsize=7, clip_on=False) for _ in range(n_marks)]
    cage = Circle((r, 0.0), r, fill=False, lw=2.0, color=COLORS["cage"], zorder=4)
    ax.add_patch(cage)
    (arm,) = ax.plot([], [], color=COLORS["rotor"], lw=2.5, solid_capstyle="round", zorder=5)
    rotors = [ax.plot([], [], color=COLORS["rotor"], lw=3.0, solid_capstyle="round", zorder=5)[0] for _ in range(2)]
    (tilt_d,) = ax.plot([], [], color=COLORS["desired"], lw=0.8, ls="--", zorder=3)

    def arrow(color: str, label: str) -> FancyArrowPatch:
        a = FancyArrowPatch((0, 0), (0, 0), arrowstyle="-|>", mutation_scale=10, lw=1.8, color=color, zorder=6,
                            shrinkA=0, shrinkB=0, label=label)
        ax.add_patch(a)
        return a

    thrust = arrow(COLORS["thrust"], "thrust $u_1$")
    normal = arrow(COLORS["normal"], "normal force $N$")
    ratio = friction_scale / force_scale
    friction = arrow(COLORS["friction"], "friction" if ratio < 1.0001 else f"friction (x{ratio:.3g})")
    friction.set_mutation_scale(12)
    ax.legend(handles=[thrust, normal, friction], loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, fontsize=7,
              frameon=False, borderaxespad=0.2, handlelength=1.2, columnspacing=0.8)
    return SimpleNamespace(ax=ax, half_h=half_h, step=step, n_marks=n_marks, marks=marks, mark_labels=mark_labels,
                           cage=cage, arm=arm, rotors=rotors, tilt_d=tilt_d, thrust=thrust, normal=normal,
                           friction=friction, force_scale=force_scale, friction_scale=friction_scale, flight=flight,
                           x_wall=x_wall, cage_x=cage_x, desired_x=desired_x, desired=desired, hit_marks=hit_marks)


def _gauges(fig: Figure, run: RunOutput, f: dict[str, NDArray[np.float64]]) -> SimpleNamespace:
    """The gauges: each estimate beside the true mu0 (bars, to be set per frame)."""
    s = run.scenario
    names = run.estimate_names
    gx = fig.add_axes((0.62, 0.57, 0.28, 0.30))
    rows = list(names) + ["true $\\mu_0$"]
    values = [f[n] for n in names] + [f["mu0"]]
    pr = s.controller.projection
    if pr is not None:
        lo, hi = -1.06 * pr.bound, 1.06 * pr.bound
        for b in (-pr.bound, pr.bound):
            gx.axvline(b, color="#7f7f7f", lw=0.8, ls=":")
    else:
        allv = np.concatenate([v[np.isfinite(v)] for v in values] + [np.zeros(1)])
        lo, hi = float(allv.min()), float(allv.max())
        pad = 0.08 * max(hi - lo, 0.1)
        lo, hi = lo - pad, hi + pad
    gx.set_xlim(lo, hi)
    gx.set_ylim(-0.6, len(rows) - 0.4)
    gx.set_yticks(range(len(rows)))
    gx.set_yticklabels(rows, fontsize=8)
    gx.invert_yaxis()
    gx.axvline(0.0, color="0.6", lw=0.6)
    gx.tick_params(axis="x", labelsize=7)
    gx.set_title("friction: estimates against the true $\\mu_0$" if names else
                 f"true $\\mu_0$ ({s.controller.label} controller: no estimates)", fontsize=8)
    bars = []
    for k, name in enumerate(rows):
        color = COLORS["mu0"] if k == len(rows) - 1 else ESTIMATE_COLORS[k % len(ESTIMATE_COLORS)]
        bar = Rectangle((0.0, k - 0.32), 0.0, 0.64, color=color, alpha=0.85)
        gx.add_patch(bar)
        bars.append(bar)
    (mu0_line,) = gx.plot([], [], color=COLORS["mu0"], lw=1.4, ls="--")
    value_texts = [gx.text(1.015, k, "", transform=gx.get_yaxis_transform(), fontsize=7, va="center",
                           clip_on=False) for k in range(len(rows))]
    return SimpleNamespace(ax=gx, rows=rows, values=values, bars=bars, mu0_line=mu0_line, value_texts=value_texts)


def _height_plot(fig: Figure, run: RunOutput, view: SimpleNamespace) -> SimpleNamespace:
    """The height over the whole run, with a cursor (a flight: its x-y path, solid in contact, the impacts marked,
    with its position)."""
    tx = fig.add_axes((0.62, 0.13, 0.34, 0.29))
    if view.flight:
        from .layout import MODE_CONTACT

        r = float(run.scenario.plant.vehicle.r)
        contact = run.data["mode"] == MODE_CONTACT
        tx.plot(run.data["x"], run.data["y"], color=COLORS["cage"], lw=0.8, label="path")
        tx.plot(np.where(contact, run.data["x"], np.nan), np.where(contact, run.data["y"], np.nan),
                color=COLORS["cage"], lw=2.2, label="in contact")
        tx.axvline(view.x_wall, color="#8a8270", lw=1.5)
        if run.impacts:
            tx.plot([view.x_wall + r] * len(run.impacts), [float(d["y"]) for d in run.impacts], ls="", marker="x",
                    ms=6, mew=1.4, color="#b00000", label="impacts")
        tx.set_aspect("equal", adjustable="datalim")
        tx.set_xlabel("x [m]", fontsize=8)
        cursor = tx.axvline(float(run.data["x"][0]), color="#b00000", lw=0.6, alpha=0.5)
        ncol = 3
    else:
        tx.plot(run.t, run.data["y_d"], color=COLORS["desired"], lw=1.0, ls="--", label="$y_d$")
        tx.plot(run.t, run.data["y"], color=COLORS["cage"], lw=1.0, label="$y$")
        tx.set_xlim(run.t[0], max(run.t[-1], run.t[0] + 1e-9))
        tx.set_xlabel("time t [s]", fontsize=8)
        cursor = tx.axvline(run.t[0], color="#b00000", lw=1.0)
        ncol = 2
    tx.set_ylabel("height [m]", fontsize=8)
    tx.tick_params(labelsize=7)
    tx.grid(True, lw=0.4, alpha=0.6)
    tx.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=ncol, fontsize=7, frameon=False, borderaxespad=0.2)
    (dot,) = tx.plot([], [], "o", color="#b00000", ms=4)
    return SimpleNamespace(ax=tx, cursor=cursor, dot=dot)


def _frame_update(f: dict[str, NDArray[np.float64]], r: float, view: SimpleNamespace, gauges: SimpleNamespace,
                  height: SimpleNamespace, vectors: dict[str, Any], run: RunOutput) -> Any:
    """``update(k)``: every moving artist to frame ``k``; the force arrows also into ``vectors``."""
    hit_t = np.array([float(d["t"]) for d in run.impacts])
    hit_y = np.array([float(d["y"]) for d in run.impacts])
    y_rel = f["y"] - f["y_d"]
    half_h, step, n_marks = view.half_h, view.step, view.n_marks
    force_scale, friction_scale = view.force_scale, view.friction_scale
    arm_half, rotor_half, rotor_lift = 0.72 * r, 0.28 * r, 0.12 * r
    rows, values = gauges.rows, gauges.values

    def update(k: int) -> None:
        yv, th = float(y_rel[k]), float(f["theta"][k])
        cam = float(f["y_d"][k])
        base = math.floor((cam - half_h) / step) * step
        heights = base + step * np.arange(n_marks)
        rel = heights - cam
        view.marks.set_segments([[(-0.35 * r, h), (0.0, h)] for h in rel])
        for text, h, hr in zip(view.mark_labels, heights, rel):
            inside = -half_h <= hr <= half_h
            text.set_visible(inside)
            text.set_y(hr)
            text.set_text(f"{h:g} m")
        bx, by = math.cos(th), math.sin(th)  # body "right" axis
        ux, uy = -by, bx  # body "up" axis: the thrust's direction
        cx, cy = float(view.cage_x[k]), yv
        view.cage.center = (cx, cy)
        view.arm.set_data([cx - arm_half * bx, cx + arm_half * bx], [cy - arm_half * by, cy + arm_half * by])
        for side, line in zip((-1.0, 1.0), view.rotors):
            px, py = cx + side * arm_half * bx + rotor_lift * ux, cy + side * arm_half * by + rotor_lift * uy
            line.set_data([px - rotor_half * bx, px + rotor_half * bx], [py - rotor_half * by, py + rotor_half * by])
        thd, dx = float(f["theta_d"][k]), float(view.desired_x[k])
        view.tilt_d.set_data([dx, dx - 1.2 * r * math.sin(thd)], [0.0, 1.2 * r * math.cos(thd)])
        u1, n_f, fr = float(f["u1"][k]), float(f["normal_force"][k]), float(f["friction_force"][k])
        vectors["thrust"] = ((cx, cy), (cx + force_scale * u1 * ux, cy + force_scale * u1 * uy))
        vectors["normal"] = ((0.0, cy), (force_scale * n_f, cy))
        vectors["friction"] = ((FRICTION_X * r, cy), (FRICTION_X * r, cy + friction_scale * fr))
        for name in ("thrust", "normal", "friction"):
            getattr(view, name).set_positions(*vectors[name])
        for j, (bar, vals) in enumerate(zip(gauges.bars, values)):
            v = float(vals[k])
            bar.set_width(v if math.isfinite(v) else 0.0)
            gauges.value_texts[j].set_text(f"{v:+.3f}")
        mu0 = float(f["mu0"][k])
        gauges.mu0_line.set_data([mu0, mu0], [-0.6, len(rows) - 0.4])
        tk = float(f["t"][k])
        view.clock.set_text(f"t = {tk:.2f} s")
        text = f"u1 {u1:.2f} N\nN {n_f:.2f} N\nfriction {fr:+.2f} N"
        if view.flight:
            text = _flight_frame(f, k, tk, cam, dx, view, height, run, hit_t, hit_y) + text
        else:
            height.cursor.set_xdata([tk, tk])
            height.dot.set_data([tk], [float(f["y"][k])])
        view.readout.set_text(text)

    return update


def _flight_frame(f: dict[str, NDArray[np.float64]], k: int, tk: float, cam: float, dx: float,
                  view: SimpleNamespace, height: SimpleNamespace, run: RunOutput, hit_t: NDArray[np.float64],
                  hit_y: NDArray[np.float64]) -> str:
    """A flight's frame ``k`` besides a slide's: the desired cage, the impacts so far, the path's cursor; the
    readout's first lines (the mode and phase of the sample at or before the frame: codes are not interpolated)."""
    from .layout import MODE_NAMES, PHASE_NAMES

    view.desired.center = (dx, 0.0)
    seen = hit_t <= tk + 1e-12
    view.hit_marks.set_data(np.zeros(int(seen.sum())), hit_y[seen] - cam)
    x_now = float(f["x"][k])
    height.cursor.set_xdata([x_now, x_now])
    height.dot.set_data([x_now], [float(f["y"][k])])
    j = max(0, int(np.searchsorted(run.t, tk, side="right")) - 1)
    return (f"{MODE_NAMES[int(run.data['mode'][j])]}, {PHASE_NAMES[int(run.data['phase'][j])]}\n"
            f"gap {float(f['gap'][k]):.3f} m\n")


class _BlitFFMpegWriter(FFMpegWriter):
    """FFMpegWriter fed the blitted canvas (no full redraw per frame)."""

    def grab_frame(self, **savefig_kwargs: Any) -> None:
        self._proc.stdin.write(self.fig.canvas.buffer_rgba())


class _BlitPillowWriter(PillowWriter):
    """PillowWriter fed the blitted canvas; each frame is reduced to a palette of the first frame's
    colours as it comes (a quarter of the memory of RGB frames, and no quantization at the end)."""

    def setup(self, fig: Figure, outfile: Any, dpi: float | None = None) -> None:
        super().setup(fig, outfile, dpi=dpi)
        self._palette: Any = None

    def grab_frame(self, **savefig_kwargs: Any) -> None:
        from PIL import Image

        im = Image.frombuffer("RGBA", self.frame_size, self.fig.canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
        rgb = im.convert("RGB")
        if self._palette is None:
            self._palette = rgb.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
        self._frames.append(rgb.quantize(palette=self._palette, dither=Image.Dither.NONE))

    def finish(self) -> None:
        frames = self._frames

        def rest() -> Any:
            while len(frames) > 1:
                yield frames.pop(1)

        frames[0].save(self.outfile, format="GIF", save_all=True, append_images=rest(),
                       duration=int(round(1000 / self.fps)), loop=0)
        self._frames = []


@dataclass(frozen=True)
class AnimationInfo:
    """What :func:`write_animation` wrote."""

    path: Path
    format: str
    writer: str  #: "ffmpeg (FFMpegWriter)" or "Pillow (PillowWriter)"
    frames: int
    fps: int
    size: tuple[int, int]  #: pixels
    seconds: float  #: time taken to draw and encode


def writer_name(fmt: str) -> str:
    return "ffmpeg (matplotlib FFMpegWriter, H.264)" if fmt == "mp4" else "Pillow (matplotlib PillowWriter)"


def encode(scene: Scene, target: Path, fmt: str, fps: int) -> None:
    """Draw every frame of ``scene`` and encode them into ``target`` (written in place: see
    :func:`write_animation` for the atomic version)."""
    fig = scene.figure
    writer: Any
    if fmt == "mp4":
        writer = _BlitFFMpegWriter(fps=fps, codec="h264", bitrate=-1,
                                   extra_args=["-preset", "veryfast", "-crf", "23"])
    else:
        writer = _BlitPillowWriter(fps=fps)
    scene.render(0)  # draws the background at the figure's dpi before the writer looks at the size
    writer.setup(fig, str(target), dpi=fig.dpi)
    try:
        for k in range(scene.n_frames):
            scene.render(k)
            writer.grab_frame()
        writer.finish()
    except BaseException:
        proc = getattr(writer, "_proc", None)
        if proc is not None and proc.poll() is None:  # stop ffmpeg: nothing of this file is kept
            proc.kill()
            proc.communicate()
        raise


def write_animation(run: Any, out: str | Path, fps: int = 30, *, force: bool = False, fmt: str | None = None,
                    started: Any = None) -> AnimationInfo:
    """Write the animation of ``run`` (an output directory, a result or a :class:`RunOutput`) to
    ``out`` (its extension gives the format unless ``fmt``), whole or not at all: into a temporary
    file beside it, renamed at the end. An existing ``out`` is replaced only with ``force``.
    ``started(fmt, writer, frames)``, if given, is called once the file is reserved, before drawing."""
    from ._outdir import atomic_file, check_output_file

    space = space_dir(run)
    if space is not None:
        from .animate3d import build_space_scene
        from .viewer import view_data

        run = view_data(space, max_frames=10**6)
        build: Any = build_space_scene
    else:
        run, build = as_run(run, "OUTDIR"), build_scene
    out = Path(out)
    fmt = fmt or format_of(out)
    n = check_request(run.t, fps, fmt, out)
    check_output_file(out, force)
    start = time.perf_counter()
    with atomic_file(out, force) as tmp:
        if started is not None:
            started(fmt, writer_name(fmt), n)
        scene = build(run, fps, dpi=DPI[fmt])
        assert scene.n_frames == n
        try:
            encode(scene, tmp, fmt, fps)
        except subprocess.CalledProcessError as err:
            detail = (err.stderr or b"").decode("utf-8", "replace").strip().splitlines()[-1:] or ["no message"]
            raise AnimationError(f"--out = '{out}': ffmpeg failed ({detail[0][:200]}); nothing written") from None
    return AnimationInfo(out, fmt, writer_name(fmt), n, fps, scene.size, time.perf_counter() - start)


def space_dir(run: Any) -> Path | None:
    """``run`` itself when it is the output directory of a run in space (its summary.json says so), else None."""
    import json

    if not isinstance(run, (str, Path)):
        return None
    try:
        kind = json.loads((Path(run) / "summary.json").read_text(encoding="utf-8")).get("kind")
    except (OSError, ValueError, AttributeError):
        return None
    return Path(run) if kind == "space" else None


__all__ = ["AnimationError", "AnimationInfo", "Scene", "build_scene", "write_animation", "frame_times",
           "ffmpeg_available", "default_format", "space_dir"]
