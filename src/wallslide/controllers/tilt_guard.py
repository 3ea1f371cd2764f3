"""Tilt saturation: the operator the paper's conclusion asks for, keeping Assumption 1 true by construction.

The paper's conclusion: "to ensure Assumption 1 is always satisfied, there should be a saturation
operator to constrain the tilt angle by controlling the angular acceleration". :class:`TiltGuard`
is that operator, a wrapper around any controller's torque ``u2`` (``[controller] tilt_limits``),
so that theta stays inside ``[theta_min, theta_max]``, a sub-interval of ``(0, pi/4)``.

The plant's attitude, eq. (1c)-(1d) (units rad, rad/s, rad/s^2)::

    theta' = omega,   omega' = u2 / J + delta,   delta = u1 mu sin(theta) r / J                  (1d)

``delta`` is the wall's friction torque over the inertia; the wrapper does not know mu (a law may
compensate part of it, eqs. (6), (9)), only a bound ``|mu| <= mu_bar`` (``tilt_mu_bound``, default
1: "the friction coefficient is naturally between 0 and 1", Section 3), so
``|delta| <= D = mu_bar |u1 sin(theta)| r / J``.

Barriers (a second-order, "exponential" barrier: the angular velocity towards a bound may be at
most ``lam`` times the distance to it, so the vehicle can always stop before it; ``tilt_rate =
lam``, 1/s)::

    psi_up = lam (theta_max - theta) - omega        psi_lo = lam (theta - theta_min) + omega      (rad/s)

The viable set is ``K = {theta_min <= theta <= theta_max, psi_up >= 0, psi_lo >= 0}``:
``-lam (theta - theta_min) <= omega <= lam (theta_max - theta)``. The operator leaves the law's
angular acceleration ``alpha = u2 / J`` alone unless it would let a barrier decay faster than
``exp(-lam t)``::

    alpha_sat = min(max(alpha, L + D), U - D)
    U = lam^2 (theta_max - theta) - 2 lam omega,     L = -lam^2 (theta - theta_min) - 2 lam omega

and commands ``u2_sat = J alpha_sat``. U and L are affine in the state, so the closed loop stays
Lipschitz (no singularity near the bounds, where a law riding a bound would otherwise make the
integrator's job stiff beyond measure).

Invariance (continuous time, the model's J and r those of the plant, |mu| <= mu_bar, and
``U - D >= L + D``, i.e. ``lam^2 (theta_max - theta_min) >= 2 D``). The true
``omega' = alpha_sat + delta <= U - D + D = U``, so
``psi_up' = -lam omega - omega' >= -lam omega - U = lam omega - lam^2 (theta_max - theta) = -lam psi_up``,
and by the comparison lemma ``psi_up(t) >= psi_up(0) exp(-lam t) >= 0``. Then
``(theta_max - theta)' = -omega >= -lam (theta_max - theta)``, so
``theta_max - theta(t) >= (theta_max - theta(0)) exp(-lam t) >= 0``. The mirror argument with
``omega' >= L`` gives ``psi_lo >= 0`` and ``theta >= theta_min``. Hence K is forward invariant:
from any state in K, ``theta_min <= theta(t) <= theta_max`` for all t, whatever the law commands,
and Assumption 1 (0 < theta < pi/4) holds while sliding. Where neither constraint binds the
command is the law's own (the same float); near a bound the torque is no longer the law's, so the
law's convergence argument is suspended there.

Not covered: digital mode (the command is held for a sample period, so a barrier may be
undershot by O(lam omega dt); the engine applies the operator at every sample); a wall whose
|mu| exceeds ``mu_bar``, or a controller model whose J, r differ from the plant's; and a thrust so
large that ``2 D > lam^2 (theta_max - theta_min)`` (then both constraints cannot hold; the
operator commands the midpoint of the two bounds, which keeps it continuous, and guarantees
nothing: raise ``tilt_rate``. With the default lam = 100 1/s and the limits of ``tilt-guard`` it
holds up to |u1| = 404 N, about 40 times the vehicle's hover thrust; a rate that would not allow
even the hover thrust at theta_max, ``m g / cos(theta_max)``, is refused).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._jit import jitable
from .._validate import ParameterError, require_finite

TILT_LIMIT = math.pi / 4  #: Assumption 1: 0 < theta < pi/4
#: the operator's record as the kernels read it: field names, in order
TILT_FIELDS = ("theta_min", "theta_max", "rate", "mu_bound")


@dataclass(frozen=True)
class TiltGuard:
    """The tilt saturation operator's parameters (see the module docstring for the law and its proof).

    Attributes
    ----------
    theta_min, theta_max : float
        The tilt interval to keep, rad, with ``0 < theta_min < theta_max < pi/4`` (``tilt_limits``).
    rate : float
        The barriers' rate lam, 1/s (``tilt_rate``): the angular velocity towards a bound is kept
        below lam times the distance to it. The larger, the later the operator acts and the harder
        it then brakes.
    mu_bound : float
        Bound on the wall's |mu| = |mu0 f(v_rel)| that the friction torque of eq. (1d) can reach
        (``tilt_mu_bound``).
    """

    theta_min: float = 0.05
    theta_max: float = 0.7
    rate: float = 100.0
    mu_bound: float = 1.0

    def __post_init__(self) -> None:
        for key in TILT_FIELDS:
            require_finite(key, getattr(self, key))
        lo, hi = self.theta_min, self.theta_max
        if not 0.0 < lo < hi < TILT_LIMIT:
            raise ParameterError("tilt_limits", [lo, hi], "must satisfy 0 < theta_min < theta_max < pi/4 "
                                                         "(Assumption 1), in rad")
        for key, hi_ in (("rate", 1e4), ("mu_bound", 1e3)):
            value = getattr(self, key)
            if not 0.0 < value <= hi_:
                raise ParameterError(f"tilt_{key}", value, f"must lie in (0, {hi_:g}]")

    def parameters(self) -> dict[str, float]:
        """The record the kernels read: ``TILT_FIELDS`` -> value."""
        return {k: float(getattr(self, k)) for k in TILT_FIELDS}

    def barriers(self, theta: Any, omega: Any) -> tuple[Any, Any]:
        """``(psi_up, psi_lo)`` at tilt theta (rad) and angular velocity omega (rad/s), rad/s; a state
        with theta in the limits is in K when both are >= 0."""
        theta, omega = np.asarray(theta, dtype=float), np.asarray(omega, dtype=float)
        lam = self.rate
        return lam * (self.theta_max - theta) - omega, lam * (theta - self.theta_min) + omega

    def max_thrust(self, J: float, r: float) -> float:
        """The largest |u1| (N) for which both constraints can hold at every tilt in the limits:
        ``lam^2 (theta_max - theta_min) >= 2 mu_bar |u1| sin(theta_max) r / J``."""
        return self.rate ** 2 * (self.theta_max - self.theta_min) * J / (2.0 * self.mu_bound * math.sin(self.theta_max) * r)

    def torque(self, u1: Any, u2: Any, theta: Any, omega: Any, J: float, r: float) -> Any:
        """:func:`guarded_torque` elementwise (arrays broadcast)."""
        return np.vectorize(guarded_torque, otypes=[float])(u1, u2, theta, omega, J, r, self.theta_min,
                                                            self.theta_max, self.rate, self.mu_bound)


#: parameters of the kernels' record when a scenario has no tilt guard (never read then)
NO_GUARD = {k: 0.0 for k in TILT_FIELDS}


@jitable
def guarded_torque(u1, u2, theta, omega, J, r, theta_min, theta_max, lam, mu_bound):  # type: ignore[no-untyped-def]
    """The saturated torque ``u2_sat`` (N m) for the law's thrust u1 (N) and torque u2 (N m) at tilt
    theta (rad) and angular velocity omega (rad/s); J (kg m^2) and r (m) of the controller's model,
    lam (1/s) the barrier's rate, mu_bound the bound on the wall's |mu|.

    Returns ``u2`` itself (the same float) whenever both constraints are slack.
    """
    d = mu_bound * abs(u1 * np.sin(theta)) * r / J  # bound on the friction torque / J, eq. (1d)
    upper = lam * lam * (theta_max - theta) - 2.0 * lam * omega - d  # alpha <= upper keeps psi_up >= 0
    lower = -lam * lam * (theta - theta_min) - 2.0 * lam * omega + d  # alpha >= lower keeps psi_lo >= 0
    alpha = u2 / J
    if lower > upper:  # both cannot hold (2 D > lam^2 (theta_max - theta_min)): no guarantee; the midpoint,
        return J * (0.5 * (upper + lower))  # which keeps the command continuous where they meet
    if alpha > upper:
        return J * upper
    if alpha < lower:
        return J * lower
    return u2
