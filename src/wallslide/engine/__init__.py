"""The simulation engine: one entry point, :func:`simulate`, for one run or a batch.

Array-first: the same compiled kernel integrates one initial state or many (leading axis = run),
in parallel threads when numba is available. See :mod:`.continuous` and :mod:`.digital` for the two
modes and :mod:`.layout` for how a scenario is packed for the kernels.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from ..result import SimulationResult
from ..control import ControllerType
from ..scenario import Mode, Scenario
from . import continuous, digital
from .layout import N_COUNTERS, N_EVENTS, N_STATE, PackedRuns, pack_runs

__all__ = ["simulate", "simulate_runs"]


def simulate(scenario: Scenario, initial_state: ArrayLike | None = None, *, seed: int | None = None) -> SimulationResult:
    """Simulate ``scenario`` from one initial state (shape (6,)) or a batch of them (shape (N, 6)).

    Parameters
    ----------
    scenario : Scenario
        The set-up (plant, trajectory, controller, engine settings).
    initial_state : array, optional
        ``(y, v_y, theta, omega, mu1_hat, mu2_hat)`` in m, m/s, rad, rad/s, 1, 1, or a stack of them.
        By default it is drawn from ``scenario.initial`` with ``seed`` (default ``scenario.initial.seed``).

    Returns
    -------
    SimulationResult
        Time-major arrays: (T, ...) for one run, (T, N, ...) for a batch.
    """
    if initial_state is None:
        z0 = scenario.draw_initial_state(seed)
    else:
        z0 = np.asarray(initial_state, dtype=float)
    batch = z0.ndim == 2
    z0 = np.atleast_2d(z0)
    if z0.shape[1] != N_STATE:
        raise ValueError(f"initial_state must have {N_STATE} entries per run, got shape {np.shape(initial_state)}")
    check_initial_states(scenario, z0)
    result = simulate_runs([scenario] * z0.shape[0], z0)
    return result if batch else result.run(0)


def check_initial_states(scenario: Scenario, z0: np.ndarray) -> None:
    """Finite states, and estimates inside the projection bound (property 1 assumes it)."""
    if not np.all(np.isfinite(z0)):
        raise ValueError("initial_state must be finite")
    if scenario.controller.type is ControllerType.ADAPTIVE:
        bound = scenario.controller.projection.bound
        if np.any(np.abs(z0[:, 4:]) > bound):
            raise ValueError(f"initial estimates {z0[np.any(np.abs(z0[:, 4:]) > bound, axis=1)][0, 4:].tolist()} lie "
                             f"outside the projection bound B + varsigma = {bound:g}")


def simulate_runs(scenarios: Sequence[Scenario], z0: ArrayLike) -> SimulationResult:
    """Simulate one run per scenario (they may differ in any parameter, but not in duration or engine).

    Returns a batch result (T, N, ...).
    """
    scenarios = tuple(scenarios)
    first = scenarios[0]
    for s in scenarios[1:]:
        if s.duration != first.duration or s.engine != first.engine:
            raise ValueError("all runs of a batch need the same duration and engine settings")
    z0 = np.asarray(z0, dtype=float).reshape(len(scenarios), N_STATE)
    for s, z in zip(scenarios, z0):
        check_initial_states(s, z[None, :])
    packed = pack_runs(list(scenarios), z0)
    t_out = first.output_times()
    start = time.perf_counter()
    z_out, events, counters = _run_packed(packed, first, t_out)
    elapsed = time.perf_counter() - start
    return SimulationResult(t=t_out, states=np.moveaxis(z_out, 0, 1), scenarios=scenarios, event_times=events,
                            counters=counters, batch=True, compute_seconds=elapsed)


def _run_packed(packed: PackedRuns, scenario: Scenario, t_out: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = packed.n_runs
    z_out = np.full((n, t_out.shape[0], N_STATE), np.nan)
    events = np.full((n, N_EVENTS), np.nan)
    counters = np.zeros((n, N_COUNTERS), dtype=np.int64)
    args = (packed.z0, packed.params, packed.traj, packed.mu0p_times, packed.mu0p_values, packed.mu0c_times,
            packed.mu0c_values)
    with np.errstate(all="ignore"):
        if scenario.engine.mode is Mode.CONTINUOUS:
            continuous.run_batch(*args, t_out, float(scenario.duration), z_out, events, counters)
        else:
            eng = scenario.engine
            n_samples = int(round(scenario.duration * eng.rate))
            stride = eng.stride
            n_keep = min(t_out.shape[0], n_samples // stride + 1)
            z_tmp = np.full((n, n_samples // stride + 1, N_STATE), np.nan)
            digital.run_batch(*args, stride, n_samples, z_tmp, events, counters)
            z_out[:, :n_keep] = z_tmp[:, :n_keep]
    return z_out, events, counters
