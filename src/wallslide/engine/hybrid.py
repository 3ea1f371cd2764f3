"""The hybrid system in the plane: free flight and contact as the modes of one run, with their guards and reset
maps (the closed loop's right-hand side in every mode is :mod:`.loop_rates`; a run in space is :mod:`.spatial`).

A flight's state vector is the scenario's (:class:`wallslide.layout.StateLayout`) with the cage centre's
``x`` and ``v_x`` stored after the actuator's states (:data:`wallslide.layout.FREE_STATES`), so that the
plant's states stay contiguous: the engine's two integrators (:mod:`.digital`'s RK4 under held commands and
:mod:`.continuous`'s Radau IIA) integrate a flight exactly as they integrate a slide, through the same parts
(the actuator between every controller and the plant, the wall's friction law with its states, the
controller's law and its tilt guard). A slide is the special case that starts in contact and never leaves:
its kernels are compiled without any of this (``flight is None`` prunes it).

Modes (``sv.mode`` of the supervisor's record, :mod:`wallslide.supervisor`):

- ``free``: :func:`~wallslide.freeflight.flight_dynamics` with the applied thrust and torque, the flight's
  drag; the wall law's states rest (their rates are zero off the wall);
- ``contact``: eq. (1) with ``N = u1 sin(theta)`` of the applied thrust; ``x = x_wall + r`` and ``v_x = 0``
  (their rates are zero).

Guards, located inside a step: the gap ``x - r - x_wall`` reaching 0 moving in (free), the normal force
``N = u1 sin(theta)`` reaching 0 (contact). Reset maps: the impact law (:func:`wallslide.impact.impact_map`)
at gap = 0, after which the cage stays in contact when the impact is plastic and N > 0; at N = 0 the cage
leaves with ``v_x = 0``. Digital mode locates an event by the Illinois variant of regula falsi on the RK4
sub-step's length (to 1e-13 m or N, or 1e-15 s); continuous mode by bisection on the step's collocation
polynomial (to 1e-12 of the step). A step never ends inside the wall.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from .._jit import jitable, jitable_inline
from ..freeflight import flight_dynamics
from ..layout import (DIVERGENCE_LIMIT, EV_DIVERGED, EV_DIVISOR, MODE_CONTACT, MODE_FREE, N_PLANT, OMEGA,
                      THETA, TR_DETACH, VY, Y)
from ..supervisor import hit_wall, is_wall_phase, log_row, phase_command, slide_row, supervise, supervisor_start
from .closed_loop import Interval, plant_derivative, schedule_value

GAP_TOLERANCE = 1e-13  #: m (and N for the normal force): an event is located when |gap| is below this
EVENTS_PER_SUBSTEP = 8  #: more events than this in one sub-step: the cage is kept in contact (no Zeno loop)


class Flight(NamedTuple):
    """What a flight adds to a run (``None`` for a slide): its plan's record (:meth:`FlightPlan.record`),
    phase table, the run's trajectory table (the slide's), its free-flight controller's gains, the supervisor's
    record (a view of one row of a :data:`~wallslide.layout.SUPERVISOR_DTYPE` array), the transition log and its
    count, the output channels written beside the states, and the contact switch's delay with its history."""

    plan: Any
    phases: Any
    traj: Any
    gains: Any  #: the free-flight controller's gains (its record)
    sv: Any
    log: Any
    info: Any
    channels: Any  #: (T, N_FLIGHT_CHANNELS): mode, phase, u1, u2, x_d, y_d, theta_ref, normal_force
    contact_delay: Any  #: digital mode: samples the supervisor learns the contact mode late (a contact switch)
    modes: Any  #: digital mode: the contact modes of the last samples (a ring of at least contact_delay + 1)


@jitable
def x_index(system):  # type: ignore[no-untyped-def]
    """Where ``x`` sits in a flight's state vector (``v_x`` follows)."""
    return system.n_plant() - 2


@jitable
def wall_x(flight, params):  # type: ignore[no-untyped-def]
    """The cage centre's x in contact, m."""
    return flight.plan.x_wall + params.vehicle.r


@jitable
def body_flow(system, z, a1, a2, mu0p, f, params, flight, dz):  # type: ignore[no-untyped-def]
    """The rigid body's rates in contact, into ``dz``: eq. (1) with ``mu = mu0 f``, and a flight's x, v_x at rest
    (a slide, ``flight is None``, is contact alone). Free flight is :func:`free_flow`."""
    plant_derivative(z, a1, a2, mu0p, f, params.vehicle, dz)
    if flight is not None:
        xi = x_index(system)
        dz[xi] = 0.0
        dz[xi + 1] = 0.0


@jitable
def rigid_body_rates(system, z, a1, a2, mu0p, params, flight, dz):  # type: ignore[no-untyped-def]
    """The rigid body's and the wall law's rates in the mode in force, into ``dz`` (a slide, ``flight is None``, is
    contact alone); returns the wall's friction shape f (0 off the wall, where none is evaluated). Not inlined:
    numba prunes ``flight is None`` per function."""
    if flight is not None:
        if int(flight.sv.mode) == MODE_FREE:
            free_flow(system, z, a1, a2, params, flight, dz)
            return 0.0
    f, friction_rates = system.plant_friction(z, params)
    system.friction_flow(friction_rates, dz)
    body_flow(system, z, a1, a2, mu0p, f, params, flight, dz)
    return f


@jitable
def free_flow(system, z, a1, a2, params, flight, dz):  # type: ignore[no-untyped-def]
    """The rigid body's rates in free flight, into ``dz``: planar free flight with the applied thrust and torque
    and the flight's drag; the wall law's states at rest (no friction is evaluated off the wall)."""
    xi = x_index(system)
    veh = params.vehicle
    d0, d1, d2, d3, d4, d5 = flight_dynamics(z[xi + 1], z[VY], z[THETA], z[OMEGA], a1, a2, veh.m, veh.J, veh.g,
                                             flight.plan.drag)
    dz[xi] = d0
    dz[xi + 1] = d1
    dz[Y] = d2
    dz[VY] = d3
    dz[THETA] = d4
    dz[OMEGA] = d5
    for i in range(N_PLANT, N_PLANT + system.n_friction()):
        dz[i] = 0.0


@jitable
def guard_value(system, params, flight, z, u1):  # type: ignore[no-untyped-def]
    """The guard of the mode in force at ``z`` with the applied thrust ``u1``: the gap ``x - r - x_wall`` (m) in
    free flight, the normal force ``u1 sin(theta)`` (N) in contact; the mode ends where it crosses 0 downward."""
    if int(flight.sv.mode) == MODE_FREE:
        return z[x_index(system)] - wall_x(flight, params)
    return u1 * np.sin(z[THETA])


@jitable
def applied_thrust(system, params, z, u1, u2):  # type: ignore[no-untyped-def]
    """The actuator's thrust at ``z`` for the held command (the commanded one for the ideal vehicle), N."""
    a1, _, _ = system.actuate(z, u1, u2, params)
    return a1


@jitable
def impact(system, params, tables, flight, t, z, a1, force_contact, log_free):  # type: ignore[no-untyped-def]
    """The reset map at gap = 0: the cage on the wall, the impact law on (v_x, v_y, omega) in ``z``; the mode
    becomes contact when the impact is plastic and the applied thrust ``a1`` (N) presses the cage on (or
    ``force_contact``). ``log_free``: log a plastic impact that leaves the cage free too."""
    xi = x_index(system)
    z[xi] = wall_x(flight, params)
    vx, hit = hit_wall(t, z[xi + 1], z, a1, force_contact, log_free, flight.sv, flight.plan, params.vehicle, tables,
                       flight.log, flight.info)
    z[xi + 1] = vx
    if hit:
        z[xi + 1] = 0.0
        flight.sv.mode = MODE_CONTACT


@jitable
def detach(system, params, flight, t, z):  # type: ignore[no-untyped-def]
    """The reset at N = 0: the cage leaves the wall with ``v_x = 0``, logged."""
    xi = x_index(system)
    z[xi] = wall_x(flight, params)
    z[xi + 1] = 0.0
    flight.sv.mode = MODE_FREE
    log_row(flight.log, flight.info, t, TR_DETACH, flight.sv.phase, 0.0, 0.0, z[VY], z[VY], z[OMEGA], z[OMEGA], 0.0,
            0.0, 0.0, z[Y])


@jitable
def detach_if_pulled(system, params, flight, t, z, u1, u2):  # type: ignore[no-untyped-def]
    """At a command's change: a cage in contact whose new command pulls it off (N < 0) leaves at once."""
    if int(flight.sv.mode) == MODE_CONTACT and applied_thrust(system, params, z, u1, u2) * np.sin(z[THETA]) < 0.0:
        detach(system, params, flight, t, z)
        return True
    return False


@jitable
def flight_check(t, z, u1, divisor, flight, events):  # type: ignore[no-untyped-def]
    """A flight's broken assumptions at ``t``: divergence (any state or the thrust beyond DIVERGENCE_LIMIT, or not
    finite) and, in a wall phase, the controller's divisor at or below 0; True if the run must stop."""
    for k in range(z.shape[0]):
        if not (abs(z[k]) < DIVERGENCE_LIMIT):
            if np.isnan(events[EV_DIVERGED]):
                events[EV_DIVERGED] = t
            return True
    if not (abs(u1) < DIVERGENCE_LIMIT):
        if np.isnan(events[EV_DIVERGED]):
            events[EV_DIVERGED] = t
        return True
    if is_wall_phase(flight.sv) and not (divisor > 0.0):
        if np.isnan(events[EV_DIVISOR]):
            events[EV_DIVISOR] = t
        return True
    return False


@jitable
def write_channels(flight, row, z, cmd_u1, cmd_u2, x_d, y_d, theta_ref, u1_applied):  # type: ignore[no-untyped-def]
    """A flight's channels at one output sample (:data:`wallslide.layout.FLIGHT_TRAILING`)."""
    out = flight.channels[row]
    mode = int(flight.sv.mode)
    out[0] = mode
    out[1] = flight.sv.kind
    out[2] = cmd_u1
    out[3] = cmd_u2
    out[4] = x_d
    out[5] = y_d
    out[6] = theta_ref
    out[7] = u1_applied * np.sin(z[THETA]) if mode == MODE_CONTACT else 0.0


@jitable
def start_flight(system, params, flight, z):  # type: ignore[no-untyped-def]
    """A flight at t = 0: its mode from the plan (on the wall: x there and v_x = 0), its supervisor's first
    phase, an empty log."""
    xi = x_index(system)
    mode = MODE_CONTACT if flight.plan.start_contact > 0.5 else MODE_FREE
    if mode == MODE_CONTACT:
        z[xi] = wall_x(flight, params)
        z[xi + 1] = 0.0
    flight.info[0] = 0.0
    supervisor_start(flight.sv, flight.phases, z[xi], z, mode)


@jitable
def supervise_at(system, params, tables, flight, t, tol, z, mode_seen):  # type: ignore[no-untyped-def]
    """The supervisor at ``t`` (:func:`wallslide.supervisor.supervise`) on the state ``z`` and the contact mode
    it knows, ``mode_seen``; True if the phase changed."""
    xi = x_index(system)
    return supervise(flight.sv, t, tol, mode_seen, z[xi], z[xi + 1], z, flight.plan, flight.phases,
                     params.vehicle.g, tables.traj, flight.log, flight.info)


@jitable
def contact_switch(flight, k):  # type: ignore[no-untyped-def]
    """Digital mode, at sample ``k``: the contact mode the supervisor reads, the true one ``contact_delay``
    samples ago (the mode at sample 0 before then); with no delay, the true one."""
    if flight.contact_delay == 0:
        return int(flight.sv.mode)
    ring = flight.modes.shape[0]
    flight.modes[k % ring] = flight.sv.mode
    return int(flight.modes[max(k - flight.contact_delay, 0) % ring])


@jitable_inline
def flight_sample_command(system, params, tables, flight, t, zc, estimates):  # type: ignore[no-untyped-def]
    """Digital mode: the command of the phase in force at sample time ``t`` (the slide's segment and the
    believed mu0 in force at ``t``): ``(command, f_model, x_d, y_d, theta_ref)``."""
    mu0c = schedule_value(tables.mu0c_times, tables.mu0c_values, t)
    return phase_command(system, params, flight, t, zc, estimates, slide_row(flight.sv, t, flight.traj), mu0c)


@jitable
def clamp_output(system, params, flight, z_row):  # type: ignore[no-untyped-def]
    """An output sample between step ends: on the wall exactly in contact, never inside it in free flight."""
    xi = x_index(system)
    wall = wall_x(flight, params)
    if int(flight.sv.mode) == MODE_CONTACT:
        z_row[xi] = wall
        z_row[xi + 1] = 0.0
    elif z_row[xi] < wall:
        z_row[xi] = wall


@jitable
def flight_interval(flight, tables, t):  # type: ignore[no-untyped-def]
    """Continuous mode: the pieces held from ``t`` (right-continuous) to the next breakpoint: the slide's segment
    in force (its time counted from the phase's start), the wall's and the controller's mu0."""
    return Interval(slide_row(flight.sv, t, flight.traj), schedule_value(tables.mu0p_times, tables.mu0p_values, t),
                    schedule_value(tables.mu0c_times, tables.mu0c_values, t))


@jitable
def flight_outputs(system, params, flight, iv, t_out, z_out, k_from, k_to):  # type: ignore[no-untyped-def]
    """Continuous mode: the output samples ``k_from`` to ``k_to - 1`` just written from a step's polynomial, held
    on the wall in contact and out of it in free flight (:func:`clamp_output`), and their channels from the
    command of the phase in force there."""
    for k in range(k_from, k_to):
        row = z_out[k]
        clamp_output(system, params, flight, row)
        cmd, _, x_d, y_d, theta_ref = phase_command(system, params, flight, t_out[k], row, system.estimates_of(row),
                                                    iv.row, iv.mu0_model)
        write_channels(flight, k, row, cmd.u1, cmd.u2, x_d, y_d, theta_ref,
                       applied_thrust(system, params, row, cmd.u1, cmd.u2))
