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

Viability. With a braking deceleration ``a > 0`` (``tilt_braking``, rad/s^2) the vehicle can stop
its rotation before a bound from ``(theta, omega)`` iff the stopping distance ``omega^2 / (2 a)``
fits before it. The barriers are::

    h_up(theta, omega) = theta_max - theta - max(omega, 0)^2 / (2 a)
    h_lo(theta, omega) = theta - theta_min - max(-omega, 0)^2 / (2 a)

and the viable set is ``K = {h_up >= 0, h_lo >= 0}``, inside ``[theta_min, theta_max] x R``.
Both are C1. The operator leaves the law's angular acceleration ``alpha = u2 / J`` alone unless it
would let a barrier decay faster than ``exp(-gamma t)`` (``tilt_decay = gamma``, 1/s)::

    omega > 0:  alpha_sat = min(alpha, U - D),   U = -a + gamma a h_up / omega
    omega < 0:  alpha_sat = max(alpha, L + D),   L =  a - gamma a h_lo / (-omega)
    omega = 0:  alpha_sat = alpha

and commands ``u2_sat = J alpha_sat``. The two constraints never act together (one needs
omega > 0, the other omega < 0), so the operator is always defined, and it is continuous in the
state wherever h > 0 (as omega -> 0+ with h_up > 0, U -> +inf and the min is inactive).

Invariance (continuous time, the model's J and r those of the plant, |mu| <= mu_bar). Take
``omega > 0``. Then ``h_up' = -omega - omega omega' / a``, and the true ``omega' = alpha_sat + delta
<= U - D + D = U``, so ``h_up' >= -omega (1 + U / a) = -gamma h_up``. For ``omega <= 0``,
``h_up = theta_max - theta`` and ``h_up' = -omega >= 0 >= -gamma h_up`` whenever h_up >= 0. So along
every solution ``h_up' >= -gamma h_up`` while h_up >= 0 (the derivative exists: h_up is C1 and the
closed loop is continuous), and by the comparison lemma ``h_up(t) >= h_up(0) exp(-gamma t) >= 0``.
The same argument with the signs changed gives ``h_lo(t) >= h_lo(0) exp(-gamma t)``. Hence K is
forward invariant: from any ``(theta(0), omega(0))`` in K, ``theta_min <= theta(t) <= theta_max``
for all t, whatever the law commands, and Assumption 1 (0 < theta < pi/4) holds while sliding.
The price: near a bound the torque is no longer the law's, so the law's own convergence argument
is suspended there (its command is restored exactly once the constraint is slack). Outside K
(omega too fast for the braking) h is taken as 0 in U and L (so that the command stays bounded as
omega -> 0): the operator decelerates at ``a + D`` until omega = 0, but the bound may be crossed
first.

Not covered: digital mode (the command is held for a sample period, so the barrier may be
undershot by O(omega dt); the engine still applies the operator at every sample) and a wall whose
|mu| exceeds ``mu_bar`` or a controller model whose J, r differ from the plant's.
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
TILT_FIELDS = ("theta_min", "theta_max", "braking", "decay", "mu_bound")


@dataclass(frozen=True)
class TiltGuard:
    """The tilt saturation operator's parameters (see the module docstring for the law and its proof).

    Attributes
    ----------
    theta_min, theta_max : float
        The tilt interval to keep, rad, with ``0 < theta_min < theta_max < pi/4`` (``tilt_limits``).
    braking : float
        Braking deceleration a of the viability barrier, rad/s^2 (``tilt_braking``): the larger, the
        later the operator acts and the larger the torque it then commands.
    decay : float
        Rate gamma at which a barrier may decay, 1/s (``tilt_decay``).
    mu_bound : float
        Bound on the wall's |mu| = |mu0 f(v_rel)| that the friction torque of eq. (1d) can reach
        (``tilt_mu_bound``).
    """

    theta_min: float = 0.05
    theta_max: float = 0.7
    braking: float = 50.0
    decay: float = 10.0
    mu_bound: float = 1.0

    def __post_init__(self) -> None:
        for key in TILT_FIELDS:
            require_finite(key, getattr(self, key))
        lo, hi = self.theta_min, self.theta_max
        if not 0.0 < lo < hi < TILT_LIMIT:
            raise ParameterError("tilt_limits", [lo, hi], "must satisfy 0 < theta_min < theta_max < pi/4 "
                                                         "(Assumption 1), in rad")
        for key, hi_ in (("braking", 1e6), ("decay", 1e6), ("mu_bound", 1e3)):
            value = getattr(self, key)
            if not 0.0 < value <= hi_:
                raise ParameterError(f"tilt_{key}", value, f"must lie in (0, {hi_:g}]")

    def parameters(self) -> dict[str, float]:
        """The record the kernels read: ``TILT_FIELDS`` -> value."""
        return {k: float(getattr(self, k)) for k in TILT_FIELDS}

    def barriers(self, theta: Any, omega: Any) -> tuple[Any, Any]:
        """``(h_up, h_lo)`` at tilt theta (rad) and angular velocity omega (rad/s), rad; K is both >= 0."""
        theta, omega = np.asarray(theta, dtype=float), np.asarray(omega, dtype=float)
        a = self.braking
        return (self.theta_max - theta - np.maximum(omega, 0.0) ** 2 / (2.0 * a),
                theta - self.theta_min - np.maximum(-omega, 0.0) ** 2 / (2.0 * a))

    def torque(self, u1: Any, u2: Any, theta: Any, omega: Any, J: float, r: float) -> Any:
        """:func:`guarded_torque` elementwise (arrays broadcast)."""
        return np.vectorize(guarded_torque, otypes=[float])(u1, u2, theta, omega, J, r, self.theta_min,
                                                            self.theta_max, self.braking, self.decay, self.mu_bound)


#: parameters of the kernels' record when a scenario has no tilt guard (never read then)
NO_GUARD = {k: 0.0 for k in TILT_FIELDS}


@jitable
def guarded_torque(u1, u2, theta, omega, J, r, theta_min, theta_max, a, gamma, mu_bound):  # type: ignore[no-untyped-def]
    """The saturated torque ``u2_sat`` (N m) for the law's thrust u1 (N) and torque u2 (N m) at tilt
    theta (rad) and angular velocity omega (rad/s); J (kg m^2) and r (m) of the controller's model.

    Returns ``u2`` itself (the same float) whenever the barrier constraint is slack.
    """
    d = mu_bound * abs(u1 * np.sin(theta)) * r / J  # bound on the friction torque / J, eq. (1d)
    if omega > 0.0:
        h = max(theta_max - theta - omega * omega / (2.0 * a), 0.0)  # outside K: brake at a + D
        upper = -a + gamma * a * h / omega - d
        if u2 > J * upper:
            return J * upper
    elif omega < 0.0:
        h = max(theta - theta_min - omega * omega / (2.0 * a), 0.0)
        lower = a - gamma * a * h / (-omega) + d
        if u2 < J * lower:
            return J * lower
    return u2
