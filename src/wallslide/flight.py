"""Flying a scenario with a ``[flight]`` table: :func:`fly` for one run, :func:`fly_runs` for a batch.

Data flows as for :func:`wallslide.simulate`: scenario -> packed inputs (the engine's records and
tables, plus the flight plan's record and phase table) -> the compiled kernel of the scenario's parts
(:func:`wallslide.supervisor.fly_run`) -> a :class:`FlightResult`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .engine.inputs import new_stats, pack, records, solver_settings
from .engine.kernels import Parts, compile_error, fall_back, kernels_for, run_guarded, run_in_threads
from .layout import (EVENT_NAMES, FLIGHT_LEADING, FLIGHT_TRAILING, INFO_COUNT, LOG_COLUMNS, MAX_TRANSITIONS,
                     MODE_NAMES, N_EVENTS, N_FLIGHT_CHANNELS, N_INFO, N_LOG_COLUMNS, N_PLANT, PHASE_NAMES,
                     SUPERVISOR_DTYPE, TERMINATING, TR_PHASE, TRANSITION_NAMES)
from .scenario import Mode, Scenario
from .sensors import pack_sensors

__all__ = ["FlightResult", "fly", "fly_runs", "draw_flight_state"]


def draw_flight_state(scenario: Scenario, rng: np.random.Generator) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(z0, w0)``: the engine's state vector and ``(x, v_x)`` of one run, drawn with ``rng``.

    In contact (``flight.start = "contact"``) z0 is the usual draw around the trajectory's desired
    initial state (:meth:`InitialConditions.draw`) and x is on the wall. In free flight y, v_y, theta,
    omega are drawn around hover at the first phase's height (or y_d(0)): ``y`` + y_offset, v_y_offset,
    theta_offset and omega_offset around 0; then x = x0 + x_offset, v_x = vx_offset (draws in that order); the wall
    law's states at their start, the actuator's trimmed for hover (thrust m g, no torque).
    """
    plan = scenario.flight
    ini = scenario.initial
    if plan.start == "contact":
        z0 = scenario.initial_state_from(rng)
        return z0, np.array([plan.x_wall + scenario.plant.vehicle.r, 0.0])
    first = plan.phases[0]
    y_base = first.y if first.y is not None else float(scenario.reference0().y_d)
    z0 = np.empty(scenario.layout.size)
    for j, (fixed, rng_range, base) in enumerate(zip(
            (ini.y, ini.vy, ini.theta, ini.omega),
            (ini.y_offset, ini.vy_offset, ini.theta_offset, ini.omega_offset), (y_base, 0.0, 0.0, 0.0))):
        z0[j] = fixed if fixed is not None else base + rng.uniform(rng_range[0], rng_range[1])
    veh = scenario.plant.vehicle
    act = scenario.plant.actuator  # the actuator's states trimmed for hover (e.g. each rotor at m g / 2)
    actuator_states = tuple(act.initial_states(veh.m * veh.g, 0.0)) if type(act).states else ()
    z0[N_PLANT:] = (tuple(scenario.plant.law.initial_states()) + actuator_states
                    + ini.estimates_for(scenario.controller))
    x0 = plan.initial_x + rng.uniform(*plan.x_offset)
    vx0 = rng.uniform(*plan.vx_offset)
    return z0, np.array([x0, vx0])


@dataclass(frozen=True)
class FlightResult:
    """One flight or a batch of them.

    Attributes
    ----------
    t : array (T,)
        Output sample times, s.
    rows : array (N, T, C)
        Per run and sample: ``columns`` (x, vx, the engine's states, mode, phase, u1, u2, x_d, y_d,
        theta_ref, normal_force); NaN after a run stopped.
    columns : tuple of str
    transitions : list of list of dict
        Per run, every transition (impacts, detachments, phase switches) in time order.
    transitions_dropped : array (N,)
        Transitions beyond the log's capacity (MAX_TRANSITIONS), not kept.
    stop_reason : list of str
        Per run: ``completed``, or the first terminating event's name (:data:`wallslide.layout.EVENT_NAMES`:
        ``diverged``, ``divisor_nonpositive``, ``step_size_collapsed``, ``max_steps_reached``, ``interrupted``,
        ``wall_time_exceeded``, ``<part>_nonfinite``).
    t_stop : array (N,)
        When a run stopped early (NaN: it reached the end), s.
    scenarios : tuple of Scenario
    compute_seconds : float
    """

    t: NDArray[np.float64]
    rows: NDArray[np.float64]
    columns: tuple[str, ...]
    transitions: list[list[dict[str, Any]]]
    transitions_dropped: NDArray[np.int64]
    stop_reason: list[str]
    t_stop: NDArray[np.float64]
    scenarios: tuple[Scenario, ...]
    compute_seconds: float

    @property
    def n_runs(self) -> int:
        return int(self.rows.shape[0])

    def column(self, name: str, run: int = 0) -> NDArray[np.float64]:
        """One column of one run over time."""
        try:
            return self.rows[run, :, self.columns.index(name)]
        except ValueError:
            raise KeyError(f"no column '{name}' (columns: {', '.join(self.columns)})") from None

    def gap(self, run: int = 0) -> NDArray[np.float64]:
        """``x - r - x_wall`` at every sample, m (>= 0: no penetration)."""
        s = self.scenarios[run]
        return self.column("x", run) - s.plant.vehicle.r - s.flight.x_wall


def _log_rows(log: NDArray[np.float64], count: int) -> list[dict[str, Any]]:
    out = []
    for row in log[: min(count, MAX_TRANSITIONS)]:
        d: dict[str, Any] = dict(zip(LOG_COLUMNS, (float(v) for v in row)))
        kind = int(d["kind"])
        d["kind"] = TRANSITION_NAMES.get(kind, str(kind))
        d["phase"] = int(d["phase"])
        d["stick"] = bool(d["stick"])
        if kind == TR_PHASE:  # a phase switch: the new phase's kind and the mode at the switch
            d = {"t": d["t"], "kind": "phase", "phase": d["phase"], "phase_kind": PHASE_NAMES[int(row[3])],
                 "mode": MODE_NAMES[int(row[4])], "y": d["y"]}
        out.append(d)
    return out


def fly_runs(scenarios: Sequence[Scenario], z0: ArrayLike, w0: ArrayLike) -> FlightResult:
    """Fly one run per scenario (same parts, duration, engine settings and number of phases).

    ``z0`` (N, n): the engine's initial state of each run (``scenario.layout.names``); ``w0`` (N, 2): its
    ``(x, v_x)`` (m, m/s), a free start outside the wall (``x - r - x_wall >= 0``); N = len(scenarios).

    The engine's hybrid kernels fly them (:mod:`wallslide.engine.hybrid`): the same integrators, parts and checks
    as a slide's, with x and v_x stored after the actuator's states.
    """
    scenarios = tuple(scenarios)
    if not scenarios:
        raise ValueError("fly_runs needs at least one scenario")
    first = scenarios[0]
    for s in scenarios:
        if s.flight is None:
            raise ValueError(f"scenario {s.name!r} has no [flight] table: use wallslide.simulate")
    parts = Parts.of(first)
    n_ph = len(first.flight.phases)
    for s in scenarios:
        if Parts.of(s) != parts or s.duration != first.duration or s.engine != first.engine \
                or len(s.flight.phases) != n_ph or s.sensors.enabled != first.sensors.enabled:
            raise ValueError("all flights of a batch need the same parts, duration, engine settings, sensors and phases")
    n = len(scenarios)
    z0, w0 = _check_starts(scenarios, z0, w0)
    layout = first.layout
    n_plant = layout.n_plant_states
    state = engine_state(layout, z0, w0)
    settings = solver_settings(first)
    continuous = first.engine.mode is Mode.CONTINUOUS
    if continuous:
        t = first.output_times()
        n_out = t.shape[0]
    else:
        stride = settings.stride
        n_out = settings.n_samples // stride + 1
        t = np.round(np.arange(n_out) * stride / settings.rate, 12)
    cols = FLIGHT_LEADING + layout.names + FLIGHT_TRAILING
    start = time.perf_counter()
    ks = kernels_for(parts)

    def run(ks: Any) -> tuple[NDArray[np.float64], ...]:
        batch, plan, phases, gains, sv, log, info = pack_flights(scenarios, state, ks.compiled)
        z_out = np.full((n, n_out, state.shape[1]), np.nan)
        events = np.full((n, N_EVENTS), np.nan)
        stats = new_stats(n, ks.compiled)
        channels = np.full((n, n_out, N_FLIGHT_CHANNELS), np.nan)
        with np.errstate(all="ignore"):
            limits = {"stop": settings.stop, "max_wall_seconds": first.engine.max_wall_seconds,
                      "label": ks.parts.describe()}
            if continuous:
                run_in_threads(ks.run_flight_continuous, n, batch, plan, phases, gains, sv, t, float(first.duration),
                               settings, z_out, events, stats, log, info, channels, **limits)
            else:
                sensors = pack_sensors(scenarios, settings.n_samples)
                m_out = np.full((n, n_out if first.sensors.enabled else 0, N_PLANT), np.nan)
                sums = np.zeros((n, n_out, 2 + len(layout.controller)))
                modes = np.zeros((n, int(sensors.contact_delay.max(initial=0)) + 1))
                run_in_threads(ks.run_flight, n, batch, plan, phases, gains, sv, settings, sensors, z_out, m_out, events,
                               stats, sums, log, info, channels, modes, **limits)
        return z_out, events, log, info, channels

    if ks.compiled:
        try:
            z_out, events, log, info, channels = run_guarded(parts, lambda: run(ks))
        except compile_error() as err:
            ks = fall_back(parts, err)
    if not ks.compiled:
        z_out, events, log, info, channels = run_guarded(parts, lambda: run(ks))
    elapsed = time.perf_counter() - start
    rows = np.concatenate([z_out[:, :, n_plant:n_plant + 2], z_out[:, :, :n_plant], z_out[:, :, n_plant + 2:],
                           channels], axis=2)
    stopped = [_stop_of(e) for e in events]
    for i, (reason, t_stop) in enumerate(stopped):  # nothing after a run stopped is the model's
        if reason != "completed":
            rows[i, t > t_stop + 1e-12] = np.nan
    counts = info[:, INFO_COUNT].astype(np.int64)
    return FlightResult(t=t, rows=rows, columns=cols, transitions=[_log_rows(log[i], counts[i]) for i in range(n)],
                        transitions_dropped=np.maximum(0, counts - MAX_TRANSITIONS),
                        stop_reason=[r for r, _ in stopped], t_stop=np.array([ts for _, ts in stopped]),
                        scenarios=scenarios, compute_seconds=elapsed)


def engine_state(layout: Any, z0: NDArray[np.float64], w0: NDArray[np.float64]) -> NDArray[np.float64]:
    """A flight's engine state vectors (N, n + 2): the scenario's states ``z0`` (N, n) with ``w0 = (x, v_x)``
    (N, 2) stored after the actuator's states (:data:`wallslide.layout.FREE_STATES`)."""
    k = layout.n_plant_states
    return np.ascontiguousarray(np.concatenate([z0[:, :k], w0, z0[:, k:]], axis=1))


def pack_flights(scenarios: Sequence[Scenario], state: NDArray[np.float64], compiled: bool) -> tuple[Any, ...]:
    """What the flight kernels take beside their outputs: ``(batch, plan, phases, gains, sv, log, info)``: the
    engine's batch of ``state`` (:func:`engine_state`), the plans' records and phase tables, the free-flight
    controllers' gains, the supervisors' records, the transition logs and their counts (one per run)."""
    n = len(scenarios)
    batch = pack(scenarios, state, compiled)
    plan = records([s.flight.record() for s in scenarios], compiled)
    phases = np.ascontiguousarray(np.stack([s.flight.phase_table() for s in scenarios]))
    gains = records([s.flight.controller.parameters() for s in scenarios], compiled)
    sv = np.zeros(n, dtype=SUPERVISOR_DTYPE)
    sv = sv if compiled else sv.view(np.recarray)
    return batch, plan, phases, gains, sv, np.zeros((n, MAX_TRANSITIONS, N_LOG_COLUMNS)), np.zeros((n, N_INFO))


def _stop_of(events: NDArray[np.float64]) -> tuple[str, float]:
    """A flight's status and the time it stopped (NaN: it reached its end) from its event times: the first
    terminating event (:data:`wallslide.layout.TERMINATING`), by name (:data:`wallslide.layout.EVENT_NAMES`)."""
    first, when = "completed", math.inf
    for k in TERMINATING:
        if events[k] < when:
            first, when = EVENT_NAMES[k], float(events[k])
    return first, (when if first != "completed" else math.nan)


def _check_starts(scenarios: tuple[Scenario, ...], z0: ArrayLike, w0: ArrayLike) -> tuple[NDArray[np.float64],
                                                                                           NDArray[np.float64]]:
    """``z0``, ``w0`` as (N, n) and (N, 2) float arrays, or a ValueError naming the argument: the shapes,
    finite values, estimates inside the projection bound, and a free start outside the wall."""
    from .engine import check_initial_states

    n, size = len(scenarios), scenarios[0].layout.size
    arrays = []
    for name, value, width, what in (("z0", z0, size, ", ".join(scenarios[0].layout.names)), ("w0", w0, 2, "x, vx")):
        try:
            a = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise TypeError(f"{name} must be an array of floats, got {type(value).__name__}") from None
        if a.shape != (n, width):
            raise ValueError(f"{name} must have shape ({n}, {width}) (one row per scenario: {what}), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite, got {a[~np.all(np.isfinite(a), axis=1)][0].tolist()}")
        arrays.append(np.ascontiguousarray(a))
    z, w = arrays
    for i, s in enumerate(scenarios):
        check_initial_states(s, z[i:i + 1])
        gap = w[i, 0] - s.plant.vehicle.r - s.flight.x_wall
        if s.flight.start != "contact" and gap < -1e-12:
            raise ValueError(f"w0[{i}, 0] = x = {w[i, 0]:g} m starts inside the wall: the gap x - r - x_wall = "
                             f"{gap:g} m must be >= 0 (x_wall = {s.flight.x_wall:g} m, r = {s.plant.vehicle.r:g} m)")
    return z, w


def fly(scenario: Scenario, *, seed: int | None = None) -> FlightResult:
    """Fly ``scenario`` (it needs a ``[flight]`` table) once, its initial state drawn with ``seed``
    (default ``initial.seed``)."""
    if scenario.flight is None:
        raise ValueError(f"scenario {scenario.name!r} has no [flight] table: use wallslide.simulate")
    if seed is not None:
        scenario = scenario.with_seed(seed)
    z0, w0 = draw_flight_state(scenario, np.random.default_rng(scenario.initial.seed))
    return fly_runs([scenario], z0[None, :], w0[None, :])

