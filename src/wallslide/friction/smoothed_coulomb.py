"""A smoothed Coulomb law: ``mu = mu0 tanh(v_rel / v_s)``.

Coulomb's dry friction ``mu0 sign(v_rel)`` with the discontinuity at rest replaced by a tanh of
width ``v_s`` (m/s), the usual regularisation in simulation (e.g. Andersson, Soderberg and Bjorklund,
"Friction models for sliding dry, boundary and mixed lubricated contacts", Tribology International
40 (2007), eq. (3)). ``f`` is odd, ``|f| < 1``, reaches 0.76 at ``v_rel = v_s`` and 0.995 at
``3 v_s``; unlike eq. (2) it does not fall off at high slip. As ``v_s -> 0`` it tends to Coulomb's
law, and the closed loop becomes stiff (slope ``mu0 / v_s`` at rest).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jit import jitable
from .._validate import require_range
from .base import FrictionLaw


@jitable
def _shape(v_rel, law):  # type: ignore[no-untyped-def]
    return np.tanh(v_rel / law.v_s)


@dataclass(frozen=True)
class SmoothedCoulomb(FrictionLaw):
    """``f(v_rel) = tanh(v_rel / v_s)``; ``v_s`` (m/s) is the velocity scale of the smoothing."""

    name = "smoothed_coulomb"

    v_s: float = 0.01

    shape = staticmethod(_shape)

    def __post_init__(self) -> None:
        require_range("v_s", self.v_s, 1e-9, 1e3, "m/s")
