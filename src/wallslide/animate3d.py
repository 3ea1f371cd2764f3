"""The animation of a run in space (``wallslide animate`` of its output directory): the scene of
:mod:`wallslide.animate` drawn in 3D by matplotlib, with a fixed camera, from the geometry :mod:`wallslide.viewer`
reads out of the run (world axes, z up).

Each frame shows the run's output row at or just before its time (the rows are 5 ms apart at most in the built-ins,
so at 30 fps the nearest earlier row is within one output interval):
- the surfaces (translucent squares around the path) and the whole path, faint;
- the impacts as red crosses;
- the path flown so far;
- the cage as three great circles, the quad-X arms and rotors at the attitude;
- the contact forces as arrows from the contact points (normal in blue, friction in orange), at one scale;
- the clock.

The camera looks from azimuth -50 degrees and elevation 20 degrees at the centre of the path, with equal scales
on the three axes.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Poly3DCollection
from numpy.typing import NDArray

from .animate import FIGSIZE, Scene, frame_times
from .viewer import ViewData, _rotate

__all__ = ["build_space_scene"]

_CIRCLE = np.linspace(0.0, 2.0 * np.pi, 49)


def _ring(centre: NDArray[np.float64], u: NDArray[np.float64], v: NDArray[np.float64], radius: float) -> Any:
    pts = centre[None, :] + radius * (np.cos(_CIRCLE)[:, None] * u[None, :] + np.sin(_CIRCLE)[:, None] * v[None, :])
    return pts[:, 0], pts[:, 1], pts[:, 2]


def _segments(pairs: list[tuple[NDArray[np.float64], NDArray[np.float64]]]) -> Any:
    """Line segments as one polyline with NaN breaks (x, y, z)."""
    if not pairs:
        return np.array([np.nan]), np.array([np.nan]), np.array([np.nan])
    pts = np.concatenate([np.stack([a, b, np.full(3, np.nan)]) for a, b in pairs])
    return pts[:, 0], pts[:, 1], pts[:, 2]


def build_space_scene(data: ViewData, fps: int = 30, dpi: float = 80.0) -> Scene:
    """The animation's figure for a run in space (:func:`wallslide.viewer.view_data` of its directory), with its
    frames at ``fps``. Nothing is drawn until :meth:`Scene.render` or a savefig."""
    times = frame_times(data.t, fps)
    rows = np.clip(np.searchsorted(data.t, times + 1e-12, side="right") - 1, 0, data.t.size - 1)
    fig = Figure(figsize=FIGSIZE, dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, 0.93), projection="3d")
    finite = data.p[np.all(np.isfinite(data.p), axis=1)]
    lo, hi = finite.min(axis=0), finite.max(axis=0)
    centre = 0.5 * (lo + hi)
    extent = max(1.0, float(np.max(hi - lo))) + 4.0 * data.r
    for s in data.surfaces:
        n = np.asarray(s["normal"], dtype=float)
        o = centre + (s["offset"] - n @ centre) * n
        a = np.cross([0.0, 0.0, 1.0], n) if abs(n[2]) < 0.9 else np.cross([1.0, 0.0, 0.0], n)
        a /= np.linalg.norm(a)
        b = np.cross(n, a)
        h = 0.6 * extent
        square = [o + h * (sa * a + sb * b) for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        ax.add_collection3d(Poly3DCollection([square], facecolors="#8c99ad", edgecolors="#5a6577", alpha=0.25))
    ax.plot(data.p[:, 0], data.p[:, 1], data.p[:, 2], color="#bbbbbb", lw=0.8)
    for im in data.impacts:
        ax.scatter(*[[c] for c in im["p"]], color="#d62728", marker="x", s=40)
    for k, set_lim in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
        set_lim(centre[k] - 0.5 * extent, centre[k] + 0.5 * extent)
    ax.set_box_aspect((1.0, 1.0, 1.0))
    ax.view_init(elev=20.0, azim=-50.0)
    ax.set_xlabel("x (m)", fontsize=7)
    ax.set_ylabel("y (m)", fontsize=7)
    ax.set_zlabel("z (m)", fontsize=7)
    ax.tick_params(labelsize=6)
    fig.text(0.5, 0.985, f"{data.name} (a run in space)", ha="center", va="top", fontsize=9)
    path, = ax.plot([], [], [], color="#111111", lw=1.2)
    cage = [ax.plot([], [], [], color="#3a4fc4", lw=1.0)[0] for _ in range(3)]
    rotors = [ax.plot([], [], [], color="#e07a10", lw=1.0)[0] for _ in range(4)]
    arms, = ax.plot([], [], [], color="#333333", lw=1.2)
    normal, = ax.plot([], [], [], color="#1a59f2", lw=1.6)
    friction, = ax.plot([], [], [], color="#f28000", lw=1.6)
    clock = fig.text(0.98, 0.95, "", ha="right", va="top", fontsize=8)
    force_max = float(np.max(np.linalg.norm(data.arrows[:, :, 3:], axis=2))) if data.arrows.size else 0.0
    scale = 0.3 * extent / force_max if force_max > 0.0 else 0.0
    artists: list[Any] = [path, *cage, *rotors, arms, normal, friction, clock]

    def update(k: int) -> None:
        i = int(rows[k])
        p, q = data.p[i], data.q[i][None, :]
        ex, ey, ez = (_rotate(q, np.eye(3)[j][None, :])[0] for j in range(3))
        path.set_data_3d(data.p[: i + 1, 0], data.p[: i + 1, 1], data.p[: i + 1, 2])
        for line, (u, v) in zip(cage, ((ex, ey), (ey, ez), (ez, ex))):
            line.set_data_3d(*_ring(p, u, v, data.r))
        hubs = [p + data.arm / np.sqrt(2.0) * (sx * ex + sy * ey) for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
        for line, hub in zip(rotors, hubs):
            line.set_data_3d(*_ring(hub, ex, ey, 0.35 * data.arm))
        arms.set_data_3d(*_segments([(p, hub) for hub in hubs]))
        kinds: list[list[Any]] = [[], []]
        for j, a in enumerate(data.arrows[i]):
            if np.all(np.isfinite(a)) and np.any(a[3:]):
                kinds[j % 2].append((a[:3], a[:3] + scale * a[3:]))
        normal.set_data_3d(*_segments(kinds[0]))
        friction.set_data_3d(*_segments(kinds[1]))
        clock.set_text(f"t = {times[k]:.2f} s")

    frames = {"t": times, "row": rows.astype(float)}
    parts = {"path": path, "cage": cage, "rotors": rotors, "arms": arms, "normal": normal, "friction": friction,
             "clock": clock}
    return Scene(fig, {"scene": ax}, frames, artists, data, parts, {}, scale, scale, update)  # type: ignore[arg-type]
