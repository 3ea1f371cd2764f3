"""The closed loop (plant + controller + estimators) as the kernels evaluate it.

This module only composes the equation functions of :mod:`wallslide.dynamics`,
:mod:`wallslide.control` and :mod:`wallslide.projection`; it holds no equation of its own.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jitable
from ..control import adaptive_control, known_friction_control, model_friction_shape
from ..dynamics import relative_velocity, sliding_dynamics
from ..friction import magic_formula
from ..projection import smooth_projection
from ..trajectories import T_START, segment_reference
from .layout import (
    ADAPTIVE, C_A, C_C, C_E, C_G, C_J, C_M, C_R, EV_CONTACT, EV_DIVERGED, EV_DIVISOR, EV_TILT, K2, K4,
    KE1, KE2, KOM, KP, KTH, KV, MU1, MU2, OMEGA, P_A, P_C, P_E, P_G, P_J, P_M, P_R, PB, PEPS, PN, PRINTED,
    PVS, SAME_FRICTION, THETA, VY, Y,
)

TILT_MAX = math.pi / 4  # Assumption 1
DIVERGENCE_LIMIT = 1e8  # any state beyond this magnitude counts as divergence


@jitable
def segment_index(traj, t):  # type: ignore[no-untyped-def]
    """Index of the trajectory segment in force at time ``t`` (right-continuous)."""
    k = 0
    for j in range(1, traj.shape[0]):
        if traj[j, T_START] <= t:
            k = j
    return k


@jitable
def schedule_value(times, values, t):  # type: ignore[no-untyped-def]
    """Value of a piecewise-constant schedule at ``t`` (right-continuous)."""
    k = 0
    for j in range(times.shape[0]):
        if times[j] <= t:
            k = j + 1
    return values[k]


@jitable
@jitable
def breakpoint_tolerance(t):  # type: ignore[no-untyped-def]
    """Breakpoints closer than this to each other count as one (e.g. 0.1 + 0.2 and 0.3)."""
    return 1e-9 * max(1.0, abs(t))


@jitable
def next_breakpoint(traj, mu0p_times, mu0c_times, t, t_final):  # type: ignore[no-untyped-def]
    """First time after ``t`` (by more than the breakpoint tolerance) at which the right-hand side
    jumps, or ``t_final``."""
    after = t + breakpoint_tolerance(t)
    nxt = t_final
    for j in range(1, traj.shape[0]):
        if after < traj[j, T_START] < nxt:
            nxt = traj[j, T_START]
    for j in range(mu0p_times.shape[0]):
        if after < mu0p_times[j] < nxt:
            nxt = mu0p_times[j]
    for j in range(mu0c_times.shape[0]):
        if after < mu0c_times[j] < nxt:
            nxt = mu0c_times[j]
    return nxt


@jitable
def control_inputs(t, z, p, row, mu0_ctrl):  # type: ignore[no-untyped-def]
    """Controller at time ``t``: ``(u1, u2, divisor, x1, x2, f)`` with x1, x2 the unprojected laws
    (14)-(15) and f the friction shape as the controller models it."""
    y_d, v_d, a_d, theta_d = segment_reference(t, row)
    p_err = z[Y] - y_d
    v_err = z[VY] - v_d
    theta_err = z[THETA] - theta_d
    f = model_friction_shape(z[VY], z[OMEGA], p[C_R], p[C_A], p[C_C], p[C_E])
    if p[ADAPTIVE] > 0.5:
        u1, u2, divisor, x1, x2 = adaptive_control(
            p_err, v_err, a_d, z[THETA], theta_err, z[OMEGA], f, z[MU1], z[MU2],
            p[C_M], p[C_J], p[C_R], p[C_G], p[K2], p[K4], p[KP], p[KV], p[KTH], p[KOM], p[KE1], p[KE2],
            p[PRINTED] > 0.5,
        )
        return u1, u2, divisor, x1, x2, f
    u1, u2, divisor = known_friction_control(
        p_err, v_err, a_d, z[THETA], theta_err, z[OMEGA], f, mu0_ctrl,
        p[C_M], p[C_J], p[C_R], p[C_G], p[KP], p[KV], p[KTH], p[KOM],
    )
    return u1, u2, divisor, 0.0, 0.0, f


@jitable
def plant_derivative(z, u1, u2, mu0_plant, f_plant, p, dz):  # type: ignore[no-untyped-def]
    """Eq. (1) with the true vehicle, mu = mu0 f; writes dz[Y:OMEGA+1]."""
    mu = mu0_plant * f_plant
    dy, dvy, dth, dom = sliding_dynamics(z[VY], z[THETA], z[OMEGA], u1, u2, mu, p[P_M], p[P_J], p[P_R], p[P_G])
    dz[Y] = dy
    dz[VY] = dvy
    dz[THETA] = dth
    dz[OMEGA] = dom


@jitable
def plant_friction_shape(z, p):  # type: ignore[no-untyped-def]
    """The true wall's f(v_rel) of eq. (2) at the true contact-point velocity."""
    return magic_formula(relative_velocity(z[VY], z[OMEGA], p[P_R]), p[P_A], p[P_C], p[P_E])


@jitable
def closed_loop_derivative(t, z, p, row, mu0_plant, mu0_ctrl, dz, aux):  # type: ignore[no-untyped-def]
    """Right-hand side of the continuous closed loop; ``aux`` receives ``(u1, divisor)``."""
    u1, u2, divisor, x1, x2, f_ctrl = control_inputs(t, z, p, row, mu0_ctrl)
    # the controller's friction model is usually the true one: then f is the same number
    f_plant = f_ctrl if p[SAME_FRICTION] > 0.5 else plant_friction_shape(z, p)
    plant_derivative(z, u1, u2, mu0_plant, f_plant, p, dz)
    if p[ADAPTIVE] > 0.5:
        dz[MU1] = smooth_projection(x1, z[MU1], p[PB], p[PVS], p[PEPS], int(p[PN]))
        dz[MU2] = smooth_projection(x2, z[MU2], p[PB], p[PVS], p[PEPS], int(p[PN]))
    else:
        dz[MU1] = 0.0
        dz[MU2] = 0.0
    aux[0] = u1
    aux[1] = divisor


@jitable
def record_events(t, z, u1, divisor, events):  # type: ignore[no-untyped-def]
    """Note the first time each broken assumption is seen; return True if the run must stop."""
    finite = True
    for k in range(z.shape[0]):
        if not (abs(z[k]) < DIVERGENCE_LIMIT):  # also catches NaN
            finite = False
    if not (abs(u1) < DIVERGENCE_LIMIT):
        finite = False
    if not finite:
        if np.isnan(events[EV_DIVERGED]):
            events[EV_DIVERGED] = t
        return True
    stop = False
    if z[THETA] < 0.0 or z[THETA] > TILT_MAX:
        if np.isnan(events[EV_TILT]):
            events[EV_TILT] = t
    if u1 * np.sin(z[THETA]) <= 0.0:
        if np.isnan(events[EV_CONTACT]):
            events[EV_CONTACT] = t
        stop = True
    if divisor <= 0.0:
        if np.isnan(events[EV_DIVISOR]):
            events[EV_DIVISOR] = t
        stop = True
    return stop


@jitable
def event_margin(k, t, z, p, row, mu0_ctrl):  # type: ignore[no-untyped-def]
    """Signed margin of assumption ``k`` at (t, z): positive while it holds (for locating crossings)."""
    if k == EV_TILT:
        return min(z[THETA], TILT_MAX - z[THETA])
    u1, _, divisor, _, _, _ = control_inputs(t, z, p, row, mu0_ctrl)
    if k == EV_CONTACT:
        return u1 * np.sin(z[THETA])
    return divisor
