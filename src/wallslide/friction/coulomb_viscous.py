"""Coulomb friction with a viscous term: ``f(v) = tanh(v_rel / v_s) + b v_rel``.

Dry (Coulomb) friction ``mu0 sign(v_rel)``, regularised over the velocity scale ``v_s`` (m/s) as in
:mod:`.smoothed_coulomb`, plus viscous friction proportional to the slip speed, ``b`` in s/m (the
viscous coefficient per unit normal force and per unit mu0: ``mu = mu0 (tanh(v/v_s) + b v)``; Olsson,
Astrom, Canudas de Wit, Gafvert and Lischinsky, "Friction models and friction compensation",
European Journal of Control 4 (1998), Sect. 2.1). The viscous term makes ``|f|`` exceed 1 above
``(1 - tanh(v/v_s)) / b``: mu0 is then the dry part, not the largest coefficient.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jit import jitable
from .._validate import require_range
from .base import FrictionLaw


@jitable
def _shape(v_rel, law):  # type: ignore[no-untyped-def]
    return np.tanh(v_rel / law.v_s) + law.b * v_rel


@dataclass(frozen=True)
class CoulombViscous(FrictionLaw):
    """``f(v_rel) = tanh(v_rel / v_s) + b v_rel``: v_s (m/s) smooths the dry part, b (s/m) is viscous."""

    name = "coulomb_viscous"

    v_s: float = 0.001
    b: float = 0.1

    shape = staticmethod(_shape)

    def __post_init__(self) -> None:
        require_range("v_s", self.v_s, 1e-9, 1e3, "m/s")
        require_range("b", self.b, 0.0, 1e3, "s/m")
