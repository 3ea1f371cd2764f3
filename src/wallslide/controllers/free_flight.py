"""Free-flight controllers: the protocol a flight's free phases (hover, approach, leave) are flown by.

A free-flight controller is a frozen dataclass deriving from :class:`FreeFlightController`, as a wall
controller derives from :class:`~wallslide.controllers.Controller`; the engine compiles its ``law`` into
the flight's kernels beside the wall controller's (a plug-in: ``[flight] controller = "file.py:Class"``).
Its class declares

- ``law``: a static, numba-compatible function (mark it ``@wallslide.jitable``)::

      law(t, state, ref, model, gains) -> FlightCommand(u1, u2, theta_ref)

  with ``t`` the time (s), ``state = (x, vx, y, vy, theta, omega)`` (m, m/s, m, m/s, rad, rad/s: the cage
  centre, its velocity, the tilt and its rate, as the controller reads them), ``ref`` a
  :class:`FlightReference`, ``model`` a :class:`FlightModel` (its own model of the vehicle) and ``gains``
  its parameters, read by field name; ``u1`` is the thrust (N), ``u2`` the torque (N m), ``theta_ref`` the
  tilt it steers to (rad; written to the trajectory);
- ``Gains``: a frozen dataclass of numbers with defaults, the keys of ``[flight.gains]``.

The plant it flies is planar free flight (:mod:`wallslide.freeflight`): ``m x'' = -u1 sin(theta) - c x'``,
``m y'' = u1 cos(theta) - m g - c y'``, ``J theta'' = u2`` (theta > 0 tilts the thrust toward the wall on the
left); the applied thrust and torque are the actuator's (rotor limits and lag apply).

Built in: ``position``, :class:`PositionController` (Mellinger and Kumar 2011, planar).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, ClassVar, NamedTuple

from .._jit import jitable
from ..freeflight import FlightGains, position_control
from ..plugins import PluginError


class FlightReference(NamedTuple):
    """What the supervisor asks of a free-flight phase at time t."""

    x_d: Any  #: desired x of the cage centre, m
    vx_d: Any  #: m/s
    ax_d: Any  #: m/s^2
    y_d: Any  #: desired height, m
    vy_d: Any  #: m/s
    ay_d: Any  #: m/s^2
    theta_a: Any  #: the tilt when the phase began, rad (to blend the tilt reference from it)
    tau: Any  #: time since the phase began, s
    blend_time: Any  #: the flight's blend time, s (flight.blend_time)


class FlightModel(NamedTuple):
    """The controller's model of the vehicle in free flight."""

    m: Any  #: kg
    J: Any  #: kg m^2
    g: Any  #: m/s^2
    drag: Any  #: linear drag, N s/m (flight.drag_model)


class FlightCommand(NamedTuple):
    """What a free-flight law returns."""

    u1: Any  #: thrust, N
    u2: Any  #: torque, N m
    theta_ref: Any  #: the tilt it steers to, rad


@dataclass(frozen=True)
class FreeFlightController:
    """Base class of free-flight controllers (module docstring): a ``law``, its ``Gains`` and ``name``."""

    name: ClassVar[str] = ""
    Gains: ClassVar[type] = FlightGains
    law: ClassVar[Any] = None
    gains: Any = None

    def __post_init__(self) -> None:
        if self.gains is None:
            object.__setattr__(self, "gains", self.Gains())
        elif not isinstance(self.gains, self.Gains):
            raise TypeError(f"gains of {type(self).__name__} must be a {self.Gains.__name__}, "
                            f"got {type(self.gains).__name__}")

    def parameters(self) -> dict[str, float]:
        """The gains as the record the kernels read (by field name)."""
        return {f.name: float(getattr(self.gains, f.name)) for f in fields(self.gains)}


@jitable
def position_law(t, state, ref, model, gains):  # type: ignore[no-untyped-def]
    """The planar position controller of :mod:`wallslide.freeflight` through the free-flight protocol."""
    u1, u2, _, theta_ref = position_control(state[0], state[1], state[2], state[3], state[4], state[5], ref.x_d,
                                            ref.vx_d, ref.ax_d, ref.y_d, ref.vy_d, ref.ay_d, ref.theta_a, ref.tau,
                                            ref.blend_time, model.m, model.J, model.g, model.drag, gains.kp_x,
                                            gains.kd_x, gains.kp_y, gains.kd_y, gains.k_theta, gains.k_omega,
                                            gains.tilt_max)
    return FlightCommand(u1, u2, theta_ref)


@dataclass(frozen=True)
class PositionController(FreeFlightController):
    """Mellinger and Kumar (ICRA 2011), planar: :func:`wallslide.freeflight.position_control`."""

    name: ClassVar[str] = "position"
    Gains: ClassVar[type] = FlightGains
    law: ClassVar[Any] = staticmethod(position_law)
    gains: Any = field(default_factory=FlightGains)


#: Built-in free-flight controllers: name in scenario files -> "module:Class".
BUILTIN_FLIGHT_CONTROLLERS = {"position": "wallslide.controllers.free_flight:PositionController"}
FLIGHT_ENTRY_POINT_GROUP = "wallslide.flight_controllers"


def check_flight_controller_class(cls: Any, spec: str) -> None:
    """A :class:`PluginError` naming what ``cls`` (found by ``spec``) lacks of the protocol."""
    if not (isinstance(cls, type) and issubclass(cls, FreeFlightController)):
        raise PluginError(f"flight.controller = {spec!r}: {getattr(cls, '__name__', cls)!r} is not a "
                          "FreeFlightController (wallslide.controllers.free_flight)")
    if cls.law is None or not callable(cls.law):
        raise PluginError(f"flight.controller = {spec!r}: {cls.__name__} has no static law(t, state, ref, model, "
                          "gains)")


def resolve_flight_controller(spec: str, base_dir: Any = None) -> type[FreeFlightController]:
    """The free-flight controller class named by ``spec`` (built-in name, ``module:Class``, ``file.py:Class``)."""
    from ..plugins import resolve

    res = resolve(spec, "flight controller", BUILTIN_FLIGHT_CONTROLLERS, FLIGHT_ENTRY_POINT_GROUP, base_dir)
    check_flight_controller_class(res.cls, spec)
    return res.cls  # type: ignore[no-any-return]
