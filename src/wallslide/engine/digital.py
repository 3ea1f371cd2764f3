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

from .._jit import jitable
from ..layout import N_PLANT
from .closed_loop import control, interval_at, plant_derivative, plant_friction_shape, record_events, schedule_value


@jitable
def _next_switch(times, t, t_end):  # type: ignore[no-untyped-def]
    nxt = t_end
    for j in range(times.shape[0]):
        if t < times[j] < nxt:
            nxt = times[j]
    return nxt


@jitable
def rk4_hold(system, z, u1, u2, mu0p, params, dt, n_sub, k1, k2, k3, k4, tmp):  # type: ignore[no-untyped-def]
    """``n_sub`` classic RK4 steps of the plant (its states in z) with the inputs held."""
    veh = params.vehicle
    for _ in range(n_sub):
        plant_derivative(z, u1, u2, mu0p, plant_friction_shape(system, z, params), veh, k1)
        for i in range(N_PLANT):
            tmp[i] = z[i] + 0.5 * dt * k1[i]
        plant_derivative(tmp, u1, u2, mu0p, plant_friction_shape(system, tmp, params), veh, k2)
        for i in range(N_PLANT):
            tmp[i] = z[i] + 0.5 * dt * k2[i]
        plant_derivative(tmp, u1, u2, mu0p, plant_friction_shape(system, tmp, params), veh, k3)
        for i in range(N_PLANT):
            tmp[i] = z[i] + dt * k3[i]
        plant_derivative(tmp, u1, u2, mu0p, plant_friction_shape(system, tmp, params), veh, k4)
        for i in range(N_PLANT):
            z[i] += dt * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) / 6.0


@jitable
def hold_plant(system, params, tables, z, u1, u2, t, t_next, plant_substep, k1, k2, k3, k4, tmp):  # type: ignore[no-untyped-def]
    """The plant (its states in ``z``, updated in place) from ``t`` to ``t_next`` (s) with ``u1`` (N) and
    ``u2`` (N m) held: RK4 on equal sub-steps of at most ``plant_substep`` (s), restarting at switches of
    the wall's mu0. ``k1`` ... ``tmp`` are work arrays of N_PLANT entries. Returns the number of sub-steps."""
    n_total = 0
    a = t
    while a < t_next:
        b = _next_switch(tables.mu0p_times, a, t_next)
        mu0p = schedule_value(tables.mu0p_times, tables.mu0p_values, a)
        n_sub = max(1, int(math.ceil((b - a) / plant_substep - 1e-9)))
        rk4_hold(system, z, u1, u2, mu0p, params, (b - a) / n_sub, n_sub, k1, k2, k3, k4, tmp)
        n_total += n_sub
        a = b
    return n_total


@jitable
def rk4_scratch(z):  # type: ignore[no-untyped-def]
    """The four stage derivatives and the stage state of :func:`rk4_hold`, for the plant of ``z``."""
    tmp = np.empty(N_PLANT)
    tmp[:] = z[:N_PLANT]
    return np.empty(N_PLANT), np.empty(N_PLANT), np.empty(N_PLANT), np.empty(N_PLANT), tmp


@jitable
def hold_sample(system, params, tables, z, u1, u2, k, settings):  # type: ignore[no-untyped-def]
    """One sample period of digital mode from outside the engine (the Gym environment): the plant's
    states in ``z`` from ``t_k = k / rate`` to ``t_(k+1)`` with ``u1``, ``u2`` held, exactly as
    :func:`sample_run` holds a command. Returns the number of RK4 sub-steps."""
    k1, k2, k3, k4, tmp = rk4_scratch(z)
    rate = settings.rate
    return hold_plant(system, params, tables, z, u1, u2, k / rate, (k + 1) / rate, settings.plant_substep,
                      k1, k2, k3, k4, tmp)


@jitable
def sample_run(system, params, tables, z0, settings, z_out, events, stats):  # type: ignore[no-untyped-def]
    """Simulate ``settings.n_samples`` sample periods of one run; output every ``settings.stride``
    samples into ``z_out``."""
    rate = settings.rate
    dt_s = 1.0 / rate
    stride = settings.stride
    n_samples = settings.n_samples
    z = z0.copy()
    k1, k2, k3, k4, tmp = rk4_scratch(z)
    for k in range(n_samples + 1):
        t = k / rate
        cmd, _ = control(system, t, z, system.estimates_of(z), params, interval_at(tables, t))
        stats.rhs_evaluations += 1
        if k % stride == 0:
            z_out[k // stride, :] = z
        if record_events(t, z, cmd.u1, cmd.divisor, events) or k == n_samples:
            return
        system.estimate_step(z, cmd.estimate_rates, dt_s, params.projection)
        n_sub = hold_plant(system, params, tables, z, cmd.u1, cmd.u2, t, (k + 1) / rate, settings.plant_substep,
                           k1, k2, k3, k4, tmp)
        stats.rhs_evaluations += 4 * n_sub
        stats.accepted_steps += n_sub


@jitable
def sample_run_sensed(system, params, tables, z0, settings, noise, delay, step, z_out, m_out, events,  # type: ignore[no-untyped-def]
                      stats):
    """:func:`sample_run` with sensors (:mod:`wallslide.sensors`): at sample k the controller reads
    channel c of the plant as ``Q_c(x_c[k - delay[c]] + noise[k, c])`` (the state at sample 0 before
    ``delay[c]`` samples have passed; ``Q_c`` rounds to a multiple of ``step[c]``, none if 0) and its own
    estimates as they are. The true states go to ``z_out``, what the controller read to ``m_out``;
    the plant, the estimates' update and the checks are those of :func:`sample_run`."""
    rate = settings.rate
    dt_s = 1.0 / rate
    stride = settings.stride
    n_samples = settings.n_samples
    z = z0.copy()
    zc = z0.copy()
    k1, k2, k3, k4, tmp = rk4_scratch(z)
    depth = 1
    for c in range(N_PLANT):
        depth = max(depth, delay[c] + 1)
    hist = np.empty((depth, N_PLANT))
    for k in range(n_samples + 1):
        t = k / rate
        for c in range(N_PLANT):
            hist[k % depth, c] = z[c]
        for c in range(N_PLANT):
            x = hist[max(k - delay[c], 0) % depth, c] + noise[k, c]
            if step[c] > 0.0:
                x = step[c] * math.floor(x / step[c] + 0.5)
            zc[c] = x
        for i in range(N_PLANT, z.shape[0]):
            zc[i] = z[i]
        cmd, _ = control(system, t, zc, system.estimates_of(z), params, interval_at(tables, t))
        stats.rhs_evaluations += 1
        if k % stride == 0:
            z_out[k // stride, :] = z
            m_out[k // stride, :] = zc[:N_PLANT]
        if record_events(t, z, cmd.u1, cmd.divisor, events) or k == n_samples:
            return
        system.estimate_step(z, cmd.estimate_rates, dt_s, params.projection)
        n_sub = hold_plant(system, params, tables, z, cmd.u1, cmd.u2, t, (k + 1) / rate, settings.plant_substep,
                           k1, k2, k3, k4, tmp)
        stats.rhs_evaluations += 4 * n_sub
        stats.accepted_steps += n_sub
