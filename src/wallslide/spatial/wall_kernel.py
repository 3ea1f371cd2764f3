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
def slip_of(v, R, omega, r, n):  # type: ignore[no-untyped-def]
    """``w = P (v + (R Omega) x r_c)``, the contact point's slip (m/s, world), and its speed |w|."""
    w = tangential(v + cross3(R @ omega, -r * n), n)
    return w, math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])


@jitable
def _dot(ax, ay, az, bx, by, bz):  # type: ignore[no-untyped-def]
    return ax * bx + ay * by + az * bz


@jitable
def wall_command(p, v, R, omega, mu1, mu2, p_d, v_d, a_d, b1_d, press, force_mode, n, r, m, J, g, c, phi, w,  # type: ignore[no-untyped-def]
                 gimballed, k2, k4, kp, kv, k_theta, k_omega, ke1, ke2):
    """(W1)-(W8): ``(u1, moment (3-tuple), x1, x2, divisor, status)``, in scalars (no temporary arrays: the kernels
    call it at every sample or right-hand side).

    ``p``, ``v`` (m, m/s, world), ``R`` the attitude as its nine entries row by row (``R[3 i + j]``),
    ``omega`` (rad/s, body), the estimates ``mu1``, ``mu2``,
    the path's ``p_d``, ``v_d``, ``a_d`` and heading ``b1_d`` (world), ``press`` (theta_d in rad, or N_d in N with
    ``force_mode``), the plane's unit normal ``n``, the cage radius ``r`` (m), the model's ``m`` (kg), principal
    moments ``J`` (3, kg m^2), ``g`` (m/s^2), drag ``c`` (N s/m), the slip scale ``phi`` (s/m) at the slip ``w``
    (m/s), and the gains of :class:`wallslide.Gains`. (W4) is :func:`.geometric.desired_attitude`'s R_d and (W5)
    :func:`.wall_control.rotation_log`, written out; the status codes are :class:`.wall_control.WallStatus`'s."""
    nx, ny, nz = n[0], n[1], n[2]
    wx, wy, wz = w[0], w[1], w[2]
    b3x, b3y, b3z = R[2], R[5], R[8]
    # e, de, ad = P(.)
    ex, ey, ez = p[0] - p_d[0], p[1] - p_d[1], p[2] - p_d[2]
    k = _dot(nx, ny, nz, ex, ey, ez)
    ex, ey, ez = ex - k * nx, ey - k * ny, ez - k * nz
    dx, dy, dzz = v[0] - v_d[0], v[1] - v_d[1], v[2] - v_d[2]
    k = _dot(nx, ny, nz, dx, dy, dzz)
    dx, dy, dzz = dx - k * nx, dy - k * ny, dzz - k * nz
    k = _dot(nx, ny, nz, a_d[0], a_d[1], a_d[2])
    aax, aay, aaz = a_d[0] - k * nx, a_d[1] - k * ny, a_d[2] - k * nz
    slip = math.sqrt(wx * wx + wy * wy + wz * wz)
    N_g = m * g * nz
    gx, gy, gz = -nz * nx, -nz * ny, 1.0 - nz * nz  # P e3
    k = _dot(nx, ny, nz, v[0], v[1], v[2])
    pvx, pvy, pvz = v[0] - k * nx, v[1] - k * ny, v[2] - k * nz
    Gx = m * (aax - kp * ex - kv * dx) + m * g * gx + c * pvx
    Gy = m * (aay - kp * ey - kv * dy) + m * g * gy + c * pvy
    Gz = m * (aaz - kp * ez - kv * dzz) + m * g * gz + c * pvz
    cf = mu1 * phi * N_g
    Fx, Fy, Fz = Gx + cf * wx, Gy + cf * wy, Gz + cf * wz
    nu = -_dot(nx, ny, nz, b3x, b3y, b3z)
    k = _dot(nx, ny, nz, b3x, b3y, b3z)
    cd = mu1 * phi * nu
    hx, hy, hz = b3x - k * nx - cd * wx, b3y - k * ny - cd * wy, b3z - k * nz - cd * wz
    dd = hx * hx + hy * hy + hz * hz
    divisor = math.sqrt(dd)
    status = OK
    if dd > 0.0:
        u1 = _dot(hx, hy, hz, Fx, Fy, Fz) / dd
    else:
        u1 = math.nan
        status = DIVISOR
    N = u1 * nu + N_g
    Tx, Ty, Tz, u1_d = math.nan, math.nan, math.nan, math.nan
    if not force_mode:
        st, ct = math.sin(press), math.cos(press)
        k_c = mu1 * phi * st
        kk = ct * ct - k_c * k_c * slip * slip
        a = Fx * Fx + Fy * Fy + Fz * Fz
        b = k_c * _dot(Fx, Fy, Fz, wx, wy, wz)
        if not kk > 0.0:
            status = PRESS_INFEASIBLE
        elif not a > 0.0:
            status = DEGENERATE
        else:
            root = math.sqrt(b * b + a * kk)
            u1_d = (b + root) / kk if b >= 0.0 else a / (root - b)
            Tx = Fx + u1_d * (k_c * wx - st * nx)
            Ty = Fy + u1_d * (k_c * wy - st * ny)
            Tz = Fz + u1_d * (k_c * wz - st * nz)
    else:
        cp = mu1 * phi * press
        Tx = Gx + cp * wx - (press - N_g) * nx
        Ty = Gy + cp * wy - (press - N_g) * ny
        Tz = Gz + cp * wz - (press - N_g) * nz
        u1_d = math.sqrt(Tx * Tx + Ty * Ty + Tz * Tz)
        if not u1_d > 0.0:
            status = DEGENERATE
    hn = math.sqrt(b1_d[0] * b1_d[0] + b1_d[1] * b1_d[1] + b1_d[2] * b1_d[2])
    h1x, h1y, h1z = b1_d[0] / hn, b1_d[1] / hn, b1_d[2] / hn
    erx, ery, erz = math.nan, math.nan, math.nan
    if status == OK:
        bx, by, bz = Tx / u1_d, Ty / u1_d, Tz / u1_d
        sx, sy, sz = by * h1z - bz * h1y, bz * h1x - bx * h1z, bx * h1y - by * h1x
        if not math.sqrt(sx * sx + sy * sy + sz * sz) > 1e-9:
            status = HEADING_SINGULAR
    if status == OK:
        # R_d = [b2 x b3, b2, b3] of (W4) (geometric.desired_attitude): b3 = T/|T|, b2 = b3 x b1 / |.|
        tn = math.sqrt(Tx * Tx + Ty * Ty + Tz * Tz)
        c3x, c3y, c3z = Tx / tn, Ty / tn, Tz / tn
        c2x, c2y, c2z = c3y * h1z - c3z * h1y, c3z * h1x - c3x * h1z, c3x * h1y - c3y * h1x
        s2 = math.sqrt(c2x * c2x + c2y * c2y + c2z * c2z)
        c2x, c2y, c2z = c2x / s2, c2y / s2, c2z / s2
        c1x, c1y, c1z = c2y * c3z - c2z * c3y, c2z * c3x - c2x * c3z, c2x * c3y - c2y * c3x
        # E = R_d^T R, its skew part and trace (rotation_log)
        E = ((c1x * R[0] + c1y * R[3] + c1z * R[6], c1x * R[1] + c1y * R[4] + c1z * R[7],
              c1x * R[2] + c1y * R[5] + c1z * R[8]),
             (c2x * R[0] + c2y * R[3] + c2z * R[6], c2x * R[1] + c2y * R[4] + c2z * R[7],
              c2x * R[2] + c2y * R[5] + c2z * R[8]),
             (c3x * R[0] + c3y * R[3] + c3z * R[6], c3x * R[1] + c3y * R[4] + c3z * R[7],
              c3x * R[2] + c3y * R[5] + c3z * R[8]))
        ax_ = 0.5 * (E[2][1] - E[1][2])
        ay_ = 0.5 * (E[0][2] - E[2][0])
        az_ = 0.5 * (E[1][0] - E[0][1])
        s = math.sqrt(ax_ * ax_ + ay_ * ay_ + az_ * az_)
        cc = 0.5 * (E[0][0] + E[1][1] + E[2][2] - 1.0)
        if s == 0.0:
            erx, ery, erz = 0.0, 0.0, 0.0
        else:
            f = math.atan2(s, cc) / s
            erx, ery, erz = f * ax_, f * ay_, f * az_
        if math.sqrt(erx * erx + ery * ery + erz * erz) > math.pi - 1e-6:
            status = ATTITUDE_AT_PI
    if gimballed:
        mfx, mfy, mfz = 0.0, 0.0, 0.0
    else:
        cq = r * N * phi
        qx, qy, qz = cq * (ny * wz - nz * wy), cq * (nz * wx - nx * wz), cq * (nx * wy - ny * wx)
        mfx = R[0] * qx + R[3] * qy + R[6] * qz
        mfy = R[1] * qx + R[4] * qy + R[7] * qz
        mfz = R[2] * qx + R[5] * qy + R[8] * qz
    o0, o1, o2 = omega[0], omega[1], omega[2]
    j0, j1, j2 = J[0], J[1], J[2]
    m0 = j0 * (-k_theta * erx - k_omega * o0) + (o1 * j2 * o2 - o2 * j1 * o1) - mu2 * mfx
    m1 = j1 * (-k_theta * ery - k_omega * o1) + (o2 * j0 * o0 - o0 * j2 * o2) - mu2 * mfy
    m2 = j2 * (-k_theta * erz - k_omega * o2) + (o0 * j1 * o1 - o1 * j0 * o0) - mu2 * mfz
    zx, zy, zz = dx + k2 * ex, dy + k2 * ey, dzz + k2 * ez
    x1 = -(phi * N * _dot(zx, zy, zz, wx, wy, wz)) / (m * ke1)
    yx, yy, yz = o0 + k4 * erx, o1 + k4 * ery, o2 + k4 * erz
    x2 = (yx * mfx / j0 + yy * mfy / j1 + yz * mfz / j2) / ke2
    if status == OK and not (math.isfinite(u1) and math.isfinite(m0 + m1 + m2) and math.isfinite(x1)
                            and math.isfinite(x2)):
        status = NOT_FINITE
    return u1, (m0, m1, m2), x1, x2, divisor, status


@jitable
def slip_scale_of(f_of_s, s):  # type: ignore[no-untyped-def]
    """``f(s)/s`` held below :data:`~.surfaces.SLIP_FLOOR` (as :func:`.surfaces.slip_scale`)."""
    return f_of_s / max(s, SLIP_FLOOR)
