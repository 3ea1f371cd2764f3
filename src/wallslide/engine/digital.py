"""Digital mode: controller and estimators sampled at a fixed rate, commands held between samples.

At each sample ``t_k = k T`` the controller reads the state, computes u1, u2 (eqs. (8)-(9), or
(5)-(6)) and the unprojected laws x1, x2 of (14)-(15), and updates the estimates with
:func:`wallslide.projection.projected_euler_step` (implicit in the projection, so it stays inside
``B + varsigma`` and is stable at 1 kHz, where explicit Euler of (14)-(15) with (10) diverges).
The plant, eq. (1) with u1 and u2 held (zero-order hold), is integrated between samples by classic
RK4 on sub-steps no longer than ``engine.plant_substep`` (the plant alone is only mildly stiff,
about 1e2 1/s), restarting at switches of mu0.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import compile_kernel, jitable, prange
from ..projection import projected_euler_step
from .closed_loop import (control_inputs, plant_derivative, plant_friction_shape, record_events, schedule_value,
                          segment_index)
from .layout import (ADAPTIVE, CNT_RHS, CNT_STEPS, MU1, MU2, N_STATE, PB, PEPS, PN, PVS, RATE,
                     SUBSTEP_MAX)


@jitable
def _next_switch(times, t, t_end):  # type: ignore[no-untyped-def]
    nxt = t_end
    for j in range(times.shape[0]):
        if t < times[j] < nxt:
            nxt = times[j]
    return nxt


@jitable
def _rk4_hold(z, u1, u2, mu0p, p, dt, n_sub, k1, k2, k3, k4, tmp):  # type: ignore[no-untyped-def]
    """``n_sub`` classic RK4 steps of the plant (first four states of z) with the inputs held."""
    for _ in range(n_sub):
        plant_derivative(z, u1, u2, mu0p, plant_friction_shape(z, p), p, k1)
        for i in range(4):
            tmp[i] = z[i] + 0.5 * dt * k1[i]
        plant_derivative(tmp, u1, u2, mu0p, plant_friction_shape(tmp, p), p, k2)
        for i in range(4):
            tmp[i] = z[i] + 0.5 * dt * k2[i]
        plant_derivative(tmp, u1, u2, mu0p, plant_friction_shape(tmp, p), p, k3)
        for i in range(4):
            tmp[i] = z[i] + dt * k3[i]
        plant_derivative(tmp, u1, u2, mu0p, plant_friction_shape(tmp, p), p, k4)
        for i in range(4):
            z[i] += dt * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) / 6.0


@jitable
def sample_run(z0, p, traj, mu0p_t, mu0p_v, mu0c_t, mu0c_v, stride, n_samples, z_out, events, counters):  # type: ignore[no-untyped-def]
    """Simulate ``n_samples`` sample periods of one run; output every ``stride`` samples into ``z_out``."""
    rate = p[RATE]
    dt_s = 1.0 / rate
    z = z0.copy()
    k1 = np.empty(N_STATE)
    k2 = np.empty(N_STATE)
    k3 = np.empty(N_STATE)
    k4 = np.empty(N_STATE)
    tmp = np.empty(N_STATE)
    tmp[:] = z
    adaptive = p[ADAPTIVE] > 0.5
    for k in range(n_samples + 1):
        t = k / rate
        row = traj[segment_index(traj, t)]
        mu0c = schedule_value(mu0c_t, mu0c_v, t)
        u1, u2, divisor, x1, x2, _ = control_inputs(t, z, p, row, mu0c)
        counters[CNT_RHS] += 1
        if k % stride == 0:
            z_out[k // stride, :] = z
        if record_events(t, z, u1, divisor, events) or k == n_samples:
            return
        if adaptive:
            z[MU1] = projected_euler_step(z[MU1], x1, dt_s, p[PB], p[PVS], p[PEPS], int(p[PN]))
            z[MU2] = projected_euler_step(z[MU2], x2, dt_s, p[PB], p[PVS], p[PEPS], int(p[PN]))
        t_next = (k + 1) / rate
        a = t
        while a < t_next:
            b = _next_switch(mu0p_t, a, t_next)
            mu0p = schedule_value(mu0p_t, mu0p_v, a)
            n_sub = max(1, int(math.ceil((b - a) / p[SUBSTEP_MAX] - 1e-9)))
            _rk4_hold(z, u1, u2, mu0p, p, (b - a) / n_sub, n_sub, k1, k2, k3, k4, tmp)
            counters[CNT_RHS] += 4 * n_sub
            counters[CNT_STEPS] += n_sub
            a = b


@compile_kernel(parallel=True)
def run_batch(z0, params, traj, mu0p_t, mu0p_v, mu0c_t, mu0c_v, stride, n_samples, z_out, events, counters):  # type: ignore[no-untyped-def]
    """All runs of a batch (leading axis = run), in parallel threads when compiled."""
    for i in prange(z0.shape[0]):
        sample_run(z0[i], params[i], traj[i], mu0p_t[i], mu0p_v[i], mu0c_t[i], mu0c_v[i], stride, n_samples,
                   z_out[i], events[i], counters[i])
