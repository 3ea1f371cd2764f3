"""The caged quadrotor in space: :func:`fly_space` flies a scenario with a ``[space]`` table (the table, validated
once into a :class:`~wallslide.spaceplan.SpacePlan`, and its keys: :mod:`wallslide.spaceplan`, docs/space.md).

The plane's ``sine`` is ``sine-3d``'s special case: a wall of normal +x at 0, the path a = 0 and b = the sine,
the heading +x: the run stays in the vertical plane y = 0 and its z(t) is the plane's y(t).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .layout import MODE_NAMES, N_EVENTS, N_INFO, INFO_COUNT, MAX_TRANSITIONS, N_LOG_COLUMNS, TRANSITION_NAMES
from .layout import N_PLANT as _N_PLANT_2D
from .spaceplan import SpaceError, SpacePlan, Surface, Vehicle3D, plan_from_table, prepare_document  # noqa: F401

__all__ = ["SpaceBatch", "SpaceError", "SpacePlan", "SpaceResult", "Surface", "Vehicle3D", "check_space_start",
           "draw_space_state", "fly_space", "fly_spaces", "plan_from_table", "prepare_document", "state_names"]


# --- the run ------------------------------------------------------------------------------------------------------
def _rotation_to_quaternion(R: NDArray[np.float64]) -> NDArray[np.float64]:
    w = math.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    if w > 1e-6:
        return np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)])
    i = int(np.argmax(np.diag(R)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = math.sqrt(max(0.0, 1.0 + R[i, i] - R[j, j] - R[k, k])) * 2.0
    q = np.zeros(4)
    q[0] = (R[k, j] - R[j, k]) / s
    q[1 + i] = s / 4
    q[1 + j] = (R[j, i] + R[i, j]) / s
    q[1 + k] = (R[k, i] + R[i, k]) / s
    return q / np.linalg.norm(q)


def tilt_quaternion(theta: float, n: Any, t_a: Any, t_b: Any) -> NDArray[np.float64]:
    """The attitude tilted by ``theta`` (rad) into the surface from its tangent t_b, heading ``-n``... exactly the
    rotation by ``-theta`` about ``t_a`` applied to the surface's frame (for the wall of normal +x: the rotation
    by -theta about +y, the plane's theta)."""
    from .spatial.rotation import axis_angle_quaternion, quaternion_multiply

    base = np.column_stack([np.cross(np.asarray(t_a), np.asarray(t_b)), np.asarray(t_a), np.asarray(t_b)])
    q_base = _rotation_to_quaternion(base)
    return np.asarray(quaternion_multiply(axis_angle_quaternion(np.asarray(t_a, float), -theta), q_base))


def draw_space_state(scenario: Any, rng: np.random.Generator) -> NDArray[np.float64]:
    """The engine's state in space (:data:`wallslide.engine.spatial.SPACE_STATES`, rotors, estimates), drawn with
    ``rng`` exactly as the plane's (:meth:`Scenario.initial_state_from`): in contact, the plane's (y, v_y, theta,
    omega) become (b, v_b, the tilt into the surface, the rate about -t_a) on the path's surface at a = a0."""
    plan = scenario.space
    z2 = scenario.initial_state_from(rng)
    r = scenario.plant.vehicle.r
    n_rot = 4 if plan.vehicle.actuator == "quadx" else 0
    z = np.zeros(13 + n_rot + 2)
    z[13 + n_rot:] = z2[_N_PLANT_2D:_N_PLANT_2D + 2]
    veh = scenario.plant.vehicle
    if plan.start == "contact":
        o, ta, tb = plan.frame(r)
        a = float(plan.along.reference(0.0).y_d)
        va = float(plan.along.reference(0.0).v_d)
        z[0:3] = o + a * ta + z2[0] * tb
        z[3:6] = va * ta + z2[1] * tb
        for j in plan.contacts[1:]:  # a second contact (a corner): the start on its plane too
            sj = plan.surfaces[j]
            g = sj.gap(z[0:3], r)
            z[0:3] -= g * sj.n
            z[3:6] -= float(sj.n @ z[3:6]) * sj.n
        s = plan.surfaces[plan.path_surface]
        if plan.press == "tilt":
            q = tilt_quaternion(float(z2[2]), s.n, ta, tb)
        else:  # a ceiling or a floor: the wall law's desired attitude R_d at the start (W3)-(W4), N = N_d there,
            # turned by the drawn tilt offset about t_a
            from .spatial.rotation import axis_angle_quaternion, quaternion_multiply

            z[6:10] = (1.0, 0.0, 0.0, 0.0)
            R_d = first_command(scenario, z, terms=True)
            q = np.asarray(quaternion_multiply(axis_angle_quaternion(
                np.asarray(ta, float), -(float(z2[2]) - float(scenario.reference0().theta_d))),
                _rotation_to_quaternion(R_d)))
        z[6:10] = q
        from .spatial.rotation import quaternion_to_matrix

        R = quaternion_to_matrix(q)
        z[10:13] = R.T @ (-float(z2[3]) * np.asarray(ta))
    else:
        from .spatial.rotation import axis_angle_quaternion

        z[0:3] = plan.approach_start
        z[3:6] = plan.approach_velocity
        z[6:10] = axis_angle_quaternion(np.array([0.0, 0.0, 1.0]), plan.yaw)
        z[10:13] = (0.0, 0.0, plan.yaw_rate)
    if n_rot:  # the rotors trimmed: at the wall law's first command in contact, for hover in free flight
        from .spatial.quadx import allocate

        thrust, moment = veh.m * veh.g, np.zeros(3)
        if plan.start == "contact":
            thrust, moment = first_command(scenario, z)
        f, _ = allocate(thrust, moment[0], moment[1], moment[2], plan.vehicle.l, plan.vehicle.kappa,
                        plan.vehicle.f_min, plan.vehicle.f_max)
        z[13:17] = f
    return z


def first_command(scenario: Any, z: NDArray[np.float64], terms: bool = False) -> Any:
    """The wall law's (W1)-(W8) thrust (N) and moment (N m, body) at the start ``z`` (the numpy law,
    :class:`wallslide.spatial.WallControl`, with the controller's model and gains); its R_d with ``terms``."""
    from .space_certificate import wall_control
    from .spatial import WallReference

    plan = scenario.space
    mv = scenario.controller.model.vehicle
    wc = wall_control(scenario)
    o, ta, tb = plan.frame(mv.r)
    ra, rb = plan.along.reference(0.0), scenario.trajectory.reference(0.0)
    ref = WallReference(o + float(ra.y_d) * ta + float(rb.y_d) * tb, float(ra.v_d) * ta + float(rb.v_d) * tb,
                        float(ra.a_d) * ta + float(rb.a_d) * tb, np.asarray(plan.heading),
                        float(rb.theta_d) if plan.press == "tilt" else plan.press_force)
    n_rot = 4 if plan.vehicle.actuator == "quadx" else 0
    cmd = wc.command(z[0:3], z[3:6], z[6:10], z[10:13], z[13 + n_rot:15 + n_rot], ref)
    if terms:
        return np.asarray(cmd.terms.R_d)
    return float(cmd.thrust), np.asarray(cmd.moment)


def check_space_start(scenario: Any, z0: NDArray[np.float64]) -> None:
    """A start must be finite (its quaternion nonzero) and outside every surface (gap >= 0; in contact 0 on the
    touched ones); a ValueError naming the key and the value."""
    plan = scenario.space
    if not np.all(np.isfinite(z0)):
        bad = [k for k, v in zip(("x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "wx", "wy", "wz"), z0)
               if not math.isfinite(v)]
        raise SpaceError(f"initial state: {', '.join(bad) or 'a state'} = {[float(v) for v in z0[:13]]!r}: must be "
                         "finite (the quaternion too)")
    if not np.linalg.norm(z0[6:10]) > 1e-12:
        raise SpaceError(f"initial quaternion = {z0[6:10].tolist()!r}: must not be zero")
    r = scenario.plant.vehicle.r
    for j, s in enumerate(plan.surfaces):
        g = s.gap(z0[0:3], r)
        if g < -1e-9:
            raise SpaceError(f"space.surface[{j}] = normal {list(s.normal)}, offset {s.offset:g}: the start "
                             f"{z0[0:3].round(6).tolist()} is inside it (gap {g:.4g} m)")


@dataclass(frozen=True)
class SpaceResult:
    """One run in space: ``t`` (T,), ``rows`` (T, C) of ``columns`` (the states, then the channels), the transitions
    (impacts, releases, phase switches), ``stop_reason``, ``t_stop`` (NaN: completed), the scenario, compute time."""

    t: NDArray[np.float64]
    rows: NDArray[np.float64]
    columns: tuple[str, ...]
    transitions: list[dict[str, Any]]
    transitions_dropped: int
    stop_reason: str
    t_stop: float
    scenario: Any
    compute_seconds: float
    stats: dict[str, int]

    def column(self, name: str) -> NDArray[np.float64]:
        try:
            return self.rows[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(f"no column '{name}' (columns: {', '.join(self.columns)})") from None


def _records(rows: list[dict[str, Any]], compiled: bool) -> Any:
    from .engine.inputs import records

    return records(rows, compiled)


def _space_record(scenario: Any) -> dict[str, float]:
    """The plan's record of one run in space (:class:`wallslide.engine.spatial.Space`'s ``plan``)."""
    plan = scenario.space
    o, ta, tb = plan.frame(float(scenario.plant.vehicle.r))
    c = list(plan.contacts) + [-1]
    h = np.asarray(plan.heading) / np.linalg.norm(plan.heading)
    kx, kv, kR, kO = plan.geometric
    rec = {"n_surf": float(len(plan.surfaces)), "gimballed": float(plan.vehicle.gimballed),
           "start_contact": float(plan.start == "contact"), "c0": float(c[0]), "c1": float(c[1]),
           "blend_time": plan.blend_time, "press_depth": plan.press_depth, "h_x": h[0], "h_y": h[1], "h_z": h[2],
           "force_press": float(plan.press == "force"), "press_n": plan.press_force,
           "path_surface": float(plan.path_surface), "ta_x": ta[0], "ta_y": ta[1], "ta_z": ta[2], "tb_x": tb[0],
           "tb_y": tb[1], "tb_z": tb[2], "o_x": o[0], "o_y": o[1], "o_z": o[2], "va_x": plan.approach_velocity[0],
           "va_y": plan.approach_velocity[1], "va_z": plan.approach_velocity[2], "yaw0": plan.yaw,
           "yaw_rate": plan.yaw_rate, "k_x": kx, "k_v": kv, "k_R": kR, "k_Omega": kO}
    return {k: float(v) for k, v in rec.items()}


def pack_spaces(scenarios: Sequence[Any], z0: NDArray[np.float64], compiled: bool) -> tuple[Any, ...]:
    """The engine's batch of runs in space (one per scenario, ``z0`` (N, n) their starts), the plans' records,
    the surfaces (N, S, 8) and the paths' a-tables (padded as the trajectories are)."""
    from .controllers.tilt_guard import NO_GUARD
    from .engine.inputs import Batch, _pad_rows, _pad_schedules, _projection, same_friction

    def vehicle(v: Any, mv3: Any) -> dict[str, float]:
        return {"m": float(v.m), "J": mv3.J[1], "Jx": mv3.J[0], "Jy": mv3.J[1], "Jz": mv3.J[2], "r": float(v.r),
                "g": float(v.g), "drag": mv3.drag, "l": mv3.l, "kappa": mv3.kappa, "f_min": mv3.f_min,
                "f_max": mv3.f_max, "tau_m": mv3.tau_m}

    mp_t, mp_v = _pad_schedules([(s.plant.mu0.switch_times, s.plant.mu0.values) for s in scenarios])
    mc_t, mc_v = _pad_schedules([(s.controller.model.mu0.switch_times, s.controller.model.mu0.values)
                                 for s in scenarios])
    batch = Batch(
        z0=np.ascontiguousarray(z0),
        vehicle=_records([vehicle(s.plant.vehicle, s.space.vehicle) for s in scenarios], compiled),
        friction=_records([s.plant.law.parameters() for s in scenarios], compiled),
        model_vehicle=_records([vehicle(s.controller.model.vehicle, s.space.vehicle) for s in scenarios], compiled),
        model_friction=_records([s.controller.model.law.parameters() for s in scenarios], compiled),
        gains=_records([s.controller.parameters() for s in scenarios], compiled),
        projection=_records([_projection(s.controller.projection) for s in scenarios], compiled),
        same_friction=np.array([same_friction(s) for s in scenarios]),
        tilt=_records([NO_GUARD] * len(scenarios), compiled),
        traj=np.ascontiguousarray(_pad_rows([s.trajectory.table() for s in scenarios])),
        mu0p_times=mp_t, mu0p_values=mp_v, mu0c_times=mc_t, mu0c_values=mc_v)
    surf = np.array([[[*f.normal, f.offset, f.mu0, f.restitution, f.plastic_speed] for f in s.space.surfaces]
                     for s in scenarios])
    along = _pad_rows([s.space.along.table() for s in scenarios])
    return batch, _records([_space_record(s) for s in scenarios], compiled), np.ascontiguousarray(surf), \
        np.ascontiguousarray(along)


def space_parts(scenario: Any) -> Any:
    from .actuators import Ideal
    from .engine.kernels import Parts

    return Parts(type(scenario.controller), type(scenario.plant.law), type(scenario.controller.model.law),
                 tilt_guard=False, actuator=Ideal, spatial=scenario.space.vehicle.actuator)


def state_names(scenario: Any) -> tuple[str, ...]:
    from .engine.spatial import ROTOR_STATES, SPACE_STATES

    rot = ROTOR_STATES if scenario.space.vehicle.actuator == "quadx" else ()
    return SPACE_STATES + rot + tuple(type(scenario.controller).estimates)


@dataclass(frozen=True)
class SpaceBatch:
    """Runs in space flown together (:func:`fly_spaces`): ``t`` (T,), ``rows`` (N, T, C) of ``columns``, per run
    its transitions, dropped transitions, stop reason, stop time (NaN: completed) and solver counts; the
    scenarios and the batch's compute time. :meth:`run` is one run as :func:`fly_space` returns it."""

    t: NDArray[np.float64]
    rows: NDArray[np.float64]
    columns: tuple[str, ...]
    transitions: list[list[dict[str, Any]]]
    transitions_dropped: list[int]
    stop_reason: list[str]
    t_stop: NDArray[np.float64]
    scenarios: tuple[Any, ...]
    compute_seconds: float
    stats: list[dict[str, int]]

    def __len__(self) -> int:
        return len(self.scenarios)

    def run(self, i: int) -> SpaceResult:
        return SpaceResult(self.t, self.rows[i], self.columns, self.transitions[i], self.transitions_dropped[i],
                           self.stop_reason[i], float(self.t_stop[i]), self.scenarios[i], self.compute_seconds,
                           self.stats[i])


def fly_space(scenario: Any, *, seed: int | None = None, z0: Any = None) -> SpaceResult:
    """Fly a scenario with a ``[space]`` table once, its start drawn with ``seed`` (default ``initial.seed``) or
    given as ``z0`` (:func:`state_names`), in the engine's mode (digital or continuous) of its ``[engine]``."""
    scenario, z0 = _space_start(scenario, seed, z0)
    return fly_spaces([scenario], z0[None, :]).run(0)


def fly_spaces(scenarios: Sequence[Any], z0: Any) -> SpaceBatch:
    """Fly one run in space per scenario (the same parts, duration, engine settings and number of surfaces), from
    the starts ``z0`` (N, n) (:func:`state_names`; each checked as :func:`check_space_start` checks it), in the
    engine's kernels: the runs are split among its threads, and each run's numbers do not depend on the batch."""
    from .engine.inputs import new_stats, solver_settings
    from .engine.kernels import compile_error, fall_back, kernels_for, run_guarded, run_in_threads
    from .engine.spatial import N_SPACE_CHANNELS, SPACE_CHANNELS, SPACE_SV_DTYPE
    from .flight import _stop_of
    from .scenario import Mode
    from .sensors import pack_sensors

    scenarios = tuple(scenarios)
    z0 = _check_batch(scenarios, z0)
    first, n = scenarios[0], len(scenarios)
    names = state_names(first)
    parts = space_parts(first)
    settings = solver_settings(first)
    continuous = first.engine.mode is Mode.CONTINUOUS
    if continuous:
        t = first.output_times()
    else:
        n_out = settings.n_samples // settings.stride + 1
        t = np.round(np.arange(n_out) * settings.stride / settings.rate, 12)
    n_out = t.shape[0]
    start = time.perf_counter()
    ks = kernels_for(parts)

    def run(ks: Any) -> tuple[Any, ...]:
        batch, plan, surf, along = pack_spaces(scenarios, z0, ks.compiled)
        sv = np.zeros(n, dtype=SPACE_SV_DTYPE)
        sv = sv if ks.compiled else sv.view(np.recarray)
        z_out = np.full((n, n_out, len(names)), np.nan)
        events = np.full((n, N_EVENTS), np.nan)
        stats = new_stats(n, ks.compiled)
        log = np.zeros((n, MAX_TRANSITIONS, N_LOG_COLUMNS))
        info = np.zeros((n, N_INFO))
        channels = np.full((n, n_out, N_SPACE_CHANNELS), np.nan)
        limits = {"stop": settings.stop, "max_wall_seconds": first.engine.max_wall_seconds,
                  "label": ks.parts.describe()}
        with np.errstate(all="ignore"):
            if continuous:
                run_in_threads(ks.run_space_continuous, n, batch, plan, surf, along, sv, t, float(first.duration),
                               settings, z_out, events, stats, log, info, channels, **limits)
            else:
                sensors = pack_sensors(scenarios, settings.n_samples)
                m_out = np.full((n, 0, _N_PLANT_2D), np.nan)
                sums = np.zeros((n, n_out, 4))
                run_in_threads(ks.run_space, n, batch, plan, surf, along, sv, settings, sensors, z_out, m_out, events,
                               stats, sums, log, info, channels, **limits)
        return z_out, events, log, info, channels, stats

    if ks.compiled:
        try:
            out = run_guarded(parts, lambda: run(ks))
        except compile_error() as err:
            ks = fall_back(parts, err)
    if not ks.compiled:
        out = run_guarded(parts, lambda: run(ks))
    z_out, events, log, info, channels, stats = out
    elapsed = time.perf_counter() - start
    rows = np.concatenate([z_out, channels], axis=2)
    stopped = [_stop_of(e) for e in events]
    for i, (reason, t_stop) in enumerate(stopped):  # nothing after a run stopped is the model's
        if reason != "completed":
            rows[i, t > t_stop + 1e-12] = np.nan
    counts = info[:, INFO_COUNT].astype(np.int64)
    return SpaceBatch(t, rows, names + SPACE_CHANNELS, [_space_transitions(log[i], int(counts[i])) for i in range(n)],
                      [max(0, int(c) - MAX_TRANSITIONS) for c in counts], [r for r, _ in stopped],
                      np.array([ts for _, ts in stopped]), scenarios, elapsed,
                      [{k: int(stats[i][k]) for k in stats.dtype.names} for i in range(n)])


def _check_batch(scenarios: tuple[Any, ...], z0: Any) -> NDArray[np.float64]:
    """The starts ``z0`` of a batch of runs in space as an (N, n) array, after the checks: scenarios with a
    ``[space]`` table, alike in parts, duration, engine settings, surfaces and states; each start as
    :func:`check_space_start` wants it. A ValueError naming what differs."""
    if not scenarios:
        raise ValueError("fly_spaces needs at least one scenario")
    first = scenarios[0]
    for s in scenarios:
        if getattr(s, "space", None) is None:
            raise ValueError(f"scenario {s.name!r} has no [space] table: use wallslide.simulate or wallslide.fly")
    names, parts = state_names(first), space_parts(first)
    for s in scenarios[1:]:
        if space_parts(s) != parts or s.duration != first.duration or s.engine != first.engine \
                or len(s.space.surfaces) != len(first.space.surfaces) or state_names(s) != names:
            raise ValueError("all runs in space of a batch need the same parts, duration, engine settings, "
                             "number of surfaces and states")
    z0 = np.asarray(z0, dtype=float)
    if z0.shape != (len(scenarios), len(names)):
        raise ValueError(f"z0 must have shape ({len(scenarios)}, {len(names)}) ({', '.join(names)}), got {z0.shape}")
    for s, z in zip(scenarios, z0):
        check_space_start(s, z)
    return z0


def _space_start(scenario: Any, seed: int | None, z0: Any) -> tuple[Any, NDArray[np.float64]]:
    """The scenario (with ``seed``, if given) and its start: ``z0`` (its shape checked), or drawn from the seed."""
    if getattr(scenario, "space", None) is None:
        raise ValueError(f"scenario {scenario.name!r} has no [space] table: use wallslide.simulate or wallslide.fly")
    if z0 is None:
        if seed is not None:
            scenario = scenario.with_seed(seed)
        z0 = draw_space_state(scenario, np.random.default_rng(scenario.initial.seed))
    z0 = np.asarray(z0, dtype=float)
    names = state_names(scenario)
    if z0.shape != (len(names),):
        raise ValueError(f"z0 must have shape ({len(names)},) ({', '.join(names)}), got {z0.shape}")
    return scenario, z0


def _space_transitions(log: NDArray[np.float64], count: int) -> list[dict[str, Any]]:
    """A run in space's transition log (:data:`.engine.spatial.SPACE_LOG_COLUMNS`) as named rows."""
    from .engine.spatial import SPACE_LOG_COLUMNS

    transitions = []
    for row in log[: min(count, MAX_TRANSITIONS)]:
        d: dict[str, Any] = dict(zip(SPACE_LOG_COLUMNS, (float(v) for v in row)))
        d["kind"] = TRANSITION_NAMES.get(int(d["kind"]), str(int(d["kind"])))
        if d["kind"] == "phase":
            d = {"t": d["t"], "kind": "phase", "phase": int(row[2]), "phase_kind": ("approach" if int(row[3]) == 1
                                                                                   else "slide"),
                 "mode": MODE_NAMES[int(row[4])]}
        else:
            d["surface"] = int(d["surface"])
            d["stick"] = bool(d["stick"])
        transitions.append(d)
    return transitions
