"""Digital mode: controller and estimators sampled at a fixed rate, commands held between samples.

At each sample ``t_k = k T`` the controller reads the state and computes u1, u2 and its estimate
rates; a projected controller's estimates are updated with
:func:`wallslide.projection.projected_euler_step` (implicit in the projection, so they stay inside
``B + varsigma`` and are stable at 1 kHz, where explicit Euler of (14)-(15) with (10) diverges),
other estimates by explicit Euler of the held rates. The plant, eq. (1) with u1 and u2 held
(zero-order hold), is integrated between samples by classic RK4 on sub-steps no longer than
``engine.plant_substep`` (the plant alone is only mildly stiff, about 1e2 1/s), restarting at
switches of mu0.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import borrowed, jitable, jitable_inline, read_flag
from ..layout import (EV_INTERRUPTED, EV_WALL_TIME, MODE_CONTACT, MODE_FREE, N_PLANT, PART_CONTROLLER, PART_NONE,
                      STOP_CHECK_INTERVAL, STOP_INTERRUPTED, STOP_NONE)
from ..sensors import read
from ..trajectories import Reference, segment_reference
from .hybrid import EVENTS_PER_SUBSTEP, GAP_TOLERANCE, applied_thrust, flight_check
from .hooks import (contact_switch, detach, detach_if_pulled, flight_sample_command, guard_value, impact,
                    rigid_body_rates, sample_channels, settle_state, start_flight, supervise_at)
from .kinds import total
from ..supervisor import illinois, is_wall_phase, narrow
from .closed_loop import (borrowed_copy, borrowed_tables, command_at, command_part, control, interval_at,
                          plant_part, record_events, record_nonfinite, schedule_value,
                          state_is_finite, tables_size)


@jitable
def _next_switch(times, t, t_end):  # type: ignore[no-untyped-def]
    nxt = t_end
    for j in range(times.shape[0]):
        if t < times[j] < nxt:
            nxt = times[j]
    return nxt


@jitable_inline
def plant_rates(system, z, u1, u2, mu0p, params, dz, flight):  # type: ignore[no-untyped-def]
    """The plant's derivatives (eq. (1), the wall law's states and the actuator's; a flight's in the mode in
    force, :func:`.hooks.rigid_body_rates`) with the commands ``u1``, ``u2`` held, into ``dz``. Returns the sum of
    the parts' forces: with :func:`stage_total` of ``dz`` (their states' rates), not finite when one of them
    is not (see :func:`nonfinite_stage`)."""
    a1, a2, actuator_rates = system.actuate(z, u1, u2, params)
    system.actuator_flow(actuator_rates, dz)
    return a1 + total(a2) + rigid_body_rates(system, z, a1, a2, mu0p, params, flight, dz)


@jitable
def stage_total(dz, n):  # type: ignore[no-untyped-def]
    """``sum(dz[:n])``: not finite when an entry is not (a loop kept out of the inlined :func:`plant_rates`)."""
    total = 0.0
    for i in range(n):
        total += dz[i]
    return total


@jitable
def nonfinite_stage(system, z, u1, u2, params, dz):  # type: ignore[no-untyped-def]
    """The PART_* code of the part that made an RK4 stage at ``z`` non-finite (its rates in ``dz``): the
    parts evaluated again there (a rare path), see :func:`~.closed_loop.plant_part`."""
    a1, a2, _ = system.actuate(z, u1, u2, params)
    f, _ = system.plant_friction(z, params)
    return plant_part(system, z, a1, a2, f, dz)


@jitable_inline
def rk4_step(system, z, u1, u2, mu0p, params, dt, k1, k2, k3, k4, tmp, flight):  # type: ignore[no-untyped-def]
    """One classic RK4 step of length ``dt`` (s) of the plant (its states in z; a flight's in the mode in force)
    with the inputs held. Returns the PART_* code of the first part that returned a non-finite value (0: none;
    it stops at that stage, z left at the start of the step). Inlined into the hot loops (its many array
    arguments cost more to pass than the step's arithmetic); :func:`rk4_hold` for the others."""
    n = system.n_plant()
    if not abs(plant_rates(system, z, u1, u2, mu0p, params, k1, flight) + stage_total(k1, n)) < math.inf:
        part = nonfinite_stage(system, z, u1, u2, params, k1)
        if part != PART_NONE:
            return part
    for i in range(n):
        tmp[i] = z[i] + 0.5 * dt * k1[i]
    if not abs(plant_rates(system, tmp, u1, u2, mu0p, params, k2, flight) + stage_total(k2, n)) < math.inf:
        part = nonfinite_stage(system, tmp, u1, u2, params, k2)
        if part != PART_NONE:
            return part
    for i in range(n):
        tmp[i] = z[i] + 0.5 * dt * k2[i]
    if not abs(plant_rates(system, tmp, u1, u2, mu0p, params, k3, flight) + stage_total(k3, n)) < math.inf:
        part = nonfinite_stage(system, tmp, u1, u2, params, k3)
        if part != PART_NONE:
            return part
    for i in range(n):
        tmp[i] = z[i] + dt * k3[i]
    if not abs(plant_rates(system, tmp, u1, u2, mu0p, params, k4, flight) + stage_total(k4, n)) < math.inf:
        part = nonfinite_stage(system, tmp, u1, u2, params, k4)
        if part != PART_NONE:
            return part
    for i in range(n):
        z[i] += dt * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) / 6.0
    return PART_NONE


@jitable
def rk4_hold(system, z, u1, u2, mu0p, params, dt, n_sub, k1, k2, k3, k4, tmp, flight):  # type: ignore[no-untyped-def]
    """``n_sub`` steps of :func:`rk4_step` (a call, for the paths that are not hot: an event's location).
    Returns the PART_* code of the first part that returned a non-finite value (0: none)."""
    for _ in range(n_sub):
        part = rk4_step(system, z, u1, u2, mu0p, params, dt, k1, k2, k3, k4, tmp, flight)
        if part != PART_NONE:
            return part
    return PART_NONE


@jitable_inline
def hold_plant(system, params, tables, z, u1, u2, t, t_next, plant_substep, k1, k2, k3, k4, tmp):  # type: ignore[no-untyped-def]
    """The plant (its states in ``z``, updated in place) from ``t`` to ``t_next`` (s) with ``u1`` (N) and
    ``u2`` (N m) held: RK4 on equal sub-steps of at most ``plant_substep`` (s), restarting at switches of
    the wall's mu0. ``k1`` ... ``tmp`` are work arrays of ``system.n_plant()`` entries. Returns the number of
    sub-steps and the PART_* code of a part that returned a non-finite value (0: none)."""
    n_total = 0
    a = t
    while a < t_next:
        b = _next_switch(tables.mu0p_times, a, t_next)
        mu0p = schedule_value(tables.mu0p_times, tables.mu0p_values, a)
        n_sub = max(1, int(math.ceil((b - a) / plant_substep - 1e-9)))
        for _ in range(n_sub):
            part = rk4_step(system, z, u1, u2, mu0p, params, (b - a) / n_sub, k1, k2, k3, k4, tmp, None)
            n_total += 1
            if part != PART_NONE:
                return n_total, part
        a = b
    return n_total, PART_NONE


@jitable_inline
def hybrid_hold(system, params, tables, flight, z, u1, u2, t, t_next, plant_substep, k1, k2, k3, k4, tmp, zt):  # type: ignore[no-untyped-def]
    """Digital mode's plant of a flight (:mod:`.hybrid`) from ``t`` to ``t_next`` (s) with ``u1``, ``u2`` held:
    RK4 on equal sub-steps of at most ``plant_substep`` (s), restarting at switches of the wall's mu0, as
    :func:`hold_plant`, each cut where a guard is crossed (Illinois on the step length), the reset applied and the
    rest of the sub-step flown in the new mode. Returns the number of RK4 steps and the PART_* code of a part that
    returned a non-finite value (0: none). Inlined into its two callers: its arguments cost more to pass than
    a sample's arithmetic."""
    n = system.n_plant()
    n_steps = 0
    a_seg = t
    while a_seg < t_next:  # restarting at switches of the wall's mu0, as hold_plant does
        b_seg = _next_switch(tables.mu0p_times, a_seg, t_next)
        mu0p = schedule_value(tables.mu0p_times, tables.mu0p_values, a_seg)
        n_sub = max(1, int(math.ceil((b_seg - a_seg) / plant_substep - 1e-9)))
        h_sub = (b_seg - a_seg) / n_sub
        for j in range(n_sub):
            ts = a_seg + j * h_sub
            rem = h_sub
            events = 0
            while rem > 0.0:
                t_here = ts + (h_sub - rem)
                for i in range(n):
                    zt[i] = z[i]
                part = rk4_step(system, zt, u1, u2, mu0p, params, rem, k1, k2, k3, k4, tmp, flight)
                n_steps += 1
                if part != 0:
                    return n_steps, part
                fb = guard_value(system, params, flight, zt, applied_thrust(system, params, zt, u1, u2))
                if fb >= 0.0 or (events >= EVENTS_PER_SUBSTEP and int(flight.sv.mode) == MODE_CONTACT):
                    for i in range(n):
                        z[i] = zt[i]
                    settle_state(system, params, flight, z)
                    rem = 0.0
                    continue
                # the guard crosses 0 inside: locate it (g(a) >= 0 > g(b))
                a, b = 0.0, rem
                fa = max(0.0, guard_value(system, params, flight, z, applied_thrust(system, params, z, u1, u2)))
                side = 0
                for _ in range(100):
                    c = illinois(fa, fb, a, b)
                    for i in range(n):
                        zt[i] = z[i]
                    rk4_hold(system, zt, u1, u2, mu0p, params, c, 1, k1, k2, k3, k4, tmp, flight)
                    fc = guard_value(system, params, flight, zt, applied_thrust(system, params, zt, u1, u2))
                    a, fa, b, fb, side = narrow(a, fa, b, fb, c, fc, side)
                    if fa < GAP_TOLERANCE or b - a < 1e-15:
                        break
                if a > 0.0:
                    rk4_hold(system, z, u1, u2, mu0p, params, a, 1, k1, k2, k3, k4, tmp, flight)
                    n_steps += 1
                rem -= a
                events += 1
                if int(flight.sv.mode) == MODE_FREE:
                    impact(system, params, tables, flight, t_here + a, z, applied_thrust(system, params, z, u1, u2),
                           events >= EVENTS_PER_SUBSTEP, True)
                else:
                    detach(system, params, flight, t_here + a, z)
        a_seg = b_seg
    return n_steps, 0


@jitable
def rk4_scratch(z, n):  # type: ignore[no-untyped-def]
    """The four stage derivatives and the stage state of :func:`rk4_hold`, for the ``n`` plant states of ``z``."""
    tmp = np.empty(n)
    tmp[:] = z[:n]
    return np.empty(n), np.empty(n), np.empty(n), np.empty(n), tmp


@jitable
def hold_sample(system, params, tables, z, u1, u2, k, settings, flight):  # type: ignore[no-untyped-def]
    """One sample period of digital mode from outside the engine (the Gym environment): the plant's
    states in ``z`` from ``t_k = k / rate`` to ``t_(k+1)`` with ``u1``, ``u2`` held, exactly as
    :func:`sample_run` holds a command (a flight's, ``flight`` not None, by :func:`hybrid_hold`, its
    impacts and detachments located and logged). Returns the number of RK4 sub-steps."""
    n = system.n_plant()
    k1, k2, k3, k4, tmp = rk4_scratch(z, n)
    rate = settings.rate
    if flight is None:
        n_sub, _ = hold_plant(system, params, tables, z, u1, u2, k / rate, (k + 1) / rate, settings.plant_substep,
                              k1, k2, k3, k4, tmp)
        return n_sub
    zt = tmp.copy()
    detach_if_pulled(system, params, flight, k / rate, z, u1, u2)
    n_sub, _ = hybrid_hold(system, params, tables, flight, z, u1, u2, k / rate, (k + 1) / rate, settings.plant_substep,
                           k1, k2, k3, k4, tmp, zt)
    return n_sub


@jitable
def control_sample(system, params, tables, z, k, settings, out, flight):  # type: ignore[no-untyped-def]
    """One controller sample of digital mode from outside the engine (the MuJoCo cross-check): at
    ``t_k = k / rate`` the command for the plant and estimate states in ``z``, written into ``out``
    as ``(u1, u2, divisor)`` (N, N m, -), then the estimates in ``z`` updated over the sample period,
    exactly as :func:`sample_run` does before it holds the command.

    A flight's (``flight`` not None; ``z`` its state vector, ``flight.sv.mode`` the contact mode as the caller
    knows it): at k = 0 the flight starts (:func:`.hybrid.start_flight`); the supervisor acts, the controller of
    its phase commands, ``out[3:6] = (x_d, y_d, theta_ref)`` (m, m, rad), and the estimates adapt in wall
    phases only."""
    t = k / settings.rate
    if flight is None:
        iv = interval_at(tables, t)
        y_d, v_d, a_d, theta_d = segment_reference(t, iv.row)
        sample_step(system, params, t, z, Reference(y_d, v_d, a_d, theta_d), iv.mu0_model, 1.0 / settings.rate, out)
        return
    if k == 0:
        start_flight(system, params, flight, z)
    supervise_at(system, params, tables, flight, t, 1e-9 / settings.rate, z, flight.sv.mode)
    cmd, _, x_d, y_d, theta_ref = flight_sample_command(system, params, tables, flight, t, z, system.estimates_of(z))
    out[0] = cmd.u1
    out[1] = cmd.u2
    out[2] = cmd.divisor
    out[3] = x_d
    out[4] = y_d
    out[5] = theta_ref
    if is_wall_phase(flight.sv):
        system.estimate_step(z, cmd.estimate_rates, 1.0 / settings.rate, params.projection)


@jitable
def sample_step(system, params, t, z, ref, mu0_model, dt, out):  # type: ignore[no-untyped-def]
    """One controller sample at ``t`` (s) for the reference ``ref`` and the believed ``mu0_model``: the
    command into ``out`` as ``(u1, u2, divisor)`` (N, N m, -), then the estimates in ``z`` updated over
    the period ``dt`` (s), as :func:`sample_loop` does at every sample. This is the step the generated
    C performs (:mod:`wallslide.codegen` translates it, with everything it calls)."""
    cmd, _ = command_at(system, t, z, system.estimates_of(z), ref, params, mu0_model)
    out[0] = cmd.u1
    out[1] = cmd.u2
    out[2] = cmd.divisor
    system.estimate_step(z, cmd.estimate_rates, dt, params.projection)


@jitable
def sample_run(system, params, tables, z0, settings, noise, delay, step, z_out, m_out, events,  # type: ignore[no-untyped-def]
               stats, sums, flight):
    """Simulate ``settings.n_samples`` sample periods of one run; output every ``settings.stride``
    samples into ``z_out``.

    ``sums`` (rows of ``z_out``, 2 + estimates) accumulates, over the samples of each output interval
    that take a step (row j: samples j stride ... (j + 1) stride - 1), their count, the sum of omega^2
    (rad^2/s^2, the true state the sample starts from) and of each estimate's squared rate over the
    sample, ((mu_hat_(k+1) - mu_hat_k) rate)^2 (1/s^2, after the projection): the oscillation measures
    of :mod:`wallslide.sampling` at the controller's rate, whatever the output interval.

    With sensors (:mod:`wallslide.sensors`; ``noise`` (n_samples + 1, 4), empty when off) the
    controller reads channel c of the plant at sample k as ``Q_c(x_c[k - delay[c]] + noise[k, c])``
    (the state at sample 0 before ``delay[c]`` samples have passed; ``Q_c`` rounds to a multiple of
    ``step[c]``, none if 0) and its own estimates as they are; what it read goes to ``m_out``. Without
    them it reads the true states. The plant, the estimates' update and the checks are the same.

    A flight (``flight``, :class:`.hybrid.Flight`; None for a slide) runs the same loop: at every sample the
    supervisor acts first, the controller of its phase reads the measurements, its channels are written beside
    the states, and the plant is held by :func:`hybrid_hold`, which locates impacts and detachments inside its
    sub-steps. The estimates adapt only in the wall phases."""
    n = z0.shape[0]
    n_plant = system.n_plant()
    depth = 1
    for c in range(N_PLANT):
        depth = max(depth, delay[c] + 1)
    # the run's work arrays and a copy of its tables, as views of one buffer that numba does not
    # reference-count (a third of digital mode's time went to counting them at every sample)
    buffer = np.empty(2 * n + 6 * n_plant + depth * N_PLANT + events.shape[0] + (n - n_plant) + tables_size(tables))
    z = borrowed_copy(buffer, 0, z0)
    zc = borrowed_copy(buffer, n, z0)
    scratch = borrowed(buffer, 2 * n, (6, n_plant))
    for r in range(6):
        for c in range(n_plant):
            scratch[r, c] = z0[c]
    k = 2 * n + 6 * n_plant
    hist = borrowed(buffer, k, (depth, N_PLANT))
    k += depth * N_PLANT
    k_events = k
    ev = borrowed_copy(buffer, k_events, events)
    k += events.shape[0]
    before = borrowed(buffer, k, (n - n_plant,))
    k += n - n_plant
    sample_loop(system, params, borrowed_tables(tables, buffer, k), settings, noise, delay, step, z_out, m_out, ev,
                stats, z, zc if noise.shape[0] > 0 else z, scratch, hist, sums, before, buffer, flight)
    for c in range(events.shape[0]):  # read from the buffer itself, not a view: numba may free it after its last use
        events[c] = buffer[k_events + c]


@jitable
def sample_loop(system, params, tables, settings, noise, delay, step, z_out, m_out, events, stats, z, zc,  # type: ignore[no-untyped-def]
                scratch, hist, sums, before, owner, flight):
    """The samples of :func:`sample_run`, on its work arrays (``before``: the estimates before a step;
    ``owner`` is the buffer they are views of, passed so that it lives until the loop ends)."""
    rate = settings.rate
    dt_s = 1.0 / rate
    stride = settings.stride
    n_samples = settings.n_samples
    sensed = noise.shape[0] > 0  # else zc is z: the controller reads the true state
    k1, k2, k3, k4, tmp, zt = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4], scratch[5]
    depth = hist.shape[0]
    first = system.n_plant()  # the estimates are z[first:]
    n = z.shape[0]
    n_plant = system.n_plant()
    if flight is not None:
        start_flight(system, params, flight, z)
        for c in range(n):
            zc[c] = z[c]
    row, place = 0, 0  # the output row of sample k (k // stride) and k's place in it (k % stride), counted
    for k in range(n_samples + 1):
        t = k / rate
        if k % STOP_CHECK_INTERVAL == 0:  # the call's stop flag (.stop), every few thousand samples
            code = read_flag(settings.stop)
            if code != STOP_NONE:
                events[EV_INTERRUPTED if code == STOP_INTERRUPTED else EV_WALL_TIME] = t
                return
        if sensed:
            for c in range(N_PLANT):
                hist[k % depth, c] = z[c]
            for c in range(N_PLANT):
                zc[c] = read(hist[max(k - delay[c], 0) % depth, c], noise[k, c], step[c])
            for c in range(N_PLANT, z.shape[0]):
                zc[c] = z[c]
        if flight is None:
            cmd, f_model = control(system, t, zc, system.estimates_of(z), params, interval_at(tables, t))
        else:  # the supervisor acts on what is measured (and on the contact mode, as an ideal contact switch)
            supervise_at(system, params, tables, flight, t, 1e-9 * dt_s, zc, contact_switch(flight, k))
            cmd, f_model, x_d, y_d, theta_ref = flight_sample_command(system, params, tables, flight, t, zc,
                                                                      system.estimates_of(z))
        stats.rhs_evaluations += 1
        if place == 0:
            z_out[row, :] = z
            if sensed:
                m_out[row, :] = zc[:N_PLANT]
        u1, _, _ = system.actuate(z, cmd.u1, cmd.u2, params)
        if flight is None:
            if (record_nonfinite(t, command_part(zc, cmd, f_model, u1, params), events)
                    or record_events(t, z, u1, cmd.divisor, events) or k == n_samples):
                return
        else:
            if place == 0:
                sample_channels(system, params, flight, row, z, cmd, x_d, y_d, theta_ref, u1)
            if (record_nonfinite(t, command_part(zc, cmd, f_model, u1, params), events)
                    or flight_check(t, z, u1, cmd.divisor, flight, events) or k == n_samples):
                return
        for c in range(before.shape[0]):
            before[c] = z[first + c]
        if flight is None or is_wall_phase(flight.sv):
            system.estimate_step(z, cmd.estimate_rates, dt_s, params.projection)
        if not state_is_finite(z, n_plant, n):  # finite estimates and a finite command, then a non-finite rate
            record_nonfinite(t, PART_CONTROLLER, events)
            return
        sums[row, 0] += 1.0
        sums[row, 1] += z[3] * z[3]
        for c in range(before.shape[0]):
            d = (z[first + c] - before[c]) * rate
            sums[row, 2 + c] += d * d
        if flight is None:
            n_sub, part = hold_plant(system, params, tables, z, cmd.u1, cmd.u2, t, (k + 1) / rate,
                                     settings.plant_substep, k1, k2, k3, k4, tmp)
        else:
            detach_if_pulled(system, params, flight, t, z, cmd.u1, cmd.u2)
            n_sub, part = hybrid_hold(system, params, tables, flight, z, cmd.u1, cmd.u2, t, (k + 1) / rate,
                                      settings.plant_substep, k1, k2, k3, k4, tmp, zt)
        stats.rhs_evaluations += 4 * n_sub
        stats.accepted_steps += n_sub
        if record_nonfinite(t, part, events):
            return
        row, place = (row + 1, 0) if place + 1 == stride else (row, place + 1)
