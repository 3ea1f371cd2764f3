"""Independent check of continuous mode: the same closed loop integrated by scipy's ``solve_ivp``.

Used by the tests (the engine must stay within 1e-4 m of a tight reference) and by the benchmarks
(scipy RK45 and LSODA on the same problem). The right-hand side is the engine's own
:func:`~wallslide.engine.closed_loop.closed_loop_derivative`; by default its compiled form is called
(fast); ``compiled=False`` calls the plain-Python form of the very same code, the way a user of
scipy with a Python right-hand side would.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._jit import compile_kernel
from ..scenario import Scenario
from .closed_loop import breakpoint_tolerance, closed_loop_derivative, next_breakpoint, schedule_value, segment_index
from .layout import N_STATE, pack_runs


@compile_kernel
def _rhs_compiled(t, z, p, row, mu0p, mu0c):  # type: ignore[no-untyped-def]
    dz = np.empty(z.shape[0])
    aux = np.empty(2)
    closed_loop_derivative(t, z, p, row, mu0p, mu0c, dz, aux)
    return dz


def _rhs_python(t, z, p, row, mu0p, mu0c):  # type: ignore[no-untyped-def]
    dz = np.empty(z.shape[0])
    aux = np.empty(2)
    closed_loop_derivative(t, z, p, row, mu0p, mu0c, dz, aux)
    return dz


@dataclass(frozen=True)
class ReferenceSolution:
    t: NDArray[np.float64]
    states: NDArray[np.float64]  # (T, 6)
    n_rhs: int


def reference_solution(scenario: Scenario, initial_state: ArrayLike, *, method: str = "LSODA",
                       rtol: float = 1e-10, atol: float = 1e-12, compiled: bool = True) -> ReferenceSolution:
    """Integrate the continuous closed loop with ``scipy.integrate.solve_ivp``, interval by interval
    between breakpoints, and sample it at the scenario's output times.
    """
    from scipy.integrate import solve_ivp

    packed = pack_runs([scenario], np.asarray(initial_state, dtype=float).reshape(1, N_STATE))
    p, traj = packed.params[0], packed.traj[0]
    mp_t, mp_v, mc_t, mc_v = packed.mu0p_times[0], packed.mu0p_values[0], packed.mu0c_times[0], packed.mu0c_values[0]
    rhs: Callable[..., NDArray[np.float64]] = _rhs_compiled if compiled else _rhs_python
    t_out = scenario.output_times()
    out = np.full((t_out.size, N_STATE), np.nan)
    z = packed.z0[0].copy()
    t, t_end = 0.0, float(scenario.duration)
    n_rhs = 0
    out[0] = z
    with np.errstate(all="ignore"):
        while t < t_end:
            t_b = float(next_breakpoint(traj, mp_t, mc_t, t, t_end))
            t_in = t + float(breakpoint_tolerance(t))
            row = traj[segment_index(traj, t_in)].copy()
            mu0p, mu0c = float(schedule_value(mp_t, mp_v, t_in)), float(schedule_value(mc_t, mc_v, t_in))
            sel = (t_out > t) & (t_out <= t_b)
            t_eval = t_out[sel]
            if t_eval.size == 0 or t_eval[-1] != t_b:
                t_eval = np.append(t_eval, t_b)
            sol = solve_ivp(lambda tt, zz: rhs(tt, zz, p, row, mu0p, mu0c), (t, t_b), z, method=method,
                            rtol=rtol, atol=atol, t_eval=t_eval)
            n_rhs += sol.nfev
            if not sol.success:
                break
            out[sel] = sol.y.T[: sel.sum()]
            z = sol.y[:, -1].copy()
            t = t_b
    return ReferenceSolution(t_out, out, n_rhs)
