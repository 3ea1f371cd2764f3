"""Wall friction: the velocity-based model of eq. (2) and a piecewise-constant mu0 schedule.

Eq. (2) of the paper (Pacejka's "Magic Formula" shape, ref. [13]):

    mu = mu0 * f(v_rel),
    f(v) = sin(C * arctan(A v - E (A v - arctan(A v)))),

with ``v_rel = e2^T v - r omega`` the velocity of the contact point relative to the wall (m/s).
``f`` is odd, ``f(0) = 0`` (the model has no stiction: a hovering vehicle feels no friction) and
``|f| <= 1``, so ``|mu| <= mu0``. The paper gives no values for A, C, E; the defaults are the common
dry-road set A = 10 s/m, C = 1.9, E = 0.97, for which f peaks near v_rel = 0.18 m/s and f(1 m/s) = 0.915.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._jit import jitable
from ._validate import ParameterError, require_finite, require_nonnegative, require_positive

FloatOrArray = Any  # a float, or a numpy array of floats (the functions here are elementwise)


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


@dataclass(frozen=True)
class MagicFormula:
    """The constants A (s/m), C and E of eq. (2). Defaults: the dry-road set (the paper gives none)."""

    A: float = 10.0
    C: float = 1.9
    E: float = 0.97

    def __post_init__(self) -> None:
        # f must keep the sign of v_rel at every speed, so that friction always opposes sliding
        # (dissipates): that holds exactly when 0 < C <= 2 and E <= 1
        require_positive("A", self.A)
        require_positive("C", self.C)
        require_finite("E", self.E)
        if self.C > 2.0:
            raise ParameterError("C", self.C, "must be <= 2 (for C > 2 friction reverses at high slip speed)")
        if self.E > 1.0:
            raise ParameterError("E", self.E, "must be <= 1 (for E > 1 friction reverses at high slip speed)")

    def __call__(self, v_rel: ArrayLike) -> FloatOrArray:
        """``f(v_rel)`` of eq. (2)."""
        return magic_formula(np.asarray(v_rel, dtype=float), self.A, self.C, self.E)


@dataclass(frozen=True)
class Mu0Schedule:
    """Maximum friction coefficient mu0 as a piecewise-constant function of time.

    ``values[0]`` holds on ``t < switch_times[0]``, ``values[k]`` on
    ``switch_times[k-1] <= t < switch_times[k]``, and the last value after the last switch
    (right-continuous). Simulation 3 of the paper (texture change) is
    ``Mu0Schedule(values=(0.1, 0.3), switch_times=(20.0,))``.
    """

    values: tuple[float, ...]
    switch_times: tuple[float, ...] = field(default=())

    def __post_init__(self) -> None:
        for v in self.values:
            require_finite("mu0", v)
        for t in self.switch_times:
            require_finite("switch_times", t)
        object.__setattr__(self, "values", tuple(float(v) for v in self.values))
        object.__setattr__(self, "switch_times", tuple(float(t) for t in self.switch_times))
        if len(self.values) == 0:
            raise ParameterError("mu0", list(self.values), "needs at least one value")
        if len(self.switch_times) != len(self.values) - 1:
            raise ParameterError(
                "switch_times",
                list(self.switch_times),
                f"needs exactly one entry fewer than mu0 (which has {len(self.values)})",
            )
        for v in self.values:
            require_nonnegative("mu0", v)
        if any(b <= a for a, b in zip(self.switch_times, self.switch_times[1:])):
            raise ParameterError("switch_times", list(self.switch_times), "must increase strictly")

    @classmethod
    def constant(cls, mu0: float) -> "Mu0Schedule":
        return cls(values=(mu0,))

    @property
    def max(self) -> float:
        return max(self.values)

    def __call__(self, t: ArrayLike) -> NDArray[np.float64] | float:
        """mu0 at time(s) ``t`` (s)."""
        t_arr = np.asarray(t, dtype=float)
        idx = np.searchsorted(np.asarray(self.switch_times), t_arr, side="right")
        out = np.asarray(self.values)[idx]
        return float(out) if out.ndim == 0 else out
