"""A scenario's ``[space]`` table, validated once into typed objects (:class:`SpacePlan`); the run is
:mod:`wallslide.space`.

A scenario in space is a plane's scenario (its ``[vehicle]``, ``[friction]``, ``[controller]``, ``[gains]``,
``[initial]``, ``[engine]`` and ``[trajectory]``, which is the path's coordinate ``b``, up the wall) with a
``[space]`` table (docs/space.md)::

    [space]
    start = "contact"                 # or "free" (an approach under the geometric controller, [space.approach])
    contacts = [0]                    # contact start: the surfaces touched at t = 0 (one or two)
    press = "tilt"                    # the wall law's press reference (W3): "tilt" (theta_d) or "force" (N_d)
    press_force = 3.0                 # N, N_d of press = "force"
    heading = [1.0, 0.0, 0.0]         # b1_d of (W4)
    blend_time = 0.3                  # s: an approach in contact this long hands over to the slide
    press_depth = 0.05                # m: after the first impact the approach aims this far inside the surface
    [space.vehicle]                   # the 3D body beside [vehicle]'s m, r, g (and J = J_yy, the pitch axis)
    J = [0.02, 0.02, 0.04]            # kg m^2, principal moments (the middle one is [vehicle].J)
    drag = 0.0                        # N s/m
    actuator = "ideal"                # or "quadx": four rotors with lag (wallslide.spatial.quadx.REALISTIC)
    gimballed = false                 # the cage turns freely: contact forces reach the body, their moments not
    [[space.surface]]                 # planes n . x = offset, n toward the free side
    normal = [1.0, 0.0, 0.0]
    offset = 0.0                      # m
    law = "magic_formula"             # the wall's law: [friction]'s (one law per scenario)
    mu0 = 0.3                         # default [friction].mu0
    restitution = 0.3
    plastic_speed = 0.02              # m/s
    [space.path]
    surface = 0                       # the surface the path lies on (the wall law's plane)
    type = "trajectory"               # b = [trajectory] (up the surface), a = a0 (along it); or "raster"
    a0 = 0.0                          # m

"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validate import ParameterError
from .impact import PLASTIC_SPEED, check_restitution

SPACE_KEYS = ("start", "contacts", "press", "press_force", "heading", "blend_time", "press_depth", "vehicle",
              "surface", "path", "approach")
VEHICLE_KEYS = ("J", "drag", "actuator", "gimballed", "l", "kappa", "f_min", "f_max", "tau_m")
SURFACE_KEYS = ("normal", "offset", "law", "mu0", "restitution", "plastic_speed")
PATH_KEYS = ("surface", "type", "a0", "rows", "row_length", "spacing", "speed", "blend", "theta_d", "start")
APPROACH_KEYS = ("start", "velocity", "yaw", "yaw_rate", "k_x", "k_v", "k_R", "k_Omega")


class SpaceError(ValueError):
    """A ``[space]`` key with a value that cannot be used (one line: the key and the value)."""


def _fail(key: str, value: Any, why: str) -> SpaceError:
    return SpaceError(f"space.{key} = {value!r}: {why}")


def _vector(key: str, value: Any, size: int) -> tuple[float, ...]:
    if (not isinstance(value, (list, tuple)) or len(value) != size
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise _fail(key, value, f"must be a list of {size} numbers")
    out = tuple(float(v) for v in value)
    if not all(math.isfinite(v) for v in out):
        raise _fail(key, value, "must be finite")
    return out


def _number(key: str, value: Any, lo: float, hi: float) -> float:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise _fail(key, value, "must be a finite number")
    if not lo <= value <= hi:
        raise _fail(key, value, f"must be in [{lo:g}, {hi:g}]")
    return float(value)


def _check_keys(prefix: str, table: Any, keys: tuple[str, ...]) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise SpaceError(f"space{prefix} = {table!r}: must be a table")
    for k in table:
        if k not in keys:
            raise SpaceError(f"space{prefix}.{k} = {table[k]!r}: unknown key (known: {', '.join(keys)})")
    return table


@dataclass(frozen=True)
class Surface:
    """A plane ``n . x = offset`` (n unit, toward the free side) with its wall: mu0, restitution e, plastic speed (m/s)."""

    normal: tuple[float, float, float]
    offset: float
    mu0: float
    restitution: float = 0.3
    plastic_speed: float = PLASTIC_SPEED

    @property
    def n(self) -> NDArray[np.float64]:
        return np.asarray(self.normal)

    def gap(self, p: Any, r: float) -> float:
        return float(self.n @ np.asarray(p)) - self.offset - r


@dataclass(frozen=True)
class Vehicle3D:
    """The 3D body beside the plane's vehicle (m, r, g there): principal moments J (kg m^2), drag (N s/m), the
    actuator ("ideal" or "quadx": rotors at l (m), yaw ratio kappa (m), forces in [f_min, f_max] (N), lag tau_m (s))
    and the cage (rigid or gimballed)."""

    J: tuple[float, float, float] = (0.02, 0.02, 0.04)
    drag: float = 0.0
    actuator: str = "ideal"
    gimballed: bool = False
    l: float = 0.17
    kappa: float = 0.0244
    f_min: float = 0.0
    f_max: float = 4.905
    tau_m: float = 0.02


@dataclass(frozen=True)
class SpacePlan:
    """A validated ``[space]`` table (module docstring)."""

    vehicle: Vehicle3D
    surfaces: tuple[Surface, ...]
    path_surface: int = 0
    path_type: str = "trajectory"
    a0: float = 0.0
    along: Any = None  #: the path's coordinate a (a Trajectory), b being the scenario's [trajectory]
    start: str = "contact"
    contacts: tuple[int, ...] = (0,)
    press: str = "tilt"
    press_force: float = 3.0
    heading: tuple[float, float, float] = (1.0, 0.0, 0.0)
    blend_time: float = 0.3
    press_depth: float = 0.05
    approach_start: tuple[float, float, float] = (1.0, 0.0, 2.0)
    approach_velocity: tuple[float, float, float] = (-1.0, 0.5, 0.0)
    yaw: float = 0.0
    yaw_rate: float = 0.0
    geometric: tuple[float, float, float, float] = (4.0, 4.0, 6.0, 0.8)
    table: dict[str, Any] = field(default_factory=dict, compare=False)  #: the table as given (outputs)

    def frame(self, r: float) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The path's origin (the cage centre at a = b = 0, gap 0) and axes t_a (along), t_b (up), world."""
        from .spatial.wall_control import surface_frame

        s = self.surfaces[self.path_surface]
        t_a, t_b = surface_frame(s.n)
        return (s.offset + r) * s.n, np.asarray(t_a), np.asarray(t_b)


def _surface(i: int, table: Any, friction_law: str, mu0: float) -> Surface:
    t = _check_keys(f".surface[{i}]", table, SURFACE_KEYS)
    if "normal" not in t:
        raise SpaceError(f"space.surface[{i}].normal is missing (required)")
    normal = _vector(f"surface[{i}].normal", t["normal"], 3)
    size = math.sqrt(sum(c * c for c in normal))
    if not size > 1e-12:
        raise _fail(f"surface[{i}].normal", list(t["normal"]), "must not be zero (a plane needs a direction)")
    law = t.get("law", friction_law)
    if not isinstance(law, str):
        raise _fail(f"surface[{i}].law", law, "must be a string")
    from .friction import BUILTIN_LAWS

    if law != friction_law:
        if law not in BUILTIN_LAWS:
            raise _fail(f"surface[{i}].law", law, f"unknown friction law (built-ins: {', '.join(BUILTIN_LAWS)})")
        raise _fail(f"surface[{i}].law", law, f"must be [friction].law = {friction_law!r}: one law per scenario in "
                                               "space for now (mu0 may differ per surface)")
    e = _number(f"surface[{i}].restitution", t.get("restitution", 0.3), 0.0, 1.0)
    check_restitution(f"space.surface[{i}].restitution", e)
    return Surface(tuple(c / size for c in normal), _number(f"surface[{i}].offset", t.get("offset", 0.0), -1e6, 1e6),
                   _number(f"surface[{i}].mu0", t.get("mu0", mu0), 0.0, 10.0), e,
                   _number(f"surface[{i}].plastic_speed", t.get("plastic_speed", PLASTIC_SPEED), 0.0, 100.0))


def prepare_document(doc: dict[str, Any]) -> dict[str, Any] | None:
    """Take ``[space]`` out of a scenario document (it is checked by :func:`plan_from_table`); a raster path
    needs no ``[trajectory]``: a placeholder is put in for the plane's checks (the raster replaces it)."""
    table = doc.pop("space", None)
    if table is None:
        return None
    if not isinstance(table, dict):
        raise SpaceError(f"space = {table!r}: must be a table ([space])")
    path = table.get("path", {})
    if isinstance(path, dict) and path.get("type") == "raster" and "trajectory" not in doc:
        doc["trajectory"] = {"type": "constant_velocity", "y0": 0.0, "vy": 0.0,
                             "theta_d": float(path.get("theta_d", 0.3))}
    return table


def plan_from_table(table: dict[str, Any], scenario: Any) -> tuple[SpacePlan, Any]:
    """``(plan, trajectory)``: the validated ``[space]`` of ``scenario`` and the path's coordinate b (the scenario's
    [trajectory], or the raster's). Raises :class:`SpaceError` naming the key and the value."""
    from .controllers.adaptive import AdaptiveController
    from .friction import law_spec as law_name

    t = _check_keys("", table, SPACE_KEYS)
    if type(scenario.controller) is not AdaptiveController:
        raise SpaceError(f"controller.type = {type(scenario.controller).__name__!r}: a run in space flies the "
                         "adaptive wall law (W1)-(W8) (controller.type = \"adaptive\")")
    if scenario.plant.law.states:
        raise SpaceError(f"friction.law = {law_name(scenario.plant.law)!r}: runs in space take static laws for now")
    if len(scenario.plant.mu0.values) > 1:
        raise SpaceError("friction.switch_times: a run in space has one mu0 per surface ([[space.surface]] mu0)")
    if scenario.sensors.enabled:
        raise SpaceError("sensors.enabled = true: runs in space read the true state for now")
    if scenario.flight is not None:
        raise SpaceError("flight: a scenario has [flight] (the plane) or [space], not both")
    veh = _check_keys(".vehicle", t.get("vehicle", {}), VEHICLE_KEYS)
    J = _vector("vehicle.J", veh.get("J", [0.02, scenario.plant.vehicle.J, 0.04]), 3)
    for k, v in zip("xyz", J):
        if not 1e-9 <= v <= 1e6:
            raise _fail("vehicle.J", list(J), f"J{k}{k} = {v:g} must be in [1e-9, 1e6] kg m^2")
    if abs(J[1] - scenario.plant.vehicle.J) > 1e-12 * J[1]:
        raise _fail("vehicle.J", list(J), f"the pitch moment J[1] must be [vehicle].J = {scenario.plant.vehicle.J:g}")
    actuator = veh.get("actuator", "ideal")
    if actuator not in ("ideal", "quadx"):
        raise _fail("vehicle.actuator", actuator, "must be \"ideal\" or \"quadx\"")
    gimballed = veh.get("gimballed", False)
    if not isinstance(gimballed, bool):
        raise _fail("vehicle.gimballed", gimballed, "must be true or false")
    from .spatial.quadx import REALISTIC, QuadX

    try:
        rotors = QuadX(**{k: float(veh.get(k, getattr(REALISTIC, k))) for k in ("l", "kappa", "f_min", "f_max", "tau_m")})
    except (ParameterError, TypeError, ValueError) as err:
        raise SpaceError(f"space.vehicle.{err}") from None
    if actuator == "quadx" and not rotors.tau_m > 0.0:
        raise _fail("vehicle.tau_m", rotors.tau_m, "must be > 0 for the quadx actuator (its lag states)")
    vehicle = Vehicle3D(J, _number("vehicle.drag", veh.get("drag", 0.0), 0.0, 1e6), actuator, gimballed,
                        rotors.l, rotors.kappa, rotors.f_min, rotors.f_max, rotors.tau_m)
    surfaces_in = t.get("surface", [])
    if not isinstance(surfaces_in, list) or not 1 <= len(surfaces_in) <= 6:
        raise _fail("surface", surfaces_in, "must be 1 to 6 [[space.surface]] tables")
    surfaces = tuple(_surface(i, s, law_name(scenario.plant.law), scenario.plant.mu0.values[0])
                     for i, s in enumerate(surfaces_in))
    for i, s in enumerate(surfaces):
        if s.mu0 > scenario.controller.projection.B:
            raise _fail(f"surface[{i}].mu0", s.mu0, f"exceeds the projection's B = {scenario.controller.projection.B:g}")
    path = _check_keys(".path", t.get("path", {}), PATH_KEYS)
    n_s = len(surfaces)
    ps = path.get("surface", 0)
    if not isinstance(ps, int) or isinstance(ps, bool) or not 0 <= ps < n_s:
        raise _fail("path.surface", ps, f"must be a surface index in [0, {n_s - 1}]")
    ptype = path.get("type", "trajectory")
    trajectory = scenario.trajectory
    from .trajectories import ConstantVelocityTrajectory

    if ptype == "trajectory":
        for k in ("rows", "row_length", "spacing", "speed", "blend", "start"):
            if k in path:
                raise _fail(f"path.{k}", path[k], "applies to path.type = \"raster\"")
        a0 = _number("path.a0", path.get("a0", 0.0), -1e6, 1e6)
        along = ConstantVelocityTrajectory(y0=a0, v=0.0, theta_d=0.3)  # its tilt unused
    elif ptype == "raster":
        from .spatial.paths import wall_raster

        args: dict[str, Any] = {}
        for k in ("rows", "row_length", "spacing", "speed", "blend", "theta_d"):
            if k in path:
                args[k] = path[k]
        if "start" in path:
            args["start"] = _vector("path.start", path["start"], 2)
        try:
            raster = wall_raster(**args)
        except (ParameterError, TypeError) as err:
            raise SpaceError(f"space.path.{err}") from None
        along, trajectory, a0 = raster.along, raster.up, float(args.get("start", (0.0, 1.0))[0])
    else:
        raise _fail("path.type", ptype, "must be \"trajectory\" or \"raster\"")
    start = t.get("start", "contact")
    if start not in ("contact", "free"):
        raise _fail("start", start, "must be \"contact\" or \"free\"")
    contacts = t.get("contacts", [ps])
    if (not isinstance(contacts, list) or not 1 <= len(contacts) <= 2 or len(set(contacts)) != len(contacts)
            or not all(isinstance(c, int) and not isinstance(c, bool) and 0 <= c < n_s for c in contacts)):
        raise _fail("contacts", contacts, f"must list one or two distinct surface indices in [0, {n_s - 1}]")
    if ps not in contacts:
        raise _fail("contacts", contacts, f"must include path.surface = {ps}")
    contacts = [ps] + [c for c in contacts if c != ps]
    press = t.get("press", "tilt")
    if press not in ("tilt", "force"):
        raise _fail("press", press, "must be \"tilt\" (theta_d) or \"force\" (N_d)")
    heading = _vector("heading", t.get("heading", [1.0, 0.0, 0.0]), 3)
    if not math.sqrt(sum(c * c for c in heading)) > 1e-12:
        raise _fail("heading", list(heading), "must not be zero")
    ap = _check_keys(".approach", t.get("approach", {}), APPROACH_KEYS)
    if start == "free" and "start" not in ap:
        raise SpaceError("space.approach.start is missing (required with space.start = \"free\")")
    gains = tuple(_number(f"approach.{k}", ap.get(k, d), 1e-9, 1e6) for k, d in
                  (("k_x", 4.0), ("k_v", 4.0), ("k_R", 6.0), ("k_Omega", 0.8)))
    plan = SpacePlan(vehicle, surfaces, ps, ptype, a0, along, start, tuple(contacts), press,
                     _number("press_force", t.get("press_force", 3.0), 1e-6, 1e6), heading,
                     _number("blend_time", t.get("blend_time", 0.3), 0.0, 1e3),
                     _number("press_depth", t.get("press_depth", 0.05), 0.0, 10.0),
                     _vector("approach.start", ap.get("start", [1.0, 0.0, 2.0]), 3),
                     _vector("approach.velocity", ap.get("velocity", [-1.0, 0.5, 0.0]), 3),
                     _number("approach.yaw", ap.get("yaw", 0.0), -10.0, 10.0),
                     _number("approach.yaw_rate", ap.get("yaw_rate", 0.0), -100.0, 100.0), gains,  # type: ignore[arg-type]
                     table)
    _check_path_on_surface(plan, scenario, trajectory)
    return plan, trajectory


def _check_path_on_surface(plan: SpacePlan, scenario: Any, trajectory: Any) -> None:
    """The path must stay on the free side of every other surface (gap >= 0 there, for the cage's centre on the
    path), sampled every 10 ms over the run."""
    r = scenario.plant.vehicle.r
    o, ta, tb = plan.frame(r)
    ts = np.linspace(0.0, scenario.duration, max(2, int(scenario.duration / 0.01) + 1))
    a = np.asarray(plan.along.reference(ts).y_d)
    b = np.asarray(trajectory.reference(ts).y_d)
    pts = o[None, :] + a[:, None] * ta[None, :] + b[:, None] * tb[None, :]
    for j, s in enumerate(plan.surfaces):
        if j == plan.path_surface:
            continue
        gaps = pts @ s.n - s.offset - r
        k = int(np.argmin(gaps))
        if gaps[k] < -0.2 - 1e-9:  # a corner's path may press 0.2 m at most into the other wall
            raise SpaceError(f"space.path = {plan.path_type!r}: leaves the free side of surface {j} at t = {ts[k]:g} s "
                             f"(the cage centre {gaps[k]:.3g} m inside it)")


