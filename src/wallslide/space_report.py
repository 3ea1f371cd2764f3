"""What a run in space writes (``wallslide run`` of a ``[space]`` scenario): trajectory.csv, summary.json, config.toml
and figures (the 3D path with the surfaces, the path on the surface against its reference, attitude, forces).

trajectory.csv columns: ``t``, the states ``x, y, z, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz`` (world position and
velocity, the attitude quaternion body to world, the body rates), the rotor states ``f1..f4`` (quadx), the estimates
``mu1_hat, mu2_hat``, then ``mode`` (free/contact), ``surface_0``, ``surface_1`` (the surfaces in contact, -1 none),
the commanded thrust and moment ``thrust_cmd, mx_cmd, my_cmd, mz_cmd``, the path's reference as the surface's two
coordinates: on a wall ``y_d`` (along, horizontal) and ``z_d`` (up), on a ceiling or a floor its two horizontal
ones (the columns keep the names ``y_d, z_d``), ``press_ref`` (theta_d, rad, or N_d, N), the normal and friction
forces of each contact (N), the four rotor forces (N) and the wall law's divisor.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ._outdir import atomic_dir
from ._version import __version__
from .layout import MODE_NAMES
from .space_metrics import space_metrics

CSV_FORMAT = "%.10g"
RENAMED = {"path_a": "y_d", "path_b": "z_d", "mode": "mode"}


def csv_columns(columns: tuple[str, ...]) -> list[str]:
    return [RENAMED.get(c, c) for c in columns]


def write_space_csv(path: Path, result: Any) -> None:
    names = csv_columns(result.columns)
    i_mode = names.index("mode")
    lines = [",".join(["t", *names])]
    for k in np.flatnonzero(np.isfinite(result.rows[:, 0])):
        cells = [CSV_FORMAT % result.t[k]]
        for j, v in enumerate(result.rows[k]):
            cells.append(MODE_NAMES[int(v)] if j == i_mode and math.isfinite(v) else CSV_FORMAT % v)
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def space_summary(result: Any) -> dict[str, Any]:
    from dataclasses import asdict

    from ._jit import backend_name

    s = result.scenario
    engine = {k: (v.value if hasattr(v, "value") else v) for k, v in asdict(s.engine).items()}
    engine["backend"] = backend_name()
    return {"scenario": s.name, "kind": "space", "status": result.stop_reason,
            "message": "completed" if result.stop_reason == "completed" else
            f"stopped at t = {result.t_stop:g} s: {result.stop_reason}",
            "seed": s.initial.seed, "engine": engine, "warnings": s.gain_warnings,
            "solver": result.stats, "metrics": space_metrics(result), "transitions": result.transitions,
            "transitions_dropped": result.transitions_dropped, "space": s.space.table,
            "columns": ["t", *csv_columns(result.columns)], "version": __version__}


def plot_space(result: Any) -> Any:
    """Four panels: the 3D path with the surfaces, the path on the surface against its reference, the attitude
    (roll, pitch, yaw), the normal, friction and rotor forces."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 8.0))
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    x, y, z = (result.column(c) for c in ("x", "y", "z"))
    ax3.plot(x, y, z, lw=1.0, label="cage centre")
    lo = np.nanmin(np.stack([x, y, z]), axis=1) - 0.5
    hi = np.nanmax(np.stack([x, y, z]), axis=1) + 0.5
    for s in result.scenario.space.surfaces:
        n = s.n
        k = int(np.argmax(np.abs(n)))
        i, j = [a for a in range(3) if a != k]
        g = np.meshgrid(np.linspace(lo[i], hi[i], 2), np.linspace(lo[j], hi[j], 2))
        c = (s.offset - n[i] * g[0] - n[j] * g[1]) / n[k]
        pts = [None, None, None]
        pts[i], pts[j], pts[k] = g[0], g[1], c
        ax3.plot_surface(*pts, alpha=0.2, color="grey")
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m)")
    ax = fig.add_subplot(2, 2, 2)
    plan = result.scenario.space
    o, ta, tb = plan.frame(result.scenario.plant.vehicle.r)
    p = np.stack([x, y, z], axis=1) - o[None, :]
    ax.plot(p @ ta, p @ tb, lw=1.0, label="cage (on the surface's axes)")
    ax.plot(result.column("path_a"), result.column("path_b"), "--", lw=1.0, label="reference (y_d, z_d)")
    ax.set_xlabel("a, along (m)")
    ax.set_ylabel("b, up (m)")
    ax.legend(fontsize=8)
    ax = fig.add_subplot(2, 2, 3)
    q = np.stack([result.column(c) for c in ("qw", "qx", "qy", "qz")], axis=1)
    roll = np.arctan2(2 * (q[:, 0] * q[:, 1] + q[:, 2] * q[:, 3]), 1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2))
    pitch = np.arcsin(np.clip(2 * (q[:, 0] * q[:, 2] - q[:, 3] * q[:, 1]), -1, 1))
    yaw = np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2))
    for v, name in ((roll, "roll"), (pitch, "pitch"), (yaw, "yaw")):
        ax.plot(result.t, v, lw=1.0, label=name)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("rad")
    ax.legend(fontsize=8)
    ax = fig.add_subplot(2, 2, 4)
    for c in ("normal_force_0", "normal_force_1", "friction_force_0", "friction_force_1", "rotor_f1", "rotor_f2",
              "rotor_f3", "rotor_f4"):
        ax.plot(result.t, result.column(c), lw=0.8, label=c)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("N")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def write_space(out: Path, result: Any, *, figures: bool = True, reservation: Any = None) -> dict[str, Any]:
    """trajectory.csv, summary.json, config.toml and figures.png of a run in space, atomically."""
    from .outputs import dumps_json, write_run_config

    summary = space_summary(result)
    with atomic_dir(out, reservation=reservation) as tmp:
        write_space_csv(tmp / "trajectory.csv", result)
        write_run_config(tmp, out, result.scenario)
        (tmp / "summary.json").write_text(dumps_json(summary), encoding="utf-8")
        if figures:
            plot_space(result).savefig(tmp / "figures.png", dpi=110)
    return summary
