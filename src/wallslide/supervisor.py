"""The hybrid flight: free flight, impacts, sliding contact and detachment, flown by a supervisor.

A flight is a list of phases (``[[flight.phase]]`` of a scenario, see :mod:`wallslide.flightplan`),
each flown by one controller:

- ``hover``: the free-flight position controller (:mod:`wallslide.freeflight`) holds (x, y), moving
  there from where the phase begins by a minimum-jerk blend over the phase's ``duration``;
- ``approach``: the same controller flies toward the wall at ``speed`` (the speed ramps up over
  ``flight.blend_time``) until the cage meets it; after the first impact its reference stops at
  ``flight.press_depth`` inside the wall, so that it presses on (theta > 0, N > 0) and a rebound
  flies back gently; the phase ends once the contact mode (begun by a plastic impact with N > 0)
  has lasted ``flight.blend_time``, so that the paper's controller takes over a cage already pressed on;
- ``settle``: the paper's controller (the scenario's ``[controller]``) in contact, with y_d and theta_d
  moved from the state at contact to the slide's initial reference by minimum-jerk blends over
  the phase's ``duration`` (Assumption 2: a smooth reference at the switch);
- ``slide``: the paper's controller on the scenario's ``[trajectory]``, its time counted from the
  start of the phase;
- ``leave``: the position controller flies to ``distance`` (m) from the wall (gap), along a
  minimum-jerk path over ``duration``; the tilt reference moves from the slide's tilt to the
  controller's over ``flight.blend_time``, theta passes 0, N turns negative and the cage detaches.

The last phase goes on after its duration until the end of the run. A contact lost during a wall
phase (settle, slide) makes the supervisor re-approach at ``flight.reapproach_speed``; back on the
wall it settles again: an interrupted settle from its start, an interrupted slide over
``flight.blend_time`` toward the slide's reference at the time it will resume, and the slide then
goes on, its time still counted from when it first began (so it ends when it would have).

Contact is a unilateral constraint with two modes: ``free`` (:func:`~wallslide.freeflight.flight_dynamics`)
and ``contact`` (eq. (1) with ``N = u1 sin(theta)``, x = x_wall + r, v_x = 0). The run is sampled:
the controllers and the supervisor run at ``engine.rate``, their commands held between samples
(as in digital mode, :mod:`wallslide.engine.digital`: the paper's estimates are updated by the
same implicit projected step), the plant is integrated by RK4 on sub-steps of at most
``engine.plant_substep``. Events are located inside a sub-step by step refinement: when a sub-step
would end with a negative gap (free) or a negative N (contact), the RK4 step length that ends
exactly on gap = 0 (N = 0) is found by the Illinois variant of regula falsi (to 1e-13 m, or 1e-15 s),
the state there is snapped onto the wall, the impact map (:mod:`wallslide.impact`) or the mode switch
is applied and the sub-step is finished in the new mode. A step never ends inside the wall, so
``x - r >= x_wall`` at every sample (to rounding). A grazing crossing that enters and leaves the
wall within one sub-step is not seen (sub-steps are 0.5 ms; at 1 m/s that is a 0.5 mm chord).
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jitable
from .controllers import ModelView
from .dynamics import relative_velocity
from .engine.closed_loop import plant_state, schedule_value, segment_index
from .engine.digital import rk4_hold
from .freeflight import blend, flight_dynamics, min_jerk, position_control
from .impact import impact_map
from .layout import (DIVERGENCE_LIMIT, INFO_COUNT, INFO_REASON, INFO_T_STOP, MAX_TRANSITIONS, MODE_CONTACT,
                     MODE_FREE, OMEGA, PH_DISTANCE, PH_DURATION, PH_KIND, PH_SPEED, PH_X, PH_Y, PHASE_APPROACH,
                     PHASE_HOVER, PHASE_LEAVE, PHASE_SETTLE, PHASE_SLIDE, THETA, TR_CONTACT_LOST, TR_DETACH,
                     TR_IMPACT_CONTACT, TR_IMPACT_PLASTIC_FREE, TR_IMPACT_REBOUND, TR_PHASE, VY, Y)
from .trajectories import Reference, segment_reference

ROOT_ITERATIONS = 100
GAP_TOLERANCE = 1e-13  #: m (and N for the normal force): an event is located when |gap| is below this
EVENTS_PER_SUBSTEP = 8  #: more events than this in one sub-step: the cage is kept in contact (no Zeno loop)


@jitable
def rk4_free(x, vx, y, vy, th, om, u1, u2, h, m, J, g, drag):  # type: ignore[no-untyped-def]
    """One classic RK4 step of free flight with the inputs held: the new (x, vx, y, vy, theta, omega)."""
    a1, b1, c1, d1, e1, f1 = flight_dynamics(vx, vy, th, om, u1, u2, m, J, g, drag)
    a2, b2, c2, d2, e2, f2 = flight_dynamics(vx + 0.5 * h * b1, vy + 0.5 * h * d1, th + 0.5 * h * e1, om + 0.5 * h * f1,
                                             u1, u2, m, J, g, drag)
    a3, b3, c3, d3, e3, f3 = flight_dynamics(vx + 0.5 * h * b2, vy + 0.5 * h * d2, th + 0.5 * h * e2, om + 0.5 * h * f2,
                                             u1, u2, m, J, g, drag)
    a4, b4, c4, d4, e4, f4 = flight_dynamics(vx + h * b3, vy + h * d3, th + h * e3, om + h * f3, u1, u2, m, J, g, drag)
    k = h / 6.0
    return (x + k * (a1 + 2 * a2 + 2 * a3 + a4), vx + k * (b1 + 2 * b2 + 2 * b3 + b4),
            y + k * (c1 + 2 * c2 + 2 * c3 + c4), vy + k * (d1 + 2 * d2 + 2 * d3 + d4),
            th + k * (e1 + 2 * e2 + 2 * e3 + e4), om + k * (f1 + 2 * f2 + 2 * f3 + f4))


@jitable
def free_gap(x, vx, z, u1, u2, h, wall, veh, drag):  # type: ignore[no-untyped-def]
    """Gap ``x - r - x_wall`` (m) after a free RK4 step of length ``h`` from (x, vx, z)."""
    out = rk4_free(x, vx, z[Y], z[VY], z[THETA], z[OMEGA], u1, u2, h, veh.m, veh.J, veh.g, drag)
    return out[0] - wall


@jitable
def contact_step(system, z, zt, u1, u2, mu0p, params, h, k1, k2, k3, k4, tmp):  # type: ignore[no-untyped-def]
    """``zt`` = z after a contact RK4 step of length ``h`` (eq. (1), the wall law's states with it)."""
    for i in range(z.shape[0]):
        zt[i] = z[i]
    if h > 0.0:
        rk4_hold(system, zt, u1, u2, mu0p, params, h, 1, k1, k2, k3, k4, tmp)


@jitable
def illinois(fa, fb, a, b):  # type: ignore[no-untyped-def]
    """The next trial point of regula falsi on [a, b] with f(a) >= 0 > f(b)."""
    c = b - fb * (b - a) / (fb - fa)
    if not (a < c < b):
        c = 0.5 * (a + b)
    return c


@jitable
def narrow(a, fa, b, fb, c, fc, side):  # type: ignore[no-untyped-def]
    """The bracket [a, b] (f(a) >= 0 > f(b)) after a trial point c with value fc; the value kept at the end
    that was not moved twice in a row is halved (the Illinois modification), ``side`` says which moved last."""
    if fc >= 0.0:
        if side == 1:
            fb *= 0.5
        return c, fc, b, fb, 1
    if side == -1:
        fa *= 0.5
    return a, fa, c, fc, -1


@jitable
def log_row(log, info, t, kind, phase, vx0, vx1, vy0, vy1, om0, om1, p_n, p_t, stick, y):  # type: ignore[no-untyped-def]
    k = int(info[INFO_COUNT])
    if k < MAX_TRANSITIONS:
        row = log[k]
        row[0] = t
        row[1] = kind
        row[2] = phase
        row[3] = vx0
        row[4] = vx1
        row[5] = vy0
        row[6] = vy1
        row[7] = om0
        row[8] = om1
        row[9] = p_n
        row[10] = p_t
        row[11] = stick
        row[12] = y
    info[INFO_COUNT] = k + 1


@jitable
def wall_reference(kind, tau, duration, ya, tha, settle_tau, traj):  # type: ignore[no-untyped-def]
    """(y_d, v_d, a_d, theta_d) of a wall phase, ``tau`` s after it began (module docstring); a settle blends
    from (ya, tha) to the slide's reference at its time ``settle_tau`` (0 before the slide)."""
    if kind == PHASE_SETTLE:
        y0, _, _, th0 = segment_reference(settle_tau, traj[segment_index(traj, settle_tau)])
        y_d, v_d, a_d = blend(ya, y0, tau, duration)
        return y_d, v_d, a_d, blend(tha, th0, tau, duration)[0]
    row = traj[segment_index(traj, tau)]
    return segment_reference(tau, row)


@jitable
def resume_time(t, slide_t0, y, blend_time, g, traj):  # type: ignore[no-untyped-def]
    """How long a settle back into an interrupted slide takes (s): at least ``blend_time``, and long enough that
    its minimum-jerk move of the height toward the slide's reference asks at most g/2 of acceleration (the
    blend's peak acceleration is 10/sqrt(3) |dy| / T^2); two passes, since the target moves with T."""
    duration = blend_time
    for _ in range(2):
        tau = t + duration - slide_t0
        y_target = segment_reference(tau, traj[segment_index(traj, tau)])[0]
        duration = max(blend_time, math.sqrt(10.0 / math.sqrt(3.0) * abs(y_target - y) / (0.5 * g)))
    return duration


@jitable
def flight_reference(kind, tau, duration, xa, ya, target_x, target_y, speed, ramp, pressed, press_x):  # type: ignore[no-untyped-def]
    """(x_d, vx_d, ax_d, y_d, vy_d, ay_d) of a free-flight phase, ``tau`` s after it began."""
    if kind == PHASE_APPROACH:
        if pressed:
            return press_x, 0.0, 0.0, ya, 0.0, 0.0
        if ramp > 0.0:
            u = tau / ramp
            s, ds, _ = min_jerk(u)
            if u < 1.0:
                big_s = u ** 4 * (2.5 - 3.0 * u + u * u)  # the integral of min_jerk over [0, u]
            else:
                big_s = 0.5 + (u - 1.0)
            return xa - speed * ramp * big_s, -speed * s, -speed * ds / ramp, ya, 0.0, 0.0
        return xa - speed * tau, -speed, 0.0, ya, 0.0, 0.0
    x_d, vx_d, ax_d = blend(xa, target_x, tau, duration)
    y_d, vy_d, ay_d = blend(ya, target_y, tau, duration)
    return x_d, vx_d, ax_d, y_d, vy_d, ay_d


#: the supervisor's state (a float array, so that both kernels share :func:`supervise`)
(SV_P, SV_KIND, SV_T0, SV_DURATION, SV_T_END, SV_SETTLE_TAU, SV_XA, SV_YA, SV_THA, SV_PRESSED, SV_REAPPROACH,
 SV_RESUMING, SV_SLIDE_T0, SV_CONTACT_SINCE) = range(14)
N_SV = 14


@jitable
def supervisor_start(sv, phases, x, z):  # type: ignore[no-untyped-def]
    """The supervisor at t = 0: the first phase, anchored at the initial state (or at its own x, y)."""
    for i in range(N_SV):
        sv[i] = 0.0
    kind = int(phases[0, PH_KIND])
    sv[SV_KIND] = kind
    sv[SV_DURATION] = phases[0, PH_DURATION]  # of the phase's reference blends, s
    sv[SV_T_END] = phases[0, PH_DURATION] if kind != PHASE_APPROACH else math.inf
    sv[SV_XA] = x if math.isnan(phases[0, PH_X]) else phases[0, PH_X]
    sv[SV_YA] = z[Y] if math.isnan(phases[0, PH_Y]) else phases[0, PH_Y]
    sv[SV_THA] = z[THETA]


@jitable
def supervise(sv, t, tol, mode, x, vx, z, plan, phases, g, traj, log, info):  # type: ignore[no-untyped-def]
    """The supervisor at time ``t`` (module docstring): phase switches on measured events (the contact mode)
    and elapsed times (within ``tol`` s), logged; returns True if the phase changed."""
    p = int(sv[SV_P])
    kind = int(sv[SV_KIND])
    n_phases = int(plan.n_phases)
    reapproach = sv[SV_REAPPROACH] > 0.5
    resuming = sv[SV_RESUMING] > 0.5
    switched = False
    next_phase = False
    if (kind == PHASE_SETTLE or kind == PHASE_SLIDE) and mode == MODE_FREE:
        log_row(log, info, t, TR_CONTACT_LOST, p, vx, vx, z[VY], z[VY], z[OMEGA], z[OMEGA], 0.0, 0.0, 0.0, z[Y])
        if kind == PHASE_SLIDE or resuming:
            if kind == PHASE_SLIDE:
                sv[SV_SLIDE_T0] = sv[SV_T0]
            sv[SV_RESUMING] = 1.0
        sv[SV_REAPPROACH] = 1.0
        kind = PHASE_APPROACH
        sv[SV_T0] = t
        sv[SV_DURATION] = 0.0
        sv[SV_T_END] = math.inf
        switched = True
    elif (kind == PHASE_APPROACH and mode == MODE_CONTACT and t >= sv[SV_CONTACT_SINCE] + plan.blend_time - tol
          and (reapproach or p + 1 < n_phases)):
        if reapproach:  # back on the wall: settle again (into the slide where it was, if one was interrupted)
            sv[SV_REAPPROACH] = 0.0
            slide_t0 = sv[SV_SLIDE_T0]
            if resuming and slide_t0 + phases[p, PH_DURATION] <= t + plan.blend_time and p + 1 < n_phases:
                sv[SV_RESUMING] = 0.0  # the interrupted slide would be over by then: on to the next phase
                next_phase = True
            else:
                kind = PHASE_SETTLE
                sv[SV_T0] = t
                duration = phases[p, PH_DURATION]
                settle_tau = 0.0
                if resuming:
                    duration = resume_time(t, slide_t0, z[Y], plan.blend_time, g, traj)
                    settle_tau = t + duration - slide_t0
                sv[SV_DURATION] = duration
                sv[SV_SETTLE_TAU] = settle_tau
                sv[SV_T_END] = t + duration
                switched = True
        else:
            next_phase = True
    elif kind != PHASE_APPROACH and t >= sv[SV_T_END] - tol and (resuming or p + 1 < n_phases):
        if resuming:  # the interrupted slide goes on, its time counted from when it first began
            sv[SV_RESUMING] = 0.0
            kind = PHASE_SLIDE
            sv[SV_T0] = sv[SV_SLIDE_T0]
            sv[SV_DURATION] = phases[p, PH_DURATION]
            sv[SV_T_END] = sv[SV_SLIDE_T0] + phases[p, PH_DURATION]
            switched = True
        else:
            next_phase = True
    if next_phase:
        p += 1
        kind = int(phases[p, PH_KIND])
        sv[SV_T0] = t
        sv[SV_DURATION] = phases[p, PH_DURATION]
        sv[SV_T_END] = t + phases[p, PH_DURATION] if kind != PHASE_APPROACH else math.inf
        sv[SV_SETTLE_TAU] = 0.0
        switched = True
    sv[SV_P] = p
    sv[SV_KIND] = kind
    if switched:
        sv[SV_XA] = x
        sv[SV_YA] = z[Y]
        sv[SV_THA] = z[THETA]
        sv[SV_PRESSED] = 0.0
        log_row(log, info, t, TR_PHASE, p, float(kind), float(mode), z[VY], z[VY], z[OMEGA], z[OMEGA], 0.0, 0.0, 0.0,
                z[Y])
    return switched


@jitable
def is_wall_phase(sv):  # type: ignore[no-untyped-def]
    """Whether the phase in force is flown by the paper's controller."""
    kind = int(sv[SV_KIND])
    return kind == PHASE_SETTLE or kind == PHASE_SLIDE


@jitable
def wall_command(system, params, tables, sv, t, z):  # type: ignore[no-untyped-def]
    """The paper's controller in a wall phase: ``(command, y_d, theta_d)``."""
    mv = params.model_vehicle
    y_d, v_d, a_d, theta_d = wall_reference(int(sv[SV_KIND]), t - sv[SV_T0], sv[SV_DURATION], sv[SV_YA], sv[SV_THA],
                                            sv[SV_SETTLE_TAU], tables.traj)
    f = system.model_shape(relative_velocity(z[VY], z[OMEGA], mv.r), params.model_friction)
    model = ModelView(mv.m, mv.J, mv.r, mv.g, schedule_value(tables.mu0c_times, tables.mu0c_values, t), f)
    cmd = system.law(t, plant_state(z), system.estimates_of(z), Reference(y_d, v_d, a_d, theta_d), model,
                     params.gains)
    return cmd, y_d, theta_d


@jitable
def flight_command(sv, t, x, vx, z, plan, phases, mv, wall):  # type: ignore[no-untyped-def]
    """The position controller in a free-flight phase: ``(u1, u2, x_d, y_d, theta_ref)``."""
    p = int(sv[SV_P])
    kind = int(sv[SV_KIND])
    tau = t - sv[SV_T0]
    xa = sv[SV_XA]
    ya = sv[SV_YA]
    speed = plan.reapproach_speed if sv[SV_REAPPROACH] > 0.5 else phases[p, PH_SPEED]
    target_x = wall + phases[p, PH_DISTANCE] if kind == PHASE_LEAVE else phases[p, PH_X]
    if math.isnan(target_x):
        target_x = xa
    target_y = phases[p, PH_Y] if kind == PHASE_HOVER else ya
    if math.isnan(target_y):
        target_y = ya
    x_d, vx_d, ax_d, y_d, vy_d, ay_d = flight_reference(kind, tau, sv[SV_DURATION], xa, ya, target_x, target_y, speed,
                                                        plan.blend_time, sv[SV_PRESSED] > 0.5, wall - plan.press_depth)
    u1, u2, _, theta_ref = position_control(x, vx, z[Y], z[VY], z[THETA], z[OMEGA], x_d, vx_d, ax_d, y_d, vy_d, ay_d,
                                            sv[SV_THA], tau, plan.blend_time, mv.m, mv.J, mv.g, plan.drag_model,
                                            plan.kp_x, plan.kd_x, plan.kp_y, plan.kd_y, plan.k_theta, plan.k_omega,
                                            plan.tilt_max)
    return u1, u2, x_d, y_d, theta_ref


@jitable
def fly_run(system, params, tables, plan, phases, z0, w0, settings, out, log, info):  # type: ignore[no-untyped-def]
    """Fly one run: ``settings.n_samples`` sample periods; every ``settings.stride``-th sample into ``out``
    (rows: x, vx, the engine's state, then the trailing flight columns of :mod:`wallslide.layout`)."""
    rate = settings.rate
    dt = 1.0 / rate
    n = z0.shape[0]
    z = z0.copy()
    zt = z0.copy()
    zs = z0.copy()
    k1, k2, k3, k4, tmp = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    tmp[:] = z0
    x = w0[0]
    vx = w0[1]
    veh = params.vehicle
    mv = params.model_vehicle
    r = veh.r
    wall = plan.x_wall + r  # the cage centre's x in contact
    mode = MODE_CONTACT if plan.start_contact > 0.5 else MODE_FREE
    if mode == MODE_CONTACT:
        x = wall
        vx = 0.0
    sv = np.zeros(N_SV)
    supervisor_start(sv, phases, x, z)
    info[INFO_COUNT] = 0.0
    info[INFO_T_STOP] = np.nan
    info[INFO_REASON] = 0.0
    n_sub = max(1, int(math.ceil(dt / settings.plant_substep - 1e-9)))
    h_sub = dt / n_sub
    for k in range(settings.n_samples + 1):
        t = k * dt
        supervise(sv, t, 1e-9 * dt, mode, x, vx, z, plan, phases, veh.g, tables.traj, log, info)
        p = int(sv[SV_P])
        # --- the controller of the phase
        wall_phase = is_wall_phase(sv)
        if wall_phase:
            cmd, y_d, theta_ref = wall_command(system, params, tables, sv, t, z)
            u1 = cmd.u1
            u2 = cmd.u2
            for i in range(n):
                zs[i] = z[i]
            system.estimate_step(zs, cmd.estimate_rates, dt, params.projection)  # applied after the output
            x_d = wall
        else:
            u1, u2, x_d, y_d, theta_ref = flight_command(sv, t, x, vx, z, plan, phases, mv, wall)
        normal = u1 * np.sin(z[THETA]) if mode == MODE_CONTACT else 0.0
        if k % settings.stride == 0:
            row = out[k // settings.stride]
            row[0] = x
            row[1] = vx
            for i in range(n):
                row[2 + i] = z[i]
            row[2 + n] = mode
            row[3 + n] = sv[SV_KIND]
            row[4 + n] = u1
            row[5 + n] = u2
            row[6 + n] = x_d
            row[7 + n] = y_d
            row[8 + n] = theta_ref
            row[9 + n] = normal
        finite = abs(u1) < DIVERGENCE_LIMIT and abs(u2) < DIVERGENCE_LIMIT and abs(x) < DIVERGENCE_LIMIT
        for i in range(n):
            finite = finite and abs(z[i]) < DIVERGENCE_LIMIT
        if not finite:
            info[INFO_T_STOP] = t
            info[INFO_REASON] = 1.0
            return
        if k == settings.n_samples:
            return
        if wall_phase:
            for i in range(system.n_plant, n):
                z[i] = zs[i]
        if mode == MODE_CONTACT and not (u1 * np.sin(z[THETA]) >= 0.0):  # the command itself pulls off the wall
            log_row(log, info, t, TR_DETACH, p, 0.0, 0.0, z[VY], z[VY], z[OMEGA], z[OMEGA], 0.0, 0.0, 0.0, z[Y])
            mode = MODE_FREE
        # --- the plant over the sample period, events located inside the sub-steps
        for j in range(n_sub):
            ts = t + j * h_sub
            rem = h_sub
            events = 0
            while rem > 0.0:
                t_here = ts + (h_sub - rem)
                if mode == MODE_FREE:
                    nx, nvx, ny, nvy, nth, nom = rk4_free(x, vx, z[Y], z[VY], z[THETA], z[OMEGA], u1, u2, rem, veh.m,
                                                          veh.J, veh.g, plan.drag)
                    if nx - wall >= 0.0:
                        x, vx, z[Y], z[VY], z[THETA], z[OMEGA] = nx, nvx, ny, nvy, nth, nom
                        rem = 0.0
                        continue
                    # the gap reaches 0 inside: locate it (gap(a) >= 0 > gap(b))
                    a, b = 0.0, rem
                    fa, fb = x - wall, nx - wall
                    side = 0
                    for _ in range(ROOT_ITERATIONS):
                        c = illinois(fa, fb, a, b)
                        fc = free_gap(x, vx, z, u1, u2, c, wall, veh, plan.drag)
                        a, fa, b, fb, side = narrow(a, fa, b, fb, c, fc, side)
                        if fa < GAP_TOLERANCE or b - a < 1e-15:
                            break
                    nx, nvx, ny, nvy, nth, nom = rk4_free(x, vx, z[Y], z[VY], z[THETA], z[OMEGA], u1, u2, a, veh.m,
                                                          veh.J, veh.g, plan.drag)
                    x, z[Y], z[VY], z[THETA], z[OMEGA] = wall, ny, nvy, nth, nom
                    rem -= a
                    events += 1
                    mu0 = schedule_value(tables.mu0p_times, tables.mu0p_values, t_here + a)
                    vx1, vy1, om1, p_n, p_t, stick, plastic = impact_map(min(nvx, 0.0), z[VY], z[OMEGA], veh.m, veh.J,
                                                                         r, plan.restitution, mu0, plan.plastic_speed)
                    if plastic and (u1 * np.sin(z[THETA]) > 0.0 or events >= EVENTS_PER_SUBSTEP):
                        code = TR_IMPACT_CONTACT
                        mode = MODE_CONTACT
                        sv[SV_CONTACT_SINCE] = t_here + a
                    elif plastic:
                        code = TR_IMPACT_PLASTIC_FREE
                    else:
                        code = TR_IMPACT_REBOUND
                    log_row(log, info, t_here + a, code, p, nvx, vx1, z[VY], vy1, z[OMEGA], om1, p_n, p_t,
                            1.0 if stick else 0.0, z[Y])
                    vx = vx1
                    z[VY] = vy1
                    z[OMEGA] = om1
                    if int(sv[SV_KIND]) == PHASE_APPROACH:
                        sv[SV_PRESSED] = 1.0
                else:
                    mu0p = schedule_value(tables.mu0p_times, tables.mu0p_values, t_here)
                    contact_step(system, z, zt, u1, u2, mu0p, params, rem, k1, k2, k3, k4, tmp)
                    if u1 * np.sin(zt[THETA]) >= 0.0 or events >= EVENTS_PER_SUBSTEP:
                        for i in range(n):
                            z[i] = zt[i]
                        x = wall
                        vx = 0.0
                        rem = 0.0
                        continue
                    # N turns negative inside: locate N = 0
                    a, b = 0.0, rem
                    fa, fb = u1 * np.sin(z[THETA]), u1 * np.sin(zt[THETA])
                    side = 0
                    for _ in range(ROOT_ITERATIONS):
                        c = illinois(fa, fb, a, b)
                        contact_step(system, z, zs, u1, u2, mu0p, params, c, k1, k2, k3, k4, tmp)
                        fc = u1 * np.sin(zs[THETA])
                        a, fa, b, fb, side = narrow(a, fa, b, fb, c, fc, side)
                        if fa < GAP_TOLERANCE or b - a < 1e-15:
                            break
                    contact_step(system, z, zs, u1, u2, mu0p, params, a, k1, k2, k3, k4, tmp)
                    for i in range(n):
                        z[i] = zs[i]
                    rem -= a
                    events += 1
                    log_row(log, info, t_here + a, TR_DETACH, p, 0.0, 0.0, z[VY], z[VY], z[OMEGA], z[OMEGA], 0.0, 0.0,
                            0.0, z[Y])
                    mode = MODE_FREE
                    x = wall
                    vx = 0.0
