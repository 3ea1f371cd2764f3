"""The closed loop (plant + controller + estimators) as the kernels evaluate it, for any parts.

This module only composes the equation functions of the plant (:mod:`wallslide.dynamics`), the
controller's law, the friction laws and the projection (:mod:`wallslide.projection`); it holds no
equation of its own and knows no particular controller or friction law. Which ones run is decided
once, by the :class:`System` the kernel is compiled with (see :mod:`.kernels`): its fields are
functions, so numba specialises the code on them at compile time.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from .._jit import borrowed, jitable, jitable_inline
from ..controllers import Command, ModelView
from ..controllers.tilt_guard import guarded_torque
from ..dynamics import relative_velocity, sliding_dynamics
from ..layout import (DIVERGENCE_LIMIT, DIVISOR_SINGULAR, EV_CONTACT, EV_DIVERGED, EV_DIVISOR, EV_NONFINITE_CONTROLLER, EV_TILT,
                      N_PLANT, OMEGA, PART_ACTUATOR, PART_CONTROLLER, PART_MODEL_LAW, PART_NONE, PART_PLANT_LAW,
                      THETA, VY, Y)
from ..projection import projected_euler_step, smooth_projection
from ..trajectories import T_START, Reference, segment_reference
from .kinds import planar_torque, total

TILT_MAX = math.pi / 4  # Assumption 1


class System(NamedTuple):
    """What a kernel is specialised on (compile time): the functions of the closed loop's parts."""

    law: Any  #: the controller's law(t, state, estimates, ref, model, gains) -> Command
    estimates_of: Any  #: z -> the controller's estimates as a tuple
    estimate_flow: Any  #: (rates, estimates, projection, dz): writes the estimates' derivatives into dz
    estimate_step: Any  #: digital mode, (z, rates, dt, projection): updates the estimates in z
    plant_friction: Any  #: (z, params) -> (f, rates): the true wall's shape and its states' derivatives
    loop_friction: Any  #: (z, f_model, params) -> (f, rates): the same, sharing f_model when it is the truth
    friction_flow: Any  #: (rates, dz): writes the wall's states' derivatives into dz
    model_shape: Any  #: the controller's model of the wall's shape(v_rel, law) (a static law)
    n_plant: Any  #: () -> how many states the plant integrates: its four, the wall law's and the actuator's
    tilt: Any  #: (command, z, model, tilt record) -> command: the tilt saturation, or the identity
    actuate: Any  #: (z, u1, u2, params) -> (u1_applied, u2_applied, rates): the actuator (see .kernels)
    actuator_flow: Any  #: (rates, dz): writes the actuator's states' derivatives into dz
    rotor_forces: Any  #: (z, u1, u2, params) -> (f1, f2, saturated): the applied rotor forces (channels)
    n_states: Any  #: () -> the number of states: the plant's and the controller's estimates
    n_friction: Any  #: () -> how many states the wall's law has (stored after the plant's four)
    resting_rates: Any  #: () -> the estimates' rates off the wall (all zero): they rest in a flight's free phases
    flight_law: Any  #: a flight's free-flight controller's law (wallslide.controllers.free_flight), None for a slide
    # (n_plant and n_states are functions returning constants, so that loops over the states unroll)


class Params(NamedTuple):
    """One run's parameters (run time), as records read by field name (passed by reference)."""

    vehicle: Any  #: the true vehicle (m, J, r, g)
    friction: Any  #: the true wall's friction-law parameters
    model_vehicle: Any  #: the controller's vehicle model
    model_friction: Any  #: the controller's friction-law parameters
    gains: Any  #: the controller's parameters
    projection: Any  #: B, varsigma, epsilon, n (read only by projected controllers)
    same_friction: Any  #: True when the model's friction (law, parameters, r) is the true one
    tilt: Any  #: the tilt saturation's parameters (read only by kernels compiled with it)
    actuator: Any  #: the actuator's parameters: the true vehicle's record, which carries them


class Tables(NamedTuple):
    """One run's time tables: the desired trajectory's segments and both mu0 schedules."""

    traj: Any  #: segment table of the desired trajectory (S, SEGMENT_COLUMNS)
    mu0p_times: Any  #: the wall's mu0 schedule: switch times (+inf padded) and values
    mu0p_values: Any
    mu0c_times: Any  #: the controller's believed mu0 schedule
    mu0c_values: Any


@jitable
def tables_of(batch, i):  # type: ignore[no-untyped-def]
    """Run ``i``'s time tables in a :class:`~wallslide.engine.inputs.Batch`."""
    return Tables(batch.traj[i], batch.mu0p_times[i], batch.mu0p_values[i], batch.mu0c_times[i], batch.mu0c_values[i])


@jitable
def tables_size(tables):  # type: ignore[no-untyped-def]
    """Entries :func:`borrowed_tables` needs."""
    return (tables.traj.size + tables.mu0p_times.size + tables.mu0p_values.size + tables.mu0c_times.size
            + tables.mu0c_values.size)


@jitable
def borrowed_copy(buffer, start, a):  # type: ignore[no-untyped-def]
    """A copy of array ``a`` in ``buffer[start:]``, as a view numba does not reference-count."""
    flat = a.reshape(a.size)  # a loop, not ``out[:] = a``: numba compiles slice assignment slowly (seconds)
    for k in range(a.size):
        buffer[start + k] = flat[k]
    return borrowed(buffer, start, a.shape)


@jitable
def borrowed_tables(tables, buffer, start):  # type: ignore[no-untyped-def]
    """A copy of ``tables`` in ``buffer[start:]`` as views numba does not reference-count
    (:func:`wallslide._jit.borrowed`), for loops that look up the interval at every sample; the
    caller keeps ``buffer`` alive while they are used."""
    k = start
    traj = borrowed_copy(buffer, k, tables.traj)
    k += tables.traj.size
    mu0p_times = borrowed_copy(buffer, k, tables.mu0p_times)
    k += tables.mu0p_times.size
    mu0p_values = borrowed_copy(buffer, k, tables.mu0p_values)
    k += tables.mu0p_values.size
    mu0c_times = borrowed_copy(buffer, k, tables.mu0c_times)
    k += tables.mu0c_times.size
    return Tables(traj, mu0p_times, mu0p_values, mu0c_times, borrowed_copy(buffer, k, tables.mu0c_values))


@jitable
def with_run(fn, system, batch, i, *args):  # type: ignore[no-untyped-def]
    """``fn(system, params, tables, *args)`` for run ``i`` of a batch: the one place a run's records
    are taken out of the batch (numba passes them on by reference but cannot return them)."""
    params = Params(batch.vehicle[i], batch.friction[i], batch.model_vehicle[i], batch.model_friction[i],
                    batch.gains[i], batch.projection[i], batch.same_friction[i], batch.tilt[i], batch.vehicle[i])
    return fn(system, params, tables_of(batch, i), *args)


class Interval(NamedTuple):
    """What stays constant between two breakpoints: the trajectory segment and both mu0 values."""

    row: Any
    mu0_plant: Any
    mu0_model: Any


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


@jitable_inline
def interval_at(tables, t):  # type: ignore[no-untyped-def]
    """The :class:`Interval` in force at time ``t``."""
    return Interval(tables.traj[segment_index(tables.traj, t)],
                    schedule_value(tables.mu0p_times, tables.mu0p_values, t),
                    schedule_value(tables.mu0c_times, tables.mu0c_values, t))


@jitable
def breakpoint_tolerance(t):  # type: ignore[no-untyped-def]
    """Breakpoints closer than this to each other count as one (e.g. 0.1 + 0.2 and 0.3)."""
    return 1e-9 * max(1.0, abs(t))


@jitable
def next_breakpoint(tables, t, t_final):  # type: ignore[no-untyped-def]
    """First time after ``t`` (by more than the breakpoint tolerance) at which the right-hand side
    jumps, or ``t_final``."""
    after = t + breakpoint_tolerance(t)
    nxt = t_final
    traj = tables.traj
    for j in range(1, traj.shape[0]):
        if after < traj[j, T_START] < nxt:
            nxt = traj[j, T_START]
    for j in range(tables.mu0p_times.shape[0]):
        if after < tables.mu0p_times[j] < nxt:
            nxt = tables.mu0p_times[j]
    for j in range(tables.mu0c_times.shape[0]):
        if after < tables.mu0c_times[j] < nxt:
            nxt = tables.mu0c_times[j]
    return nxt


# --- estimates: how their rates enter the state -------------------------------------------------------
# A kernel's System carries, per controller, ``estimates_of(z)`` (the estimates as a tuple),
# ``estimate_flow(rates, estimates, projection, dz)`` and ``estimate_step(z, rates, dt, projection)``,
# written out estimate by estimate by the kernel generator (see .kernels) from these single-estimate
# rules, so that no tuple is indexed at run time.
@jitable
def projected_rate(rate, estimate, projection):  # type: ignore[no-untyped-def]
    """``mu_hat' = Proj(x, mu_hat)``, eqs. (12)-(13)."""
    return smooth_projection(rate, estimate, projection.B, projection.varsigma, projection.epsilon, projection.n)


@jitable
def plain_rate(rate, estimate, projection):  # type: ignore[no-untyped-def]
    """Unprojected estimates: the derivative is the law's rate."""
    return rate


@jitable
def projected_update(estimate, rate, dt, projection):  # type: ignore[no-untyped-def]
    """Digital mode: :func:`~wallslide.projection.projected_euler_step` (implicit in the projection,
    stays inside B + varsigma at any sampling period)."""
    return projected_euler_step(estimate, rate, dt, projection.B, projection.varsigma, projection.epsilon,
                                projection.n)


@jitable
def plain_update(estimate, rate, dt, projection):  # type: ignore[no-untyped-def]
    """Digital mode, unprojected estimates: explicit Euler with the law held over the period."""
    return estimate + dt * rate


@jitable
def plant_state(z):  # type: ignore[no-untyped-def]
    """The plant's states ``(y, vy, theta, omega)`` as a tuple (what laws receive as ``state``)."""
    return (z[Y], z[VY], z[THETA], z[OMEGA])


# --- the tilt saturation: a kernel is compiled with one of these two as System.tilt ------------------------
@jitable
def unguarded(cmd, z, model, tilt):  # type: ignore[no-untyped-def]
    """No tilt saturation: the law's command as it is (the paper's)."""
    return cmd


@jitable
def tilt_guarded(cmd, z, model, tilt):  # type: ignore[no-untyped-def]
    """The law's command with its torque through :func:`~wallslide.controllers.tilt_guard.guarded_torque`."""
    u2 = guarded_torque(cmd.u1, cmd.u2, z[THETA], z[OMEGA], model.J, model.r, tilt.theta_min, tilt.theta_max,
                        tilt.rate, tilt.mu_bound)
    return Command(cmd.u1, u2, cmd.divisor, cmd.estimate_rates)


# --- the loop ------------------------------------------------------------------------------------------
@jitable_inline
def control(system, t, z, estimates, params, iv):  # type: ignore[no-untyped-def]
    """The controller at time ``t``: ``(command, f_model)``, the latter the friction shape as the
    controller models it (shared with the plant when the model's friction is the true one).

    Inlined by numba into its callers: as a call, returning the command costs a quarter of a
    right-hand side."""
    y_d, v_d, a_d, theta_d = segment_reference(t, iv.row)
    return command_at(system, t, z, estimates, Reference(y_d, v_d, a_d, theta_d), params, iv.mu0_model)


@jitable_inline
def command_at(system, t, z, estimates, ref, params, mu0_model):  # type: ignore[no-untyped-def]
    """:func:`control` for a given reference ``ref`` and believed ``mu0_model``: the controller's model
    at the state (its friction shape at its own v_rel), the law, the tilt saturation. What the generated
    firmware runs (:mod:`wallslide.codegen` translates this function and the ones it calls)."""
    mv = params.model_vehicle
    f = system.model_shape(relative_velocity(z[VY], z[OMEGA], mv.r), params.model_friction)
    model = ModelView(mv.m, mv.J, mv.r, mv.g, mu0_model, f)
    cmd = system.law(t, plant_state(z), estimates, ref, model, params.gains)
    return system.tilt(cmd, z, model, params.tilt), f


@jitable
def plant_derivative(z, u1, u2, mu0_plant, f_plant, vehicle, dz):  # type: ignore[no-untyped-def]
    """Eq. (1) with the true vehicle, mu = mu0 f; writes dz[Y:OMEGA+1]."""
    mu = mu0_plant * f_plant
    dy, dvy, dth, dom = sliding_dynamics(z[VY], z[THETA], z[OMEGA], u1, planar_torque(u2), mu, vehicle.m, vehicle.J,
                                         vehicle.r, vehicle.g)
    dz[Y] = dy
    dz[VY] = dvy
    dz[THETA] = dth
    dz[OMEGA] = dom


@jitable
def finite(x):  # type: ignore[no-untyped-def]
    """``x`` is neither NaN nor infinite."""
    return abs(x) < math.inf


@jitable
def state_is_finite(z, start, stop):  # type: ignore[no-untyped-def]
    """``z[start:stop]`` holds no NaN or infinity."""
    for k in range(start, stop):
        if not abs(z[k]) < math.inf:
            return False
    return True


@jitable
def nonfinite_part(system, z, f_model, cmd, u1, u2, f_plant, dz, params):  # type: ignore[no-untyped-def]
    """Which part turned the finite state ``z`` into the non-finite derivative ``dz`` (the rare path
    of :func:`.loop_rates.closed_loop_derivative`): a PART_* code of :mod:`wallslide.layout`, PART_NONE when the
    state itself is not finite (divergence, not a part's doing) or nothing is. Parts are asked in
    the order values flow: the model's friction, the controller (its command; its estimate rates are
    the last entries of ``dz``), the actuator, the wall's law. A wall law that is also the model's
    (``params.same_friction``) is named as the wall's."""
    if not state_is_finite(z, 0, z.shape[0]):
        return PART_NONE
    if not finite(f_model):
        return PART_PLANT_LAW if params.same_friction else PART_MODEL_LAW
    if not finite(cmd.u1 + total(cmd.u2) + cmd.divisor):  # but at its divisor's zero the law is singular by design
        return PART_NONE if finite(cmd.divisor) and cmd.divisor < DIVISOR_SINGULAR else PART_CONTROLLER
    if not finite(u1 + total(u2)):
        return PART_ACTUATOR
    if not finite(f_plant):
        return PART_PLANT_LAW
    n_fric = N_PLANT + system.n_friction()
    for k in range(N_PLANT, system.n_states()):
        if not finite(dz[k]):
            if k < n_fric:
                return PART_PLANT_LAW
            if k < system.n_plant():
                return PART_ACTUATOR
            return PART_CONTROLLER
    return PART_NONE


@jitable
def command_part(zc, cmd, f_model, u1, params):  # type: ignore[no-untyped-def]
    """Digital mode, at a sample: the PART_* code of the part whose output is not finite although what it
    read, ``zc``, is (the model's friction ``f_model``, the controller's command, the actuator's thrust
    ``u1``); 0 when all are finite (one sum checked) or ``zc`` is not."""
    if finite(cmd.u1 + total(cmd.u2) + cmd.divisor + f_model + u1) or not state_is_finite(zc, 0, zc.shape[0]):
        return PART_NONE
    if not finite(f_model):
        return PART_PLANT_LAW if params.same_friction else PART_MODEL_LAW
    if not finite(cmd.u1 + total(cmd.u2) + cmd.divisor):
        return PART_NONE if finite(cmd.divisor) and cmd.divisor < DIVISOR_SINGULAR else PART_CONTROLLER
    return PART_ACTUATOR


@jitable
def plant_part(system, z, a1, a2, f, dz):  # type: ignore[no-untyped-def]
    """Digital mode, at a stage of the plant's RK4: the PART_* code of the part whose output is not finite
    although the plant's states in ``z`` are (the actuator's forces ``a1``, ``a2`` or its states' rates,
    the wall's friction ``f`` or its states' rates, in ``dz``); 0 if none is."""
    if not state_is_finite(z, 0, system.n_plant()):
        return PART_NONE
    if not finite(a1 + total(a2)):
        return PART_ACTUATOR
    if not finite(f):
        return PART_PLANT_LAW
    for k in range(N_PLANT, system.n_plant()):
        if not finite(dz[k]):
            return PART_PLANT_LAW if k < N_PLANT + system.n_friction() else PART_ACTUATOR
    return PART_NONE


@jitable
def record_nonfinite(t, part, events):  # type: ignore[no-untyped-def]
    """Note a part's non-finite output (``part``, a PART_* code; 0: none) at ``t``; True if there was one
    (the run stops: status ``<part>_nonfinite``)."""
    if part == PART_NONE:
        return False
    k = EV_NONFINITE_CONTROLLER - PART_CONTROLLER + int(part)
    if np.isnan(events[k]):
        events[k] = t
    return True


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
    if not (divisor > 0.0):
        if np.isnan(events[EV_DIVISOR]):
            events[EV_DIVISOR] = t
        stop = True
    return stop


@jitable
def event_margin(system, k, t, z, params, iv):  # type: ignore[no-untyped-def]
    """Signed margin of assumption ``k`` at (t, z): positive while it holds (for locating crossings)."""
    if k == EV_TILT:
        return min(z[THETA], TILT_MAX - z[THETA])
    cmd, _ = control(system, t, z, system.estimates_of(z), params, iv)
    if k == EV_CONTACT:
        u1, _, _ = system.actuate(z, cmd.u1, cmd.u2, params)
        return u1 * np.sin(z[THETA])
    return cmd.divisor


@jitable
def run_channels(system, params, tables, t, states, measured, out):  # type: ignore[no-untyped-def]
    """:func:`output_channels` of every finite sample of one run (``states`` (T, n), ``out`` (T, 10)).

    With sensors, ``measured`` (T, 4) is what the controller read of the plant states (the command is
    computed from it, the plant's quantities from the true states); empty without them."""
    sensed = measured.shape[0] > 0
    for k in range(states.shape[0]):
        if np.isfinite(states[k, 0]):
            z = states[k]
            zc = z.copy() if sensed else z
            if sensed:
                for c in range(measured.shape[1]):
                    zc[c] = measured[k, c]
            output_channels(system, params, tables, t[k], z, zc, sensed, out[k])


@jitable
def output_channels(system, params, tables, t, z, zc, sensed, out):  # type: ignore[no-untyped-def]
    """The derived channels at one output sample: u1, u2 (commanded), divisor, v_rel, N, friction
    force, mu, f1, f2 (the applied rotor forces) and rotor_saturated (1 when the command was cut).

    Evaluated with the pieces in force at ``t`` (right-continuous), as the engine integrated them;
    the command from what the controller read, ``zc`` (``z`` itself unless ``sensed``). N and the
    friction force are those of the applied thrust.
    """
    iv = interval_at(tables, t)
    cmd, f_model = control(system, t, zc, system.estimates_of(z), params, iv)
    u1, _, _ = system.actuate(z, cmd.u1, cmd.u2, params)
    if sensed:  # the model's friction was evaluated at the measured state: not the wall's
        f_plant, _ = system.plant_friction(z, params)
    else:
        f_plant, _ = system.loop_friction(z, f_model, params)
    mu = iv.mu0_plant * f_plant
    s = np.sin(z[THETA])
    out[0] = cmd.u1
    out[1] = cmd.u2
    out[2] = cmd.divisor
    out[3] = relative_velocity(z[VY], z[OMEGA], params.vehicle.r)
    out[4] = u1 * s
    out[5] = -mu * u1 * s
    out[6] = mu
    f1, f2, saturated = system.rotor_forces(z, cmd.u1, cmd.u2, params)
    out[7] = f1
    out[8] = f2
    out[9] = saturated
