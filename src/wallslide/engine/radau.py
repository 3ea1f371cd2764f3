"""The parts of the Radau IIA integrator (order 5, 3 stages) that continuous mode is made of.

Implemented as in Hairer and Wanner, *Solving Ordinary Differential Equations II*, Sect. IV.8:
simplified Newton iterations on the transformed collocation system (one real and one complex LU
per step size), a forward-difference Jacobian refreshed only when Newton converges slowly,
Hairer's embedded error estimate with Gustafsson's predictive step-size controller, and dense
output from the collocation polynomial. The pieces, in the order a step uses them:

- :class:`Workspace` / :func:`make_workspace`: every array one run needs, allocated once;
- :func:`refresh_jacobian`: the forward-difference Jacobian (the one place it is computed);
- :func:`initial_guess`: stage increments from the previous step's polynomial;
- :func:`factor`, :func:`newton`: the LU factors for a step size, and Newton on the collocation system;
- :func:`collocation_polynomial`, :func:`write_dense_output`: output samples inside the step;
- :func:`first_tilt_excursion`, :func:`locate_crossing`: events inside a step.

The closed loop's right-hand side comes in as ``system, params, iv`` (see :mod:`.closed_loop`).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from .._jit import borrowed, jitable
from .closed_loop import TILT_MAX, event_margin
from .loop_rates import closed_loop_derivative

S6 = math.sqrt(6.0)
# nodes, error weights, the eigenvalues of the inverse coefficient matrix, and the transformation
# that block-diagonalises it (Hairer and Wanner, Sect. IV.8)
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

MIN_FACTOR, MAX_FACTOR = 0.2, 10.0
EPS = 2.220446049250313e-16
FD_REL = 1.4901161193847656e-08  # sqrt(machine epsilon)
FD_FLOOR = 0.1  # typical magnitude of the states, below which the difference step stops shrinking


class Workspace(NamedTuple):
    """The arrays of one run's integration (n = number of states)."""

    z: Any  #: (n,) state at t
    z_new: Any  #: (n,) state at t + h
    z_old: Any  #: (n,) state at the start of the previous step (for the dense output and guesses)
    f0: Any  #: (n,) derivative at (t, z)
    f_new: Any  #: (n,) derivative at (t + h, z_new)
    zs: Any  #: (n,) scratch state
    fs: Any  #: (n,) scratch derivative
    scale: Any  #: (n,) error weights atol + |z| rtol
    err: Any  #: (n,) error estimate
    ze: Any  #: (n,) error-estimate part from the stages
    aux: Any  #: (3,) u1, divisor and the part that made the derivative non-finite, at (t, z)
    aux_s: Any  #: (3,) scratch
    Z: Any  #: (3, n) stage increments
    W: Any  #: (3, n) transformed stage increments
    F: Any  #: (3, n) stage derivatives
    dW: Any  #: (3, n) Newton correction
    Q: Any  #: (n, 3) collocation polynomial of the last accepted step
    jac: Any  #: (n, n) Jacobian
    lu_r: Any  #: (n, n) LU of MU_REAL/h I - J
    lu_c: Any  #: (n, n) complex LU of MU_COMPLEX/h I - J
    piv_r: Any
    piv_c: Any
    f_r: Any  #: (n,) Newton right-hand side, real block
    f_c: Any  #: (n,) complex block


@jitable
def workspace_sizes(n):  # type: ignore[no-untyped-def]
    """Entries of the real, complex and integer buffers of a :class:`Workspace` of ``n`` states."""
    return 11 * n + 6 + 15 * n + 2 * n * n, n * n + n, 2 * n


@jitable
def workspace_buffers(n):  # type: ignore[no-untyped-def]
    """The three buffers a :class:`Workspace` of ``n`` states is made of (see :func:`make_workspace`).

    Whoever calls this owns them and must keep them alive while the workspace is used: pass them
    down into the function that uses the workspace, do not let them go out of scope before it."""
    n_real, n_complex, n_int = workspace_sizes(n)
    return np.zeros(n_real), np.zeros(n_complex, dtype=np.complex128), np.zeros(n_int, dtype=np.int64)


@jitable
def make_workspace(n, real, cplx, ints):  # type: ignore[no-untyped-def]
    """Every array of one run's integration, as views into the buffers of :func:`workspace_buffers`
    that numba does not reference-count (:func:`wallslide._jit.borrowed`): the hot calls (the
    right-hand side, Newton, the LU solves) pass them by pointer alone. ``Z`` and ``Q`` start at zero."""
    z, z_new, z_old, f0, f_new = (borrowed(real, 0, n), borrowed(real, n, n), borrowed(real, 2 * n, n),
                                  borrowed(real, 3 * n, n), borrowed(real, 4 * n, n))
    zs, fs, scale, err, ze = (borrowed(real, 5 * n, n), borrowed(real, 6 * n, n), borrowed(real, 7 * n, n),
                              borrowed(real, 8 * n, n), borrowed(real, 9 * n, n))
    k = 10 * n
    aux = borrowed(real, k, 3)
    aux_s = borrowed(real, k + 3, 3)
    k += 6
    Z = borrowed(real, k, (3, n))
    W = borrowed(real, k + 3 * n, (3, n))
    F = borrowed(real, k + 6 * n, (3, n))
    dW = borrowed(real, k + 9 * n, (3, n))
    Q = borrowed(real, k + 12 * n, (n, 3))
    k += 15 * n
    jac = borrowed(real, k, (n, n))
    lu_r = borrowed(real, k + n * n, (n, n))
    k += 2 * n * n
    f_r = borrowed(real, k, n)
    lu_c = borrowed(cplx, 0, (n, n))
    f_c = borrowed(cplx, n * n, n)
    piv_r = borrowed(ints, 0, n)
    piv_c = borrowed(ints, n, n)
    return Workspace(z, z_new, z_old, f0, f_new, zs, fs, scale, err, ze, aux, aux_s, Z, W, F, dW, Q, jac, lu_r, lu_c,
                     piv_r, piv_c, f_r, f_c)


@jitable
def lu_factor(a, piv):  # type: ignore[no-untyped-def]
    """In-place LU factorisation with partial pivoting of a small square matrix. A row whose multiplier is zero is
    not updated: the same factors, since x - 0 * y = x for every finite y."""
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
                lik = a[i, k] * inv
                a[i, k] = lik
                if lik != 0.0:  # a zero multiplier leaves row i as it is (the Jacobians are sparse)
                    for j in range(k + 1, n):
                        a[i, j] -= lik * a[k, j]


@jitable
def lu_solve(a, piv, b):  # type: ignore[no-untyped-def]
    """Solve in place with the factors of :func:`lu_factor`."""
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
def refresh_jacobian(system, t, z, f0, params, iv, jac, zs, fs, aux_s, stats, flight):  # type: ignore[no-untyped-def]
    """Forward-difference Jacobian of the closed loop at (t, z) into ``jac``; ``f0`` is the derivative
    there. The one place the Jacobian is computed; counts n right-hand sides and one Jacobian."""
    n = z.shape[0]
    for j in range(n):
        dzj = FD_REL * max(abs(z[j]), FD_FLOOR)
        zs[:] = z
        zs[j] += dzj
        closed_loop_derivative(system, t, zs, params, iv, fs, aux_s, flight)
        for i in range(n):
            jac[i, j] = (fs[i] - f0[i]) / dzj
    stats.rhs_evaluations += n
    stats.jacobians += 1


@jitable
def factor(jac, h, lu_r, piv_r, lu_c, piv_c):  # type: ignore[no-untyped-def]
    """LU factors of MU_REAL/h I - J and MU_COMPLEX/h I - J."""
    n = jac.shape[0]
    for i in range(n):
        for j in range(n):
            lu_r[i, j] = -jac[i, j]
            lu_c[i, j] = -jac[i, j]
        lu_r[i, i] += MU_REAL / h
        lu_c[i, i] += MU_COMPLEX / h
    lu_factor(lu_r, piv_r)
    lu_factor(lu_c, piv_c)


@jitable
def rms(x, scale):  # type: ignore[no-untyped-def]
    acc = 0.0
    for k in range(x.shape[0]):
        for i in range(x.shape[1]):
            acc += (x[k, i] / scale[i]) ** 2
    return math.sqrt(acc / (x.shape[0] * x.shape[1]))


@jitable
def newton(system, t, z, h, Z, W, F, dW, scale, tol, max_iterations, lu_r, piv_r, lu_c, piv_c, params, iv,  # type: ignore[no-untyped-def]
           zs, aux_s, f_r, f_c, flight):
    """Simplified Newton iterations for the collocation system of the step [t, t + h].

    Returns ``(converged, iterations, rate, singular, part)`` (rate < 0 when undefined); ``singular``
    is True when a stage met the controller's divisor at or below 0 (the law is undefined there: the
    step cannot converge across it); ``part`` is the PART_* code of a part that returned a non-finite
    value at a stage (0: none). ``Z`` holds the initial guess on entry and the stage increments on exit.
    """
    n = z.shape[0]
    singular = False
    part = 0.0
    m_real = MU_REAL / h
    m_complex = MU_COMPLEX / h
    for k in range(3):
        for i in range(n):
            W[k, i] = TI_MAT[k, 0] * Z[0, i] + TI_MAT[k, 1] * Z[1, i] + TI_MAT[k, 2] * Z[2, i]
    dw_norm_old = -1.0
    rate = -1.0
    converged = False
    it = 0
    for it in range(1, max_iterations + 1):
        finite = True
        for s_ in range(3):
            c = C1 if s_ == 0 else (C2 if s_ == 1 else C3)
            for i in range(n):
                zs[i] = z[i] + Z[s_, i]
            closed_loop_derivative(system, t + c * h, zs, params, iv, F[s_], aux_s, flight)
            if not (aux_s[1] > 0.0):
                singular = True
            if aux_s[2] > 0.0 and part == 0.0:
                part = aux_s[2]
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
        lu_solve(lu_r, piv_r, f_r)
        lu_solve(lu_c, piv_c, f_c)
        for i in range(n):
            dW[0, i] = f_r[i]
            dW[1, i] = f_c[i].real
            dW[2, i] = f_c[i].imag
        dw_norm = rms(dW, scale)
        if dw_norm_old >= 0.0:
            rate = dw_norm / dw_norm_old
        if rate >= 0.0 and (rate >= 1.0 or rate ** (max_iterations - it + 1) / (1.0 - rate) * dw_norm > tol):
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
    return converged, it, rate, singular, part


@jitable
def initial_guess(t, h, z, have_poly, t_prev, h_prev, z_old, Q, Z):  # type: ignore[no-untyped-def]
    """Stage increments ``Z`` guessed from the previous step's collocation polynomial (zero if none)."""
    n = z.shape[0]
    for s_ in range(3):
        c = C1 if s_ == 0 else (C2 if s_ == 1 else C3)
        if have_poly:
            x = (t + c * h - t_prev) / h_prev
            for i in range(n):
                Z[s_, i] = z_old[i] + x * (Q[i, 0] + x * (Q[i, 1] + x * Q[i, 2])) - z[i]
        else:
            for i in range(n):
                Z[s_, i] = 0.0


@jitable
def predict_factor(h, h_old, err, err_old):  # type: ignore[no-untyped-def]
    """Step-size factor of Gustafsson's predictive controller (Hairer and Wanner, Sect. IV.8)."""
    if err_old < 0.0 or h_old < 0.0 or err == 0.0:
        multiplier = 1.0
    else:
        multiplier = h / h_old * (err_old / err) ** 0.25
    if err == 0.0:
        return MAX_FACTOR
    return min(1.0, multiplier) * err ** -0.25


@jitable
def collocation_polynomial(Z, Q):  # type: ignore[no-untyped-def]
    """The dense-output polynomial ``Q`` of the accepted step from its stage increments ``Z``."""
    n = Q.shape[0]
    for i in range(n):
        for k in range(3):
            Q[i, k] = Z[0, i] * P_MAT[0, k] + Z[1, i] * P_MAT[1, k] + Z[2, i] * P_MAT[2, k]


@jitable
def write_dense_output(t, h, t_new, z, Q, t_out, k_out, z_out):  # type: ignore[no-untyped-def]
    """Output samples in (t, t_new] from the step's collocation polynomial; returns the next sample index."""
    n = z.shape[0]
    n_out = t_out.shape[0]
    while k_out < n_out and t_out[k_out] <= t_new:
        x = (t_out[k_out] - t) / h
        for i in range(n):
            z_out[k_out, i] = z[i] + x * (Q[i, 0] + x * (Q[i, 1] + x * Q[i, 2]))
        k_out += 1
    return k_out


@jitable
def first_tilt_excursion(th0, q0, q1, q2):  # type: ignore[no-untyped-def]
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
def locate_crossing(system, k, t0, h, z0, Q, s_end, params, iv, zs):  # type: ignore[no-untyped-def]
    """Time at which assumption ``k`` first fails inside [t0, t0 + s_end h] of a step, by bisection on
    the step's collocation polynomial ``Q`` (it holds at t0 and fails at t0 + s_end h)."""
    lo, hi = 0.0, 1.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        x = mid * s_end
        for i in range(z0.shape[0]):
            zs[i] = z0[i] + x * (Q[i, 0] + x * (Q[i, 1] + x * Q[i, 2]))
        if event_margin(system, k, t0 + mid * s_end * h, zs, params, iv) > 0.0:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12:
            break
    return t0 + hi * s_end * h
