"""Controllers: one protocol for every control law, the paper's two laws, and user plug-ins.

The protocol
------------
A controller is a frozen dataclass deriving from :class:`Controller`. Its class declares

- ``law``: a static, numba-compatible function (mark it ``@wallslide.jitable``)::

      law(t, state, estimates, ref, model, gains) -> Command(u1, u2, divisor, estimate_rates)

  with ``t`` the time (s), ``state = (y, vy, theta, omega)`` (index it ``state[0]`` ... or with
  :data:`wallslide.layout.Y` ...), ``estimates`` the controller's own states (a sequence, possibly
  empty), ``ref`` a :class:`~wallslide.trajectories.Reference` ``(y_d, v_d, a_d, theta_d)``,
  ``model`` a :class:`ModelView` (the controller's own, possibly wrong, model of the vehicle and
  the wall, evaluated at this state), and ``gains`` its parameters, read by field name;
- ``Gains``: a frozen dataclass (or NamedTuple) of numbers with defaults, the keys of ``[gains]``
  in scenario files;
- ``estimates``: the names of its states (default none), which become states of the closed loop,
  columns of ``trajectory.csv`` and keys of ``[initial]``; ``estimate_rates`` in the command gives
  their time derivatives (a tuple of floats, one per estimate);
- ``projected``: True when each estimate's rate is to pass through the smooth projection of
  eqs. (10)-(11) (``mu' = Proj(rate, mu)``, the engine applies it, see [projection]).

The engine calls ``law`` at every right-hand-side evaluation (continuous mode) or sample (digital
mode), from compiled code when the law compiles with numba and from Python otherwise, and applies
its checks (contact, tilt, divisor, divergence) to whatever the law commands. ``divisor`` is a
quantity that must stay positive for the law to be defined (1.0 if it has none).

Adding a controller takes one module and, for a short name, one line in
:data:`BUILTIN_CONTROLLERS` (or an entry point in the group ``wallslide.controllers``, or
``[controller] type = "file.py:Class"`` in a scenario). See ``docs/controllers.md``.
"""

from __future__ import annotations

from pathlib import Path

from ..plugins import Resolved, resolve, spec_of
from .adaptive import AdaptiveController, EstimatorForm
from .base import (RESERVED, Command, Controller, ControllerModel, ModelView, NoGains, check_command,
                   check_controller_class, gain_fields)
from .known_friction import KnownFrictionController

#: Built-in controllers: name in scenario files -> "module:Class".
BUILTIN_CONTROLLERS = {
    "adaptive": "wallslide.controllers.adaptive:AdaptiveController",
    "known": "wallslide.controllers.known_friction:KnownFrictionController",
}
ENTRY_POINT_GROUP = "wallslide.controllers"
DEFAULT_CONTROLLER = "adaptive"


def resolve_controller(spec: str, base_dir: Path | None = None) -> Resolved:
    """The controller class named by ``spec`` (see :mod:`wallslide.plugins`), checked to follow the protocol."""
    res = resolve(spec, "controller", BUILTIN_CONTROLLERS, ENTRY_POINT_GROUP, base_dir)
    check_controller_class(res.cls, spec)
    return res


def controller_spec(cls: type) -> str:
    """The name that finds a controller class again from anywhere."""
    return spec_of(cls, BUILTIN_CONTROLLERS)



__all__ = ["AdaptiveController", "BUILTIN_CONTROLLERS", "Command", "Controller", "ControllerModel",
           "EstimatorForm", "KnownFrictionController", "ModelView", "NoGains", "RESERVED", "check_command",
           "check_controller_class", "controller_spec", "gain_fields", "resolve_controller"]
