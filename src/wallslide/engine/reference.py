"""Independent check of continuous mode: the same closed loop integrated by scipy's ``solve_ivp``.

Used by the tests (the engine must stay within 1e-4 m of a tight reference) and by the benchmarks
(scipy RK45 and LSODA on the same problem). The right-hand side is the engine's own
:func:`~wallslide.engine.loop_rates.closed_loop_derivative` for the scenario's parts; by default
its compiled form is called (fast); ``compiled=False`` calls the plain-Python form of the very
same code, the way a user of scipy with a Python right-hand side would.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..scenario import Scenario
from .closed_loop import breakpoint_tolerance, interval_at, next_breakpoint, tables_of
from .inputs import pack
from .kernels import Parts, kernels_for, python_kernels


@dataclass(frozen=True)
class ReferenceSolution:
    t: NDArray[np.float64]
    states: NDArray[np.float64]  # (T, n)
    n_rhs: int


def reference_solution(scenario: Scenario, initial_state: ArrayLike, *, method: str = "LSODA",
                       rtol: float = 1e-10, atol: float = 1e-12, compiled: bool = True) -> ReferenceSolution:
    """Integrate the continuous closed loop with ``scipy.integrate.solve_ivp``, interval by interval
    between breakpoints, and sample it at the scenario's output times.
    """
    from scipy.integrate import solve_ivp

    parts = Parts.of(scenario)
    ks = kernels_for(parts) if compiled else python_kernels(parts)
    n = scenario.layout.size
    batch = pack([scenario], np.asarray(initial_state, dtype=float).reshape(1, n), ks.compiled)
    tables = tables_of(batch, 0)
    rhs = ks.rhs
    t_out = scenario.output_times()
    out = np.full((t_out.size, n), np.nan)
    z = batch.z0[0].copy()
    t, t_end = 0.0, float(scenario.duration)
    n_rhs = 0
    out[0] = z
    with np.errstate(all="ignore"):
        while t < t_end:
            t_b = float(next_breakpoint(tables, t, t_end))
            iv = interval_at(tables, t + float(breakpoint_tolerance(t)))
            row, mu0p, mu0c = iv.row.copy(), float(iv.mu0_plant), float(iv.mu0_model)
            sel = (t_out > t) & (t_out <= t_b)
            t_eval = t_out[sel]
            if t_eval.size == 0 or t_eval[-1] != t_b:
                t_eval = np.append(t_eval, t_b)
            sol = solve_ivp(lambda tt, zz: rhs(batch, 0, tt, zz, row, mu0p, mu0c), (t, t_b), z, method=method,
                            rtol=rtol, atol=atol, t_eval=t_eval)
            n_rhs += sol.nfev
            if not sol.success:
                break
            out[sel] = sol.y.T[: sel.sum()]
            z = sol.y[:, -1].copy()
            t = t_b
    return ReferenceSolution(t_out, out, n_rhs)
