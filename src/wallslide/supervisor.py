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

Contact is a unilateral constraint with two modes, ``free`` (:func:`~wallslide.freeflight.flight_dynamics`)
and ``contact`` (eq. (1) with ``N = u1 sin(theta)`` of the applied thrust, x = x_wall + r, v_x = 0). The
engine integrates both (:mod:`wallslide.engine.hybrid`, in digital and continuous mode alike); this module
holds only the supervisor: its state (one record per run, :data:`wallslide.layout.SUPERVISOR_DTYPE`, fields
read by name), its phase switches (:func:`supervise`), the references of each phase and the command of the
controller in force (:func:`phase_command`: the paper's controller through the same law, tilt guard and model
as a slide's, or the free-flight position controller), and the log of transitions.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jitable, jitable_inline
from .controllers import Command
from .controllers.free_flight import FlightModel, FlightReference
from .engine.closed_loop import command_at, schedule_value, segment_index
from .freeflight import blend, min_jerk
from .impact import impact_map
from .layout import (INFO_COUNT, MAX_TRANSITIONS, MODE_CONTACT, MODE_FREE, OMEGA, PH_DISTANCE, PH_DURATION, PH_KIND,
                     PH_SPEED, PH_X, PH_Y, PHASE_APPROACH, PHASE_HOVER, PHASE_LEAVE, PHASE_SETTLE, PHASE_SLIDE, THETA,
                     TR_CONTACT_LOST, TR_IMPACT_CONTACT, TR_IMPACT_PLASTIC_FREE, TR_IMPACT_REBOUND, TR_PHASE, VY, Y)
from .trajectories import Reference, segment_reference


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
    """One transition into the log (columns :data:`wallslide.layout.LOG_COLUMNS`), counted even when the log is
    full."""
    k = int(info[INFO_COUNT])
    if k < MAX_TRANSITIONS:
        values = (float(t), float(kind), float(phase), float(vx0), float(vx1), float(vy0), float(vy1), float(om0),
                  float(om1), float(p_n), float(p_t), float(stick), float(y))
        for j in range(len(values)):
            log[k, j] = values[j]
    info[INFO_COUNT] = k + 1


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
def wall_reference(sv, tau, row, traj):  # type: ignore[no-untyped-def]
    """(y_d, v_d, a_d, theta_d) of the wall phase in force, ``tau`` s after it began (module docstring); a settle
    blends from (ya, tha) to the slide's reference at its time ``settle_tau``; a slide follows the trajectory
    segment ``row`` (the one in force at ``tau``)."""
    if int(sv.kind) == PHASE_SETTLE:
        y0, _, _, th0 = segment_reference(sv.settle_tau, traj[segment_index(traj, sv.settle_tau)])
        y_d, v_d, a_d = blend(sv.ya, y0, tau, sv.duration)
        return y_d, v_d, a_d, blend(sv.tha, th0, tau, sv.duration)[0]
    return segment_reference(tau, row)


@jitable
def slide_row(sv, t, traj):  # type: ignore[no-untyped-def]
    """The trajectory segment in force at ``t`` in a slide (whose time starts with the phase), or the first."""
    if int(sv.kind) != PHASE_SLIDE:
        return traj[0]
    return traj[segment_index(traj, t - sv.t0)]


@jitable
def supervisor_start(sv, phases, x, z, mode):  # type: ignore[no-untyped-def]
    """The supervisor at t = 0: the first phase, anchored at the initial state (or at its own x, y)."""
    kind = int(phases[0, PH_KIND])
    sv.phase = 0.0
    sv.kind = kind
    sv.t0 = 0.0
    sv.duration = phases[0, PH_DURATION]  # of the phase's reference blends, s
    sv.t_end = phases[0, PH_DURATION] if kind != PHASE_APPROACH else math.inf
    sv.settle_tau = 0.0
    sv.xa = x if math.isnan(phases[0, PH_X]) else phases[0, PH_X]
    sv.ya = z[Y] if math.isnan(phases[0, PH_Y]) else phases[0, PH_Y]
    sv.tha = z[THETA]
    sv.pressed = 0.0
    sv.reapproach = 0.0
    sv.resuming = 0.0
    sv.slide_t0 = 0.0
    sv.contact_since = 0.0
    sv.mode = mode


@jitable
def supervise(sv, t, tol, x, vx, z, plan, phases, g, traj, log, info):  # type: ignore[no-untyped-def]
    """The supervisor at time ``t`` (module docstring): phase switches on measured events (the contact mode
    ``sv.mode``) and elapsed times (within ``tol`` s), logged; returns True if the phase changed."""
    p = int(sv.phase)
    kind = int(sv.kind)
    mode = int(sv.mode)
    n_phases = int(plan.n_phases)
    reapproach = sv.reapproach > 0.5
    resuming = sv.resuming > 0.5
    switched = False
    next_phase = False
    if (kind == PHASE_SETTLE or kind == PHASE_SLIDE) and mode == MODE_FREE:
        log_row(log, info, t, TR_CONTACT_LOST, p, vx, vx, z[VY], z[VY], z[OMEGA], z[OMEGA], 0.0, 0.0, 0.0, z[Y])
        if kind == PHASE_SLIDE or resuming:
            if kind == PHASE_SLIDE:
                sv.slide_t0 = sv.t0
            sv.resuming = 1.0
        sv.reapproach = 1.0
        kind = PHASE_APPROACH
        sv.t0 = t
        sv.duration = 0.0
        sv.t_end = math.inf
        switched = True
    elif (kind == PHASE_APPROACH and mode == MODE_CONTACT and t >= sv.contact_since + plan.blend_time - tol
          and (reapproach or p + 1 < n_phases)):
        if reapproach:  # back on the wall: settle again (into the slide where it was, if one was interrupted)
            sv.reapproach = 0.0
            slide_t0 = sv.slide_t0
            if resuming and slide_t0 + phases[p, PH_DURATION] <= t + plan.blend_time and p + 1 < n_phases:
                sv.resuming = 0.0  # the interrupted slide would be over by then: on to the next phase
                next_phase = True
            else:
                kind = PHASE_SETTLE
                sv.t0 = t
                duration = phases[p, PH_DURATION]
                settle_tau = 0.0
                if resuming:
                    duration = resume_time(t, slide_t0, z[Y], plan.blend_time, g, traj)
                    settle_tau = t + duration - slide_t0
                sv.duration = duration
                sv.settle_tau = settle_tau
                sv.t_end = t + duration
                switched = True
        else:
            next_phase = True
    elif kind != PHASE_APPROACH and t >= sv.t_end - tol and (resuming or p + 1 < n_phases):
        if resuming:  # the interrupted slide goes on, its time counted from when it first began
            sv.resuming = 0.0
            kind = PHASE_SLIDE
            sv.t0 = sv.slide_t0
            sv.duration = phases[p, PH_DURATION]
            sv.t_end = sv.slide_t0 + phases[p, PH_DURATION]
            switched = True
        else:
            next_phase = True
    if next_phase:
        p += 1
        kind = int(phases[p, PH_KIND])
        sv.t0 = t
        sv.duration = phases[p, PH_DURATION]
        sv.t_end = t + phases[p, PH_DURATION] if kind != PHASE_APPROACH else math.inf
        sv.settle_tau = 0.0
        switched = True
    sv.phase = p
    sv.kind = kind
    if switched:
        sv.xa = x
        sv.ya = z[Y]
        sv.tha = z[THETA]
        sv.pressed = 0.0
        log_row(log, info, t, TR_PHASE, p, float(kind), float(mode), z[VY], z[VY], z[OMEGA], z[OMEGA], 0.0, 0.0, 0.0,
                z[Y])
    return switched


@jitable
def next_supervisor_time(sv, t, plan, traj):  # type: ignore[no-untyped-def]
    """The next time after ``t`` at which the supervisor acts or the reference jumps: the phase's end, the
    hand-over after ``blend_time`` of contact in an approach, a join of the slide's trajectory (continuous mode
    restarts there, as at a slide's joins)."""
    tol = 1e-9 * max(1.0, abs(t))
    nxt = math.inf
    if t + tol < sv.t_end:
        nxt = sv.t_end
    kind = int(sv.kind)
    if kind == PHASE_APPROACH and int(sv.mode) == MODE_CONTACT:
        tc = sv.contact_since + plan.blend_time
        if t + tol < tc < nxt:
            nxt = tc
    if kind == PHASE_SLIDE:
        for j in range(1, traj.shape[0]):
            tj = sv.t0 + traj[j, 0]
            if t + tol < tj < nxt:
                nxt = tj
    return nxt


@jitable
def is_wall_phase(sv):  # type: ignore[no-untyped-def]
    """Whether the phase in force is flown by the paper's controller."""
    kind = int(sv.kind)
    return kind == PHASE_SETTLE or kind == PHASE_SLIDE


@jitable
def flight_command(system, sv, t, x, vx, z, plan, phases, gains, mv, wall):  # type: ignore[no-untyped-def]
    """The free-flight controller (:mod:`wallslide.controllers.free_flight`, ``system.flight_law``) in a
    free-flight phase, on the phase's reference: ``(u1, u2, x_d, y_d, theta_ref)``."""
    p = int(sv.phase)
    kind = int(sv.kind)
    tau = t - sv.t0
    xa = sv.xa
    ya = sv.ya
    speed = plan.reapproach_speed if sv.reapproach > 0.5 else phases[p, PH_SPEED]
    target_x = wall + phases[p, PH_DISTANCE] if kind == PHASE_LEAVE else phases[p, PH_X]
    if math.isnan(target_x):
        target_x = xa
    target_y = phases[p, PH_Y] if kind == PHASE_HOVER else ya
    if math.isnan(target_y):
        target_y = ya
    x_d, vx_d, ax_d, y_d, vy_d, ay_d = flight_reference(kind, tau, sv.duration, xa, ya, target_x, target_y, speed,
                                                        plan.blend_time, sv.pressed > 0.5, wall - plan.press_depth)
    cmd = system.flight_law(t, (x, vx, z[Y], z[VY], z[THETA], z[OMEGA]),
                            FlightReference(x_d, vx_d, ax_d, y_d, vy_d, ay_d, sv.tha, tau, plan.blend_time),
                            FlightModel(mv.m, mv.J, mv.g, plan.drag_model), gains)
    return float(cmd.u1), float(cmd.u2), x_d, y_d, float(cmd.theta_ref)


@jitable_inline
def phase_command(system, params, flight, t, zc, estimates, row, mu0_model):  # type: ignore[no-untyped-def]
    """The command of the controller in force at ``t`` for what it reads, ``zc`` (the flight's state vector):
    ``(command, f_model, x_d, y_d, theta_ref)``.

    In a wall phase the scenario's controller, exactly as a slide calls it (:func:`~.engine.closed_loop.command_at`:
    its model of the wall, its law, the tilt guard), on the phase's reference (``row``: the slide's trajectory
    segment in force, ``mu0_model``: the believed mu0); elsewhere the free-flight position controller, with the
    estimates' rates zero (they rest off the wall) and a divisor of 1."""
    sv = flight.sv
    plan = flight.plan
    wall = plan.x_wall + params.vehicle.r
    x_index = system.n_plant() - 2
    if is_wall_phase(sv):
        y_d, v_d, a_d, theta_d = wall_reference(sv, t - sv.t0, row, flight.traj)
        cmd, f_model = command_at(system, t, zc, estimates, Reference(y_d, v_d, a_d, theta_d), params, mu0_model)
        return (Command(float(cmd.u1), float(cmd.u2), float(cmd.divisor), cmd.estimate_rates), float(f_model), wall,
                y_d, theta_d)
    u1, u2, x_d, y_d, theta_ref = flight_command(system, sv, t, zc[x_index], zc[x_index + 1], zc, plan, flight.phases,
                                                 flight.gains, params.model_vehicle, wall)
    return Command(u1, u2, 1.0, system.resting_rates()), 0.0, x_d, y_d, theta_ref


@jitable
def hit_wall(t, vx, z, u1, force_contact, log_free, sv, plan, veh, tables, log, info):  # type: ignore[no-untyped-def]
    """The impact at time ``t`` of the cage arriving at ``vx`` (z's v_y and omega updated in place by the impact
    map, the wall's mu0 at ``t``): logged, and ``(vx+, contact)``, contact when it is plastic and the applied
    thrust ``u1`` presses the cage on (N = u1 sin(theta) > 0) or ``force_contact``. ``log_free``: log a plastic
    impact that leaves the cage free too."""
    mu0 = schedule_value(tables.mu0p_times, tables.mu0p_values, t)
    vx1, vy1, om1, p_n, p_t, stick, plastic = impact_map(min(vx, 0.0), z[VY], z[OMEGA], veh.m, veh.J, veh.r,
                                                         plan.restitution, mu0, plan.plastic_speed)
    contact = plastic and (u1 * np.sin(z[THETA]) > 0.0 or force_contact)
    if contact:
        code = TR_IMPACT_CONTACT
        sv.contact_since = t
    elif plastic:
        code = TR_IMPACT_PLASTIC_FREE
    else:
        code = TR_IMPACT_REBOUND
    if code != TR_IMPACT_PLASTIC_FREE or log_free:
        log_row(log, info, t, code, sv.phase, vx, vx1, z[VY], vy1, z[OMEGA], om1, p_n, p_t, 1.0 if stick else 0.0,
                z[Y])
    z[VY] = vy1
    z[OMEGA] = om1
    if int(sv.kind) == PHASE_APPROACH:
        sv.pressed = 1.0
    return vx1, contact
