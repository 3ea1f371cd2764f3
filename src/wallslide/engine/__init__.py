"""The simulation engine: one entry point, :func:`simulate`, for one run or a batch.

Array-first: the same compiled kernel integrates one initial state or many (leading axis = run),
in parallel threads when numba is available. See :mod:`.continuous` and :mod:`.digital` for the two
modes, :mod:`.inputs` for how scenarios reach the kernels, and :mod:`.kernels` for how the kernels
are specialised on a scenario's controller and friction laws.
"""

from __future__ import annotations

import os
import time
import warnings
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import real_array
from ..layout import N_EVENTS, N_PLANT
from ..result import SimulationResult
from ..scenario import Mode, Scenario
from ..sensors import pack_sensors
from .inputs import new_stats, pack, solver_settings
from .invariants import check_projection_bound
from .stop import KernelStuck, request_stop
from .kernels import (N_CHANNELS, Kernels, Parts, PythonFallbackWarning, compile_error, fall_back, kernels_for,
                      run_guarded, run_in_threads)

__all__ = ["KernelStuck", "PythonFallbackWarning", "request_stop", "simulate", "simulate_runs"]


def simulate(scenario: Scenario | str | os.PathLike[str], initial_state: ArrayLike | None = None, *,
             seed: int | None = None) -> SimulationResult:
    """Simulate ``scenario`` from one initial state or a batch of them.

    Parameters
    ----------
    scenario : Scenario, or str or path
        The set-up (plant, trajectory, controller, engine settings), or the name of a built-in
        scenario or a TOML file, loaded with :func:`wallslide.load_scenario`.
    initial_state : array, optional
        ``(y, v_y, theta, omega, *estimates)`` in m, m/s, rad, rad/s and the estimates' units
        (``scenario.layout.names`` gives the order), shape (n,), or a stack of them, shape (N, n).
        By default it is drawn from ``scenario.initial`` with ``seed`` (default ``scenario.initial.seed``).
    seed : int, optional
        Seed of the initial-state draw, in [0, 2**63).

    Returns
    -------
    SimulationResult
        Time-major arrays: (T, ...) for one run, (T, N, ...) for a batch.
    """
    if isinstance(scenario, (str, os.PathLike)):
        from ..config import load

        scenario = load(scenario)
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario, a built-in scenario's name (e.g. 'sine') or a TOML file's "
                        f"path, got {type(scenario).__name__}")
    if scenario.flight is not None:
        raise ValueError(f"scenario {scenario.name!r} has a [flight] table: fly it with wallslide.fly")
    if initial_state is None:
        z0 = scenario.draw_initial_state(seed)
        if seed is not None:  # the result records the seed that drew its initial state
            scenario = scenario.with_seed(seed)
    else:
        if seed is not None:
            raise TypeError("give either initial_state or seed, not both")
        z0 = real_array("initial_state", initial_state)
    batch = z0.ndim == 2
    n = scenario.layout.size
    if z0.ndim not in (1, 2) or z0.shape[-1] != n or (batch and z0.shape[0] == 0):
        raise ValueError(f"initial_state must have shape ({n},) or (N, {n}) with N >= 1 (states "
                         f"{', '.join(scenario.layout.names)}), got shape {np.shape(initial_state)}")
    z0 = np.atleast_2d(z0)
    result = simulate_runs([scenario] * z0.shape[0], z0)
    return result if batch else result.run(0)


def check_initial_states(scenario: Scenario, z0: NDArray[np.float64]) -> None:
    """Finite states, and (for a projected controller) estimates inside the projection bound."""
    if not np.all(np.isfinite(z0)):
        raise ValueError("initial_state must be finite")
    ctl = scenario.controller
    if type(ctl).projected and ctl.projection is not None:
        est = z0[:, scenario.layout.estimates]
        bound = ctl.projection.bound
        outside = np.any(np.abs(est) > bound, axis=1)
        if np.any(outside):
            raise ValueError(f"initial estimates {est[outside][0].tolist()} lie outside the projection bound "
                             f"B + varsigma = {bound:g}")


def simulate_runs(scenarios: Sequence[Scenario], z0: ArrayLike) -> SimulationResult:
    """Simulate one run per scenario (they may differ in any parameter, but not in duration, engine
    settings or the kinds of their parts). Returns a batch result (T, N, ...)."""
    scenarios = tuple(scenarios)
    if not scenarios:
        raise ValueError("simulate_runs needs at least one scenario")
    first = scenarios[0]
    if any(s.flight is not None for s in scenarios):
        raise ValueError(f"scenario {first.name!r} has a [flight] table: fly it with wallslide.fly")
    parts = Parts.of(first)
    for s in scenarios[1:]:
        if s.duration != first.duration or s.engine != first.engine:
            raise ValueError("all runs of a batch need the same duration and engine settings")
        if Parts.of(s) != parts:
            raise ValueError("all runs of a batch need the same controller and friction laws")
        if s.sensors.enabled != first.sensors.enabled:
            raise ValueError("all runs of a batch need sensors on, or all off")
    layout = first.layout
    z0 = real_array("z0", z0)
    if z0.shape != (len(scenarios), layout.size):
        raise ValueError(f"z0 must have shape ({len(scenarios)}, {layout.size}) (one initial state per scenario: "
                         f"{', '.join(layout.names)}), got {z0.shape}")
    for s, z in zip(scenarios, z0):
        check_initial_states(s, z[None, :])
    t_out = first.output_times()
    start = time.perf_counter()
    ks = kernels_for(parts)
    if ks.compiled:
        try:
            z_out, events, stats, m_out, sums = run_guarded(parts, lambda: _run(ks, scenarios, z0, first, t_out))
        except compile_error() as err:  # a law numba cannot compile: the same code as plain Python
            ks = fall_back(parts, err)
    if not ks.compiled:
        z_out, events, stats, m_out, sums = run_guarded(parts, lambda: _run(ks, scenarios, z0, first, t_out))
    measured = None if m_out is None else np.moveaxis(m_out, 0, 1)
    check_projection_bound(scenarios, t_out, z_out, events)
    elapsed = time.perf_counter() - start
    return SimulationResult(t=t_out, states=np.moveaxis(z_out, 0, 1), scenarios=scenarios, layout=layout,
                            event_times=events, stats=np.asarray(stats), batch=True, compute_seconds=elapsed,
                            derive=_channel_function(ks, scenarios, t_out, measured), measured=measured,
                            sample_sums=None if sums is None else np.moveaxis(sums, 0, 1))


def _run(ks: Kernels, scenarios: tuple[Scenario, ...], z0: NDArray[np.float64], scenario: Scenario,
         t_out: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.void],
                                              NDArray[np.float64] | None, NDArray[np.float64] | None]:
    """The runs of a batch: states (N, T, n), event times, solver statistics, in digital mode with
    sensors what the controller read (N, T, 4) (None otherwise), and in digital mode the per-sample
    sums of :func:`.digital.sample_run` (N, T, 2 + estimates) (None in continuous mode)."""
    n = len(scenarios)
    batch = pack(scenarios, z0, ks.compiled)
    settings = solver_settings(scenario)
    z_out = np.full((n, t_out.shape[0], z0.shape[1]), np.nan)
    events = np.full((n, N_EVENTS), np.nan)
    stats = new_stats(n, ks.compiled)
    m_out = sums = None
    limits = {"stop": settings.stop, "max_wall_seconds": scenario.engine.max_wall_seconds,
              "label": ks.parts.describe()}
    with np.errstate(all="ignore"):
        if scenario.engine.mode is Mode.CONTINUOUS:
            run_in_threads(ks.run_continuous, n, batch, t_out, float(scenario.duration), settings, z_out, events,
                           stats, **limits)
        else:
            sensors = pack_sensors(scenarios, settings.n_samples)
            n_rows = settings.n_samples // settings.stride + 1
            n_keep = min(t_out.shape[0], n_rows)
            z_tmp = np.full((n, n_rows, z0.shape[1]), np.nan)
            m_tmp = np.full((n, n_rows if scenario.sensors.enabled else 0, N_PLANT), np.nan)
            s_tmp = np.zeros((n, n_rows, 2 + len(scenario.layout.controller)))
            run_in_threads(ks.run_digital, n, batch, settings, sensors, z_tmp, m_tmp, events, stats, s_tmp, **limits)
            z_out[:, :n_keep] = z_tmp[:, :n_keep]
            sums = np.zeros((n, t_out.shape[0], s_tmp.shape[2]))
            sums[:, :n_keep] = s_tmp[:, :n_keep]
            if scenario.sensors.enabled:
                m_out = np.full((n, t_out.shape[0], N_PLANT), np.nan)
                m_out[:, :n_keep] = m_tmp[:, :n_keep]
    return z_out, events, stats, m_out, sums


def _channel_function(ks: Kernels, scenarios: tuple[Scenario, ...], t_out: NDArray[np.float64],  # type: ignore[no-untyped-def]
                      measured: NDArray[np.float64] | None = None):
    """The derived channels of the result's samples, computed on demand by the same kernels (with
    sensors, the command from what the controller read: ``measured`` (T, N, 4))."""

    def derive(states: NDArray[np.float64]) -> NDArray[np.float64]:
        """``states`` (T, N, n) -> channels (T, N, N_CHANNELS)."""
        by_run = np.ascontiguousarray(np.moveaxis(states, 1, 0))
        out = np.full(by_run.shape[:2] + (N_CHANNELS,), np.nan)
        batch = pack(scenarios, by_run[:, 0], ks.compiled)
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", PythonFallbackWarning)
            m = (np.empty((by_run.shape[0], 0, N_PLANT)) if measured is None
                 else np.ascontiguousarray(np.moveaxis(measured, 1, 0)))
            run_in_threads(ks.channels, by_run.shape[0], batch, t_out, by_run, m, out, label=ks.parts.describe())
        return np.moveaxis(out, 0, 1)

    return derive

