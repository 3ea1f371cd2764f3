"""The figures of ``wallslide compare`` for runs in space (docs/compare.md): the 3D paths overlaid with the first
run's surfaces, the path error on the surface, the contact forces and the estimates against time. The labels, the
metrics table and the files written are :mod:`wallslide.compare`'s, as for the plane's runs."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from .rundir import RunOutput

__all__ = ["path_error", "plot_space_paths", "plot_space_timelines"]


def _reference(run: RunOutput) -> NDArray[np.float64]:
    """The path's reference for the cage centre (world, m): o + y_d t_a + z_d t_b of the path's surface frame."""
    plan = run.scenario.space
    o, ta, tb = plan.frame(run.scenario.controller.model.vehicle.r)
    return o[None, :] + run.channel("y_d")[:, None] * ta[None, :] + run.channel("z_d")[:, None] * tb[None, :]


def path_error(run: RunOutput) -> NDArray[np.float64]:
    """|p - p_ref| (m) at each output sample: the cage centre against the path's reference."""
    p = np.stack([run.channel("x"), run.channel("y"), run.channel("z")], axis=1)
    return np.asarray(np.linalg.norm(p - _reference(run), axis=1))


def plot_space_paths(runs: Sequence[RunOutput], labels: Sequence[str], palette: Sequence[str]) -> Figure:
    """The cage centre's path of every run in 3D (thick in contact), its impacts marked ``x``, and the first run's
    surfaces as translucent squares around the paths; equal scales on the three axes."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = Figure(figsize=(8.0, 7.0), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    points = np.concatenate([np.stack([r.channel(c) for c in ("x", "y", "z")], axis=1) for r in runs])
    points = points[np.all(np.isfinite(points), axis=1)]
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, extent = 0.5 * (lo + hi), max(1.0, float(np.max(hi - lo))) + 1.0
    for s in runs[0].scenario.space.surfaces:
        n = np.asarray(s.normal, dtype=float) / np.linalg.norm(s.normal)
        o = centre + (s.offset - n @ centre) * n
        a = np.cross([0.0, 0.0, 1.0], n) if abs(n[2]) < 0.9 else np.cross([1.0, 0.0, 0.0], n)
        a /= np.linalg.norm(a)
        b, h = np.cross(n, a), 0.55 * extent
        ax.add_collection3d(Poly3DCollection([[o + h * (i * a + j * b) for i, j in ((-1, -1), (1, -1), (1, 1),
                                                                                      (-1, 1))]],
                                             facecolors="#8c99ad", edgecolors="#5a6577", alpha=0.2))
    for i, (r, label) in enumerate(zip(runs, labels)):
        color = palette[i % len(palette)]
        x, y, z = r.channel("x"), r.channel("y"), r.channel("z")
        contact = r.channel("mode") == 1
        ax.plot(x, y, z, color=color, lw=0.8, alpha=0.8, label=label)
        ax.plot(np.where(contact, x, np.nan), np.where(contact, y, np.nan), np.where(contact, z, np.nan),
                color=color, lw=2.2)
        for hit in r.impacts:
            k = int(np.argmin(np.abs(r.t - float(hit["t"]))))
            ax.scatter([x[k]], [y[k]], [z[k]], color=color, marker="x", s=45)
    for k, set_lim in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
        set_lim(centre[k] - 0.5 * extent, centre[k] + 0.5 * extent)
    ax.set_box_aspect((1.0, 1.0, 1.0))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left", fontsize=8, title="thick: in contact; x: impacts", title_fontsize=8)
    return fig


def plot_space_timelines(runs: Sequence[RunOutput], labels: Sequence[str], palette: Sequence[str]) -> Figure:
    """Against time: the path error |p - p_ref| (log scale), the normal force of the first contact, and each
    estimate with the true mu0 of the run's path surface (dashed)."""
    names = [e for e in ("mu1_hat", "mu2_hat") if any(e in r.data for r in runs)]
    fig = Figure(figsize=(9.0, 2.4 * (2 + len(names)) + 0.8), layout="constrained")
    axs = list(np.atleast_1d(fig.subplots(2 + len(names), 1, sharex=True)))
    for i, (r, label) in enumerate(zip(runs, labels)):
        color = palette[i % len(palette)]
        axs[0].semilogy(r.t, np.maximum(path_error(r), 1e-9), color=color, lw=1.1, label=label)
        axs[1].plot(r.t, r.channel("normal_force_0"), color=color, lw=1.1)
        mu0 = r.scenario.space.surfaces[r.scenario.space.path_surface].mu0
        for ax, name in zip(axs[2:], names):
            if name in r.data:
                ax.plot(r.t, r.channel(name), color=color, lw=1.1)
                ax.axhline(mu0, color=color, lw=0.9, ls="--", alpha=0.8)
    axs[0].set_ylabel("|p - p_ref| [m]")
    axs[1].set_ylabel("normal force [N]")
    for ax, name in zip(axs[2:], names):
        ax.set_ylabel(name)
    for ax in axs:
        ax.grid(True, lw=0.4, alpha=0.6)
    axs[-1].set_xlabel("time t [s]")
    axs[0].legend(loc="upper right", fontsize=8)
    return fig


def space_figures(runs: Sequence[RunOutput], labels: Sequence[str], palette: Sequence[str]) -> dict[str, Any]:
    """The comparison's figures of runs in space, by file name."""
    return {"path": plot_space_paths(runs, labels, palette), "timelines": plot_space_timelines(runs, labels, palette)}
