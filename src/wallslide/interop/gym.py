"""A Gymnasium environment for any scenario: ``wallslide/WallSlide-v0`` (extra ``gym``).

The agent takes the controller's place in the engine's digital mode: at each sample ``t_k = k / rate``
(``engine.rate`` of the scenario) it reads the observation and commands thrust and torque, which
are held for one sample period while the plant, eq. (1) with the scenario's true vehicle, wall and
mu0 schedule, is integrated by the engine's own compiled RK4 sub-steps (``engine.plant_substep``),
exactly as :func:`wallslide.simulate` holds a controller's command in digital mode.

Importing this module registers the environment (Gymnasium 1.x has no plug-in discovery by entry
points; see ``docs/interop.md``)::

    import gymnasium
    env = gymnasium.make("wallslide.interop.gym:wallslide/WallSlide-v0", scenario="sine")

or, after ``import wallslide.interop.gym``, ``gymnasium.make("wallslide/WallSlide-v0", scenario=...)``.

Spaces
------
action : ``Box(-1, 1, (2,), float64)``
    Normalised ``(a1, a2)``: thrust ``u1 = (a1 + 1) / 2 * u1_max`` in [0, u1_max] (N) and torque
    ``u2 = a2 * u2_max`` in [-u2_max, u2_max] (N m). Defaults from the true vehicle:
    ``u1_max = 4 m g`` (thrust-to-weight ratio 4) and ``u2_max = m g r`` (the vehicle's weight at
    the cage radius). Actions outside [-1, 1], of another shape or not finite raise ValueError.
    On a vehicle with rotors (``[actuator] type = "rotors"``, :mod:`wallslide.actuators`) the action
    is the two rotor forces instead: ``f_i = f_min + (a_i + 1) / 2 (f_max - f_min)`` (N), giving
    ``u1 = f1 + f2`` and ``u2 = l (f2 - f1)`` (eqs. (A1)-(A2)); with motor lag these are the
    commanded forces, and the rotors follow them with the time constant ``tau_m`` (their forces are
    in ``info["f1"]``, ``info["f2"]``).
observation : ``Box(float64, (8,))``
    ``(y, vy, theta, omega, y_d, v_d, a_d, theta_d)`` at ``t_k``: the plant's state (m, m/s, rad,
    rad/s) and the desired trajectory (m, m/s, m/s^2, rad). Bounds: +-1e8 (the engine's divergence
    limit: an episode ends when a state reaches it) for the first seven, [0, pi/4] for theta_d.
    With the scenario's sensors on (``[sensors]``, :mod:`wallslide.sensors`) the first four are what
    the sensors read, exactly as the engine's digital mode gives them to a controller (noise, bias,
    delay, quantisation); the true state is then ``info["state"]``. The noise of an episode is drawn
    at ``reset`` from the seed the engine would use for that seed (``reset(seed=s)`` reads what a
    digital run with ``initial.seed = s`` reads; a reset without a seed draws a seed from
    ``np_random``).

Reward, termination
-------------------
``reward = -dt (w_y e_y^2 + w_v e_v^2 + w_theta e_theta^2 + w_omega omega^2 + w_u |a|^2)`` with
``dt = 1 / rate``, the errors ``e = state - desired`` after the step (the true state), ``a`` the normalised action
and the weights of :class:`RewardWeights`; a return approximates minus the integral of the cost
over the episode, whatever the rate.

``terminated`` when the engine's checks (:func:`wallslide.engine.closed_loop.record_events`) find
contact lost (``N = u1 sin(theta) <= 0``), a divergence (a state or the thrust non-finite or beyond
1e8), or the tilt outside [0, pi/4] (which the engine records without stopping a run; an agent
that leaves Assumption 1 ends its episode). They run at the start of each step with the new action
(as the engine checks each sample with its new command; the plant is then not advanced) and at its
end with the held action. ``truncated`` at the scenario's duration.

``reset(seed=...)`` seeds the environment's ``np_random`` (a ``numpy.random.Generator``) and draws
the initial state with it as the scenario does (:meth:`wallslide.InitialConditions.draw`): the
first reset without a seed uses the scenario's ``initial.seed``, so ``reset()`` then
``reset(seed=s)`` give the engine's initial states for seeds ``initial.seed`` and ``s``.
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
    raise ModuleNotFoundError("wallslide.interop.gym needs gymnasium >= 1.0: pip install 'wallslide[gym]'",
                              name=err.name) from err

from .._validate import require_nonnegative, require_positive
from ..controllers import Command, Controller
from ..engine.closed_loop import TILT_MAX, plain_update, projected_update, record_events
from ..engine.inputs import pack, solver_settings
from ..engine.kernels import Parts, compile_error, fall_back, kernels_for
from ..layout import DIVERGENCE_LIMIT, EV_TILT, EVENT_NAMES, N_EVENTS, N_PLANT, PLANT_STATES
from ..actuators.base import desaturate, wrench
from ..sensors import read
from ..trajectories import Reference
from . import reset_arguments, scenario_of

__all__ = ["APPROACH_ENV_ID", "APPROACH_OBSERVATIONS", "ApproachWeights", "ENV_ID", "OBSERVATIONS",
           "ControllerPolicy", "RewardWeights", "WallApproachEnv", "WallSlideEnv", "register_envs"]

ENV_ID = "wallslide/WallSlide-v0"
APPROACH_ENV_ID = "wallslide/WallApproach-v0"
#: names of the observation's entries, in order
OBSERVATIONS = PLANT_STATES + ("y_d", "v_d", "a_d", "theta_d")
#: thrust-to-weight ratio of the default u1_max
THRUST_TO_WEIGHT = 4.0


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the cost whose negative, times the sample period, is the reward (all >= 0).

    Attributes
    ----------
    position : float
        On ``(y - y_d)^2``, 1/m^2.
    velocity : float
        On ``(vy - v_d)^2``, s^2/m^2.
    tilt : float
        On ``(theta - theta_d)^2``, 1/rad^2.
    angular_rate : float
        On ``omega^2`` (the desired angular velocity is 0), s^2/rad^2.
    action : float
        On ``a1^2 + a2^2``, the normalised action (dimensionless).
    """

    position: float = 1.0
    velocity: float = 0.1
    tilt: float = 1.0
    angular_rate: float = 0.01
    action: float = 0.01

    def __post_init__(self) -> None:
        for f in fields(self):
            require_nonnegative(f"reward_weights.{f.name}", getattr(self, f.name))


class WallSlideEnv(gymnasium.Env):  # type: ignore[misc]
    """The plant of a scenario, sampled and held as in the engine's digital mode (see the module docstring).

    Parameters
    ----------
    scenario : str, Path or Scenario
        A built-in scenario name (``"sine"``, ``"piecewise"``, ``"texture"``), a scenario file, or a
        :class:`~wallslide.Scenario`. Its plant, trajectory, duration, ``engine.rate`` and
        ``engine.plant_substep`` are used (whatever its ``engine.mode``); its controller only names
        the compiled kernels and is otherwise unused. A scenario with a ``[flight]`` is refused
        (``ValueError`` naming ``flight``): the environment steps the wall slide only.
    u1_max : float, optional
        Largest thrust, N (default ``4 m g`` of the true vehicle).
    u2_max : float, optional
        Largest torque magnitude, N m (default ``m g r``).
    reward_weights : RewardWeights, optional
        Weights of the reward (default :class:`RewardWeights`).
    render_mode : None
        No rendering is implemented.
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario: Any = "sine", *, u1_max: float | None = None, u2_max: float | None = None,
                 reward_weights: RewardWeights | None = None, render_mode: str | None = None) -> None:
        super().__init__()
        if render_mode is not None:
            raise ValueError(f"render_mode = {render_mode!r}: WallSlideEnv renders nothing (use None)")
        self.scenario = scenario_of(scenario, "the Gymnasium environment")
        if type(self.scenario.plant.law).states:
            raise ValueError(f"scenario.plant.law = {type(self.scenario.plant.law).name}: a friction law with states "
                             "(stiff, continuous mode only) cannot be stepped sample by sample")
        act = self.scenario.plant.actuator
        self.rotor_limits = act.limits()  #: (f_min, f_max) per rotor (N) when the action is rotor forces, else None
        if self.rotor_limits is not None and (u1_max is not None or u2_max is not None):
            raise ValueError("u1_max, u2_max: the action of a vehicle with rotors is its rotor forces, scaled to "
                             f"[f_min, f_max] = {list(self.rotor_limits)} N (leave u1_max, u2_max out)")
        self._n_plant = N_PLANT + len(type(act).states)  # the plant's states and the actuator's (rotor forces)
        veh = self.scenario.plant.vehicle
        self.u1_max = float(THRUST_TO_WEIGHT * veh.m * veh.g if u1_max is None else u1_max)
        self.u2_max = float(veh.m * veh.g * veh.r if u2_max is None else u2_max)
        require_positive("u1_max", self.u1_max)
        require_positive("u2_max", self.u2_max)
        if reward_weights is not None and not isinstance(reward_weights, RewardWeights):
            raise TypeError(f"reward_weights must be a RewardWeights, got {type(reward_weights).__name__}")
        self.reward_weights = reward_weights if reward_weights is not None else RewardWeights()
        self.render_mode = None
        self.settings = solver_settings(self.scenario)
        self.rate = float(self.settings.rate)  #: samples per second, Hz
        self.dt = 1.0 / self.rate  #: sample period, s
        self.n_samples = int(self.settings.n_samples)  #: steps in a full episode
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
        low = np.full(len(OBSERVATIONS), -DIVERGENCE_LIMIT)
        high = np.full(len(OBSERVATIONS), DIVERGENCE_LIMIT)
        low[-1], high[-1] = 0.0, TILT_MAX
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        self._check_reference_bounds()
        self._parts = Parts.of(self.scenario)
        self._kernels = kernels_for(self._parts)
        self._batch = pack([self.scenario], np.zeros((1, self.scenario.layout.size)), self._kernels.compiled)
        self._z = np.full(self._n_plant, np.nan)
        self._k = 0
        self._events = np.full(N_EVENTS, np.nan)
        self._done = True
        self._seeded = False

    # --- actions ---------------------------------------------------------------------------------
    def inputs_of(self, action: ArrayLike) -> tuple[float, float]:
        """``(u1, u2)`` in N and N m of a normalised action (checked: shape (2,), finite, in [-1, 1])."""
        a = self._checked(action)
        if self.rotor_limits is not None:
            lo, hi = self.rotor_limits
            f1, f2 = (lo + (a + 1.0) * 0.5 * (hi - lo)).tolist()
            u1, u2 = wrench(f1, f2, self.scenario.plant.actuator.l)
            return float(u1), float(u2)
        return float((a[0] + 1.0) * 0.5 * self.u1_max), float(a[1] * self.u2_max)

    @staticmethod
    def _checked(action: ArrayLike) -> NDArray[np.float64]:
        try:
            a = np.asarray(action, dtype=float)
        except (TypeError, ValueError):
            raise TypeError(f"action must be two numbers (a1, a2) in [-1, 1], got {action!r}") from None
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,) (normalised thrust and torque), got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action = {a.tolist()}: must be finite")
        if np.any(np.abs(a) > 1.0):
            raise ValueError(f"action = {a.tolist()}: must lie in [-1, 1] (the action space)")
        return a

    def action_of(self, u1: float, u2: float) -> NDArray[np.float64]:
        """The normalised action commanding thrust ``u1`` (N) and torque ``u2`` (N m); ValueError if
        either lies outside [0, u1_max] or [-u2_max, u2_max]. On a vehicle with rotors: the action of
        the rotor forces the actuator makes of that command (its attitude-first desaturation,
        :func:`wallslide.actuators.base.desaturate`), so any command has an action."""
        u1, u2 = float(u1), float(u2)
        if self.rotor_limits is not None:
            lo, hi = self.rotor_limits
            act = self.scenario.plant.actuator
            f1, f2, _ = desaturate(u1, u2, lo, hi, act.l)
            return np.clip(np.array([2.0 * (f1 - lo) / (hi - lo) - 1.0, 2.0 * (f2 - lo) / (hi - lo) - 1.0]), -1.0, 1.0)
        if not (0.0 <= u1 <= self.u1_max):
            raise ValueError(f"u1 = {u1!r} N: outside the action range [0, u1_max = {self.u1_max:g}] N")
        if not (-self.u2_max <= u2 <= self.u2_max):
            raise ValueError(f"u2 = {u2!r} N m: outside the action range [-u2_max, u2_max], u2_max = "
                             f"{self.u2_max:g} N m")
        return np.array([2.0 * u1 / self.u1_max - 1.0, u2 / self.u2_max])

    # --- the Gymnasium API -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[
            NDArray[np.float64], dict[str, Any]]:
        """Start an episode at t = 0 from the scenario's initial-state draw (see the module docstring).

        Parameters
        ----------
        seed : int, optional
            Seeds ``np_random`` (the first reset without one uses the scenario's ``initial.seed``).
        options : dict, optional
            ``{"initial_state": (y, vy, theta, omega)}`` starts from that state instead of a draw (with
            lagged rotors also their forces: ``(y, vy, theta, omega, f1, f2)``).
        """
        seed, state = reset_arguments(self, seed, options)
        super().reset(seed=seed)
        sensors = self.scenario.sensors
        if sensors.enabled:  # the noise of the episode, as digital mode draws it for this seed
            noise_seed = seed if seed is not None else int(self.np_random.integers(0, 2**63 - 1))
            self._noise = sensors.draw(noise_seed, self.n_samples, self.rate)
            self._delay, self._step = sensors.kernel_arrays()
        if state is None:
            s = self.scenario
            z = s.initial_state_from(self.np_random)
            z = np.concatenate([z[:N_PLANT], z[s.layout.actuator_states]])
        else:
            z = np.asarray(state, dtype=float)
            names = PLANT_STATES + type(self.scenario.plant.actuator).states
            if z.shape != (self._n_plant,) or not np.all(np.isfinite(z)):
                raise ValueError(f"options['initial_state'] must be {self._n_plant} finite numbers "
                                 f"({', '.join(names)}), got {state!r}")
        self._z = np.array(z, dtype=float)
        self._history = [self._z.copy()]  # the true plant state at each sample (for the sensors' delays)
        self._k = 0
        self._events = np.full(N_EVENTS, np.nan)
        self._done = False
        return self._observation(), self._info()

    def step(self, action: ArrayLike) -> tuple[NDArray[np.float64], float, bool, bool, dict[str, Any]]:
        """Hold ``action`` for one sample period; returns ``(observation, reward, terminated, truncated, info)``.

        ``info``: ``t`` (s, the time of the observation), ``u1`` (N) and ``u2`` (N m) applied, and
        ``events``, the first time (s) of each engine event seen in the episode (``reset``'s info
        has ``t`` and ``events``).
        """
        if self._done:
            raise RuntimeError("the episode is over (or has not started): call reset() first")
        a = self._checked(action)
        u1, u2 = self.inputs_of(a)
        t = self._k / self.rate
        stop = bool(record_events(t, self._z, self._applied_thrust(u1, u2), 1.0, self._events))
        if not stop:
            self._hold(u1, u2)
            self._k += 1
            if self.scenario.sensors.enabled:
                self._history.append(self._z.copy())
            stop = bool(record_events(self._k / self.rate, self._z, self._applied_thrust(u1, u2), 1.0, self._events))
        terminated = stop or not np.isnan(self._events[EV_TILT])
        truncated = not terminated and self._k >= self.n_samples
        self._done = terminated or truncated
        obs = self._observation()
        return obs, self._reward(a), terminated, truncated, self._info(u1, u2)

    # --- internals -------------------------------------------------------------------------------
    def _hold(self, u1: float, u2: float) -> None:
        """The plant over sample period k with (u1, u2) held: the engine's compiled digital-mode hold."""
        ks = self._kernels
        try:
            ks.hold_sample(self._batch, 0, self._z, u1, u2, self._k, self.settings)
        except compile_error() as err:  # a law numba cannot compile: the same code as plain Python
            if not ks.compiled:
                raise
            self._kernels = fall_back(self._parts, err)
            self._batch = pack([self.scenario], np.zeros((1, self.scenario.layout.size)), False)
            self._kernels.hold_sample(self._batch, 0, self._z, u1, u2, self._k, self.settings)

    def _applied_thrust(self, u1: float, u2: float) -> float:
        """The thrust the vehicle receives for the command (the lagged rotors' present forces), N."""
        if type(self.scenario.plant.actuator).passthrough:
            return u1
        return float(self.scenario.plant.actuator.apply(u1, u2, tuple(self._z[N_PLANT:self._n_plant]))[0])

    def _reference(self, t: float) -> Reference:
        return Reference(*(float(v) for v in self.scenario.trajectory.reference(t)))

    def _measured(self) -> NDArray[np.float64]:
        """What the sensors read at sample k: channel c of the state ``delay[c]`` samples back (the
        initial state before), plus the noise, rounded to the quantisation step (wallslide.sensors)."""
        k = self._k
        out = np.empty(N_PLANT)
        for c in range(N_PLANT):
            out[c] = read(float(self._history[max(k - int(self._delay[c]), 0)][c]), float(self._noise[k, c]),
                          float(self._step[c]))
        return out

    def _observation(self) -> NDArray[np.float64]:
        plant = self._measured() if self.scenario.sensors.enabled else self._z[:N_PLANT]
        return np.concatenate([plant, self._reference(self._k / self.rate)]).astype(np.float64)

    def _reward(self, a: NDArray[np.float64]) -> float:
        w = self.reward_weights
        y, vy, theta, omega = self._z[:N_PLANT]
        y_d, v_d, _, theta_d = self._reference(self._k / self.rate)
        cost = (w.position * (y - y_d) ** 2 + w.velocity * (vy - v_d) ** 2 + w.tilt * (theta - theta_d) ** 2
                + w.angular_rate * omega**2 + w.action * float(a @ a))
        return float(-self.dt * cost)

    def _info(self, *inputs: float) -> dict[str, Any]:
        events = {EVENT_NAMES[k]: float(v) for k, v in enumerate(self._events) if not np.isnan(v)}
        info: dict[str, Any] = {"t": self._k / self.rate, "events": events}
        if self.scenario.sensors.enabled:
            info["state"] = self._z[:N_PLANT].copy()
        if inputs and self.rotor_limits is not None:  # the rotor forces applied over the step just taken
            act = self.scenario.plant.actuator
            f1, f2, _ = act.forces(*inputs, tuple(self._z[N_PLANT:self._n_plant]))
            info["f1"], info["f2"] = float(f1), float(f2)
        if inputs:
            info["u1"], info["u2"] = inputs
        return info

    def _check_reference_bounds(self, chunk: int = 2**18) -> None:
        """ValueError if the reference at some sample time lies outside the observation bounds."""
        low, high = self.observation_space.low[N_PLANT:], self.observation_space.high[N_PLANT:]
        for start in range(0, self.n_samples + 1, chunk):
            times = np.arange(start, min(start + chunk, self.n_samples + 1)) / self.rate
            ref = np.stack([np.broadcast_to(np.asarray(v, dtype=float), times.shape)
                            for v in self.scenario.trajectory.reference(times)], axis=-1)
            outside = ~((ref >= low) & (ref <= high))
            if np.any(outside):
                k, j = np.argwhere(outside)[0]
                raise ValueError(f"scenario {self.scenario.name!r}: {OBSERVATIONS[N_PLANT + j]} = {ref[k, j]:g} at "
                                 f"t = {times[k]:g} s lies outside the observation bounds")


class ControllerPolicy:
    """A wallslide controller as a policy of :class:`WallSlideEnv`, sampled as in digital mode.

    At each call it evaluates the controller's law on the observation, updates the controller's
    estimates (kept here, not in the environment) once per sample exactly as the engine does
    (:func:`~wallslide.engine.closed_loop.projected_update`, the implicit projected Euler step, for a
    projected controller; explicit Euler of the held rates otherwise) and returns the command as a
    normalised action. With it, ``env.step`` reproduces ``wallslide.simulate`` in digital mode.

    Parameters
    ----------
    controller : Controller
        Any controller of the protocol (e.g. ``env.scenario.controller``).
    env : WallSlideEnv
        The environment whose action scaling and sample period apply.
    estimates : sequence of float, optional
        Initial estimates (default: those of ``env.scenario.initial`` for this controller).

    Examples
    --------
    ``policy = ControllerPolicy(env.scenario.controller, env)``, then
    ``obs, info = env.reset(); action = policy(obs, info["t"])``; call :meth:`reset` for a new episode.
    """

    def __init__(self, controller: Controller, env: WallSlideEnv, estimates: ArrayLike | None = None) -> None:
        if not isinstance(controller, Controller):
            raise TypeError(f"controller must be a wallslide.Controller, got {type(controller).__name__}")
        if not isinstance(env, WallSlideEnv):
            raise TypeError(f"env must be a WallSlideEnv (env.unwrapped of gymnasium.make), got {type(env).__name__}")
        self.controller = controller
        self.env = env
        n = len(type(controller).estimates)
        start = env.scenario.initial.estimates_for(controller) if estimates is None else estimates
        self._initial = np.asarray(start, dtype=float).reshape(-1)
        if self._initial.shape != (n,):
            raise ValueError(f"estimates must have {n} entries ({', '.join(type(controller).estimates) or 'none'}),"
                             f" got {np.shape(start)}")
        self.estimates = self._initial.copy()  #: the controller's current estimates
        self.last_command: Command | None = None

    def reset(self) -> None:
        """Back to the initial estimates (for a new episode)."""
        self.estimates = self._initial.copy()
        self.last_command = None

    def __call__(self, observation: ArrayLike, t: float) -> NDArray[np.float64]:
        """The normalised action at time ``t`` (s) for ``observation``; updates the estimates."""
        obs = np.asarray(observation, dtype=float)
        if obs.shape != (len(OBSERVATIONS),):
            raise ValueError(f"observation must have shape ({len(OBSERVATIONS)},), got {obs.shape}")
        ctrl = self.controller
        cmd = ctrl.command(t, obs[:N_PLANT], self.estimates, Reference(*obs[N_PLANT:]))
        update = projected_update if type(ctrl).projected else plain_update
        self.estimates = np.array([update(float(s), float(x), self.env.dt, ctrl.projection)
                                   for s, x in zip(self.estimates, cmd.estimate_rates)], dtype=float)
        self.last_command = cmd
        return self.env.action_of(float(cmd.u1), float(cmd.u2))


# --- the approach task: from free flight onto the wall ------------------------------------------------
#: names of the approach task's observation entries, in order
APPROACH_OBSERVATIONS = ("gap", "vx", "y", "vy", "theta", "omega", "contact", "y_target")
#: the approach task ends in failure when |theta| reaches this (rad): the vehicle has turned over
FLIP_TILT = 0.5 * np.pi


@dataclass(frozen=True)
class ApproachWeights:
    """Weights of the approach task's reward (all >= 0; see :class:`WallApproachEnv`).

    Attributes
    ----------
    gap : float
        On the gap squared ``(x - r - x_wall)^2``, 1/m^2.
    height : float
        On ``(y - y_target)^2``, 1/m^2.
    velocity : float
        On ``vx^2 + vy^2``, s^2/m^2.
    angular_rate : float
        On ``omega^2``, s^2/rad^2.
    action : float
        On ``a1^2 + a2^2`` (normalised action).
    contact : float
        Paid per second in contact with the wall (a reward, 1/s).
    impact : float
        On the squared speed ``vx^2`` of each impact, s^2/m^2 (a penalty: soft arrivals are better).
    settled : float
        Paid once when the cage has stayed in contact for ``settle_time`` (the episode then ends).
    """

    gap: float = 1.0
    height: float = 1.0
    velocity: float = 0.1
    angular_rate: float = 0.01
    action: float = 0.01
    contact: float = 1.0
    impact: float = 1.0
    settled: float = 10.0

    def __post_init__(self) -> None:
        for f in fields(self):
            require_nonnegative(f"reward_weights.{f.name}", getattr(self, f.name))


class WallApproachEnv(gymnasium.Env):  # type: ignore[misc]
    """The approach task ``wallslide/WallApproach-v0``: fly a caged vehicle from free flight onto the wall
    and settle into contact there.

    The scenario is a flight (default ``approach``, docs/flight.md) with ``start = "free"``: its true
    vehicle, wall (``x_wall``, restitution ``e``, ``plastic_speed``, the friction law and mu0, the
    linear drag), ``engine.rate`` and ``engine.plant_substep``, its duration and its initial-state
    draw (:func:`wallslide.flight.draw_flight_state`: ``reset(seed=s)`` starts where ``fly(scenario,
    seed=s)`` starts). Its phases and controllers are not used: the agent flies.

    Stepping (one sample period ``dt = 1 / rate`` with the action held): the engine's own digital plant
    of a flight, the per-sample kernel ``flight_hold_sample`` (:func:`wallslide.engine.digital.hold_sample`,
    the same RK4 sub-steps, guards, impact law and detachment as ``fly`` in digital mode): free flight, an
    impact located where the gap reaches 0 (``v_x+ = -e v_x-``, Coulomb's tangential impulse with mu0), a
    plastic impact with the applied thrust pressing on (``N = u1 sin(theta) > 0``) putting the cage in
    contact, eq. (1) there with the scenario's wall law (its states too), leaving where N reaches 0 or at a
    step whose command pulls off. The action is the command the scenario's actuator receives (rotor limits
    and lag apply when the scenario has them).

    Spaces: action ``Box(-1, 1, (2,))``, thrust ``u1 = (a1 + 1) / 2 u1_max`` (N, default 4 m g) and
    torque ``u2 = a2 u2_max`` (N m, default m g r), as :class:`WallSlideEnv`'s. Observation
    ``(gap, vx, y, vy, theta, omega, contact, y_target)``: the gap ``x - r - x_wall`` (m, >= 0), the
    velocities, tilt and rate (m/s, m, m/s, rad, rad/s), 1.0 in contact else 0.0, and the height at
    which to arrive (the first phase's ``y``, else the initial height), m.

    Reward per step: ``-dt (w_gap gap^2 + w_height (y - y_target)^2 + w_velocity (vx^2 + vy^2) +
    w_angular_rate omega^2 + w_action |a|^2) + dt w_contact [in contact after the step] -
    w_impact sum(vx-^2 over the step's impacts) + w_settled [settled]`` with :class:`ApproachWeights`:
    the shaping pulls the cage to the wall at its height, contact pays by the second, each impact
    costs its squared speed, and settling pays once. ``terminated``: settled (in contact without a
    break for ``settle_time``, default 1 s: success), turned over (|theta| >= pi/2) or diverged (a
    state beyond 1e8); ``truncated`` at the scenario's duration. ``info``: ``t``, ``u1``, ``u2``,
    ``impacts`` (this step's: ``t``, ``vx_before``, ``vx_after``, ``p_n``, ``p_t``, ``plastic``),
    ``n_impacts`` (the episode's), ``contact_since`` (s, or None), ``settled``, ``x``.
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario: Any = "approach", *, u1_max: float | None = None, u2_max: float | None = None,
                 settle_time: float = 1.0, reward_weights: ApproachWeights | None = None,
                 render_mode: str | None = None) -> None:
        super().__init__()
        if render_mode is not None:
            raise ValueError(f"render_mode = {render_mode!r}: WallApproachEnv renders nothing (use None)")
        self.scenario = scenario_of(scenario, "the approach task", flight=True)
        s = self.scenario
        veh = s.plant.vehicle
        self.u1_max = float(THRUST_TO_WEIGHT * veh.m * veh.g if u1_max is None else u1_max)
        self.u2_max = float(veh.m * veh.g * veh.r if u2_max is None else u2_max)
        require_positive("u1_max", self.u1_max)
        require_positive("u2_max", self.u2_max)
        require_positive("settle_time", settle_time)
        self.settle_time = float(settle_time)
        if reward_weights is not None and not isinstance(reward_weights, ApproachWeights):
            raise TypeError(f"reward_weights must be an ApproachWeights, got {type(reward_weights).__name__}")
        self.reward_weights = reward_weights if reward_weights is not None else ApproachWeights()
        self.render_mode = None
        self.rate = float(s.engine.rate)
        self.dt = 1.0 / self.rate
        self.n_samples = int(round(s.duration * self.rate))
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
        low = np.array([0.0, -DIVERGENCE_LIMIT, -DIVERGENCE_LIMIT, -DIVERGENCE_LIMIT, -FLIP_TILT, -DIVERGENCE_LIMIT,
                        0.0, -DIVERGENCE_LIMIT])
        high = np.array([DIVERGENCE_LIMIT] * 4 + [FLIP_TILT, DIVERGENCE_LIMIT, 1.0, DIVERGENCE_LIMIT])
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        self._w = np.full(6, np.nan)  # x, vx, y, vy, theta, omega
        self._z = np.full(s.layout.size + 2, np.nan)  # the engine's state vector of the flight
        self._kernels: Any = None
        self._contact = False
        self._k = 0
        self._done = True
        self._seeded = False

    @property
    def x_contact(self) -> float:
        """The cage centre's x on the wall, ``x_wall + r`` (m)."""
        return float(self.scenario.flight.x_wall + self.scenario.plant.vehicle.r)

    def inputs_of(self, action: ArrayLike) -> tuple[float, float]:
        """``(u1, u2)`` (N, N m) of a normalised action (checked as :meth:`WallSlideEnv.inputs_of`)."""
        a = WallSlideEnv._checked(action)
        return float((a[0] + 1.0) * 0.5 * self.u1_max), float(a[1] * self.u2_max)

    def action_of(self, u1: float, u2: float) -> NDArray[np.float64]:
        """The normalised action of ``(u1, u2)``, clipped to the action space."""
        return np.clip(np.array([2.0 * float(u1) / self.u1_max - 1.0, float(u2) / self.u2_max]), -1.0, 1.0)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[
            NDArray[np.float64], dict[str, Any]]:
        """Start in free flight at t = 0, drawn as the flight draws it (the first reset without a seed uses
        ``initial.seed``). ``options={"initial_state": (x, vx, y, vy, theta, omega)}`` starts there instead
        (outside the wall)."""
        from ..flight import draw_flight_state

        seed, state = reset_arguments(self, seed, options)
        super().reset(seed=seed)
        z, w = draw_flight_state(self.scenario, self.np_random)
        if state is None:
            self._w = np.array([w[0], w[1], z[0], z[1], z[2], z[3]], dtype=float)
        else:
            w = np.asarray(state, dtype=float)
            if w.shape != (6,) or not np.all(np.isfinite(w)):
                raise ValueError(f"options['initial_state'] must be 6 finite numbers (x, vx, y, vy, theta, omega), "
                                 f"got {state!r}")
            if w[0] < self.x_contact:
                raise ValueError(f"options['initial_state']: x = {w[0]:g} m starts inside the wall (x - r must be >= "
                                 f"x_wall = {self.scenario.flight.x_wall:g} m)")
            self._w = w.copy()
        self._start_plant(z)
        first = self.scenario.flight.phases[0]
        self.y_target = float(first.y) if first.y is not None else float(self._w[2])
        self._contact = False
        self._contact_since: float | None = None
        self._n_impacts = 0
        self._k = 0
        self._done = False
        return self._observation(), {"t": 0.0, "x": float(self._w[0]), "n_impacts": 0, "contact_since": None,
                                     "settled": False, "impacts": []}

    def step(self, action: ArrayLike) -> tuple[NDArray[np.float64], float, bool, bool, dict[str, Any]]:
        """Hold ``action`` for one sample period (see the class docstring)."""
        if self._done:
            raise RuntimeError("the episode is over (or has not started): call reset() first")
        a = WallSlideEnv._checked(action)
        u1, u2 = self.inputs_of(a)
        t0 = self._k * self.dt
        impacts = self._hold(u1, u2)
        self._k += 1
        t = self._k * self.dt
        self._n_impacts += len(impacts)
        if self._contact and self._contact_since is None:
            self._contact_since = next((d["t"] for d in impacts if d["contact"]), t0)
        settled = self._contact and self._contact_since is not None and t - self._contact_since >= \
            self.settle_time - 1e-9
        diverged = not bool(np.all(np.abs(self._w) < DIVERGENCE_LIMIT))
        flipped = not diverged and abs(self._w[4]) >= FLIP_TILT
        terminated = settled or diverged or flipped
        truncated = not terminated and self._k >= self.n_samples
        self._done = terminated or truncated
        reward = self._reward(a, impacts, settled)
        obs = self._observation()
        if diverged or flipped:  # the observation stays inside its space; the episode is over
            obs = np.clip(np.nan_to_num(obs, nan=0.0), self.observation_space.low, self.observation_space.high)
        info = {"t": t, "x": float(self._w[0]), "u1": u1, "u2": u2, "impacts": impacts, "n_impacts": self._n_impacts,
                "contact_since": self._contact_since if self._contact else None, "settled": settled,
                "diverged": diverged, "flipped": flipped}
        return obs, reward, terminated, truncated, info

    # --- the hybrid plant: the engine's ------------------------------------------------------------------
    def _start_plant(self, z: NDArray[np.float64]) -> None:
        """The engine's flight inputs for one run starting at ``self._w`` in free flight (``z``: the drawn
        state vector, whose plant states are replaced by ``self._w``'s, its other states kept)."""
        from ..flight import engine_state, pack_flights
        from ..layout import MODE_FREE

        s = self.scenario
        if self._kernels is None:
            self._kernels = kernels_for(Parts.of(s))
            self._settings = solver_settings(s)
        z = np.array(z, dtype=float)
        z[:N_PLANT] = self._w[2:]
        state = engine_state(s.layout, z[None, :], self._w[None, :2])
        (self._batch, self._plan, self._phases, self._gains, self._sv, self._log,
         self._info) = pack_flights([s], state, self._kernels.compiled)
        self._sv["mode"][0] = MODE_FREE
        self._z = state[0].copy()

    def _hold(self, u1: float, u2: float) -> list[dict[str, Any]]:
        """One sample period of the engine's plant with ``(u1, u2)`` held; the impacts it logged."""
        from ..layout import LOG_COLUMNS, MODE_CONTACT, TR_IMPACT_CONTACT, TR_IMPACT_PLASTIC_FREE, TR_IMPACT_REBOUND

        self._info[0, 0] = 0.0  # this step's transitions only
        self._kernels.flight_hold_sample(self._batch, 0, self._plan, self._phases, self._gains, self._sv, self._log,
                                         self._info, self._z, u1, u2, self._k, self._settings)
        k_x = self.scenario.layout.n_plant_states
        self._w = np.concatenate([self._z[k_x:k_x + 2], self._z[:N_PLANT]])
        contact = int(self._sv["mode"][0]) == MODE_CONTACT
        col = {c: i for i, c in enumerate(LOG_COLUMNS)}
        impacts = []
        for row in self._log[0, :int(self._info[0, 0])]:
            kind = int(row[col["kind"]])
            if kind in (TR_IMPACT_REBOUND, TR_IMPACT_CONTACT, TR_IMPACT_PLASTIC_FREE):
                impacts.append({"t": float(row[col["t"]]), "vx_before": float(row[col["vx_before"]]),
                                "vx_after": float(row[col["vx_after"]]), "p_n": float(row[col["p_n"]]),
                                "p_t": float(row[col["p_t"]]), "plastic": kind != TR_IMPACT_REBOUND,
                                "contact": kind == TR_IMPACT_CONTACT})
        if not contact:
            self._contact_since = None
        self._contact = contact
        return impacts

    def _observation(self) -> NDArray[np.float64]:
        x, vx, y, vy, theta, omega = self._w
        gap = max(0.0, float(x - self.x_contact))  # >= 0 by construction; rounding kept out of the space
        return np.array([gap, vx, y, vy, theta, omega, 1.0 if self._contact else 0.0, self.y_target])

    def _reward(self, a: NDArray[np.float64], impacts: list[dict[str, Any]], settled: bool) -> float:
        w = self.reward_weights
        x, vx, y, vy, theta, omega = self._w
        gap = float(x - self.x_contact)
        cost = (w.gap * gap * gap + w.height * (y - self.y_target) ** 2 + w.velocity * (vx * vx + vy * vy)
                + w.angular_rate * omega * omega + w.action * float(a @ a))
        reward = -self.dt * cost + (self.dt * w.contact if self._contact else 0.0)
        reward -= w.impact * sum(d["vx_before"] ** 2 for d in impacts)
        return float(reward + (w.settled if settled else 0.0))


def register_envs() -> None:
    """Register ``wallslide/WallSlide-v0``, ``wallslide/WallApproach-v0`` and ``wallslide/WallSlide3D-v0``
    (:mod:`.gym3d`) with Gymnasium (done on import of this module; idempotent)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="wallslide.interop.gym:WallSlideEnv", kwargs={"scenario": "sine"})
    if APPROACH_ENV_ID not in gymnasium.registry:
        gymnasium.register(id=APPROACH_ENV_ID, entry_point="wallslide.interop.gym:WallApproachEnv",
                           kwargs={"scenario": "approach"})
    from .gym3d import register_env

    register_env()  # wallslide/WallSlide3D-v0


register_envs()
