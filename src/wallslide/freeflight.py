"""Free flight in the plane: the vehicle off the wall, and a position controller that flies it.

Model (the paper's conventions, :mod:`wallslide.dynamics`: theta > 0 tilts the thrust toward the wall
on the left, thrust direction ``(-sin theta, cos theta)``), with an optional linear drag ``c`` (N s/m)::

    m x''   = -u1 sin(theta) - c x'
    m y''   =  u1 cos(theta) - m g - c y'
    J theta'' = u2

State ``(x, v_x, y, v_y, theta, omega)``: the cage centre (m), its velocity (m/s), the tilt (rad) and
its rate (rad/s). The wall is the line ``x = x_wall``; the cage touches it when ``x - r = x_wall``.

Controller: the planar form of the geometric position controller of Mellinger and Kumar,
"Minimum snap trajectory generation and control for quadrotors", ICRA 2011, eqs. (6)-(8) (also
Mahony, Kumar and Corke, IEEE RAM 2012, Sect. "Position control"): a PD on position gives the
desired acceleration, the desired force ``F = m (a_des + g e2) + c v`` gives the desired tilt
``theta_des = atan2(-F_x, F_y)`` (clamped to ``[-tilt_max, tilt_max]``) and the thrust, the desired
force projected on the current thrust axis ``u1 = F . (-sin theta, cos theta)``; an attitude PD gives
``u2 = J (-k_theta (theta - theta_ref) - k_omega omega)``. ``theta_ref`` is ``theta_des``, moved
smoothly from the tilt at a switch of controllers (:func:`blend`, Assumption 2). The controller uses
its own model (m, J, g, c), not the plant's.

Linearised about hover (theta ~ 0, u1 ~ m g, exact model), y obeys ``e'' + kd_y e' + kp_y e = 0``
and (x, theta) the fourth-order loop ``x'' = -g theta``, ``theta'' = -k_omega omega - k_theta (theta
- theta_des)`` with ``theta_des = (kp_x (x - x_d) + kd_x v_x) / g``; ``tests/test_freeflight.py``
checks both against their closed forms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._jit import jitable
from ._validate import ParameterError, require_positive, require_range


@jitable
def flight_dynamics(vx, vy, theta, omega, u1, u2, m, J, g, drag):  # type: ignore[no-untyped-def]
    """``(x', v_x', y', v_y', theta', omega')`` of free flight (module docstring), elementwise."""
    s = np.sin(theta)
    c = np.cos(theta)
    return vx, (-u1 * s - drag * vx) / m, vy, (u1 * c - drag * vy) / m - g, omega, u2 / J


@dataclass(frozen=True)
class FlightGains:
    """Gains of the free-flight position controller (Mellinger and Kumar 2011, planar).

    With the defaults the linearised hover loop has the height at a double pole -2 1/s (kp_y = 4,
    kd_y = 4); the attitude loop alone at -10 and -30 1/s (k_theta = 300, k_omega = 40); the horizontal
    loop through it (kp_x = 3, kd_x = 4) at -0.95, -3.7 +- 4.1j and -31.7 1/s (the roots of
    s^4 + k_omega s^3 + k_theta s^2 + k_theta kd_x s + k_theta kp_x; ``tests/test_freeflight.py``).

    Attributes
    ----------
    kp_x, kp_y : float
        Position gains, 1/s^2.
    kd_x, kd_y : float
        Velocity gains, 1/s.
    k_theta : float
        Attitude gain, 1/s^2.
    k_omega : float
        Angular-rate gain, 1/s.
    tilt_max : float
        Largest desired tilt in free flight, rad, in (0, pi/2).
    """

    kp_x: float = 3.0
    kd_x: float = 4.0
    kp_y: float = 4.0
    kd_y: float = 4.0
    k_theta: float = 300.0
    k_omega: float = 40.0
    tilt_max: float = 0.6

    def __post_init__(self) -> None:
        for key in ("kp_x", "kd_x", "kp_y", "kd_y", "k_theta", "k_omega"):
            require_positive(key, getattr(self, key))
            require_range(key, getattr(self, key), 0.0, 1e6)
        require_positive("tilt_max", self.tilt_max)
        if not self.tilt_max < math.pi / 2:
            raise ParameterError("tilt_max", self.tilt_max, "must be < pi/2 rad")


@jitable
def min_jerk(u):  # type: ignore[no-untyped-def]
    """``(s, s', s'')`` of the minimum-jerk blend ``s(u) = 10 u^3 - 15 u^4 + 6 u^5`` on [0, 1]
    (0 before, 1 after; derivatives with respect to u): C2 at both ends."""
    if u <= 0.0:
        return 0.0, 0.0, 0.0
    if u >= 1.0:
        return 1.0, 0.0, 0.0
    u2 = u * u
    return u2 * u * (10.0 - 15.0 * u + 6.0 * u2), 30.0 * u2 * (1.0 - 2.0 * u + u2), 60.0 * u * (1.0 - 3.0 * u + 2.0 * u2)


@jitable
def blend(a, b, tau, duration):  # type: ignore[no-untyped-def]
    """``a`` moved to ``b`` over ``duration`` (s) by :func:`min_jerk`, ``tau`` (s) after the switch:
    ``(value, rate, acceleration)``."""
    if duration <= 0.0:
        return b, 0.0, 0.0
    s, ds, dds = min_jerk(tau / duration)
    d = b - a
    return a + s * d, ds * d / duration, dds * d / (duration * duration)


@jitable
def position_control(x, vx, y, vy, theta, omega, x_d, vx_d, ax_d, y_d, vy_d, ay_d, theta_a, tau, blend_time, m, J, g,
                     drag, kp_x, kd_x, kp_y, kd_y, k_theta, k_omega, tilt_max):  # type: ignore[no-untyped-def]
    """The position controller (module docstring): ``(u1, u2, theta_des, theta_ref)``.

    ``theta_a`` is the tilt at the last switch and ``tau`` the time since it: ``theta_ref`` moves from
    ``theta_a`` to ``theta_des`` over ``blend_time`` (s). m, J, g, drag are the controller's model.
    """
    ax = ax_d + kp_x * (x_d - x) + kd_x * (vx_d - vx)
    ay = ay_d + kp_y * (y_d - y) + kd_y * (vy_d - vy)
    fx = m * ax + drag * vx
    fy = m * (ay + g) + drag * vy
    theta_des = math.atan2(-fx, fy)
    theta_des = min(max(theta_des, -tilt_max), tilt_max)
    theta_ref = blend(theta_a, theta_des, tau, blend_time)[0]
    u1 = max(0.0, -fx * np.sin(theta) + fy * np.cos(theta))
    u2 = J * (-k_theta * (theta - theta_ref) - k_omega * omega)
    return u1, u2, theta_des, theta_ref
