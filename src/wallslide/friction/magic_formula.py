"""The friction shape of eq. (2): Pacejka's "Magic Formula" (ref. [13] of the paper).

    mu = mu0 * f(v_rel),
    f(v) = sin(C * arctan(A v - E (A v - arctan(A v)))),

with ``v_rel = e2^T v - r omega`` the velocity of the contact point relative to the wall (m/s).
``f`` is odd, ``f(0) = 0`` (the model has no stiction: a hovering vehicle feels no friction) and
``|f| <= 1``, so ``|mu| <= mu0``. The paper gives no values for A, C, E; the defaults are the common
dry-road set A = 10 s/m, C = 1.9, E = 0.97, for which f peaks near v_rel = 0.18 m/s and f(1 m/s) = 0.915.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._jit import jitable
from .._validate import ParameterError, require_positive, require_range
from .base import FrictionLaw

FloatOrArray = Any


@jitable
def magic_formula(v_rel: FloatOrArray, A: float, C: float, E: float) -> FloatOrArray:
    """Friction shape ``f(v_rel)`` of eq. (2), dimensionless, elementwise.

    Parameters
    ----------
    v_rel : float or array
        Contact-point velocity relative to the wall, m/s.
    A : float
        Stiffness factor, s/m.
    C : float
        Shape factor (dimensionless).
    E : float
        Curvature factor (dimensionless).
    """
    x = A * v_rel
    return np.sin(C * np.arctan(x - E * (x - np.arctan(x))))


@jitable
def _shape(v_rel, law):  # type: ignore[no-untyped-def]
    return magic_formula(v_rel, law.A, law.C, law.E)


@dataclass(frozen=True)
class MagicFormula(FrictionLaw):
    """The constants A (s/m), C and E of eq. (2). Defaults: the dry-road set (the paper gives none)."""

    name = "magic_formula"

    A: float = 10.0
    C: float = 1.9
    E: float = 0.97

    shape = staticmethod(_shape)

    def __post_init__(self) -> None:
        # f must keep the sign of v_rel at every speed, so that friction always opposes sliding
        # (dissipates): that holds exactly when 0 < C <= 2 and E <= 1
        require_range("A", self.A, 1e-6, 1e6, "s/m")
        require_positive("C", self.C)
        require_range("E", self.E, -1e6, 1e6)
        if self.C > 2.0:
            raise ParameterError("C", self.C, "must be <= 2 (for C > 2 friction reverses at high slip speed)")
        if self.E > 1.0:
            raise ParameterError("E", self.E, "must be <= 1 (for E > 1 friction reverses at high slip speed)")
