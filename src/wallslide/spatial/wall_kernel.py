"""The wall law (W1)-(W8) of :mod:`.wall_control` as the engine's kernels run it: scalars and small arrays, no
dataclasses, compiled into the kernels of a run in space (:mod:`wallslide.engine.spatial`).

:func:`wall_command` is :func:`.wall_control.wall_law` term by term (the same equations in the same order, for
either press mode); ``tests/test_space.py`` checks the two against each other at random states. The friction
model's slip scale ``phi = f(|w|)/|w|`` ((S5)) is computed by the caller with the controller's own law (the
engine's ``model_shape``), so that any registered static law runs here.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jitable
from .geometric import desired_attitude
from .surfaces import SLIP_FLOOR, tangential

#: WallStatus codes (:class:`.wall_control.WallStatus`), as floats in the kernels
OK, PRESS_INFEASIBLE, DEGENERATE, HEADING_SINGULAR, ATTITUDE_AT_PI, DIVISOR, NOT_FINITE = range(7)


@jitable
def cross3(a, b):  # type: ignore[no-untyped-def]
    """``a x b`` of two 3-vectors."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@jitable
def project_out(x, n):  # type: ignore[no-untyped-def]
    """``P x = x - (n . x) n`` (``P = I - n n^T``)."""
    return x - (n[0] * x[0] + n[1] * x[1] + n[2] * x[2]) * n


@jitable
def rotation_log_jit(E):  # type: ignore[no-untyped-def]
    """``log(E)^vee`` (rad), as :func:`.wall_control.rotation_log`."""
    a = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    s = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    c = 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)
    if s == 0.0:
        return np.zeros(3)
    return (math.atan2(s, c) / s) * a


@jitable
def slip_of(v, R, omega, r, n):  # type: ignore[no-untyped-def]
    """``w = P (v + (R Omega) x r_c)``, the contact point's slip (m/s, world), and its speed |w|."""
    w = tangential(v + cross3(R @ omega, -r * n), n)
    return w, math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])


@jitable
def wall_command(p, v, R, omega, mu1, mu2, p_d, v_d, a_d, b1_d, press, force_mode, n, r, m, J, g, c, phi, w,  # type: ignore[no-untyped-def]
                 gimballed, k2, k4, kp, kv, k_theta, k_omega, ke1, ke2):
    """(W1)-(W8): ``(u1, moment (3,), x1, x2, divisor, status)``.

    ``p``, ``v`` (m, m/s, world), ``R`` the attitude, ``omega`` (rad/s, body), the estimates ``mu1``, ``mu2``,
    the path's ``p_d``, ``v_d``, ``a_d`` and heading ``b1_d`` (world), ``press`` (theta_d in rad, or N_d in N with
    ``force_mode``), the plane's unit normal ``n``, the cage radius ``r`` (m), the model's ``m`` (kg), principal
    moments ``J`` (3, kg m^2), ``g`` (m/s^2), drag ``c`` (N s/m), the slip scale ``phi`` (s/m) at the slip ``w``
    (m/s), and the gains of :class:`wallslide.Gains`."""
    b3 = R[:, 2]
    e = project_out(p - p_d, n)
    de = project_out(v - v_d, n)
    ad = project_out(a_d, n)
    slip = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    N_g = m * g * n[2]
    e3 = np.array([0.0, 0.0, 1.0])
    G = m * (ad - kp * e - kv * de) + m * g * project_out(e3, n) + c * project_out(v, n)  # (W1) without friction
    F_star = G + mu1 * phi * N_g * w
    nu = -(n[0] * b3[0] + n[1] * b3[1] + n[2] * b3[2])
    d_hat = project_out(b3, n) - mu1 * phi * nu * w
    dd = d_hat[0] * d_hat[0] + d_hat[1] * d_hat[1] + d_hat[2] * d_hat[2]
    divisor = math.sqrt(dd)
    status = OK
    if dd > 0.0:
        u1 = (d_hat[0] * F_star[0] + d_hat[1] * F_star[1] + d_hat[2] * F_star[2]) / dd
    else:
        u1 = math.nan
        status = DIVISOR
    N = u1 * nu + N_g
    # (W3): the desired thrust vector u1_d b3_d
    T_d = np.full(3, math.nan)
    u1_d = math.nan
    if not force_mode:
        st, ct = math.sin(press), math.cos(press)
        k_c = mu1 * phi * st
        k = ct * ct - k_c * k_c * slip * slip
        a = F_star[0] * F_star[0] + F_star[1] * F_star[1] + F_star[2] * F_star[2]
        b = k_c * (F_star[0] * w[0] + F_star[1] * w[1] + F_star[2] * w[2])
        if not k > 0.0:
            status = PRESS_INFEASIBLE
        elif not a > 0.0:
            status = DEGENERATE
        else:
            root = math.sqrt(b * b + a * k)
            u1_d = (b + root) / k if b >= 0.0 else a / (root - b)
            T_d = F_star + u1_d * (k_c * w - st * n)
    else:
        T_d = G + mu1 * phi * press * w - (press - N_g) * n
        u1_d = math.sqrt(T_d[0] * T_d[0] + T_d[1] * T_d[1] + T_d[2] * T_d[2])
        if not u1_d > 0.0:
            status = DEGENERATE
    hn = math.sqrt(b1_d[0] * b1_d[0] + b1_d[1] * b1_d[1] + b1_d[2] * b1_d[2])
    heading = b1_d / hn
    e_R = np.full(3, math.nan)
    if status == OK:
        side = cross3(T_d / u1_d, heading)
        if not math.sqrt(side[0] * side[0] + side[1] * side[1] + side[2] * side[2]) > 1e-9:
            status = HEADING_SINGULAR
    if status == OK:
        R_d = desired_attitude(T_d, heading)  # (W4)
        e_R = rotation_log_jit(R_d.T @ R)  # (W5)
        if math.sqrt(e_R[0] * e_R[0] + e_R[1] * e_R[1] + e_R[2] * e_R[2]) > math.pi - 1e-6:
            status = ATTITUDE_AT_PI
    # (W6)
    if gimballed:
        M_f = np.zeros(3)
    else:
        M_f = R.T @ (r * N * phi * cross3(n, w))
    Jw = J * omega
    moment = J * (-k_theta * e_R - k_omega * omega) + cross3(omega, Jw) - mu2 * M_f
    # (W7)-(W8), unprojected
    zpos = de + k2 * e
    x1 = -(phi * N * (zpos[0] * w[0] + zpos[1] * w[1] + zpos[2] * w[2])) / (m * ke1)
    y = omega + k4 * e_R
    x2 = (y[0] * M_f[0] / J[0] + y[1] * M_f[1] / J[1] + y[2] * M_f[2] / J[2]) / ke2
    if status == OK and not (math.isfinite(u1) and math.isfinite(moment[0] + moment[1] + moment[2])
                             and math.isfinite(x1) and math.isfinite(x2)):
        status = NOT_FINITE
    return u1, moment, x1, x2, divisor, status


@jitable
def slip_scale_of(f_of_s, s):  # type: ignore[no-untyped-def]
    """``f(s)/s`` held below :data:`~.surfaces.SLIP_FLOOR` (as :func:`.surfaces.slip_scale`)."""
    return f_of_s / max(s, SLIP_FLOOR)
