"""A Stribeck law: static friction above kinetic, decaying exponentially with the slip speed.

    f(v) = tanh(v / v_s) [r + (1 - r) exp(-(|v| / v_st)^delta)] + b v

with ``mu0`` the static coefficient (mu_s), ``r = mu_k / mu_s`` in (0, 1] the kinetic-to-static
ratio, ``v_st`` (m/s) the Stribeck velocity, ``delta`` the shape exponent (2 in most models), ``b``
(s/m) viscous friction, and the sign regularised over ``v_s`` (m/s). The form and the parameter
ranges follow Olsson et al., "Friction models and friction compensation", European Journal of
Control 4 (1998), Sect. 2.1 (the "Stribeck curve"), and Armstrong-Helouvry, Dupont and Canudas de
Wit, "A survey of models, analysis tools and compensation methods for the control of machines with
friction", Automatica 30 (1994). At constant slip it is the steady state of the LuGre law with the
same ``r, v_st, b`` and ``delta = 2`` (:mod:`.lugre`), up to the sign's smoothing.

Like every regularised law it has no true stiction: a contact pushed below mu_s N creeps at the
small speed where ``f`` balances the push (:mod:`.lugre` has stiction).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jit import jitable
from .._validate import ParameterError, require_range
from .base import FrictionLaw


@jitable
def stribeck_curve(v_rel, r, v_st, delta):  # type: ignore[no-untyped-def]
    """``r + (1 - r) exp(-(|v| / v_st)^delta)``: the magnitude of the dry part at slip speed ``v_rel``."""
    return r + (1.0 - r) * np.exp(-(np.abs(v_rel) / v_st) ** delta)


@jitable
def _shape(v_rel, law):  # type: ignore[no-untyped-def]
    return np.tanh(v_rel / law.v_s) * stribeck_curve(v_rel, law.r, law.v_st, law.delta) + law.b * v_rel


@dataclass(frozen=True)
class Stribeck(FrictionLaw):
    """mu0 = mu_s; r = mu_k / mu_s; v_st (m/s), delta; b (s/m); the sign smoothed over v_s (m/s)."""

    name = "stribeck"

    r: float = 0.667
    v_st: float = 0.01
    delta: float = 2.0
    b: float = 0.0
    v_s: float = 1e-4

    shape = staticmethod(_shape)

    def __post_init__(self) -> None:
        require_range("r", self.r, 1e-3, 1.0)
        require_range("v_st", self.v_st, 1e-6, 1e3, "m/s")
        require_range("delta", self.delta, 0.1, 10.0)
        require_range("b", self.b, 0.0, 1e3, "s/m")
        require_range("v_s", self.v_s, 1e-9, 1e3, "m/s")
        if self.v_s >= self.v_st:
            raise ParameterError("v_s", self.v_s, f"must be below v_st = {self.v_st:g} m/s (the sign's smoothing "
                                                  "must be narrower than the Stribeck decay)")
