"""Continuous mode: the closed loop integrated as one ODE, as the paper simulates it.

Why an implicit method. Near the projection bound the estimator equations are stiff (the
correction of eq. (10) grows like ``(s^2 - B^2)^5``; ``d Proj/ds`` reaches -1e4..-1e5 1/s), and while
the estimators adapt, the loop (theta, omega, mu2_hat) rings at 100-190 rad/s. An explicit method is
then limited by stability, not accuracy: fixed-step RK4 at 1 ms diverges on the ``piecewise``
scenario and adaptive DOPRI5 needs about 6,400 right-hand-side evaluations per simulated second.
With the paper's gains the estimate mu1_hat also swings between the bounds in bursts, and the
height error is sensitive to the timing of each swing, which calls for a high order.

The method is Radau IIA of order 5 (3 stages, L-stable, stiffly accurate), assembled from the parts
in :mod:`.radau`. Measured on the paper's scenarios (both gain presets, 20 initial states each) at
the default ``rtol = 6e-7, atol = 1e-9``: y within 3e-6 m of scipy's LSODA at rtol 1e-11
(``benchmarks/accuracy.py``). Events (a broken assumption) are located inside the step by bisection
on the collocation polynomial.

The integration restarts at every breakpoint (joins of the desired trajectory, switches of mu0),
where the right-hand side jumps. Each run's first time of each broken assumption is recorded at
the accepted steps; contact loss, a vanishing divisor, divergence or a solver failure stop the run
(its later samples stay NaN). The solver's limits (``max_steps``, ``newton_max_iterations``,
``max_step``, ``min_step``) are engine settings.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jitable, read_flag
from ..layout import (EV_DIVISOR, EV_INTERRUPTED, EV_MAX_STEPS, EV_NEWTON_FAILED, EV_STEP_COLLAPSED, EV_TILT,
                      EV_WALL_TIME, LOCATED, STOP_CHECK_INTERVAL, STOP_INTERRUPTED, STOP_NONE)
from ..layout import DIVISOR_SINGULAR, MODE_FREE, TERMINATING, THETA
from .hybrid import EVENTS_PER_SUBSTEP, flight_check, flight_interval
from .hooks import (detach, flight_outputs, guard_value, impact, release_if_pulled, settle_state, start_flight,
                    supervise_at)
from .loop_rates import closed_loop_derivative
from ..supervisor import next_supervisor_time
from .closed_loop import (borrowed_tables, breakpoint_tolerance, interval_at, next_breakpoint,
                          record_events, record_nonfinite, tables_size)
from .radau import (E1, E2, E3, EPS, MAX_FACTOR, MIN_FACTOR, collocation_polynomial, factor, first_tilt_excursion,
                    initial_guess, locate_crossing, lu_solve, make_workspace, newton, predict_factor, refresh_jacobian,
                    rms, workspace_buffers, write_dense_output)


@jitable
def locate_events(system, t, t_prev, h_prev, params, iv, z_old, Q, zs, events):  # type: ignore[no-untyped-def]
    """After an accepted step [t_prev, t]: a tilt excursion inside the step (extremes of theta on the
    collocation polynomial ``Q``), and the crossing time of each assumption first seen failing at ``t``."""
    if np.isnan(events[EV_TILT]):
        s_out = first_tilt_excursion(z_old[THETA], Q[THETA, 0], Q[THETA, 1], Q[THETA, 2])
        if s_out > 0.0:
            events[EV_TILT] = locate_crossing(system, EV_TILT, t_prev, h_prev, z_old, Q, s_out, params, iv, zs)
    for k in LOCATED:
        if events[k] == t:  # first seen at this step end: locate the crossing inside the step
            events[k] = locate_crossing(system, k, t_prev, h_prev, z_old, Q, 1.0, params, iv, zs)


@jitable
def polynomial_guard(system, params, flight, iv, t0, h, z0, Q, zs, aux_s, fs):  # type: ignore[no-untyped-def]
    """Continuous mode, after an accepted step [t0, t0 + h] whose end crossed the guard: the fraction ``s`` of the
    step (on its collocation polynomial ``Q``) where the guard reaches 0, by bisection to 1e-12 of the step, taken on
    the side where the guard still holds (the state there is left in ``zs``)."""
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        for i in range(z0.shape[0]):
            zs[i] = z0[i] + mid * (Q[i, 0] + mid * (Q[i, 1] + mid * Q[i, 2]))
        closed_loop_derivative(system, t0 + mid * h, zs, params, iv, fs, aux_s, flight)
        if guard_value(system, params, flight, zs, aux_s[0]) >= 0.0:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12:
            break
    for i in range(z0.shape[0]):
        zs[i] = z0[i] + lo * (Q[i, 0] + lo * (Q[i, 1] + lo * Q[i, 2]))
    closed_loop_derivative(system, t0 + lo * h, zs, params, iv, fs, aux_s, flight)  # aux_s: the thrust there
    return lo


@jitable
def stop_requested(t, steps, stop, events):  # type: ignore[no-untyped-def]
    """Every STOP_CHECK_INTERVAL steps (and at the first): the call's stop flag (:mod:`.stop`); if it is set,
    note the event (``interrupted`` or ``wall_time_exceeded``) at ``t`` and return True."""
    if steps % STOP_CHECK_INTERVAL != 1 and STOP_CHECK_INTERVAL > 1:
        return False
    code = read_flag(stop)
    if code == STOP_NONE:
        return False
    k = EV_INTERRUPTED if code == STOP_INTERRUPTED else EV_WALL_TIME
    if np.isnan(events[k]):
        events[k] = t
    return True


@jitable
def blank_after_stop(t, t_out, k_out, z_out, events):  # type: ignore[no-untyped-def]
    """The run ends at the first located terminating event: samples past it are not the model's."""
    t_stop = t
    for k in TERMINATING:
        if events[k] < t_stop:  # NaN compares False
            t_stop = events[k]
    j = k_out - 1
    while j >= 0 and t_out[j] > t_stop:
        for i in range(z_out.shape[1]):
            z_out[j, i] = np.nan
        j -= 1


@jitable
def integrate_run(system, params, tables, z0, t_out, t_final, settings, z_out, events, stats, flight):  # type: ignore[no-untyped-def]
    """Integrate one run of the continuous closed loop; fills ``z_out`` (T, n), ``events``, ``stats`` (a flight's
    channels and transitions too: ``flight``, :class:`.hybrid.Flight`; None for a slide).

    Owns the run's workspace buffers (:func:`~.radau.workspace_buffers`) and a copy of its tables
    (:func:`~.closed_loop.borrowed_tables`): they live until :func:`integrate` returns."""
    n = system.n_states()
    buffers = workspace_buffers(n)
    table_buffer = np.empty(tables_size(tables))
    integrate(system, params, borrowed_tables(tables, table_buffer, 0), z0, t_out, t_final, settings, z_out, events,
              stats, make_workspace(n, *buffers), (buffers, table_buffer), flight)


@jitable
def integrate(system, params, tables, z0, t_out, t_final, settings, z_out, events, stats, ws, owner, flight):  # type: ignore[no-untyped-def]
    """:func:`integrate_run` with the workspace ``ws`` (a :class:`~.radau.Workspace`; ``owner`` holds the
    buffers it is made of, passed so that they live until the integration ends).

    Mode by mode: the integration restarts at every breakpoint, and for a flight also at the supervisor's times
    (:func:`wallslide.supervisor.next_supervisor_time`) and at every located guard (:mod:`.hybrid`), where the
    reset is applied; a slide is the run that starts in contact and never leaves."""
    n = system.n_states()
    rtol = settings.rtol
    atol = settings.atol
    fixed = settings.fixed_step  # > 0: verification mode, constant steps and no error control
    max_iter = settings.newton_max_iterations
    newton_tol = max(10.0 * EPS / rtol, min(0.03, math.sqrt(rtol)))
    z, z_new, z_old, f0, f_new, zs, fs, scale, err, ze, aux, aux_s = (
        ws.z, ws.z_new, ws.z_old, ws.f0, ws.f_new, ws.zs, ws.fs, ws.scale, ws.err, ws.ze, ws.aux, ws.aux_s)
    Z, W, F, dW, Q, jac, lu_r, lu_c, piv_r, piv_c, f_r, f_c = (
        ws.Z, ws.W, ws.F, ws.dW, ws.Q, ws.jac, ws.lu_r, ws.lu_c, ws.piv_r, ws.piv_c, ws.f_r, ws.f_c)
    z[:] = z0
    n_out = t_out.shape[0]

    t = 0.0
    if flight is None:
        iv = interval_at(tables, t)
    else:
        start_flight(system, params, flight, z)
        supervise_at(system, params, tables, flight, t, 1e-12, z, flight.sv.mode)
        iv = flight_interval(flight, tables, t)
    closed_loop_derivative(system, t, z, params, iv, f0, aux, flight)
    stats.rhs_evaluations += 1
    k_out = 0
    while k_out < n_out and t_out[k_out] <= 0.0:
        z_out[k_out, :] = z
        k_out += 1
    if flight is None:
        if record_nonfinite(t, aux[2], events) or record_events(t, z, aux[0], aux[1], events):
            return
    else:
        flight_outputs(system, params, flight, iv, t_out, z_out, 0, k_out)
        if record_nonfinite(t, aux[2], events) or flight_check(t, z, aux[0], aux[1], flight, events):
            return

    h = fixed if fixed > 0.0 else settings.initial_step
    steps = 0
    stuck = 0
    while t < t_final:
        # a new interval between breakpoints: the right-hand side may have jumped at t;
        # the pieces in force just after t (breakpoints within the tolerance of t count as passed)
        t_b = next_breakpoint(tables, t, t_final)
        if flight is None:
            iv = interval_at(tables, t + breakpoint_tolerance(t))
        else:  # the supervisor acts at t; the pieces of its phase; a command that pulls off the wall detaches
            supervise_at(system, params, tables, flight, t, breakpoint_tolerance(t), z, flight.sv.mode)
            t_b = min(t_b, next_supervisor_time(flight.sv, t, flight.plan, flight.traj))
            iv = flight_interval(flight, tables, t + breakpoint_tolerance(t))
            closed_loop_derivative(system, t, z, params, iv, f0, aux, flight)
            release_if_pulled(system, params, flight, t, z, aux)
        closed_loop_derivative(system, t, z, params, iv, f0, aux, flight)
        stats.rhs_evaluations += 1
        refresh_jacobian(system, t, z, f0, params, iv, jac, zs, fs, aux_s, stats, flight)
        current_jac = True
        lu_h = -1.0  # step size of the current LU factors (none yet)
        have_poly = False  # collocation polynomial of the previous step in this interval
        t_prev = t
        h_prev = 1.0
        h_old = -1.0
        err_old = -1.0
        if t > 0.0 and fixed <= 0.0:
            h = max(min(h, 1e-3), settings.initial_step)
        while t < t_b:
            steps += 1
            if steps > settings.max_steps:
                events[EV_MAX_STEPS] = t
                return
            if stop_requested(t, steps, settings.stop, events):
                return
            h = fixed if fixed > 0.0 else min(h, settings.max_step)
            rejected = False
            accepted = False
            n_iter = 0
            rate = -1.0
            en = 0.0
            safety = 0.9
            t_new = t
            singular = False  # a stage of a failed attempt met the divisor at or below 0
            part = 0.0  # a part that returned a non-finite value at a stage of a failed attempt (PART_*)
            # try the step [t, t + h], smaller until its error estimate is accepted
            while not accepted:
                if h < settings.min_step:
                    # the step collapsed; at a singularity of the law it is the law's divisor that broke
                    singular = singular or aux[1] < DIVISOR_SINGULAR
                    if not record_nonfinite(t, part, events):  # a part's NaN is named, not blamed on the step
                        events[EV_DIVISOR if singular else EV_STEP_COLLAPSED] = t
                    blank_after_stop(t, t_out, k_out, z_out, events)
                    return
                t_new = t + h
                if t_new >= t_b - 1e-12 * max(1.0, abs(t_b)):
                    t_new = t_b
                h = t_new - t
                initial_guess(t, h, z, have_poly, t_prev, h_prev, z_old, Q, Z)
                for i in range(n):
                    scale[i] = atol + abs(z[i]) * rtol
                # Newton on the collocation system; with a stale Jacobian that fails, refresh it once
                converged = False
                while not converged:
                    if lu_h != h:
                        factor(jac, h, lu_r, piv_r, lu_c, piv_c)
                        lu_h = h
                    converged, n_iter, rate, hit, bad = newton(system, t, z, h, Z, W, F, dW, scale, newton_tol, max_iter,
                                                          lu_r, piv_r, lu_c, piv_c, params, iv, zs, aux_s, f_r, f_c,
                                                          flight)
                    stats.rhs_evaluations += 3 * n_iter
                    singular = singular or hit
                    if bad > 0.0:  # kept for the step, as `singular` is: the step collapses because of it
                        part = bad
                    if not converged:
                        if current_jac:
                            break
                        refresh_jacobian(system, t, z, f0, params, iv, jac, zs, fs, aux_s, stats, flight)
                        current_jac = True
                        lu_h = -1.0
                if not converged:
                    if fixed > 0.0:
                        if not record_nonfinite(t, part, events):
                            events[EV_NEWTON_FAILED] = t
                        return
                    h *= 0.5
                    stats.rejected_steps += 1
                    continue
                # error estimate (Hairer and Wanner, eq. IV.8.19), refined by one more right-hand side after
                # a rejection; written here rather than as a function: a call with this many arrays costs
                # about 10 % of a run
                for i in range(n):
                    z_new[i] = z[i] + Z[2, i]
                    ze[i] = (E1 * Z[0, i] + E2 * Z[1, i] + E3 * Z[2, i]) / h
                    err[i] = f0[i] + ze[i]
                lu_solve(lu_r, piv_r, err)
                for i in range(n):
                    scale[i] = atol + max(abs(z[i]), abs(z_new[i])) * rtol
                en = rms(err.reshape((1, n)), scale)
                if rejected and not (en <= 1.0):
                    for i in range(n):
                        zs[i] = z[i] + err[i]
                    closed_loop_derivative(system, t, zs, params, iv, fs, aux_s, flight)
                    stats.rhs_evaluations += 1
                    if aux_s[2] > 0.0:
                        part = aux_s[2]
                    for i in range(n):
                        err[i] = fs[i] + ze[i]
                    lu_solve(lu_r, piv_r, err)
                    en = rms(err.reshape((1, n)), scale)
                safety = 0.9 * (2 * max_iter + 1) / (2 * max_iter + n_iter)
                if not (en <= 1.0) and fixed <= 0.0:
                    stats.rejected_steps += 1
                    if en < math.inf:
                        h *= max(MIN_FACTOR, safety * predict_factor(h, h_old, en, err_old))
                    else:
                        h *= MIN_FACTOR
                    rejected = True
                else:
                    accepted = True
            # accepted step
            stats.accepted_steps += 1
            recompute_jac = n_iter > 2 and rate > 1e-3
            step_factor = min(MAX_FACTOR, safety * predict_factor(h, h_old, en, err_old))
            if not recompute_jac and step_factor < 1.2:
                step_factor = 1.0
            closed_loop_derivative(system, t_new, z_new, params, iv, f_new, aux, flight)
            stats.rhs_evaluations += 1
            collocation_polynomial(Z, Q)
            if flight is not None and guard_value(system, params, flight, z_new, aux[0]) < 0.0:
                # a guard crossed inside the step: the step ends there, the reset is applied, a new mode begins
                s_e = polynomial_guard(system, params, flight, iv, t, h, z, Q, zs, aux_s, fs)
                t_e = t + s_e * h
                k_from = k_out
                k_out = write_dense_output(t, h, t_e, z, Q, t_out, k_out, z_out)
                flight_outputs(system, params, flight, iv, t_out, z_out, k_from, k_out)
                for i in range(n):
                    z[i] = zs[i]
                t = t_e
                stuck = stuck + 1 if s_e * h <= 1e-15 * max(1.0, t) else 0  # events in a row at one instant
                if int(flight.sv.mode) == MODE_FREE:  # a cage resting on the wall is logged once, then kept on it
                    impact(system, params, tables, flight, t, z, aux_s[0], stuck >= EVENTS_PER_SUBSTEP, stuck == 0)
                else:
                    detach(system, params, flight, t, z)
                h = max(h, settings.initial_step)
                break
            k_from = k_out
            k_out = write_dense_output(t, h, t_new, z, Q, t_out, k_out, z_out)
            if flight is not None:
                flight_outputs(system, params, flight, iv, t_out, z_out, k_from, k_out)
            for i in range(n):
                z_old[i] = z[i]
                z[i] = z_new[i]
                f0[i] = f_new[i]
            if flight is not None:
                settle_state(system, params, flight, z)
            t_prev = t
            h_prev = h
            have_poly = True
            h_old = h
            err_old = en
            t = t_new
            if recompute_jac:
                refresh_jacobian(system, t, z, f0, params, iv, jac, zs, fs, aux_s, stats, flight)
                current_jac = True
                lu_h = -1.0
            else:
                current_jac = False
            h = fixed if fixed > 0.0 else h * step_factor
            if flight is None:
                stop = record_nonfinite(t, aux[2], events) or record_events(t, z, aux[0], aux[1], events)
                locate_events(system, t, t_prev, h_prev, params, iv, z_old, Q, zs, events)
            else:
                stop = record_nonfinite(t, aux[2], events) or flight_check(t, z, aux[0], aux[1], flight, events)
            if stop:
                blank_after_stop(t, t_out, k_out, z_out, events)
                return
