"""Continuous mode: the closed loop integrated as one ODE, as the paper simulates it.

Why an implicit method. Near the projection bound the estimator equations are stiff (the
correction of eq. (10) grows like ``(s^2 - B^2)^5``; ``d Proj/ds`` reaches -1e4..-1e5 1/s), and while
the estimators adapt, the loop (theta, omega, mu2_hat) rings at 100-190 rad/s. An explicit method is
then limited by stability, not accuracy: fixed-step RK4 at 1 ms diverges on the ``piecewise``
scenario and adaptive DOPRI5 needs about 6,400 right-hand-side evaluations per simulated second.
With the paper's gains the estimate mu1_hat also swings between the bounds in bursts, and the
height error is sensitive to the timing of each swing, which calls for a high order.

The method is Radau IIA of order 5 (3 stages, L-stable, stiffly accurate), implemented as in
Hairer and Wanner, *Solving Ordinary Differential Equations II*, Sect. IV.8: simplified Newton
iterations on the transformed collocation system (one real and one complex 6x6 LU per step size),
a forward-difference Jacobian recomputed only when Newton converges slowly, Hairer's embedded
error estimate with Gustafsson's predictive step-size controller, and dense output from the
collocation polynomial. Measured on the paper's scenarios (both gain presets, 20 initial states
each) at the default ``rtol = 6e-7, atol = 1e-9``: y within 3e-6 m of scipy's LSODA at rtol 1e-11
(``benchmarks/accuracy.py``). Events (a broken assumption) are located inside the step by bisection
on the collocation polynomial.

The integration restarts at every breakpoint (joins of the desired trajectory, switches of mu0),
where the right-hand side jumps. Each run's first time of each broken assumption is recorded at
the accepted steps; contact loss, a vanishing divisor of eq. (8) or divergence stop the run (its
later samples stay NaN).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import compile_kernel, jitable, prange
from .closed_loop import (breakpoint_tolerance, closed_loop_derivative, event_margin, next_breakpoint, record_events,
                          schedule_value, segment_index)
from .closed_loop import TILT_MAX
from .layout import (ATOL, CNT_JAC, CNT_REJECTED, CNT_RHS, CNT_STEPS, EV_CONTACT, EV_DIVERGED, EV_DIVISOR, EV_TILT,
                     FIXED_STEP, N_STATE, RTOL, THETA)

S6 = math.sqrt(6.0)
# Radau IIA, 3 stages, order 5 (Hairer and Wanner, Solving ODEs II, Sect. IV.8): nodes, error weights,
# the eigenvalues of the inverse coefficient matrix, and the transformation that block-diagonalises it.
C1, C2, C3 = (4.0 - S6) / 10.0, (4.0 + S6) / 10.0, 1.0
E1, E2, E3 = (-13.0 - 7.0 * S6) / 3.0, (-13.0 + 7.0 * S6) / 3.0, -1.0 / 3.0
MU_REAL = 3.0 + 3.0 ** (2.0 / 3.0) - 3.0 ** (1.0 / 3.0)
MU_COMPLEX = complex(3.0 + 0.5 * (3.0 ** (1.0 / 3.0) - 3.0 ** (2.0 / 3.0)),
                     -0.5 * (3.0 ** (5.0 / 6.0) + 3.0 ** (7.0 / 6.0)))
T_MAT = np.array([
    [0.09443876248897524, -0.14125529502095421, 0.03002919410514742],
    [0.25021312296533332, 0.20412935229379994, -0.38294211275726192],
    [1.0, 1.0, 0.0]])
TI_MAT = np.array([
    [4.17871859155190428, 0.32768282076106237, 0.52337644549944951],
    [-4.17871859155190428, -0.32768282076106237, 0.47662355450055044],
    [0.50287263494578682, -2.57192694985560522, 0.59603920482822492]])
# collocation polynomial: z(t_old + x h) = z_old + sum_k Q[:, k] x^(k+1), Q = Z^T P
P_MAT = np.array([
    [13.0 / 3.0 + 7.0 * S6 / 3.0, -23.0 / 3.0 - 22.0 * S6 / 3.0, 10.0 / 3.0 + 5.0 * S6],
    [13.0 / 3.0 - 7.0 * S6 / 3.0, -23.0 / 3.0 + 22.0 * S6 / 3.0, 10.0 / 3.0 - 5.0 * S6],
    [1.0 / 3.0, -8.0 / 3.0, 10.0 / 3.0]])

NEWTON_MAXITER = 6
MIN_FACTOR, MAX_FACTOR = 0.2, 10.0
H_INITIAL = 1e-4  # s, first trial step of each interval between breakpoints
H_MAX = 0.1  # s
H_MIN = 1e-12  # s; a smaller step means the problem blew up
MAX_STEPS = 20_000_000
EPS = 2.220446049250313e-16
FD_REL = 1.4901161193847656e-08  # sqrt(machine epsilon)
FD_FLOOR = 0.1  # typical magnitude of the states, below which the difference step stops shrinking


@jitable
def _lu_factor(a, piv):  # type: ignore[no-untyped-def]
    """In-place LU factorisation with partial pivoting of a small square matrix."""
    n = a.shape[0]
    for k in range(n):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                p = i
        piv[k] = p
        if p != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
        if a[k, k] != 0.0:
            inv = 1.0 / a[k, k]
            for i in range(k + 1, n):
                a[i, k] *= inv
                for j in range(k + 1, n):
                    a[i, j] -= a[i, k] * a[k, j]


@jitable
def _lu_solve(a, piv, b):  # type: ignore[no-untyped-def]
    """Solve in place with the factors of :func:`_lu_factor`."""
    n = a.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(n):
        acc = b[i]
        for j in range(i):
            acc -= a[i, j] * b[j]
        b[i] = acc
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= a[i, j] * b[j]
        b[i] = acc / a[i, i]


@jitable
def _jacobian(t, z, f0, p, row, mu0p, mu0c, jac, zs, fs, aux_s):  # type: ignore[no-untyped-def]
    """Forward-difference Jacobian of the closed loop at (t, z); ``f0`` is the derivative there."""
    n = z.shape[0]
    for j in range(n):
        dzj = FD_REL * max(abs(z[j]), FD_FLOOR)
        zs[:] = z
        zs[j] += dzj
        closed_loop_derivative(t, zs, p, row, mu0p, mu0c, fs, aux_s)
        for i in range(n):
            jac[i, j] = (fs[i] - f0[i]) / dzj


@jitable
def _factor(jac, h, lu_r, piv_r, lu_c, piv_c):  # type: ignore[no-untyped-def]
    """LU factors of MU_REAL/h I - J and MU_COMPLEX/h I - J."""
    n = jac.shape[0]
    for i in range(n):
        for j in range(n):
            lu_r[i, j] = -jac[i, j]
            lu_c[i, j] = -jac[i, j]
        lu_r[i, i] += MU_REAL / h
        lu_c[i, i] += MU_COMPLEX / h
    _lu_factor(lu_r, piv_r)
    _lu_factor(lu_c, piv_c)


@jitable
def _rms(x, scale):  # type: ignore[no-untyped-def]
    acc = 0.0
    for k in range(x.shape[0]):
        for i in range(x.shape[1]):
            acc += (x[k, i] / scale[i]) ** 2
    return math.sqrt(acc / (x.shape[0] * x.shape[1]))


@jitable
def _newton(t, z, h, Z, W, F, dW, scale, tol, lu_r, piv_r, lu_c, piv_c, p, row, mu0p, mu0c,  # type: ignore[no-untyped-def]
            zs, aux_s, f_r, f_c):
    """Simplified Newton iterations for the collocation system of one step.

    Returns ``(converged, iterations, rate)`` (rate < 0 when undefined). ``Z`` holds the initial
    guess on entry and the stage increments on exit.
    """
    n = z.shape[0]
    m_real = MU_REAL / h
    m_complex = MU_COMPLEX / h
    for k in range(3):
        for i in range(n):
            W[k, i] = TI_MAT[k, 0] * Z[0, i] + TI_MAT[k, 1] * Z[1, i] + TI_MAT[k, 2] * Z[2, i]
    dw_norm_old = -1.0
    rate = -1.0
    converged = False
    it = 0
    for it in range(1, NEWTON_MAXITER + 1):
        finite = True
        for s_ in range(3):
            c = C1 if s_ == 0 else (C2 if s_ == 1 else C3)
            for i in range(n):
                zs[i] = z[i] + Z[s_, i]
            closed_loop_derivative(t + c * h, zs, p, row, mu0p, mu0c, F[s_], aux_s)
            for i in range(n):
                if not (abs(F[s_, i]) < math.inf):
                    finite = False
        if not finite:
            break
        for i in range(n):
            f_r[i] = TI_MAT[0, 0] * F[0, i] + TI_MAT[0, 1] * F[1, i] + TI_MAT[0, 2] * F[2, i] - m_real * W[0, i]
            fc_re = TI_MAT[1, 0] * F[0, i] + TI_MAT[1, 1] * F[1, i] + TI_MAT[1, 2] * F[2, i]
            fc_im = TI_MAT[2, 0] * F[0, i] + TI_MAT[2, 1] * F[1, i] + TI_MAT[2, 2] * F[2, i]
            f_c[i] = complex(fc_re, fc_im) - m_complex * complex(W[1, i], W[2, i])
        _lu_solve(lu_r, piv_r, f_r)
        _lu_solve(lu_c, piv_c, f_c)
        for i in range(n):
            dW[0, i] = f_r[i]
            dW[1, i] = f_c[i].real
            dW[2, i] = f_c[i].imag
        dw_norm = _rms(dW, scale)
        if dw_norm_old >= 0.0:
            rate = dw_norm / dw_norm_old
        if rate >= 0.0 and (rate >= 1.0 or rate ** (NEWTON_MAXITER - it + 1) / (1.0 - rate) * dw_norm > tol):
            break
        for k in range(3):
            for i in range(n):
                W[k, i] += dW[k, i]
        for k in range(3):
            for i in range(n):
                Z[k, i] = T_MAT[k, 0] * W[0, i] + T_MAT[k, 1] * W[1, i] + T_MAT[k, 2] * W[2, i]
        if dw_norm == 0.0 or (rate >= 0.0 and rate / (1.0 - rate) * dw_norm < tol):
            converged = True
            break
        dw_norm_old = dw_norm
    return converged, it, rate


@jitable
def _predict_factor(h, h_old, err, err_old):  # type: ignore[no-untyped-def]
    """Step-size factor of Gustafsson's predictive controller (Hairer and Wanner, Sect. IV.8)."""
    if err_old < 0.0 or h_old < 0.0 or err == 0.0:
        multiplier = 1.0
    else:
        multiplier = h / h_old * (err_old / err) ** 0.25
    if err == 0.0:
        return MAX_FACTOR
    return min(1.0, multiplier) * err ** -0.25


@jitable
def _first_tilt_excursion(th0, q0, q1, q2):  # type: ignore[no-untyped-def]
    """Smallest s in (0, 1] among the extremes and the end of theta(s) = th0 + q0 s + q1 s^2 + q2 s^3
    where theta is outside [0, pi/4]; -1 if there is none."""
    cands = np.array([1.0, -1.0, -1.0])
    a, b, c = 3.0 * q2, 2.0 * q1, q0  # theta'(s) = a s^2 + b s + c
    if abs(a) > 1e-300:
        disc = b * b - 4.0 * a * c
        if disc >= 0.0:
            root = math.sqrt(disc)
            cands[1] = (-b - root) / (2.0 * a)
            cands[2] = (-b + root) / (2.0 * a)
    elif abs(b) > 1e-300:
        cands[1] = -c / b
    best = -1.0
    for s_ in cands:
        if 0.0 < s_ <= 1.0:
            th = th0 + s_ * (q0 + s_ * (q1 + s_ * q2))
            if (th < 0.0 or th > TILT_MAX) and (best < 0.0 or s_ < best):
                best = s_
    return best


@jitable
def _powers(s):  # type: ignore[no-untyped-def]
    """Rescaling of the polynomial coefficients Q for the sub-interval [0, s] of a step."""
    return np.array([s, s * s, s * s * s])


@jitable
def _locate_crossing(k, t0, h, z0, Q, p, row, mu0c, zs):  # type: ignore[no-untyped-def]
    """Time at which assumption ``k`` first fails inside the step [t0, t0 + h], found by bisection on
    the step's collocation polynomial (it holds at t0 and fails at t0 + h)."""
    lo, hi = 0.0, 1.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        for i in range(z0.shape[0]):
            zs[i] = z0[i] + mid * (Q[i, 0] + mid * (Q[i, 1] + mid * Q[i, 2]))
        if event_margin(k, t0 + mid * h, zs, p, row, mu0c) > 0.0:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12:
            break
    return t0 + hi * h


@jitable
def integrate_run(z0, p, traj, mu0p_t, mu0p_v, mu0c_t, mu0c_v, t_out, t_final, z_out, events, counters):  # type: ignore[no-untyped-def]
    """Integrate one run of the continuous closed loop; fills ``z_out`` (T, 6), ``events``, ``counters``."""
    n = N_STATE
    rtol = p[RTOL]
    atol = p[ATOL]
    fixed = p[FIXED_STEP]  # > 0: verification mode, constant steps and no error control
    newton_tol = max(10.0 * EPS / rtol, min(0.03, math.sqrt(rtol)))
    z = z0.copy()
    z_new = np.empty(n)
    z_old = np.empty(n)
    f0 = np.empty(n)
    f_new = np.empty(n)
    fs = np.empty(n)
    zs = np.empty(n)
    scale = np.empty(n)
    err = np.empty(n)
    ze = np.empty(n)
    aux = np.empty(2)
    aux_s = np.empty(2)
    Z = np.zeros((3, n))
    W = np.empty((3, n))
    F = np.empty((3, n))
    dW = np.empty((3, n))
    Q = np.zeros((n, 3))
    jac = np.empty((n, n))
    lu_r = np.empty((n, n))
    lu_c = np.empty((n, n), dtype=np.complex128)
    piv_r = np.empty(n, dtype=np.int64)
    piv_c = np.empty(n, dtype=np.int64)
    f_r = np.empty(n)
    f_c = np.empty(n, dtype=np.complex128)
    n_out = t_out.shape[0]

    t = 0.0
    row = traj[segment_index(traj, t)]
    mu0p = schedule_value(mu0p_t, mu0p_v, t)
    mu0c = schedule_value(mu0c_t, mu0c_v, t)
    closed_loop_derivative(t, z, p, row, mu0p, mu0c, f0, aux)
    counters[CNT_RHS] += 1
    k_out = 0
    while k_out < n_out and t_out[k_out] <= 0.0:
        z_out[k_out, :] = z
        k_out += 1
    if record_events(t, z, aux[0], aux[1], events):
        return

    h = fixed if fixed > 0.0 else H_INITIAL
    steps = 0
    while t < t_final:
        # a new interval between breakpoints: the right-hand side may have jumped at t
        t_b = next_breakpoint(traj, mu0p_t, mu0c_t, t, t_final)
        # the pieces in force just after t (breakpoints within the tolerance of t count as passed)
        t_in = t + breakpoint_tolerance(t)
        row = traj[segment_index(traj, t_in)]
        mu0p = schedule_value(mu0p_t, mu0p_v, t_in)
        mu0c = schedule_value(mu0c_t, mu0c_v, t_in)
        closed_loop_derivative(t, z, p, row, mu0p, mu0c, f0, aux)
        _jacobian(t, z, f0, p, row, mu0p, mu0c, jac, zs, fs, aux_s)
        counters[CNT_RHS] += 1 + n
        counters[CNT_JAC] += 1
        current_jac = True
        lu_h = -1.0  # step size of the current LU factors (none yet)
        have_poly = False  # collocation polynomial of the previous step in this interval
        t_prev = t
        h_prev = 1.0
        h_old = -1.0
        err_old = -1.0
        if t > 0.0 and fixed <= 0.0:
            h = max(min(h, 1e-3), H_INITIAL)
        while t < t_b:
            steps += 1
            if steps > MAX_STEPS:
                events[EV_DIVERGED] = t
                return
            h = fixed if fixed > 0.0 else min(h, H_MAX)
            rejected = False
            accepted = False
            n_iter = 0
            rate = -1.0
            en = 0.0
            safety = 0.9
            t_new = t
            while not accepted:
                if h < H_MIN:
                    events[EV_DIVERGED] = t
                    return
                t_new = t + h
                if t_new >= t_b - 1e-12 * max(1.0, abs(t_b)):
                    t_new = t_b
                h = t_new - t
                # initial guess from the previous step's collocation polynomial
                for s_ in range(3):
                    c = C1 if s_ == 0 else (C2 if s_ == 1 else C3)
                    if have_poly:
                        x = (t + c * h - t_prev) / h_prev
                        for i in range(n):
                            Z[s_, i] = z_old[i] + x * (Q[i, 0] + x * (Q[i, 1] + x * Q[i, 2])) - z[i]
                    else:
                        for i in range(n):
                            Z[s_, i] = 0.0
                for i in range(n):
                    scale[i] = atol + abs(z[i]) * rtol
                converged = False
                while not converged:
                    if lu_h != h:
                        _factor(jac, h, lu_r, piv_r, lu_c, piv_c)
                        lu_h = h
                    converged, n_iter, rate = _newton(t, z, h, Z, W, F, dW, scale, newton_tol, lu_r, piv_r, lu_c,
                                                      piv_c, p, row, mu0p, mu0c, zs, aux_s, f_r, f_c)
                    counters[CNT_RHS] += 3 * n_iter
                    if not converged:
                        if current_jac:
                            break
                        _jacobian(t, z, f0, p, row, mu0p, mu0c, jac, zs, fs, aux_s)
                        counters[CNT_RHS] += n
                        counters[CNT_JAC] += 1
                        current_jac = True
                        lu_h = -1.0
                if not converged:
                    if fixed > 0.0:
                        events[EV_DIVERGED] = t
                        return
                    h *= 0.5
                    counters[CNT_REJECTED] += 1
                    continue
                # error estimate (Hairer and Wanner, eq. IV.8.19 and the refinement after a rejection)
                for i in range(n):
                    z_new[i] = z[i] + Z[2, i]
                    ze[i] = (E1 * Z[0, i] + E2 * Z[1, i] + E3 * Z[2, i]) / h
                    err[i] = f0[i] + ze[i]
                _lu_solve(lu_r, piv_r, err)
                for i in range(n):
                    scale[i] = atol + max(abs(z[i]), abs(z_new[i])) * rtol
                en = _rms(err.reshape((1, n)), scale)
                safety = 0.9 * (2 * NEWTON_MAXITER + 1) / (2 * NEWTON_MAXITER + n_iter)
                if rejected and not (en <= 1.0):
                    for i in range(n):
                        zs[i] = z[i] + err[i]
                    closed_loop_derivative(t, zs, p, row, mu0p, mu0c, fs, aux_s)
                    counters[CNT_RHS] += 1
                    for i in range(n):
                        err[i] = fs[i] + ze[i]
                    _lu_solve(lu_r, piv_r, err)
                    en = _rms(err.reshape((1, n)), scale)
                if not (en <= 1.0) and fixed <= 0.0:
                    counters[CNT_REJECTED] += 1
                    if en < math.inf:
                        factor = _predict_factor(h, h_old, en, err_old)
                        h *= max(MIN_FACTOR, safety * factor)
                    else:
                        h *= MIN_FACTOR
                    rejected = True
                else:
                    accepted = True
            # accepted step
            counters[CNT_STEPS] += 1
            recompute_jac = n_iter > 2 and rate > 1e-3
            factor = min(MAX_FACTOR, safety * _predict_factor(h, h_old, en, err_old))
            if not recompute_jac and factor < 1.2:
                factor = 1.0
            closed_loop_derivative(t_new, z_new, p, row, mu0p, mu0c, f_new, aux)
            counters[CNT_RHS] += 1
            # dense output from the collocation polynomial
            for i in range(n):
                for k in range(3):
                    Q[i, k] = Z[0, i] * P_MAT[0, k] + Z[1, i] * P_MAT[1, k] + Z[2, i] * P_MAT[2, k]
            while k_out < n_out and t_out[k_out] <= t_new:
                x = (t_out[k_out] - t) / h
                for i in range(n):
                    z_out[k_out, i] = z[i] + x * (Q[i, 0] + x * (Q[i, 1] + x * Q[i, 2]))
                k_out += 1
            for i in range(n):
                z_old[i] = z[i]
                z[i] = z_new[i]
                f0[i] = f_new[i]
            t_prev = t
            h_prev = h
            have_poly = True
            h_old = h
            err_old = en
            t = t_new
            if recompute_jac:
                _jacobian(t, z, f0, p, row, mu0p, mu0c, jac, zs, fs, aux_s)
                counters[CNT_RHS] += n
                counters[CNT_JAC] += 1
                current_jac = True
                lu_h = -1.0
            else:
                current_jac = False
            h = fixed if fixed > 0.0 else h * factor
            stop = record_events(t, z, aux[0], aux[1], events)
            if np.isnan(events[EV_TILT]):
                # a tilt excursion inside the step: extremes of theta on the collocation polynomial
                s_out = _first_tilt_excursion(z_old[THETA], Q[THETA, 0], Q[THETA, 1], Q[THETA, 2])
                if s_out > 0.0:
                    events[EV_TILT] = _locate_crossing(EV_TILT, t_prev, h_prev * s_out, z_old, Q * _powers(s_out),
                                                       p, row, mu0c, zs)
            for k in (EV_TILT, EV_CONTACT, EV_DIVISOR):
                if events[k] == t:  # first seen at this step end: locate the crossing inside the step
                    events[k] = _locate_crossing(k, t_prev, h_prev, z_old, Q, p, row, mu0c, zs)
            if stop:
                # the run ends at the located event: samples of this step past it are not the model's
                t_stop = t
                for k in (EV_DIVERGED, EV_CONTACT, EV_DIVISOR):
                    if events[k] < t_stop:  # NaN compares False
                        t_stop = events[k]
                j = k_out - 1
                while j >= 0 and t_out[j] > t_stop:
                    for i in range(n):
                        z_out[j, i] = np.nan
                    j -= 1
                return


@compile_kernel(parallel=True)
def run_batch(z0, params, traj, mu0p_t, mu0p_v, mu0c_t, mu0c_v, t_out, t_final, z_out, events, counters):  # type: ignore[no-untyped-def]
    """All runs of a batch (leading axis = run), in parallel threads when compiled."""
    for i in prange(z0.shape[0]):
        integrate_run(z0[i], params[i], traj[i], mu0p_t[i], mu0p_v[i], mu0c_t[i], mu0c_v[i], t_out, t_final,
                      z_out[i], events[i], counters[i])
