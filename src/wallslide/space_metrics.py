"""The numbers of a run in space (:class:`~wallslide.space.SpaceResult`): what its summary.json's ``metrics``
hold and a Monte Carlo study's runs.csv has a column of, and the error trace a study's envelope is made of.

Every metric is per run and takes only that run's own samples, so a run gives the same numbers alone or in any
batch of a study. A metric that a run cannot measure (no impact, no settled slide) is None.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["SETTLE_WINDOW", "path_error", "space_metric_names", "space_metrics", "surface_error"]

SETTLE_WINDOW = 5.0  #: s: the tracking error is measured after this much of the slide

#: the metrics of every run in space, before those of the estimates (:func:`space_metric_names`)
SPACE_METRICS = ("impacts", "rebounds", "releases", "first_impact_speed", "first_impact_energy_lost",
                 "peak_normal_force", "time_in_contact", "slide_start", "settled_window_start",
                 "max_path_error_settled", "rms_path_error_settled")


def space_metric_names(scenario: Any) -> tuple[str, ...]:
    """The metrics of every run of ``scenario`` (a ``[space]`` scenario), in :func:`space_metrics`' order: those of
    SPACE_METRICS, then per estimate ``<name>_final_error`` and ``<name>_max_abs_error_settled``."""
    estimates = tuple(type(scenario.controller).estimates)
    return SPACE_METRICS + tuple(f"{e}_{k}" for e in estimates for k in ("final_error", "max_abs_error_settled"))


def _position(result: Any) -> NDArray[np.float64]:
    return np.stack([result.column(c) for c in ("x", "y", "z")], axis=1)


def path_error(result: Any) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """The cage centre's distance to the path's reference point (m) at every sample, and the samples in contact
    with the path's surface."""
    plan = result.scenario.space
    o, ta, tb = plan.frame(result.scenario.plant.vehicle.r)
    a, b = result.column("path_a"), result.column("path_b")
    ref = o[None, :] + a[:, None] * ta[None, :] + b[:, None] * tb[None, :]
    err = np.linalg.norm(_position(result) - ref, axis=1)
    on = (result.column("surface_0") == plan.path_surface) | (result.column("surface_1") == plan.path_surface)
    return err, on


def surface_error(result: Any) -> NDArray[np.float64]:
    """``b - b_d`` (m) at every sample: the cage centre's coordinate up the path's surface (along ``t_b`` from the
    surface frame's origin) less the path's. On a wall of normal +x this is ``z - z_d``; in ``sine-3d`` it is the
    plane's ``y - y_d``. NaN after a run stopped."""
    plan = result.scenario.space
    o, _, tb = plan.frame(result.scenario.plant.vehicle.r)
    return (_position(result) - o[None, :]) @ tb - result.column("path_b")


def space_metrics(result: Any) -> dict[str, Any]:
    """Impacts (rebounds among them), releases, the first impact's normal speed (m/s, the contact point's, into
    the surface) and the kinetic energy it took (J), the largest normal force (N) and the time in contact (s); the
    tracking error on the path's surface from SETTLE_WINDOW after the slide starts (max and RMS, m); per estimate
    ``mu0 - estimate`` at the end and its largest magnitude in that window (mu0 of the path's surface)."""
    t = result.t
    mode = result.column("mode")
    valid = np.isfinite(mode)
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    impacts = [d for d in result.transitions if d["kind"].startswith("impact")]
    err, on = path_error(result)
    slide_start = next((d["t"] for d in result.transitions if d["kind"] == "phase" and d["phase_kind"] == "slide"),
                       0.0 if result.scenario.space.start == "contact" else math.nan)
    settled = valid & on & (t >= slide_start + SETTLE_WINDOW)
    forces = np.stack([result.column("normal_force_0"), result.column("normal_force_1")], axis=1)[valid]
    forces = forces[np.isfinite(forces)]
    mu0 = result.scenario.space.surfaces[result.scenario.space.path_surface].mu0
    first = impacts[0] if impacts else None
    out: dict[str, Any] = {
        "impacts": len(impacts), "rebounds": sum(1 for d in impacts if d["kind"] == "impact_rebound"),
        "releases": sum(1 for d in result.transitions if d["kind"] == "detach"),
        "first_impact_speed": None if first is None else -float(first["vn_before"]),
        "first_impact_energy_lost": None if first is None else float(first["energy_before"] - first["energy_after"]),
        "peak_normal_force": float(np.max(forces)) if forces.size else None,
        "time_in_contact": float(np.sum(mode[valid] == 1) * dt),
        "slide_start": slide_start,
        "settled_window_start": slide_start + SETTLE_WINDOW,
        "max_path_error_settled": float(np.max(err[settled])) if np.any(settled) else None,
        "rms_path_error_settled": float(np.sqrt(np.mean(err[settled] ** 2))) if np.any(settled) else None,
    }
    for name in type(result.scenario.controller).estimates:
        if name in result.columns:
            col = result.column(name)
            last = col[valid][-1] if np.any(valid) else math.nan
            out[f"{name}_final_error"] = float(mu0 - last)
            worst = float(np.max(np.abs(mu0 - col[settled]))) if np.any(settled) else None
            out[f"{name}_max_abs_error_settled"] = worst
    return out
