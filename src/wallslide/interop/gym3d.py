"""The caged quadrotor in space as a Gymnasium environment: ``wallslide/WallSlide3D-v0`` (extra ``gym``).

The agent takes the place of the supervisor and the wall law of a run in space (a scenario with a ``[space]``
table, docs/space.md) in the engine's digital mode: at each sample ``t_k = k / rate`` (``engine.rate``) it reads
the observation and commands the four rotor forces, which are held for one sample period while the engine's own
compiled plant of a run in space (the kernel ``space_hold_sample``, :func:`wallslide.engine.digital.hold_sample`:
RK4 sub-steps of ``engine.plant_substep``, the contacts with every surface, impacts located inside a sub-step
and mapped by (I1)-(I5), releases where a normal force reaches 0) integrates the rigid body.

Spaces
------
action : ``Box(-1, 1, (4,), float64)``
    The rotor forces ``f_i = f_min + (a_i + 1) / 2 (f_max - f_min)`` (N) of the vehicle's ``space.vehicle``
    (``f_min``, ``f_max``), rotors 1 to 4 of the quad-X (docs/spatial.md); their thrust and body moment (X1),
    ``T = sum f_i``, ``M = (d (f1 + f2 - f3 - f4), d (-f1 + f2 + f3 - f4), kappa (f1 - f2 + f3 - f4))`` with
    ``d = l / sqrt(2)``, is the command the scenario's actuator receives (``quadx``: allocated back to the rotors,
    which lag by ``tau_m``; ``ideal``: applied as it is).
observation : ``Box(low, high, (16 + S,), float64)``, :func:`observation_names` (S the scenario's surfaces; the
    bounds +-1e8, the quaternion's +-1, the contacts' [0, 1])
    What digital mode's wall law reads: the state ``x, y, z`` (m), ``vx, vy, vz`` (m/s, world), ``qw, qx, qy, qz``
    (the attitude, body to world), ``wx, wy, wz`` (body rates, rad/s); ``contact_j`` (1.0 while surface j is
    touched, else 0.0); the path's reference point ``x_d, y_d, z_d`` (m, world) at ``t_k`` (in the slide the
    path at ``t_k - t0``, ``t0`` the slide's start: 0 for a run that starts in contact; before it, the path's
    start).

Reward
------
Per step, with :class:`SpaceRewardWeights` ``w`` (``p_d``, ``v_d`` the path's point and velocity, 0 before the
slide): ``-dt (w.path |p - p_d|^2 + w.velocity |v - v_d|^2 +
w.angular_rate |omega|^2 + w.action |a|^2) + dt w.contact [the path's surface touched after the step] -
w.impact sum(v_n^2 over the step's impacts)`` (``v_n`` the contact point's normal speed before each impact).

Episodes
--------
``reset(seed=s)`` starts where ``fly_space(scenario, seed=s)`` starts (:func:`wallslide.space.draw_space_state`):
in contact with the scenario's surfaces when ``space.start = "contact"``, in free flight when it is ``"free"``
(the free-flight start: e.g. ``scenario="oblique-bump"``). ``options={"initial_state": (13 numbers)}`` starts at
that state instead (outside every surface; in contact with those the scenario starts on only if on them).
``terminated`` when the state diverges (beyond 1e8) or is not finite; ``truncated`` at the scenario's duration.
``info``: ``t``, ``forces`` (the four, N), ``thrust`` (N), ``moment`` (N m, body), ``impacts`` (this step's: ``t``,
``surface``, ``vn_before``, ``vn_after``, ``p_n``, ``p_t``, ``stick``), ``contacts`` (the surfaces touched).

:class:`SpaceControllerPolicy` flies the environment with the engine's own supervisor and wall law (the kernel
``space_control_sample`` on the environment's record): its episode is the engine's digital run, to rounding
(``tests/test_gym3d.py``: 1e-9 m).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

try:
    import gymnasium
    from gymnasium import spaces
except ModuleNotFoundError as err:  # pragma: no cover - exercised without the extra
    raise ModuleNotFoundError("wallslide.interop.gym3d needs gymnasium >= 1.0: pip install 'wallslide[gym]'",
                              name=err.name) from err

from .._validate import require_nonnegative
from ..engine.inputs import solver_settings
from ..engine.kernels import compile_error, fall_back, kernels_for
from ..layout import DIVERGENCE_LIMIT, INFO_COUNT, MAX_TRANSITIONS, N_INFO, N_LOG_COLUMNS
from . import reset_arguments, scenario_of

__all__ = ["OBSERVATIONS_BODY", "SPACE_ENV_ID", "SpaceControllerPolicy", "SpaceRewardWeights", "WallSlide3DEnv",
           "observation_names"]

SPACE_ENV_ID = "wallslide/WallSlide3D-v0"
#: the body's part of the observation, in order (then ``contact_j`` per surface, then the path's point)
OBSERVATIONS_BODY = ("x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "wx", "wy", "wz")


def _log_columns() -> dict[str, int]:
    from ..engine.spatial import SPACE_LOG_COLUMNS

    return {c: i for i, c in enumerate(SPACE_LOG_COLUMNS)}


#: where each entry of a transition's row of a run in space's log sits
LOG_COLUMN = _log_columns()


def observation_names(n_surfaces: int) -> tuple[str, ...]:
    """The observation's entries for a scenario of ``n_surfaces`` surfaces."""
    return OBSERVATIONS_BODY + tuple(f"contact_{j}" for j in range(n_surfaces)) + ("x_d", "y_d", "z_d")


@dataclass(frozen=True)
class SpaceRewardWeights:
    """Weights of the reward (module docstring); each >= 0."""

    path: float = 10.0  #: 1/(m^2 s), on |p - p_d|^2
    velocity: float = 1.0  #: s/m^2, on |v - v_d|^2
    angular_rate: float = 0.1  #: s/rad^2, on |omega|^2
    action: float = 0.01  #: 1/s, on |a|^2
    contact: float = 1.0  #: 1/s, paid while the path's surface is touched
    impact: float = 1.0  #: s^2/m^2, on each impact's v_n^2

    def __post_init__(self) -> None:
        for f in fields(self):
            require_nonnegative(f"reward_weights.{f.name}", getattr(self, f.name))


class WallSlide3DEnv(gymnasium.Env):  # type: ignore[misc]
    """``wallslide/WallSlide3D-v0``: the caged quadrotor of a run in space flown by its four rotor forces (module
    docstring). ``scenario``: a scenario with a ``[space]`` table (default ``wall-raster``), a built-in name or a
    TOML path; whatever its ``engine.mode``, the environment steps it as digital mode does."""

    metadata = {"render_modes": []}

    def __init__(self, scenario: Any = "wall-raster", *, reward_weights: SpaceRewardWeights | None = None,
                 render_mode: str | None = None) -> None:
        from ..space import space_parts

        super().__init__()
        if render_mode is not None:
            raise ValueError(f"render_mode = {render_mode!r}: WallSlide3DEnv renders nothing (use None)")
        self.scenario = scenario_of(scenario, "WallSlide3D-v0", space=True)
        if reward_weights is not None and not isinstance(reward_weights, SpaceRewardWeights):
            raise TypeError(f"reward_weights must be a SpaceRewardWeights, got {type(reward_weights).__name__}")
        self.reward_weights = reward_weights if reward_weights is not None else SpaceRewardWeights()
        self.render_mode = None
        plan = self.scenario.space
        veh = plan.vehicle
        self.f_min, self.f_max = float(veh.f_min), float(veh.f_max)
        if not self.f_max > self.f_min:
            raise ValueError(f"space.vehicle.f_max = {self.f_max:g} N: must exceed f_min = {self.f_min:g} N")
        self.rate = float(self.scenario.engine.rate)
        self.dt = 1.0 / self.rate
        self.n_samples = int(round(self.scenario.duration * self.rate))
        self.n_surfaces = len(plan.surfaces)
        self.observation_names = observation_names(self.n_surfaces)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float64)
        high = np.full(len(self.observation_names), DIVERGENCE_LIMIT)
        high[6:10] = 1.0 + 1e-9  # the unit quaternion (renormalised after every step; rounding kept inside)
        high[13:13 + self.n_surfaces] = 1.0
        low = -high
        low[13:13 + self.n_surfaces] = 0.0
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        self._parts = space_parts(self.scenario)
        self._kernels = kernels_for(self._parts)
        self._settings = solver_settings(self.scenario)
        self._z = np.full(0, np.nan)
        self._k = 0
        self._done = True
        self._seeded = False

    # --- actions -------------------------------------------------------------------------------------------
    def forces_of(self, action: ArrayLike) -> NDArray[np.float64]:
        """The rotor forces (N) of a normalised action (4 finite numbers in [-1, 1])."""
        a = np.asarray(action, dtype=float)
        if a.shape != (4,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be 4 finite numbers in [-1, 1], got {action!r}")
        if np.any(np.abs(a) > 1.0):
            raise ValueError(f"action = {a.tolist()!r}: every entry must lie in [-1, 1] (the rotors' limits)")
        return self.f_min + (a + 1.0) * 0.5 * (self.f_max - self.f_min)

    def action_of(self, forces: ArrayLike) -> NDArray[np.float64]:
        """The normalised action of four rotor forces (N), clipped to the action space."""
        f = np.asarray(forces, dtype=float)
        return np.clip(2.0 * (f - self.f_min) / (self.f_max - self.f_min) - 1.0, -1.0, 1.0)

    def wrench_of(self, forces: ArrayLike) -> tuple[float, tuple[float, float, float]]:
        """(X1): the thrust (N) and body moment (N m) of four rotor forces."""
        from ..spatial.quadx import allocation_matrix

        veh = self.scenario.space.vehicle
        w = allocation_matrix(veh.l, veh.kappa) @ np.asarray(forces, dtype=float)
        return float(w[0]), (float(w[1]), float(w[2]), float(w[3]))

    # --- episodes ------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[
            NDArray[np.float64], dict[str, Any]]:
        """Start at t = 0 where ``fly_space(scenario, seed=seed)`` starts (the first reset without a seed uses
        ``initial.seed``), or at ``options["initial_state"]`` (13 numbers: the body's states)."""
        from ..space import check_space_start, draw_space_state

        seed, state = reset_arguments(self, seed, options)
        super().reset(seed=seed)
        z = draw_space_state(self.scenario, self.np_random)
        if state is not None:
            body = np.asarray(state, dtype=float)
            if body.shape != (13,) or not np.all(np.isfinite(body)):
                raise ValueError(f"options['initial_state'] must be 13 finite numbers ({', '.join(OBSERVATIONS_BODY)}),"
                                 f" got {state!r}")
            z[:13] = body
        check_space_start(self.scenario, z)
        self._start(z)
        self._k = 0
        self._done = False
        return self._observation(), {"t": 0.0, "contacts": self._contacts(), "impacts": []}

    def step(self, action: ArrayLike) -> tuple[NDArray[np.float64], float, bool, bool, dict[str, Any]]:
        """Hold the rotor forces of ``action`` for one sample period (module docstring)."""
        if self._done:
            raise RuntimeError("the episode is over (or has not started): call reset() first")
        a = np.asarray(action, dtype=float)
        forces = self.forces_of(a)
        thrust, moment = self.wrench_of(forces)
        impacts = self._hold(thrust, moment)
        self._k += 1
        t = self._k * self.dt
        body = self._z[:13]
        diverged = not bool(np.all(np.isfinite(body)) and np.all(np.abs(body) < DIVERGENCE_LIMIT))
        terminated = diverged
        truncated = not terminated and self._k >= self.n_samples
        self._done = terminated or truncated
        path = self.path_point(t)
        obs = self._observation(path[0])
        reward = self._reward(a, impacts, path)
        if diverged:  # the observation stays finite; the episode is over
            obs = np.nan_to_num(obs, nan=0.0, posinf=DIVERGENCE_LIMIT, neginf=-DIVERGENCE_LIMIT)
            reward = float(np.nan_to_num(reward, nan=-DIVERGENCE_LIMIT))
        info = {"t": t, "forces": forces, "thrust": thrust, "moment": moment, "impacts": impacts,
                "contacts": self._contacts(), "diverged": diverged}
        return obs, reward, terminated, truncated, info

    # --- the engine's plant of a run in space ---------------------------------------------------------------
    def _arrays(self) -> tuple[Any, ...]:
        return (self._batch, 0, self._plan, self._surf, self._along, self._sv, self._log, self._info,
                self._channels)

    def _call(self, name: str, *args: Any) -> Any:
        """The kernel ``name`` on this run's arrays (plain Python if numba rejects a part, as the engine does)."""
        try:
            return getattr(self._kernels, name)(*self._arrays(), *args)
        except compile_error() as err:
            self._kernels = fall_back(self._parts, err)
            kept = (self._sv.copy(), self._log, self._info)
            self._pack(self._z)  # the records as plain Python reads them, the run's state kept
            self._sv[:] = kept[0]
            self._log, self._info = kept[1], kept[2]
            return getattr(self._kernels, name)(*self._arrays(), *args)

    def _pack(self, z: NDArray[np.float64]) -> None:
        from ..engine.spatial import N_SPACE_CHANNELS, SPACE_SV_DTYPE
        from ..space import pack_spaces

        compiled = self._kernels.compiled
        self._batch, self._plan, self._surf, self._along = pack_spaces([self.scenario], z[None, :], compiled)
        sv = np.zeros(1, dtype=SPACE_SV_DTYPE)
        self._sv = sv if compiled else sv.view(np.recarray)
        self._log = np.zeros((1, MAX_TRANSITIONS, N_LOG_COLUMNS))
        self._info = np.zeros((1, N_INFO))
        self._channels = np.full((1, 1, N_SPACE_CHANNELS), np.nan)

    def _start(self, z: NDArray[np.float64]) -> None:
        self._pack(z)
        self._z = np.array(z, dtype=float)
        self._call("space_start", self._z)

    def _hold(self, thrust: float, moment: tuple[float, float, float]) -> list[dict[str, Any]]:
        """One sample period of the plant with the wrench held; the impacts it logged."""
        from ..layout import TRANSITION_NAMES

        sv = self._sv
        sv["u1"][0] = thrust
        sv["mx"][0], sv["my"][0], sv["mz"][0] = moment
        self._info[0, INFO_COUNT] = 0.0  # this step's transitions only
        self._call("space_hold_sample", self._z, float(thrust), tuple(float(m) for m in moment), self._k,
                   self._settings)
        col = LOG_COLUMN
        impacts = []
        for row in self._log[0, :min(int(self._info[0, INFO_COUNT]), MAX_TRANSITIONS)]:
            kind = TRANSITION_NAMES.get(int(row[col["kind"]]), "")
            if kind.startswith("impact"):
                impacts.append({"t": float(row[col["t"]]), "surface": int(row[col["surface"]]),
                                "vn_before": float(row[col["vn_before"]]), "vn_after": float(row[col["vn_after"]]),
                                "p_n": float(row[col["p_n"]]), "p_t": float(row[col["p_t"]]),
                                "stick": bool(row[col["stick"]])})
        return impacts

    def _contacts(self) -> list[int]:
        return [int(j) for j in (self._sv["s0"][0], self._sv["s1"][0]) if j >= 0]

    def path_point(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The path's reference point (m, world) and velocity (m/s) at ``t``: the path at ``t - t0`` in the slide
        (``t0`` its start), its start before."""
        plan = self.scenario.space
        o, ta, tb = plan.frame(self.scenario.plant.vehicle.r)
        tau = max(0.0, t - float(self._sv["t0"][0])) if self._sliding() else 0.0
        ra, rb = plan.along.reference(tau), self.scenario.trajectory.reference(tau)
        moving = 1.0 if self._sliding() else 0.0
        return (o + float(ra.y_d) * ta + float(rb.y_d) * tb,
                moving * (float(ra.v_d) * ta + float(rb.v_d) * tb))

    def _sliding(self) -> bool:
        from ..layout import PHASE_SLIDE

        return int(self._sv["kind"][0]) == PHASE_SLIDE

    def _observation(self, p_d: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        touched = self._contacts()
        contact = [1.0 if j in touched else 0.0 for j in range(self.n_surfaces)]
        if p_d is None:
            p_d = self.path_point(self._k * self.dt)[0]
        return np.concatenate([self._z[:13], contact, p_d])

    def _reward(self, a: NDArray[np.float64], impacts: list[dict[str, Any]],
                path: tuple[NDArray[np.float64], NDArray[np.float64]]) -> float:
        """The step's reward (module docstring), ``path`` the path's point and velocity after it."""
        w = self.reward_weights
        p, v, om = self._z[0:3], self._z[3:6], self._z[10:13]
        p_d, v_d = path
        cost = (w.path * float((p - p_d) @ (p - p_d)) + w.velocity * float((v - v_d) @ (v - v_d))
                + w.angular_rate * float(om @ om) + w.action * float(a @ a))
        on = self.scenario.space.path_surface in self._contacts()
        reward = -self.dt * cost + (self.dt * w.contact if on else 0.0)
        reward -= w.impact * sum(d["vn_before"] ** 2 for d in impacts)
        return float(reward)


class SpaceControllerPolicy:
    """The engine's own supervisor and wall law as a policy of :class:`WallSlide3DEnv`: at each step the kernel
    ``space_control_sample`` on the environment's record (its supervisor's state and the estimates in its state
    vector, as the engine's digital loop keeps them) gives the command; its rotor forces are the action: those the
    quad-X actuator allocates (:func:`wallslide.spatial.quadx.allocate`, inside the rotors' limits), or for the
    ideal vehicle (X2) (a command outside the action space's range is clipped, and then differs from the engine's). Flown from
    ``reset(seed=s)``, the episode is ``fly_space(scenario, seed=s)`` in digital mode, to rounding."""

    def __init__(self, env: WallSlide3DEnv) -> None:
        if not isinstance(env, WallSlide3DEnv):
            raise TypeError(f"env must be a WallSlide3DEnv, got {type(env).__name__}")
        self.env = env
        self.out = np.zeros(8)

    def __call__(self, observation: ArrayLike | None = None) -> NDArray[np.float64]:
        from ..spatial.quadx import allocate, split_forces

        env = self.env
        env._call("space_control_sample", env._z, env._k, env._settings, self.out)
        u1, mx, my, mz = (float(x) for x in self.out[:4])
        veh = env.scenario.space.vehicle
        if veh.actuator == "quadx":  # the rotors' commands as the actuator allocates them (inside their limits)
            forces, _ = allocate(u1, mx, my, mz, veh.l, veh.kappa, veh.f_min, veh.f_max)
        else:  # the ideal vehicle applies the wrench as it is: (X2)
            c, rp, yaw = split_forces(u1, mx, my, mz, veh.l, veh.kappa)
            forces = c + np.asarray(rp) + np.asarray(yaw)
        return env.action_of(forces)


def register_env() -> None:
    """Register ``wallslide/WallSlide3D-v0`` with Gymnasium (done on import of :mod:`wallslide.interop.gym`)."""
    if SPACE_ENV_ID not in gymnasium.registry:
        gymnasium.register(id=SPACE_ENV_ID, entry_point="wallslide.interop.gym3d:WallSlide3DEnv",
                           kwargs={"scenario": "wall-raster"})


register_env()
