"""The paper's vehicle: the thrust and torque it is commanded are the ones it gets (no limits, no lag).

This is the default actuator; with it the engine is the one of eq. (1) exactly (the kernel
generator emits no actuator code, see :attr:`Actuator.passthrough`). Its arm length ``l`` only
serves to report the rotor forces of eq. (A3) that a two-rotor vehicle would need, which can be
anything, negative included.
"""

from __future__ import annotations

from dataclasses import dataclass

from .._jit import jitable
from .._validate import require_range
from .base import Actuator, allocate


@jitable
def _actuate(u1, u2, states, act):  # type: ignore[no-untyped-def]
    return u1, u2, ()


@jitable
def _rotor_forces(u1, u2, states, act):  # type: ignore[no-untyped-def]
    f1, f2 = allocate(u1, u2, act.l)
    return f1, f2, 0.0


@dataclass(frozen=True)
class Ideal(Actuator):
    """No limits, no lag: ``u1_applied = u1``, ``u2_applied = u2``. ``l`` (m): arm length for the
    reported rotor forces (eq. (A3)) only."""

    name = "ideal"
    passthrough = True

    l: float = 0.17

    actuate = staticmethod(_actuate)
    rotor_forces = staticmethod(_rotor_forces)

    def __post_init__(self) -> None:
        require_range("l", self.l, 1e-6, 1e3, "m")
