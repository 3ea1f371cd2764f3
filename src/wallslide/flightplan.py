"""A flight plan: the ``[flight]`` table of a scenario, validated once into typed objects.

A scenario with a ``[flight]`` table flies the whole manoeuvre (:mod:`wallslide.supervisor`): the
usual tables describe the vehicle, the wall, the paper's controller and the wall trajectory (the
``slide`` phase's); ``[flight]`` adds where the wall is, the impact law, the free-flight controller
and the phases. Every error names the key and the value (``flight.restitution = 1.5: ...``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .plugins import PluginError
from ._validate import MAGNITUDE, ParameterError, require_nonnegative, require_positive, require_range
from .controllers.free_flight import (BUILTIN_FLIGHT_CONTROLLERS, FreeFlightController, PositionController,
                                      resolve_flight_controller)
from .impact import PLASTIC_SPEED, check_restitution
from .layout import (PH_DISTANCE, PH_DURATION, PH_KIND, PH_SPEED, PH_X, PH_Y, PHASE_APPROACH, PHASE_COLUMNS,
                     PHASE_HOVER, PHASE_LEAVE, PHASE_NAMES, PHASE_SETTLE, PHASE_SLIDE)

PHASE_KEYS = {"kind": "string", "duration": "number", "x": "number", "y": "number", "speed": "number",
              "distance": "number"}
FLIGHT_KEYS = ("start", "x_wall", "restitution", "plastic_speed", "drag", "drag_model", "press_depth", "blend_time",
               "reapproach_speed", "x0", "x_offset", "vx_offset", "controller", "gains", "phase")


@dataclass(frozen=True)
class Phase:
    """One phase of the supervisor (see :mod:`wallslide.supervisor` for what each kind does).

    Attributes
    ----------
    kind : str
        ``hover``, ``approach``, ``settle``, ``slide`` or ``leave``.
    duration : float
        s; for ``approach`` unused (it ends at contact).
    x, y : float or None
        ``hover``: the target position of the cage centre, m (None: where the phase begins).
    speed : float
        ``approach``: the speed toward the wall, m/s.
    distance : float
        ``leave``: the gap to the wall to fly to, m.
    """

    kind: str
    duration: float = 0.0
    x: float | None = None
    y: float | None = None
    speed: float = 0.3
    distance: float = 0.5

    def __post_init__(self) -> None:
        if self.kind not in PHASE_NAMES:
            raise ParameterError("kind", self.kind, f"must be one of {', '.join(PHASE_NAMES)}")
        require_nonnegative("duration", self.duration)
        require_range("duration", self.duration, 0.0, MAGNITUDE, "s")
        for key in ("x", "y"):
            if getattr(self, key) is not None:
                require_range(key, getattr(self, key), -MAGNITUDE, MAGNITUDE, "m")
        require_positive("speed", self.speed)
        require_range("speed", self.speed, 0.0, 100.0, "m/s")
        require_positive("distance", self.distance)
        require_range("distance", self.distance, 0.0, MAGNITUDE, "m")

    def row(self) -> NDArray[np.float64]:
        out = np.zeros(PHASE_COLUMNS)
        out[PH_KIND] = PHASE_NAMES.index(self.kind)
        out[PH_DURATION] = self.duration
        out[PH_X] = math.nan if self.x is None else self.x
        out[PH_Y] = math.nan if self.y is None else self.y
        out[PH_SPEED] = self.speed
        out[PH_DISTANCE] = self.distance
        return out


@dataclass(frozen=True)
class FlightPlan:
    """The ``[flight]`` table.

    Attributes
    ----------
    phases : tuple of Phase
        What the supervisor flies, in order.
    start : str
        ``free`` (in the air at ``x0``) or ``contact`` (on the wall, the paper's initial state).
    x_wall : float
        The wall's line, m; the cage touches it when ``x - r = x_wall``.
    restitution : float
        Coefficient of restitution e in [0, 1].
    plastic_speed : float
        Impacts slower than this are plastic, m/s (:data:`wallslide.impact.PLASTIC_SPEED`).
    drag, drag_model : float
        Linear drag of the true vehicle and of the controller's model, N s/m (model: None = true).
    press_depth : float
        How far inside the wall the approach's reference stops after the first impact, m.
    blend_time : float
        Minimum-jerk time of the approach's speed ramp and of the tilt reference at a switch, s.
    reapproach_speed : float
        Speed of the re-approach after a contact lost during a wall phase, m/s.
    x0 : float or None
        ``free`` start: the cage centre's initial x, m (None: the first phase's ``x``).
    x_offset, vx_offset : (float, float)
        Ranges of the uniform draws added to x0 (m) and to v_x(0) = 0 (m/s).
    controller : FreeFlightController
        The controller of the free-flight phases (:mod:`wallslide.controllers.free_flight`), with its gains
        (``[flight.gains]``); default the position controller (Mellinger and Kumar 2011, planar).
    """

    phases: tuple[Phase, ...]
    start: str = "free"
    x_wall: float = 0.0
    restitution: float = 0.0
    plastic_speed: float = PLASTIC_SPEED
    drag: float = 0.0
    drag_model: float | None = None
    press_depth: float = 0.05
    blend_time: float = 0.5
    reapproach_speed: float = 0.1
    x0: float | None = None
    x_offset: tuple[float, float] = (0.0, 0.0)
    vx_offset: tuple[float, float] = (0.0, 0.0)
    controller: FreeFlightController = field(default_factory=PositionController)

    def __post_init__(self) -> None:
        if self.start not in ("free", "contact"):
            raise ParameterError("start", self.start, "must be \"free\" or \"contact\"")
        check_restitution("restitution", self.restitution)
        require_range("x_wall", self.x_wall, -MAGNITUDE, MAGNITUDE, "m")
        for key in ("plastic_speed", "drag", "press_depth"):
            require_nonnegative(key, getattr(self, key))
        if self.drag_model is not None:
            require_nonnegative("drag_model", self.drag_model)
        require_nonnegative("blend_time", self.blend_time)
        require_positive("reapproach_speed", self.reapproach_speed)
        if self.x0 is not None:
            require_range("x0", self.x0, -MAGNITUDE, MAGNITUDE, "m")
        for key in ("x_offset", "vx_offset"):
            lo, hi = getattr(self, key)
            require_range(key, lo, -MAGNITUDE, MAGNITUDE)
            require_range(key, hi, -MAGNITUDE, MAGNITUDE)
            if hi < lo:
                raise ParameterError(key, [lo, hi], "needs [low, high] with low <= high")
        if not self.phases:
            raise ParameterError("phase", [], "a flight needs at least one [[flight.phase]]")
        contact = self.start == "contact"
        for i, ph in enumerate(self.phases):
            if ph.kind == PHASE_NAMES[PHASE_APPROACH]:
                contact = True
            if ph.kind in (PHASE_NAMES[PHASE_SETTLE], PHASE_NAMES[PHASE_SLIDE]) and not contact:
                raise ParameterError(f"phase[{i}].kind", ph.kind,
                                     "asks the supervisor to be on the wall with no contact before it: no approach "
                                     "phase precedes it and flight.start = \"free\"")
            if ph.kind == PHASE_NAMES[PHASE_LEAVE]:
                contact = False
        if self.start == "free" and self.x0 is None and self.phases[0].x is None:
            raise ParameterError("x0", None, "a free start needs flight.x0 or an x in the first phase")
        if self.start == "contact" and self.phases[0].kind not in (PHASE_NAMES[PHASE_SETTLE],
                                                                   PHASE_NAMES[PHASE_SLIDE],
                                                                   PHASE_NAMES[PHASE_LEAVE]):
            raise ParameterError("phase[0].kind", self.phases[0].kind,
                                 "a flight that starts in contact begins with settle, slide or leave")

    @property
    def initial_x(self) -> float:
        """The cage centre's nominal initial x (free start), m."""
        return float(self.x0 if self.x0 is not None else self.phases[0].x)  # type: ignore[arg-type]

    def check_against(self, r: float) -> None:
        """Cross-checks with the vehicle's cage radius ``r`` (m): nothing starts inside the wall."""
        if self.start == "free":
            lowest = self.initial_x + self.x_offset[0] - r
            if lowest < self.x_wall:
                key, value = ("flight.x0", self.x0) if self.x0 is not None else ("flight.phase[0].x", self.phases[0].x)
                raise ParameterError(key, value, f"starts inside the wall: x - r can be {lowest:g} m < flight.x_wall "
                                                 f"= {self.x_wall:g} m (cage radius {r:g} m)")
        for i, ph in enumerate(self.phases):
            if ph.kind == PHASE_NAMES[PHASE_HOVER] and ph.x is not None and ph.x - r < self.x_wall:
                raise ParameterError(f"flight.phase[{i}].x", ph.x, f"is inside the wall: x - r = {ph.x - r:g} m < "
                                                            f"flight.x_wall = {self.x_wall:g} m")

    def phase_table(self) -> NDArray[np.float64]:
        return np.stack([p.row() for p in self.phases])

    @property
    def gains(self) -> object:
        """The free-flight controller's gains."""
        return self.controller.gains

    def record(self) -> dict[str, float]:
        """The numbers the flight kernel reads (one record per run; the controller's gains are their own record)."""
        return {"x_wall": float(self.x_wall), "restitution": float(self.restitution),
                "plastic_speed": float(self.plastic_speed), "drag": float(self.drag),
                "drag_model": float(self.drag if self.drag_model is None else self.drag_model),
                "press_depth": float(self.press_depth), "blend_time": float(self.blend_time),
                "reapproach_speed": float(self.reapproach_speed),
                "start_contact": 1.0 if self.start == "contact" else 0.0, "n_phases": float(len(self.phases))}


def plan_to_table(plan: FlightPlan) -> dict[str, Any]:
    """The ``[flight]`` table of a plan, every value explicit: ``plan_from_table(plan_to_table(p)) == p``."""
    table: dict[str, Any] = {"start": plan.start}
    for key in ("x_wall", "restitution", "plastic_speed", "drag", "drag_model", "press_depth", "blend_time",
                "reapproach_speed", "x0"):
        if getattr(plan, key) is not None:
            table[key] = float(getattr(plan, key))
    table["x_offset"], table["vx_offset"] = list(plan.x_offset), list(plan.vx_offset)
    table["controller"] = _controller_spec(type(plan.controller))
    table["gains"] = plan.controller.parameters()
    table["phase"] = [{"kind": p.kind, "duration": float(p.duration),
                       **{k: float(getattr(p, k)) for k in ("x", "y") if getattr(p, k) is not None},
                       "speed": float(p.speed), "distance": float(p.distance)} for p in plan.phases]
    return table


def _number(dotted: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(dotted, value, "must be a number")
    return float(value)


def _controller_spec(cls: type) -> str:
    from .plugins import spec_of

    return spec_of(cls, BUILTIN_FLIGHT_CONTROLLERS)


def plan_from_table(table: Any, base_dir: Any = None) -> FlightPlan:
    """A :class:`FlightPlan` from a parsed ``[flight]`` table; :class:`ParameterError` with ``flight.KEY``."""
    if not isinstance(table, dict):
        raise ParameterError("flight", table, "must be a table ([flight])")
    for key in table:
        if key not in FLIGHT_KEYS:
            raise ParameterError(f"flight.{key}", table[key], f"is not a key of [flight] (keys: {', '.join(FLIGHT_KEYS)})")
    args: dict[str, Any] = {}
    for key, value in table.items():
        if key in ("gains", "phase", "controller"):
            continue
        if key == "start":
            if not isinstance(value, str):
                raise ParameterError("flight.start", value, "must be \"free\" or \"contact\"")
            args[key] = value
        elif key in ("x_offset", "vx_offset"):
            if not isinstance(value, list) or len(value) != 2:
                raise ParameterError(f"flight.{key}", value, "must be [low, high]")
            args[key] = tuple(_number(f"flight.{key}", v) for v in value)
        else:
            args[key] = _number(f"flight.{key}", value)
    spec = table.get("controller", "position")
    if not isinstance(spec, str):
        raise ParameterError("flight.controller", spec, "must be a string: a built-in name "
                             f"({', '.join(BUILTIN_FLIGHT_CONTROLLERS)}), \"module:Class\" or \"file.py:Class\"")
    try:
        cls = resolve_flight_controller(spec, base_dir)
    except PluginError as err:
        raise ParameterError("flight.controller", spec, str(err).removeprefix(f"flight.controller = {spec!r}: ")) from None
    gains = table.get("gains", {})
    if not isinstance(gains, dict):
        raise ParameterError("flight.gains", gains, "must be a table ([flight.gains])")
    gain_keys = tuple(f.name for f in fields(cls.Gains))
    for key in gains:
        if key not in gain_keys:
            raise ParameterError(f"flight.gains.{key}", gains[key], f"is not a gain of {cls.__name__} (gains: "
                                 f"{', '.join(gain_keys)})")
    numbers = {k: _number(f"flight.gains.{k}", v) for k, v in gains.items()}
    try:
        args["controller"] = cls(gains=cls.Gains(**numbers))
    except ParameterError as err:
        raise err.with_prefix("flight.gains") from None
    phases = table.get("phase")
    if not isinstance(phases, list) or not phases:
        raise ParameterError("flight.phase", phases, "a flight needs [[flight.phase]] tables")
    built = []
    for i, ph in enumerate(phases):
        if not isinstance(ph, dict):
            raise ParameterError(f"flight.phase[{i}]", ph, "must be a table")
        for key in ph:
            if key not in PHASE_KEYS:
                raise ParameterError(f"flight.phase[{i}].{key}", ph[key],
                                     f"is not a key of a phase (keys: {', '.join(PHASE_KEYS)})")
        if "kind" not in ph:
            raise ParameterError(f"flight.phase[{i}].kind", None, "is missing (required)")
        kw = {k: (v if k == "kind" else _number(f"flight.phase[{i}].{k}", v)) for k, v in ph.items()}
        try:
            built.append(Phase(**kw))
        except ParameterError as err:
            raise err.with_prefix(f"flight.phase[{i}]") from None
    try:
        return FlightPlan(phases=tuple(built), **args)
    except ParameterError as err:
        raise err.with_prefix("flight") from None
