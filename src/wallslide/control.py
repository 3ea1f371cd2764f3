"""The backstepping controllers of Sections 3-4 and the friction estimators (14)-(15).

Error variables (Section 2): ``p_err = y - y_d`` (m), ``v_err = v_y - v_d`` (m/s),
``theta_err = theta - theta_d`` (rad); the desired angular velocity is 0.

Known friction, Proposition 1::

    u1 = m (g - kp p_err - kv v_err + a_d) / (cos(theta) - mu0 f sin(theta))          (5)
    u2 = J (-k_omega omega - k_theta theta_err) - u1 mu0 f sin(theta) r                 (6)

Unknown friction, Proposition 2: the same laws with the estimates mu1_hat in (8) and mu2_hat in (9),
and the estimators, each projected with its own law (12)-(13)::

    mu1_hat' = Proj(x1, mu1_hat),  x1 = -f sin(theta) (v_err + k2 p_err) (g - kp p_err - kv v_err + a_d)
                                         / (k_e1 (cos(theta) - mu1_hat f sin(theta)))     (14)
    mu2_hat' = Proj(x2, mu2_hat),  x2 = (omega + k4 theta_err) u1 f sin(theta) r / (k_e2 J)  (15)

Eq. (15) is used in the form that the derivation of V2' actually requires (docs/paper-errata.md#e1):
``theta_err`` where the paper prints theta, and the factor 1/J that the paper drops. The printed
form, ``x2 = (omega + k4 theta) u1 f sin(theta) r / k_e2``, is available as
``EstimatorForm.PRINTED`` for comparison; it is never the default. Eq. (13) prints
``Proj(mu1_hat', mu2_hat)``; ``Proj(mu2_hat', mu2_hat)`` is meant and used (docs/paper-errata.md#e2).

Everything the controller needs of the vehicle and the wall (m, J, r, g, A, C, E) comes from its own
:class:`ControllerModel`, never from the plant, so model mismatch is explicit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ._jit import jitable
from .dynamics import Vehicle, relative_velocity
from .friction import MagicFormula, Mu0Schedule, magic_formula
from .gains import Gains
from .projection import Projection
from .trajectories import Reference

FloatOrArray = Any


@jitable
def thrust(p_err, v_err, a_d, theta, mu, f, m, g, kp, kv):  # type: ignore[no-untyped-def]
    """Thrust u1 (N) of eq. (5) (``mu = mu0``) or eq. (8) (``mu = mu1_hat``), and its divisor.

    Returns ``(u1, divisor)`` with ``divisor = cos(theta) - mu f sin(theta)``; the law is defined
    only while the divisor is positive.
    """
    divisor = np.cos(theta) - mu * f * np.sin(theta)
    u1 = m * (g - kp * p_err - kv * v_err + a_d) / divisor
    return u1, divisor


@jitable
def torque(u1, theta, theta_err, omega, mu, f, J, r, k_theta, k_omega):  # type: ignore[no-untyped-def]
    """Torque u2 (N m) of eq. (6) (``mu = mu0``) or eq. (9) (``mu = mu2_hat``)."""
    return J * (-k_omega * omega - k_theta * theta_err) - u1 * mu * f * np.sin(theta) * r


@jitable
def mu1_law(p_err, v_err, a_d, theta, f, divisor, g, k2, kp, kv, ke1):  # type: ignore[no-untyped-def]
    """Unprojected estimator law x1 of eq. (14) (1/s); ``divisor`` is that of eq. (8)."""
    return -f * np.sin(theta) / (ke1 * divisor) * (v_err + k2 * p_err) * (g - kp * p_err - kv * v_err + a_d)


@jitable
def mu2_law(u1, theta, theta_err, omega, f, J, r, k4, ke2):  # type: ignore[no-untyped-def]
    """Unprojected estimator law x2 of eq. (15) in its derivation-consistent form (1/s)."""
    return (omega + k4 * theta_err) * u1 * f * np.sin(theta) * r / (ke2 * J)


@jitable
def mu2_law_printed(u1, theta, omega, f, r, k4, ke2):  # type: ignore[no-untyped-def]
    """Eq. (15) exactly as printed: ``(omega + k4 theta) u1 f sin(theta) r / k_e2`` (for comparison only)."""
    return (omega + k4 * theta) * u1 * f * np.sin(theta) * r / ke2


@jitable
def model_friction_shape(v_y, omega, r, A, C, E):  # type: ignore[no-untyped-def]
    """f(v_rel) of eq. (2) with a model's cage radius and friction constants."""
    return magic_formula(relative_velocity(v_y, omega, r), A, C, E)


@jitable
def adaptive_control(  # type: ignore[no-untyped-def]
    p_err, v_err, a_d, theta, theta_err, omega, f, mu1_hat, mu2_hat,
    m, J, r, g, k2, k4, kp, kv, k_theta, k_omega, ke1, ke2, printed_form,
):
    """The adaptive controller in one call: inputs (8)-(9) and the unprojected laws (14)-(15).

    ``f`` is the friction shape of eq. (2) as the controller models it (its own A, C, E, at its own
    v_rel = v_y - r omega, see :func:`model_friction_shape`); ``m, J, r, g`` are the controller's own
    model too. Returns ``(u1, u2, divisor, x1, x2)``; the estimates evolve as
    ``mu_i_hat' = Proj(x_i, mu_i_hat)``, eqs. (12)-(13).
    """
    u1, divisor = thrust(p_err, v_err, a_d, theta, mu1_hat, f, m, g, kp, kv)
    u2 = torque(u1, theta, theta_err, omega, mu2_hat, f, J, r, k_theta, k_omega)
    x1 = mu1_law(p_err, v_err, a_d, theta, f, divisor, g, k2, kp, kv, ke1)
    if printed_form:
        x2 = mu2_law_printed(u1, theta, omega, f, r, k4, ke2)
    else:
        x2 = mu2_law(u1, theta, theta_err, omega, f, J, r, k4, ke2)
    return u1, u2, divisor, x1, x2


@jitable
def known_friction_control(  # type: ignore[no-untyped-def]
    p_err, v_err, a_d, theta, theta_err, omega, f, mu0, m, J, r, g, kp, kv, k_theta, k_omega
):
    """The known-friction controller, eqs. (5)-(6), with ``f`` as in :func:`adaptive_control`.
    Returns ``(u1, u2, divisor)``."""
    u1, divisor = thrust(p_err, v_err, a_d, theta, mu0, f, m, g, kp, kv)
    u2 = torque(u1, theta, theta_err, omega, mu0, f, J, r, k_theta, k_omega)
    return u1, u2, divisor


class EstimatorForm(str, Enum):
    """Which form of eq. (15) the second estimator uses."""

    DERIVED = "derived"  #: theta_err and 1/J, as the derivation of V2' requires (default)
    PRINTED = "printed"  #: the paper's printed (15), theta and no 1/J (for comparison)


class ControllerType(str, Enum):
    ADAPTIVE = "adaptive"  #: eqs. (8)-(9) with the estimators (14)-(15)
    KNOWN = "known"  #: eqs. (5)-(6), friction coefficient known


@dataclass(frozen=True)
class ControllerModel:
    """The controller's own copy of the model: vehicle (m, J, r, g) and friction law (A, C, E).

    By default it equals the plant's defaults; give it different values to study model mismatch.
    """

    vehicle: Vehicle = Vehicle()
    law: MagicFormula = MagicFormula()


class Command(NamedTuple):
    """Control inputs: thrust u1 (N), torque u2 (N m), and the divisor of eq. (5)/(8) (must stay > 0)."""

    u1: Any
    u2: Any
    divisor: Any


def _errors(state: ArrayLike, ref: Reference) -> tuple[Any, Any, Any, Any, Any, Any]:
    x = np.asarray(state, dtype=float)
    y, v_y, theta, omega = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    return y - ref.y_d, v_y - ref.v_d, theta, theta - ref.theta_d, omega, v_y


@dataclass(frozen=True)
class KnownFrictionController:
    """Proposition 1: eqs. (5)-(6), with the friction coefficient mu0 known to the controller.

    ``mu0`` is the controller's knowledge of the wall (by default in scenarios, the true schedule).
    """

    gains: Gains = Gains()
    mu0: Mu0Schedule = Mu0Schedule(values=(0.3,))
    model: ControllerModel = ControllerModel()

    def command(self, t: ArrayLike, state: ArrayLike, ref: Reference) -> Command:
        """Inputs at time ``t`` (s) for ``state = (y, v_y, theta, omega)`` (last axis)."""
        p_err, v_err, theta, theta_err, omega, v_y = _errors(state, ref)
        veh, law, k = self.model.vehicle, self.model.law, self.gains
        f = model_friction_shape(v_y, omega, veh.r, law.A, law.C, law.E)
        u1, u2, divisor = known_friction_control(
            p_err, v_err, np.asarray(ref.a_d, float), theta, theta_err, omega, f, self.mu0(t),
            veh.m, veh.J, veh.r, veh.g, k.kp, k.kv, k.k_theta, k.k_omega,
        )
        return Command(u1, u2, divisor)


class AdaptiveOutput(NamedTuple):
    """Inputs, unprojected laws x1, x2 of (14)-(15) and projected estimator rates (12)-(13)."""

    u1: Any
    u2: Any
    divisor: Any
    x1: Any
    x2: Any
    mu1_hat_rate: Any
    mu2_hat_rate: Any


@dataclass(frozen=True)
class AdaptiveController:
    """Proposition 2: eqs. (8)-(9) with the projected estimators (12)-(15).

    The estimates (mu1_hat, mu2_hat) are states of the closed loop; this object evaluates the laws,
    it does not integrate them (the engine does, see :func:`wallslide.simulate`).

    Example
    -------
    >>> from wallslide.trajectories import Reference
    >>> ctrl = AdaptiveController()
    >>> out = ctrl.evaluate([1.0, 0.0, 0.3, 0.0], [0.3, 0.3], Reference(1.0, 0.0, 0.0, 0.3))
    >>> round(float(out.u1), 4)  # hovering on target: f(0) = 0, so u1 = m g / cos(theta)
    10.2686
    """

    gains: Gains = Gains()
    projection: Projection = Projection()
    model: ControllerModel = ControllerModel()
    form: EstimatorForm = field(default=EstimatorForm.DERIVED)

    def evaluate(self, state: ArrayLike, estimates: ArrayLike, ref: Reference) -> AdaptiveOutput:
        """Inputs and projected estimator rates for ``state = (y, v_y, theta, omega)`` and
        ``estimates = (mu1_hat, mu2_hat)`` (last axes)."""
        p_err, v_err, theta, theta_err, omega, v_y = _errors(state, ref)
        est = np.asarray(estimates, dtype=float)
        veh, law, k, pr = self.model.vehicle, self.model.law, self.gains, self.projection
        mu1_hat, mu2_hat = est[..., 0], est[..., 1]
        f = model_friction_shape(v_y, omega, veh.r, law.A, law.C, law.E)
        u1, u2, divisor, x1, x2 = adaptive_control(
            p_err, v_err, np.asarray(ref.a_d, float), theta, theta_err, omega, f, mu1_hat, mu2_hat,
            veh.m, veh.J, veh.r, veh.g, k.k2, k.k4, k.kp, k.kv, k.k_theta, k.k_omega, k.ke1, k.ke2,
            self.form is EstimatorForm.PRINTED,
        )
        return AdaptiveOutput(u1, u2, divisor, x1, x2, self.projection(x1, mu1_hat), self.projection(x2, mu2_hat))
