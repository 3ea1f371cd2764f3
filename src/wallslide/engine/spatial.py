"""The caged quadrotor in space as a kind of run of the one hybrid engine: its rigid body, contacts, guards and
resets, its supervisor and its channels, as the hooks the engine's loops call (:mod:`.kinds`).

A run in space passes a :class:`Space` record as the loops' ``flight`` argument; the loops
(:func:`.digital.sample_loop` with :func:`.digital.hybrid_hold`'s RK4 sub-steps, :func:`.continuous.integrate`'s
Radau IIA) are the plane's, unchanged: only the hooks differ. State vector (:data:`SPACE_STATES`)::

    x, y, z (m), vx, vy, vz (m/s), qw, qx, qy, qz (unit quaternion, body to world), wx, wy, wz (rad/s, body)
    <rotor forces f1..f4 (N, lagged)>    the quad-X actuator's states (none for the ideal vehicle)
    mu1_hat, mu2_hat                     the wall law's estimates (W7)-(W8)

Rates: (B1), (Q1), (B2) of :mod:`wallslide.spatial.body` with the thrust and moment the actuator applies and
the contact wrench of the active planes (one or two), their normal forces solved exactly from (C1)
(:mod:`wallslide.spatial.contact`), the friction of each along its contact point's slip (S5) with the
scenario's law, the moment of the contacts about the centre (none for a gimballed cage). In contact the
velocity and position rates are projected onto the active planes' tangent space (the constraint), so that
the cage stays on them to rounding.

After every step (an RK4 sub-step in digital mode, an accepted Radau step in continuous mode, each reset)
:func:`settle_state` renormalises the quaternion (q / |q|: the same rotation, the drift of the integrator's
error removed) and puts the cage exactly on its active planes (gap 0, no normal velocity).

Guards (one function, :func:`guard_value`, the smallest of): the gap (S1) of every plane not in contact, the
normal force of every plane in contact. Resets at a guard's zero (:func:`reset`): the impact map (I1)-(I5)
of :func:`wallslide.spatial.impact.impact_map_3d` on a plane the cage reaches (it stays on after a plastic
impact if that plane's normal force of (C1) is then positive), the release of a plane whose normal force
reaches 0. Every impact and release is logged (:data:`SPACE_LOG_COLUMNS`).

Phases: ``approach`` (free flight under the geometric SE(3) controller of Lee et al., :mod:`.geometric`,
toward the path's start at the plan's approach velocity; after the first impact it presses on at
``press_depth``), then, once in contact for ``blend_time``, ``slide``: the wall law (W1)-(W8) on the path.
A run that starts in contact slides from t = 0.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from .._jit import jitable
from ..controllers import Command
from ..layout import (MODE_CONTACT, MODE_FREE, PHASE_APPROACH, PHASE_SLIDE, TR_CONTACT_LOST, TR_DETACH,
                      TR_IMPACT_CONTACT, TR_IMPACT_PLASTIC_FREE, TR_IMPACT_REBOUND, TR_PHASE)
from ..spatial.geometric import geometric_control
from ..spatial.impact import impact_map_3d
from ..spatial.quadx import allocate, split_forces
from ..spatial.rotation import quaternion_to_matrix
from ..spatial.surfaces import SLIP_FLOOR
from ..spatial.wall_kernel import cross3, slip_of, slip_scale_of, wall_command
from ..supervisor import log_row, slide_row
from ..trajectories import segment_reference
from .closed_loop import segment_index
from .kinds import SPATIAL_RECORDS

SPACE_STATES = ("x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "wx", "wy", "wz")
SPACE_UNITS = ("m", "m", "m", "m/s", "m/s", "m/s", "-", "-", "-", "-", "rad/s", "rad/s", "rad/s")
N_BODY = len(SPACE_STATES)
P0, V0, Q0, W0 = 0, 3, 6, 10
ROTOR_STATES = ("f1", "f2", "f3", "f4")
#: columns of a surface's row in :attr:`Space.surf`
SURFACE_COLUMNS = ("nx", "ny", "nz", "offset", "mu0", "restitution", "plastic_speed")
N_SURFACE_COLUMNS = len(SURFACE_COLUMNS)
MAX_SURFACES = 6
#: the supervisor's record in space
SPACE_SV_DTYPE = np.dtype([(name, np.float64) for name in (
    "phase", "kind", "t0", "duration", "t_end", "mode", "contact_since", "s0", "s1", "pressed", "slide_t0",
    "xa", "ya", "za", "psi", "press_x", "press_y", "press_z", "u1", "mx", "my", "mz", "n0", "n1", "ft0", "ft1",
    "f1", "f2", "f3", "f4")])
#: a transition of a run in space (the log's 13 columns)
SPACE_LOG_COLUMNS = ("t", "kind", "surface", "vn_before", "vn_after", "slip_before", "slip_after",
                     "energy_before", "energy_after", "p_n", "p_t", "stick", "z")
#: the channels written beside the states at each output sample
SPACE_CHANNELS = ("mode", "surface_0", "surface_1", "thrust_cmd", "mx_cmd", "my_cmd", "mz_cmd", "path_a", "path_b",
                  "press_ref", "normal_force_0", "normal_force_1", "friction_force_0", "friction_force_1",
                  "rotor_f1", "rotor_f2", "rotor_f3", "rotor_f4", "divisor")
N_SPACE_CHANNELS = len(SPACE_CHANNELS)


class Space(NamedTuple):
    """What a run in space passes to the engine's loops as their ``flight`` argument (:mod:`.kinds` picks this
    module's hooks for it): the plan's record, the surfaces (S, :data:`SURFACE_COLUMNS`), the path's two
    coordinate tables (``traj``: b, which carries the press reference; ``along``: a), the supervisor's record,
    the transition log and its count, the output channels and the wall's friction shape (the kernel's
    ``plant_shape``)."""

    plan: Any
    surf: Any
    traj: Any
    along: Any
    sv: Any
    log: Any
    info: Any
    channels: Any
    shape: Any


SPATIAL_RECORDS.append(Space)


# --- geometry -------------------------------------------------------------------------------------------------
@jitable
def normal_of(surf, j):  # type: ignore[no-untyped-def]
    return np.array([surf[j, 0], surf[j, 1], surf[j, 2]])


@jitable
def gap_of(surf, j, z, r):  # type: ignore[no-untyped-def]
    """(S1) of plane j (a row of the surfaces ``surf``) at the state z, m."""
    s = surf[j]
    return s[0] * z[0] + s[1] * z[1] + s[2] * z[2] - s[3] - r


@jitable
def attitude(z):  # type: ignore[no-untyped-def]
    """R(q) of the state's quaternion (normalised first)."""
    return quaternion_to_matrix(z[Q0:Q0 + 4])


@jitable
def inertia(veh):  # type: ignore[no-untyped-def]
    return np.array([veh.Jx, veh.Jy, veh.Jz])


@jitable
def rotation9(z):  # type: ignore[no-untyped-def]
    """R(q) of the state's quaternion (normalised first) as nine scalars, row by row (the hot loops' form of
    :func:`wallslide.spatial.rotation.quaternion_to_matrix`)."""
    s = 1.0 / math.sqrt(z[Q0] * z[Q0] + z[Q0 + 1] * z[Q0 + 1] + z[Q0 + 2] * z[Q0 + 2] + z[Q0 + 3] * z[Q0 + 3])
    w, x, y, q = z[Q0] * s, z[Q0 + 1] * s, z[Q0 + 2] * s, z[Q0 + 3] * s
    return (1.0 - 2.0 * (y * y + q * q), 2.0 * (x * y - w * q), 2.0 * (x * q + w * y),
            2.0 * (x * y + w * q), 1.0 - 2.0 * (x * x + q * q), 2.0 * (y * q - w * x),
            2.0 * (x * q - w * y), 2.0 * (y * q + w * x), 1.0 - 2.0 * (x * x + y * y))


@jitable
def friction_terms(surf, shape, j, z, R, params):  # type: ignore[no-untyped-def]
    """``T_j = -mu0_j phi_j v_t,j`` of (C1) for plane j (three scalars, world): (S3)-(S5) at the contact point
    ``r_c = -r n_j`` (``R`` from :func:`rotation9`)."""
    r = params.vehicle.r
    row = surf[j]
    nx, ny, nz = row[0], row[1], row[2]
    ox, oy, oz = z[W0], z[W0 + 1], z[W0 + 2]
    wx = R[0] * ox + R[1] * oy + R[2] * oz
    wy = R[3] * ox + R[4] * oy + R[5] * oz
    wz = R[6] * ox + R[7] * oy + R[8] * oz
    lx, ly, lz = -r * nx, -r * ny, -r * nz
    cx = z[V0] + wy * lz - wz * ly
    cy = z[V0 + 1] + wz * lx - wx * lz
    cz = z[V0 + 2] + wx * ly - wy * lx
    for _ in range(2):  # (S4), projected twice (see surfaces.tangential)
        k = nx * cx + ny * cy + nz * cz
        cx -= k * nx
        cy -= k * ny
        cz -= k * nz
    s = math.sqrt(cx * cx + cy * cy + cz * cz)
    phi = slip_scale_of(shape(max(s, SLIP_FLOOR), params.friction), s)
    c = -row[4] * phi
    return c * cx, c * cy, c * cz


@jitable
def contact_forces(z, thrust, params, surf, shape, s0, s1):  # type: ignore[no-untyped-def]
    """The force of the thrust, drag and gravity plus the active planes' contact forces (N, world), the
    contacts' moment about the centre (N m, world), the normal forces N0, N1 of (C1) and the friction forces'
    sizes, for the active planes ``s0``, ``s1`` (-1: none); all as scalars:
    ``(Fx, Fy, Fz, Mx, My, Mz, N0, N1, ft0, ft1)``."""
    veh = params.vehicle
    R = rotation9(z)
    fx = thrust * R[2] - veh.drag * z[V0]
    fy = thrust * R[5] - veh.drag * z[V0 + 1]
    fz = thrust * R[8] - veh.drag * z[V0 + 2] - veh.m * veh.g
    mx, my, mz = 0.0, 0.0, 0.0
    N0, N1, ft0, ft1 = 0.0, 0.0, 0.0, 0.0
    if s0 >= 0:
        r = veh.r
        a = surf[s0]
        n0x, n0y, n0z = a[0], a[1], a[2]
        t0x, t0y, t0z = friction_terms(surf, shape, s0, z, R, params)
        b1 = -(n0x * fx + n0y * fy + n0z * fz)
        a11 = n0x * (n0x + t0x) + n0y * (n0y + t0y) + n0z * (n0z + t0z)
        if s1 >= 0:
            b = surf[s1]
            n1x, n1y, n1z = b[0], b[1], b[2]
            t1x, t1y, t1z = friction_terms(surf, shape, s1, z, R, params)
            a12 = n0x * (n1x + t1x) + n0y * (n1y + t1y) + n0z * (n1z + t1z)
            a21 = n1x * (n0x + t0x) + n1y * (n0y + t0y) + n1z * (n0z + t0z)
            a22 = n1x * (n1x + t1x) + n1y * (n1y + t1y) + n1z * (n1z + t1z)
            b2 = -(n1x * fx + n1y * fy + n1z * fz)
            det = a11 * a22 - a12 * a21
            N0 = (b1 * a22 - a12 * b2) / det
            N1 = (a11 * b2 - a21 * b1) / det
            fx += N1 * (n1x + t1x)
            fy += N1 * (n1y + t1y)
            fz += N1 * (n1z + t1z)
            lx, ly, lz = -r * n1x, -r * n1y, -r * n1z  # r_c x N T
            mx += N1 * (ly * t1z - lz * t1y)
            my += N1 * (lz * t1x - lx * t1z)
            mz += N1 * (lx * t1y - ly * t1x)
            ft1 = N1 * math.sqrt(t1x * t1x + t1y * t1y + t1z * t1z)
        else:
            N0 = b1 / a11
        fx += N0 * (n0x + t0x)
        fy += N0 * (n0y + t0y)
        fz += N0 * (n0z + t0z)
        lx, ly, lz = -r * n0x, -r * n0y, -r * n0z
        mx += N0 * (ly * t0z - lz * t0y)
        my += N0 * (lz * t0x - lx * t0z)
        mz += N0 * (lx * t0y - ly * t0x)
        ft0 = N0 * math.sqrt(t0x * t0x + t0y * t0y + t0z * t0z)
    return fx, fy, fz, mx, my, mz, N0, N1, ft0, ft1


@jitable
def constrained(x, y, z, surf, s0, s1):  # type: ignore[no-untyped-def]
    """The 3-vector (x, y, z) projected onto the tangent space of the active planes."""
    if s0 >= 0 and s1 >= 0:
        a = surf[s0]
        b = surf[s1]
        ex = a[1] * b[2] - a[2] * b[1]
        ey = a[2] * b[0] - a[0] * b[2]
        ez = a[0] * b[1] - a[1] * b[0]
        k = (ex * x + ey * y + ez * z) / (ex * ex + ey * ey + ez * ez)
        return k * ex, k * ey, k * ez
    if s0 >= 0:
        a = surf[s0]
        k = a[0] * x + a[1] * y + a[2] * z
        return x - k * a[0], y - k * a[1], z - k * a[2]
    return x, y, z


@jitable
def active(sv):  # type: ignore[no-untyped-def]
    return int(sv.s0), int(sv.s1)


# --- the hooks: rates, guards, resets --------------------------------------------------------------------------
@jitable
def body_flow(system, z, a1, a2, mu0p, f, params, flight, dz):  # type: ignore[no-untyped-def]
    """(B1), (Q1), (B2) with the applied thrust ``a1`` (N) and moment ``a2`` (3, N m, body), the active planes'
    contact wrench; the actuator's rates were written by the caller."""
    veh = params.vehicle
    s0, s1 = active(flight.sv)
    fx, fy, fz, mx, my, mz, _, _, _, _ = contact_forces(z, a1, params, flight.surf, flight.shape, s0, s1)
    vx, vy, vz = constrained(z[V0], z[V0 + 1], z[V0 + 2], flight.surf, s0, s1)
    ax, ay, az = constrained(fx / veh.m, fy / veh.m, fz / veh.m, flight.surf, s0, s1)
    dz[P0] = vx
    dz[P0 + 1] = vy
    dz[P0 + 2] = vz
    dz[V0] = ax
    dz[V0 + 1] = ay
    dz[V0 + 2] = az
    q0, q1, q2, q3 = z[Q0], z[Q0 + 1], z[Q0 + 2], z[Q0 + 3]
    o0, o1, o2 = z[W0], z[W0 + 1], z[W0 + 2]
    dz[Q0] = 0.5 * (-q1 * o0 - q2 * o1 - q3 * o2)
    dz[Q0 + 1] = 0.5 * (q0 * o0 + q2 * o2 - q3 * o1)
    dz[Q0 + 2] = 0.5 * (q0 * o1 - q1 * o2 + q3 * o0)
    dz[Q0 + 3] = 0.5 * (q0 * o2 + q1 * o1 - q2 * o0)
    if flight.plan.gimballed > 0.5:
        cx, cy, cz = 0.0, 0.0, 0.0
    else:  # the contacts' moment in the body frame, R^T M_w
        R = rotation9(z)
        cx = R[0] * mx + R[3] * my + R[6] * mz
        cy = R[1] * mx + R[4] * my + R[7] * mz
        cz = R[2] * mx + R[5] * my + R[8] * mz
    jx, jy, jz = veh.Jx, veh.Jy, veh.Jz
    dz[W0] = (a2[0] + cx - (o1 * jz * o2 - o2 * jy * o1)) / jx
    dz[W0 + 1] = (a2[1] + cy - (o2 * jx * o0 - o0 * jz * o2)) / jy
    dz[W0 + 2] = (a2[2] + cz - (o0 * jy * o1 - o1 * jx * o0)) / jz


@jitable
def rigid_body_rates(system, z, a1, a2, mu0p, params, flight, dz):  # type: ignore[no-untyped-def]
    """The rigid body's and the wall law's rates in the contacts in force (:func:`body_flow`), into ``dz``; returns
    the wall's friction shape f at ``z`` (the loops' finiteness checks)."""
    f, friction_rates = system.plant_friction(z, params)
    system.friction_flow(friction_rates, dz)
    body_flow(system, z, a1, a2, mu0p, f, params, flight, dz)
    return f


@jitable
def contact_switch(flight, k):  # type: ignore[no-untyped-def]
    """Digital mode, at sample ``k``: the contact mode the supervisor reads (space has no delayed contact switch:
    the true one)."""
    return int(flight.sv.mode)


@jitable
def guard_value(system, params, flight, z, u1):  # type: ignore[no-untyped-def]
    """The smallest of the gaps (m) of the planes not in contact and the normal forces (N) of those in contact
    (thrust ``u1`` applied); a guard is crossed where this reaches 0 downward."""
    s0, s1 = active(flight.sv)
    g = math.inf
    if s0 >= 0:
        _, _, _, _, _, _, N0, N1, _, _ = contact_forces(z, u1, params, flight.surf, flight.shape, s0, s1)
        g = N0
        if s1 >= 0:
            g = min(g, N1)
    for j in range(int(flight.plan.n_surf)):
        if j != s0 and j != s1:
            g = min(g, gap_of(flight.surf, j, z, params.vehicle.r))
    return g


@jitable
def kinetic_energy(z, veh):  # type: ignore[no-untyped-def]
    v = z[V0:V0 + 3]
    om = z[W0:W0 + 3]
    return 0.5 * veh.m * (v @ v) + 0.5 * (veh.Jx * om[0] ** 2 + veh.Jy * om[1] ** 2 + veh.Jz * om[2] ** 2)


@jitable
def settle_state(system, params, flight, z):  # type: ignore[no-untyped-def]
    """After a step: q / |q| (the same rotation, the integrator's drift of |q| removed) and the cage exactly on
    its active planes (gap 0, the normal velocity 0)."""
    s = math.sqrt(z[Q0] ** 2 + z[Q0 + 1] ** 2 + z[Q0 + 2] ** 2 + z[Q0 + 3] ** 2)
    for i in range(4):
        z[Q0 + i] /= s
    s0, s1 = active(flight.sv)
    r = params.vehicle.r
    for j in (s0, s1):
        if j >= 0:
            g = gap_of(flight.surf, j, z, r)
            n = flight.surf[j]
            for i in range(3):
                z[P0 + i] -= g * n[i]
    z[V0], z[V0 + 1], z[V0 + 2] = constrained(z[V0], z[V0 + 1], z[V0 + 2], flight.surf, s0, s1)


@jitable
def current_thrust(system, params, flight, z):  # type: ignore[no-untyped-def]
    """The thrust applied at ``z`` under the command in force (the supervisor's record holds it), N."""
    sv = flight.sv
    a1, _, _ = system.actuate(z, sv.u1, (sv.mx, sv.my, sv.mz), params)
    return a1


@jitable
def _set_active(sv, s0, s1):  # type: ignore[no-untyped-def]
    if s0 < 0 and s1 >= 0:
        s0, s1 = s1, -1
    sv.s0 = s0
    sv.s1 = s1
    sv.mode = MODE_CONTACT if s0 >= 0 else MODE_FREE


@jitable
def reset(system, params, tables, flight, t, z, a1, force_contact, log_free):  # type: ignore[no-untyped-def]
    """The reset at a guard's zero: the plane whose guard is the smallest there is released (its normal force
    reached 0) or met (its gap reached 0: the impact map (I1)-(I5); the cage stays on after a plastic impact
    when that plane's normal force of (C1) is then positive, or ``force_contact``). Logged."""
    sv = flight.sv
    veh = params.vehicle
    r = veh.r
    s0, s1 = active(sv)
    a1 = current_thrust(system, params, flight, z)
    best, which = math.inf, -1
    if s0 >= 0:
        _, _, _, _, _, _, N0, N1, _, _ = contact_forces(z, a1, params, flight.surf, flight.shape, s0, s1)
        best, which = N0, s0
        if s1 >= 0 and N1 < best:
            best, which = N1, s1
    hit = False
    for j in range(int(flight.plan.n_surf)):
        if j != s0 and j != s1:
            gj = gap_of(flight.surf, j, z, r)
            if gj < best:
                best, which, hit = gj, j, True
    if which < 0:
        return
    R = attitude(z)
    n = normal_of(flight.surf, which)
    if not hit:  # released
        _set_active(sv, -1 if which == s0 else s0, -1 if which == s1 else s1)
        w, slip = slip_of(z[V0:V0 + 3], R, z[W0:W0 + 3], r, n)
        e = kinetic_energy(z, veh)
        log_row(flight.log, flight.info, t, TR_DETACH, which, 0.0, 0.0, slip, slip, e, e, 0.0, 0.0, 0.0, z[2])
        settle_state(system, params, flight, z)
        return
    g = gap_of(flight.surf, which, z, r)
    for i in range(3):
        z[P0 + i] -= g * n[i]
    v = z[V0:V0 + 3].copy()
    om = z[W0:W0 + 3].copy()
    q = z[Q0:Q0 + 4].copy()
    w0 = R @ om
    vn0 = n @ (v + cross3(w0, -r * n))
    _, slip0 = slip_of(v, R, om, r, n)
    e0 = kinetic_energy(z, veh)
    row = flight.surf[which]
    v1, om1, p_n, p_t, stick, plastic = impact_map_3d(v, q, om, veh.m, inertia(veh), r, n, row[5], row[4], row[6])
    for i in range(3):
        z[V0 + i] = v1[i]
        z[W0 + i] = om1[i]
    vn1 = n @ (v1 + cross3(R @ om1, -r * n))
    _, slip1 = slip_of(v1, R, om1, r, n)
    e1 = kinetic_energy(z, veh)
    code = TR_IMPACT_REBOUND
    if plastic:
        code = TR_IMPACT_PLASTIC_FREE
        t0, t1 = (s0, which) if s0 >= 0 else (which, -1)
        _, _, _, _, _, _, M0, M1, _, _ = contact_forces(z, a1, params, flight.surf, flight.shape, t0, t1)
        pressing = (M1 if s0 >= 0 else M0) > 0.0
        if s1 < 0 and (pressing or force_contact):
            code = TR_IMPACT_CONTACT
            _set_active(sv, t0, t1)
            sv.contact_since = t
    if code != TR_IMPACT_PLASTIC_FREE or log_free:
        log_row(flight.log, flight.info, t, code, which, vn0, vn1, slip0, slip1, e0, e1, p_n,
                math.sqrt(p_t @ p_t), 1.0 if stick else 0.0, z[2])
    if int(sv.kind) == PHASE_APPROACH and sv.pressed < 0.5:
        sv.pressed = 1.0
        sv.press_x = z[0] - flight.plan.press_depth * n[0]
        sv.press_y = z[1] - flight.plan.press_depth * n[1]
        sv.press_z = z[2] - flight.plan.press_depth * n[2]
        sv.psi = flight.plan.yaw0 + flight.plan.yaw_rate * (t - sv.t0)
    settle_state(system, params, flight, z)


@jitable
def impact(system, params, tables, flight, t, z, a1, force_contact, log_free):  # type: ignore[no-untyped-def]
    """:func:`reset` (the loops call it in free flight)."""
    reset(system, params, tables, flight, t, z, a1, force_contact, log_free)


@jitable
def detach(system, params, flight, t, z):  # type: ignore[no-untyped-def]
    """:func:`reset` (the loops call it in contact: a plane released, or another one met)."""
    reset(system, params, None, flight, t, z, 0.0, False, True)


@jitable
def release_pulled(system, params, flight, t, z, a1):  # type: ignore[no-untyped-def]
    """At a command's change: the planes whose normal force of (C1) is negative under the thrust ``a1`` (N) are
    released at once (logged); True if one was."""
    released = False
    for _ in range(2):
        s0, s1 = active(flight.sv)
        if s0 < 0:
            break
        _, _, _, _, _, _, N0, N1, _, _ = contact_forces(z, a1, params, flight.surf, flight.shape, s0, s1)
        which = -1
        if N0 < 0.0:
            which = s0
        if s1 >= 0 and N1 < min(N0, 0.0):
            which = s1
        if which < 0:
            break
        _set_active(flight.sv, -1 if which == s0 else s0, -1 if which == s1 else s1)
        e = kinetic_energy(z, params.vehicle)
        log_row(flight.log, flight.info, t, TR_DETACH, which, 0.0, 0.0, 0.0, 0.0, e, e, 0.0, 0.0, 0.0, z[2])
        released = True
    return released


@jitable
def detach_if_pulled(system, params, flight, t, z, u1, u2):  # type: ignore[no-untyped-def]
    """Digital mode, at a command's change: :func:`release_pulled` with the thrust of the new command."""
    a1, _, _ = system.actuate(z, u1, u2, params)
    return release_pulled(system, params, flight, t, z, a1)


@jitable
def release_if_pulled(system, params, flight, t, z, aux):  # type: ignore[no-untyped-def]
    """Continuous mode, at an interval's start: :func:`release_pulled` with the applied thrust ``aux[0]``."""
    release_pulled(system, params, flight, t, z, aux[0])


# --- the supervisor ----------------------------------------------------------------------------------------------
@jitable
def start_flight(system, params, flight, z):  # type: ignore[no-untyped-def]
    """At t = 0: in contact with the plan's first planes (a slide from t = 0) or free (an approach)."""
    sv = flight.sv
    plan = flight.plan
    sv.phase = 0.0
    sv.t0 = 0.0
    sv.duration = 0.0
    sv.t_end = math.inf
    sv.contact_since = 0.0
    sv.pressed = 0.0
    sv.slide_t0 = 0.0
    sv.xa = z[0]
    sv.ya = z[1]
    sv.za = z[2]
    sv.u1 = params.vehicle.m * params.vehicle.g
    sv.mx = 0.0
    sv.my = 0.0
    sv.mz = 0.0
    flight.info[0] = 0.0
    if plan.start_contact > 0.5:
        _set_active(sv, int(plan.c0), int(plan.c1))
        sv.kind = PHASE_SLIDE
        settle_state(system, params, flight, z)
    else:
        _set_active(sv, -1, -1)
        sv.kind = PHASE_APPROACH


@jitable
def supervise_at(system, params, tables, flight, t, tol, z, mode_seen):  # type: ignore[no-untyped-def]
    """The supervisor at ``t`` on the contact mode it knows, ``mode_seen`` (space has no contact switch: the true
    mode): an approach in contact for ``blend_time`` hands over to the slide (its time from its first start); a
    slide that lost every contact approaches again. True if the phase changed."""
    sv = flight.sv
    kind = int(sv.kind)
    mode = int(mode_seen)
    switched = False
    if kind == PHASE_APPROACH and mode == MODE_CONTACT and t >= sv.contact_since + flight.plan.blend_time - tol:
        sv.kind = PHASE_SLIDE
        sv.t0 = t if sv.slide_t0 == 0.0 else sv.slide_t0
        sv.slide_t0 = sv.t0
        switched = True
    elif kind == PHASE_SLIDE and mode == MODE_FREE:
        log_row(flight.log, flight.info, t, TR_CONTACT_LOST, -1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, z[2])
        sv.kind = PHASE_APPROACH
        sv.slide_t0 = sv.t0
        sv.pressed = 1.0
        sv.press_x = z[0]
        sv.press_y = z[1]
        sv.press_z = z[2]
        switched = True
    if switched:
        sv.phase = sv.phase + 1.0
        log_row(flight.log, flight.info, t, TR_PHASE, sv.phase, sv.kind, sv.mode, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                z[2])
    return switched


@jitable
def path_point(flight, params, tau, row):  # type: ignore[no-untyped-def]
    """The path at ``tau`` s into the slide: ``(p_d, v_d, a_d, a, b, press)`` (world 3-tuples; the coordinates
    (a, b) along the plan's axes t_a, t_b from its origin; ``row`` the b-table's segment in force)."""
    plan = flight.plan
    b, vb, ab, press = segment_reference(tau, row)
    a, va, aa, _ = segment_reference(tau, flight.along[segment_index(flight.along, tau)])
    p_d = (plan.o_x + a * plan.ta_x + b * plan.tb_x, plan.o_y + a * plan.ta_y + b * plan.tb_y,
           plan.o_z + a * plan.ta_z + b * plan.tb_z)
    v_d = (va * plan.ta_x + vb * plan.tb_x, va * plan.ta_y + vb * plan.tb_y, va * plan.ta_z + vb * plan.tb_z)
    a_d = (aa * plan.ta_x + ab * plan.tb_x, aa * plan.ta_y + ab * plan.tb_y, aa * plan.ta_z + ab * plan.tb_z)
    return p_d, v_d, a_d, a, b, press


@jitable
def slip_scalars(z, R, r, nx, ny, nz):  # type: ignore[no-untyped-def]
    """:func:`wallslide.spatial.wall_kernel.slip_of` in scalars: the contact point's slip
    ``w = P (v + (R Omega) x r_c)`` (a 3-tuple, m/s, world; projected twice, as (S4)) and |w|, at the state ``z``
    (``R`` its attitude from :func:`rotation9`, ``r_c = -r n``)."""
    ox, oy, oz = z[W0], z[W0 + 1], z[W0 + 2]
    wx = R[0] * ox + R[1] * oy + R[2] * oz
    wy = R[3] * ox + R[4] * oy + R[5] * oz
    wz = R[6] * ox + R[7] * oy + R[8] * oz
    lx, ly, lz = -r * nx, -r * ny, -r * nz
    cx = z[V0] + (wy * lz - wz * ly)
    cy = z[V0 + 1] + (wz * lx - wx * lz)
    cz = z[V0 + 2] + (wx * ly - wy * lx)
    for _ in range(2):
        k = nx * cx + ny * cy + nz * cz
        cx = cx - k * nx
        cy = cy - k * ny
        cz = cz - k * nz
    return (cx, cy, cz), math.sqrt(cx * cx + cy * cy + cz * cz)


@jitable
def phase_command(system, params, flight, t, zc, estimates, row, mu0_model):  # type: ignore[no-untyped-def]
    """The command in force: ``(command, f_model, a_d, b_d, press)``; the command's u2 is the moment (3, N m, body).

    In the slide the wall law (W1)-(W8) on the path (:func:`wallslide.spatial.wall_kernel.wall_command`, the
    controller's model of the vehicle and of the wall's law, its gains), its vectors as tuples (no temporary
    arrays: it runs at every right-hand side); in an approach the geometric controller
    (L1)-(L2) toward the path's start at the approach velocity, pressing after the first impact."""
    sv = flight.sv
    plan = flight.plan
    mv = params.model_vehicle
    g = params.gains
    p = zc[P0:P0 + 3]
    v = zc[V0:V0 + 3]
    om = zc[W0:W0 + 3]
    if int(sv.kind) == PHASE_SLIDE:
        R = rotation9(zc)
        p_d, v_d, a_d, a, b, press = path_point(flight, params, t - sv.t0, row)
        surf = flight.surf[int(plan.path_surface)]
        n = (surf[0], surf[1], surf[2])
        w, s = slip_scalars(zc, R, mv.r, n[0], n[1], n[2])
        f_model = system.model_shape(max(s, SLIP_FLOOR), params.model_friction)
        phi = slip_scale_of(f_model, s)
        u1, moment, x1, x2, divisor, _ = wall_command(
            p, v, R, om, estimates[0], estimates[1], p_d, v_d, a_d, (plan.h_x, plan.h_y, plan.h_z), press,
            plan.force_press > 0.5, n, mv.r, mv.m, (mv.Jx, mv.Jy, mv.Jz), mv.g, mv.drag, phi, w,
            plan.gimballed > 0.5, g.k2, g.k4, g.kp, g.kv, g.k_theta, g.k_omega, g.ke1, g.ke2)
        cmd = Command(u1, (moment[0], moment[1], moment[2]), divisor, (x1, x2))
    else:
        tau = t - sv.t0
        if sv.pressed > 0.5:
            p_d = np.array([sv.press_x, sv.press_y, sv.press_z])
            v_d = np.zeros(3)
            psi = sv.psi
        else:
            v_d = np.array([plan.va_x, plan.va_y, plan.va_z])
            p_d = np.array([sv.xa, sv.ya, sv.za]) + tau * v_d
            psi = plan.yaw0 + plan.yaw_rate * tau
        b1 = np.array([math.cos(psi), math.sin(psi), 0.0])
        u1, moment, _ = geometric_control(p, v, zc[Q0:Q0 + 4], om, p_d, v_d, np.zeros(3), b1, mv.m, inertia(mv),
                                          mv.g, plan.k_x, plan.k_v, plan.k_R, plan.k_Omega)
        cmd = Command(u1, (moment[0], moment[1], moment[2]), 1.0, system.resting_rates())
        f_model, a, b, press = 0.0, p_d[1], p_d[2], 0.0
    sv.u1 = cmd.u1
    sv.mx = cmd.u2[0]
    sv.my = cmd.u2[1]
    sv.mz = cmd.u2[2]
    return cmd, f_model, a, b, press


@jitable
def flight_sample_command(system, params, tables, flight, t, zc, estimates):  # type: ignore[no-untyped-def]
    """Digital mode: the command of the phase in force at sample time ``t``."""
    return phase_command(system, params, flight, t, zc, estimates, slide_row(flight.sv, t, flight.traj), 0.0)


@jitable
def control_sample(system, params, tables, z, k, settings, out, flight):  # type: ignore[no-untyped-def]
    """One controller sample of a run in space from outside the engine (the Gymnasium environment's
    :class:`~wallslide.interop.gym3d.SpaceControllerPolicy`), as :func:`.digital.sample_loop` takes it: at
    ``t_k = k / rate`` the supervisor acts on the contact mode in force, the command of its phase is written into
    ``out`` as ``(u1, mx, my, mz, divisor, a_d, b_d, press)`` (N, N m body, -, m, m, rad or N), and in the slide
    the estimates in ``z`` take their step over the sample period. The run was started by :func:`start_flight`."""
    t = k / settings.rate
    supervise_at(system, params, tables, flight, t, 1e-9 / settings.rate, z, contact_switch(flight, k))
    cmd, _, a, b, press = flight_sample_command(system, params, tables, flight, t, z, system.estimates_of(z))
    out[0] = cmd.u1
    out[1] = cmd.u2[0]
    out[2] = cmd.u2[1]
    out[3] = cmd.u2[2]
    out[4] = cmd.divisor
    out[5] = a
    out[6] = b
    out[7] = press
    if int(flight.sv.kind) == PHASE_SLIDE:
        system.estimate_step(z, cmd.estimate_rates, 1.0 / settings.rate, params.projection)


@jitable
def start_run(system, params, tables, z, flight):  # type: ignore[no-untyped-def]
    """:func:`start_flight` from outside the engine (the Gymnasium environment's reset)."""
    start_flight(system, params, flight, z)


# --- outputs ----------------------------------------------------------------------------------------------------
@jitable
def record_forces(system, params, flight, z, cmd_u1, cmd_u2):  # type: ignore[no-untyped-def]
    """The contact forces and rotor forces at ``z`` under the command, into the supervisor's record (read by
    :func:`write_channels`)."""
    sv = flight.sv
    a1, _, _ = system.actuate(z, cmd_u1, cmd_u2, params)
    s0, s1 = active(sv)
    _, _, _, _, _, _, N0, N1, ft0, ft1 = contact_forces(z, a1, params, flight.surf, flight.shape, s0, s1)
    sv.n0 = N0
    sv.n1 = N1
    sv.ft0 = ft0
    sv.ft1 = ft1
    f1, f2, f3, f4, _ = system.rotor_forces(z, cmd_u1, cmd_u2, params)
    sv.f1 = f1
    sv.f2 = f2
    sv.f3 = f3
    sv.f4 = f4


@jitable
def write_channels(flight, row, z, cmd_u1, cmd_u2, x_d, y_d, theta_ref, u1_applied):  # type: ignore[no-untyped-def]
    """The channels at one output sample (:data:`SPACE_CHANNELS`); the forces as :func:`record_forces` left them."""
    sv = flight.sv
    out = flight.channels[row]
    out[0] = sv.mode
    out[1] = sv.s0
    out[2] = sv.s1
    out[3] = cmd_u1
    out[4] = cmd_u2[0]
    out[5] = cmd_u2[1]
    out[6] = cmd_u2[2]
    out[7] = x_d
    out[8] = y_d
    out[9] = theta_ref
    out[10] = sv.n0
    out[11] = sv.n1
    out[12] = sv.ft0
    out[13] = sv.ft1
    out[14] = sv.f1
    out[15] = sv.f2
    out[16] = sv.f3
    out[17] = sv.f4


@jitable
def sample_channels(system, params, flight, row, z, cmd, x_d, y_d, theta_ref, u1):  # type: ignore[no-untyped-def]
    """Digital mode's channels at an output sample: :func:`record_forces`, :func:`write_channels` and the divisor."""
    record_forces(system, params, flight, z, cmd.u1, cmd.u2)
    write_channels(flight, row, z, cmd.u1, cmd.u2, x_d, y_d, theta_ref, u1)
    flight.channels[row, N_SPACE_CHANNELS - 1] = cmd.divisor


@jitable
def flight_outputs(system, params, flight, iv, t_out, z_out, k_from, k_to):  # type: ignore[no-untyped-def]
    """Continuous mode: the output samples ``k_from`` to ``k_to - 1`` just written from a step's polynomial, put
    on the active planes (:func:`settle_state`) and their channels from the command there (the command in
    force is kept in the supervisor's record)."""
    sv = flight.sv
    u1, mx, my, mz = sv.u1, sv.mx, sv.my, sv.mz
    for k in range(k_from, k_to):
        row = z_out[k]
        settle_state(system, params, flight, row)
        cmd, _, a, b, press = phase_command(system, params, flight, t_out[k], row, system.estimates_of(row), iv.row,
                                            iv.mu0_model)
        sample_channels(system, params, flight, k, row, cmd, a, b, press, 0.0)
    sv.u1, sv.mx, sv.my, sv.mz = u1, mx, my, mz


# --- the quad-X actuator (the kernels' System.actuate in space, :func:`spatial_code`) ---------------------------
@jitable
def quadx_wrench(f1, f2, f3, f4, veh):  # type: ignore[no-untyped-def]
    """(X1): the thrust (N) and body moment (N m) of four rotor forces."""
    d = veh.l / math.sqrt(2.0)
    k = veh.kappa
    return f1 + f2 + f3 + f4, (d * (f1 + f2 - f3 - f4), d * (-f1 + f2 + f3 - f4), k * (f1 - f2 + f3 - f4))


@jitable
def quadx_actuate(u1, u2, states, veh):  # type: ignore[no-untyped-def]
    """The lagged quad-X: the commanded wrench allocated inside the rotors' limits (PX4's airmode desaturation,
    :func:`wallslide.spatial.quadx.allocate`), each rotor's force lagging it by ``tau_m``; returns the applied
    thrust, moment and the four states' rates."""
    fc, _ = allocate(u1, u2[0], u2[1], u2[2], veh.l, veh.kappa, veh.f_min, veh.f_max)
    thrust, moment = quadx_wrench(states[0], states[1], states[2], states[3], veh)
    tau = veh.tau_m
    return thrust, moment, ((fc[0] - states[0]) / tau, (fc[1] - states[1]) / tau, (fc[2] - states[2]) / tau,
                            (fc[3] - states[3]) / tau)


@jitable
def quadx_rotor_forces(u1, u2, states, veh):  # type: ignore[no-untyped-def]
    """The applied rotor forces (the states) and 1.0 when the command was desaturated."""
    _, saturated = allocate(u1, u2[0], u2[1], u2[2], veh.l, veh.kappa, veh.f_min, veh.f_max)
    return states[0], states[1], states[2], states[3], saturated


@jitable
def ideal_rotor_forces(u1, u2, veh):  # type: ignore[no-untyped-def]
    """The ideal vehicle's rotor forces of (X2) (no limits, no lag), for the outputs."""
    c, rp, yaw = split_forces(u1, u2[0], u2[1], u2[2], veh.l, veh.kappa)
    return c + rp[0] + yaw[0], c + rp[1] + yaw[1], c + rp[2] + yaw[2], c + rp[3] + yaw[3], 0.0


def spatial_code(n_estimates: int, projected: bool, lagged: bool) -> str:
    """The generated kernel module's System functions for a run in space (:mod:`.kernels`): the estimates after
    the body's 13 states and the rotors' (4 when ``lagged``), no friction states (static laws), the quad-X
    actuator (``lagged``) or the ideal vehicle's wrench as it is."""
    n_rot = len(ROTOR_STATES) if lagged else 0
    n_plant = N_BODY + n_rot
    idx = [n_plant + k for k in range(n_estimates)]
    rate, update = ("projected_rate", "projected_update") if projected else ("plain_rate", "plain_update")
    rot = "(" + "".join(f"z[{N_BODY + k}], " for k in range(n_rot)) + ")"
    nan = "_np.nan"
    lines = ["@jitable", "def law(t, state, estimates, ref, model, gains):  # the plane's slide branches, typed only",
             f"    return _spatial.Command({nan}, ({nan}, {nan}, {nan}), {nan}, (" + f"{nan}, " * n_estimates + "))",
             "", "", "@jitable", "def estimates_of(z):", "    return (" + "".join(f"z[{i}], " for i in idx) + ")", "", "",
             "@jitable", "def resting_rates():", "    return (" + "0.0, " * n_estimates + ")", "", "",
             "@jitable", "def estimate_flow(rates, estimates, projection, dz):"]
    lines += [f"    dz[{i}] = _cl.{rate}(rates[{k}], estimates[{k}], projection)" for k, i in enumerate(idx)]
    lines += ["    return None", "", "", "@jitable", "def estimate_step(z, rates, dt, projection):"]
    lines += [f"    z[{i}] = _cl.{update}(z[{i}], rates[{k}], dt, projection)" for k, i in enumerate(idx)]
    lines += ["    return None", "", "", "@jitable", "def n_plant():", f"    return {n_plant}", "", "",
              "@jitable", "def n_states():", f"    return {n_plant + n_estimates}", "", "",
              "@jitable", "def n_friction():", "    return 0", "", "", "tilt = _cl.unguarded", "",
              "@jitable", "def plant_friction(z, params):", "    return 0.0, ()", "", "",
              "@jitable", "def loop_friction(z, f_model, params):", "    return 0.0, ()", "", "",
              "@jitable", "def friction_flow(rates, dz):", "    return None", "", ""]
    if lagged:
        lines += ["@jitable", "def actuate(z, u1, u2, params):",
                  f"    return _spatial.quadx_actuate(u1, u2, {rot}, params.actuator)", "", "",
                  "@jitable", "def actuator_flow(rates, dz):"]
        lines += [f"    dz[{N_BODY + k}] = rates[{k}]" for k in range(n_rot)]
        lines += ["    return None", "", "", "@jitable", "def rotor_forces(z, u1, u2, params):",
                  f"    return _spatial.quadx_rotor_forces(u1, u2, {rot}, params.actuator)", ""]
    else:
        lines += ["@jitable", "def actuate(z, u1, u2, params):", "    return u1, u2, ()", "", "",
                  "@jitable", "def actuator_flow(rates, dz):", "    return None", "", "",
                  "@jitable", "def rotor_forces(z, u1, u2, params):",
                  "    return _spatial.ideal_rotor_forces(u1, u2, params.actuator)", ""]
    return "from wallslide.engine import spatial as _spatial\n\n\n" + "\n".join(lines)


#: the kernels of a run in space, appended to the generated module (:data:`.kernels.KERNELS`)
SPATIAL_KERNELS = '''

@compile_kernel(cache=CACHE)
def run_space(batch, start, stop, plan, surf, along, sv, settings, sensors, z_out, m_out, events, stats, sums, log,
              info, channels):
    for i in range(start, stop):  # the run's arrays as views that are not reference-counted (the kernel owns them)
        system = {system}
        space = _spatial.Space(plan[i], _view(surf[i]), _view(batch.traj[i]), _view(along[i]), sv[i], _view(log[i]),
                               _view(info[i]), _view(channels[i]), plant_shape)
        _cl.with_run(_digital.sample_run, system, batch, i, batch.z0[i], settings, sensors.noise[i], sensors.delay[i],
                     sensors.step[i], z_out[i], m_out[i], events[i], stats[i], sums[i], space)


@compile_kernel(cache=CACHE)
def run_space_continuous(batch, start, stop, plan, surf, along, sv, t_out, t_final, settings, z_out, events, stats,
                         log, info, channels):
    for i in range(start, stop):
        system = {system}
        space = _spatial.Space(plan[i], _view(surf[i]), _view(batch.traj[i]), _view(along[i]), sv[i], _view(log[i]),
                               _view(info[i]), _view(channels[i]), plant_shape)
        _cl.with_run(_continuous.integrate_run, system, batch, i, batch.z0[i], t_out, t_final, settings, z_out[i],
                     events[i], stats[i], space)


@compile_kernel(cache=CACHE)
def space_start(batch, i, plan, surf, along, sv, log, info, channels, z):
    system = {system}
    space = _spatial.Space(plan[i], surf[i], batch.traj[i], along[i], sv[i], log[i], info[i], channels[i],
                           plant_shape)
    _cl.with_run(_spatial.start_run, system, batch, i, z, space)


@compile_kernel(cache=CACHE)
def space_hold_sample(batch, i, plan, surf, along, sv, log, info, channels, z, u1, u2, k, settings):
    system = {system}
    space = _spatial.Space(plan[i], surf[i], batch.traj[i], along[i], sv[i], log[i], info[i], channels[i],
                           plant_shape)
    return _cl.with_run(_digital.hold_sample, system, batch, i, z, u1, u2, k, settings, space)


@compile_kernel(cache=CACHE)
def space_control_sample(batch, i, plan, surf, along, sv, log, info, channels, z, k, settings, out):
    system = {system}
    space = _spatial.Space(plan[i], surf[i], batch.traj[i], along[i], sv[i], log[i], info[i], channels[i],
                           plant_shape)
    _cl.with_run(_spatial.control_sample, system, batch, i, z, k, settings, out, space)
'''
