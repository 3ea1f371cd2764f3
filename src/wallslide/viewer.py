"""``wallslide view OUTDIR``: one self-contained HTML file (WebGL, every asset inlined: it opens with no network) that
plays a run back in 3D, for runs in space and for the plane's slides and flights alike (docs/view.md).

This module turns a run directory (its trajectory.csv, summary.json and config.toml) into the page's data, in one
frame of reference for every kind of run: world axes with z up, the cage centre ``p`` (m), the attitude as a unit
quaternion ``q = (w, x, y, z)``, the surfaces as planes ``n . x = offset``, the contact forces as arrows from the
contact points (N), the surface path's reference, the impacts. The plane's runs are drawn in the vertical plane
y = 0: the plane's ``(x, y, theta)`` is the world's ``(x, z)`` and a pitch of ``-theta`` about the world's y (a
positive tilt turns the thrust toward the wall at the left, as in the paper's Fig. 1). :mod:`wallslide.viewer_page`
holds the page itself.

Decimation rule: a run of more than ``max_frames`` output rows keeps every k-th row, k = ceil(rows / max_frames), and
its last row; the impacts are kept at their exact times and places whatever the rule drops.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import ConfigError, OutputError, OutputExists

__all__ = ["MAX_FRAMES", "ViewData", "view_data", "view_html", "write_view"]

#: frames kept by default (the decimation rule above): about 1.5 MB of page for a run of 40 columns
MAX_FRAMES = 3000


@dataclass(frozen=True)
class ViewData:
    """What the page draws, frame by frame (F frames; units SI, world axes, z up)."""

    name: str
    kind: str  #: "slide", "flight" or "space"
    r: float  #: cage radius, m
    arm: float  #: rotor arm (centre to rotor), m
    surfaces: list[dict[str, Any]]  #: {"normal": [3], "offset": m}
    t: NDArray[np.float64]  #: (F,) s
    p: NDArray[np.float64]  #: (F, 3) cage centre, m
    q: NDArray[np.float64]  #: (F, 4) attitude (w, x, y, z)
    reference: NDArray[np.float64] | None  #: (F, 3) the path's reference for the cage centre, m
    arrows: NDArray[np.float64]  #: (F, A, 6) per arrow: its origin (m) and its force (N); zero where none
    impacts: list[dict[str, Any]]  #: {"t": s, "p": [3] m, "kind": str}
    columns: list[str]  #: the panel's columns (every column of trajectory.csv but t)
    values: list[list[Any]]  #: (F, C) their values at each frame
    stride: int  #: the decimation's k


def _pitch_quaternion(theta: NDArray[np.float64]) -> NDArray[np.float64]:
    """The plane's tilt theta as the world attitude: a rotation by -theta about y."""
    half = -0.5 * theta
    return np.stack([np.cos(half), np.zeros_like(half), np.sin(half), np.zeros_like(half)], axis=1)


def _rotate(q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rows of body vectors ``v`` (F, 3) in the world frame by the unit quaternions ``q`` (F, 4)."""
    w, u = q[:, :1], q[:, 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def view_data(run_dir: Path, max_frames: int = MAX_FRAMES) -> ViewData:
    """The page's data of the run written in ``run_dir`` (by ``wallslide run``), decimated to ``max_frames``."""
    from .layout import MODE_NAMES, PHASE_NAMES
    from .rundir import read_run_dir

    if max_frames < 2:
        raise ConfigError(f"--max-frames = {max_frames}: must be at least 2")
    run = read_run_dir(run_dir)
    scenario, summary, header = run.scenario, run.summary, list(run.columns)
    col = {name: run.data[name] for name in header if name not in ("mode", "phase")}
    r = scenario.plant.vehicle.r
    if scenario.space is not None:
        kind, geometry = "space", _space_geometry(scenario, col)
    elif scenario.flight is not None:
        kind, geometry = "flight", _flight_geometry(scenario, col)
    else:
        kind, geometry = "slide", _slide_geometry(scenario, col)
    p, q, reference, arrows, surfaces, arm = geometry
    n = len(run.t)
    stride = max(1, math.ceil(n / max_frames))
    keep = np.unique(np.r_[np.arange(0, n, stride), n - 1])
    t = col["t"]
    impacts = [{"t": float(tr["t"]), "kind": str(tr["kind"]), "p": p[int(np.argmin(np.abs(t - tr["t"])))].tolist()}
               for tr in summary.get("transitions", []) if str(tr.get("kind", "")).startswith("impact")]
    columns = [h for h in header if h != "t"]
    names = {"mode": MODE_NAMES, "phase": PHASE_NAMES}  # the codes read_run_dir gives, by their names again
    values = [[names[c][int(run.data[c][i])] if c in names else _cell(float(run.data[c][i])) for c in columns]
              for i in keep]
    return ViewData(scenario.name, kind, r, arm, surfaces, t[keep], p[keep], q[keep],
                    None if reference is None else reference[keep], arrows[keep], impacts, columns, values, stride)


def _cell(v: float) -> float | None:
    return v if math.isfinite(v) else None


def _slide_geometry(scenario: Any, col: dict[str, NDArray[np.float64]]) -> tuple[Any, ...]:
    """The paper's slide: the wall x = 0, the cage centre at x = r; the normal force along +x and the friction
    force along z from the contact point."""
    r = scenario.plant.vehicle.r
    y = col["y"]
    zero = np.zeros_like(y)
    p = np.stack([zero + r, zero, y], axis=1)
    reference = np.stack([zero + r, zero, col["y_d"]], axis=1) if "y_d" in col else None
    arrows = np.zeros((len(y), 2, 6))
    arrows[:, :, 2] = y[:, None]
    arrows[:, 0, 3] = np.nan_to_num(col.get("normal_force", zero))
    arrows[:, 1, 5] = np.nan_to_num(col.get("friction_force", zero))
    return p, _pitch_quaternion(col["theta"]), reference, arrows, [{"normal": [1.0, 0.0, 0.0], "offset": 0.0}], \
        _arm(scenario)


def _flight_geometry(scenario: Any, col: dict[str, NDArray[np.float64]]) -> tuple[Any, ...]:
    """The plane's flight: the wall x = x_wall; the normal force along +x in contact."""
    x_wall = scenario.flight.x_wall
    x, y = col["x"], col["y"]
    zero = np.zeros_like(y)
    p = np.stack([x, zero, y], axis=1)
    reference = np.stack([col["x_d"], zero, col["y_d"]], axis=1) if "x_d" in col and "y_d" in col else None
    arrows = np.zeros((len(y), 1, 6))
    arrows[:, 0, 0] = x_wall
    arrows[:, 0, 2] = y
    arrows[:, 0, 3] = np.nan_to_num(col.get("normal_force", zero))
    return p, _pitch_quaternion(col["theta"]), reference, arrows, \
        [{"normal": [1.0, 0.0, 0.0], "offset": float(x_wall)}], _arm(scenario)


def _space_geometry(scenario: Any, col: dict[str, NDArray[np.float64]]) -> tuple[Any, ...]:
    """A run in space: each contact's normal force along its surface's normal and its friction force against the
    contact point's slip velocity v + omega x r_c (omega = R omega_body), from the contact point p - r n."""
    plan = scenario.space
    r = scenario.controller.model.vehicle.r
    p = np.stack([col["x"], col["y"], col["z"]], axis=1)
    q = np.stack([col["qw"], col["qx"], col["qy"], col["qz"]], axis=1)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    v = np.stack([col["vx"], col["vy"], col["vz"]], axis=1)
    omega = _rotate(q, np.stack([col["wx"], col["wy"], col["wz"]], axis=1))
    normals = [np.asarray(s.normal, dtype=float) / np.linalg.norm(s.normal) for s in plan.surfaces]
    arrows = np.zeros((len(p), 4, 6))
    for k in range(2):
        which = col.get(f"surface_{k}")
        if which is None:
            continue
        for i in np.flatnonzero(which >= 0):
            n = normals[int(which[i])]
            rc = -r * n
            arrows[i, 2 * k, :3] = arrows[i, 2 * k + 1, :3] = p[i] + rc
            arrows[i, 2 * k, 3:] = np.nan_to_num(col[f"normal_force_{k}"][i]) * n
            slip = v[i] + np.cross(omega[i], rc)
            slip -= (slip @ n) * n
            speed = float(np.linalg.norm(slip))
            if speed > 1e-9:
                arrows[i, 2 * k + 1, 3:] = -abs(np.nan_to_num(col[f"friction_force_{k}"][i])) * slip / speed
    o, ta, tb = plan.frame(r)
    reference = None
    if "y_d" in col and "z_d" in col:
        reference = o[None, :] + col["y_d"][:, None] * ta[None, :] + col["z_d"][:, None] * tb[None, :]
    surfaces = [{"normal": n.tolist(), "offset": float(s.offset)} for n, s in zip(normals, plan.surfaces)]
    arm = float(plan.vehicle.l) if plan.vehicle.actuator == "quadx" else 0.6 * r
    return p, q, reference, arrows, surfaces, arm


def _arm(scenario: Any) -> float:
    """The plane's rotor arm (the vehicle's ``l``, when it has one), else 0.6 r for the drawing."""
    arm = getattr(scenario.plant.vehicle, "l", None)
    return float(arm) if isinstance(arm, (int, float)) and arm > 0 else 0.6 * scenario.plant.vehicle.r


def _js_array(a: NDArray[np.float64]) -> str:
    """A flat JavaScript array of ``a``'s entries to 6 significant digits (NaN as null)."""
    return "[" + ",".join("null" if not math.isfinite(v) else f"{v:.6g}" for v in np.asarray(a, float).ravel()) + "]"


def view_html(data: ViewData) -> str:
    """The page of ``data``: the template of :mod:`wallslide.viewer_page` with the run's numbers inlined."""
    from .viewer_page import PAGE

    force_max = float(np.max(np.linalg.norm(data.arrows[:, :, 3:], axis=2))) if data.arrows.size else 0.0
    meta = {"name": data.name, "kind": data.kind, "r": data.r, "arm": data.arm, "surfaces": data.surfaces,
            "frames": int(data.t.size), "arrows": int(data.arrows.shape[1]), "impacts": data.impacts,
            "columns": data.columns, "stride": data.stride, "force_max": force_max,
            "has_reference": data.reference is not None}
    payload = ("{" + f'"meta":{json.dumps(meta)},"t":{_js_array(data.t)},"p":{_js_array(data.p)},'
               f'"q":{_js_array(data.q)},"ref":{_js_array(data.reference) if data.reference is not None else "null"},'
               f'"arrows":{_js_array(data.arrows)},"values":{json.dumps(data.values, allow_nan=False)}' + "}")
    return PAGE.replace("__TITLE__", f"wallslide view: {data.name}").replace("__DATA__", payload)


def write_view(run_dir: Path, out: Path | None = None, *, force: bool = False, max_frames: int = MAX_FRAMES) -> Path:
    """Write the page of the run in ``run_dir`` to ``out`` (default ``run_dir/view.html``), atomically; an existing
    file is replaced only with ``force``."""
    out = run_dir / "view.html" if out is None else out
    if out.exists() and not force:
        raise OutputExists(f"{out}: exists (give --force to replace it)")
    if out.is_dir():
        raise OutputError(f"{out}: is a directory, not a file")
    if not out.parent.is_dir():
        raise OutputError(f"{out.parent}: no such directory")
    html = view_html(view_data(run_dir, max_frames))
    tmp = out.with_name(f".{out.name}.tmp")
    try:
        tmp.write_text(html, encoding="utf-8")
        tmp.replace(out)
    finally:
        if tmp.exists():
            tmp.unlink()
    return out
