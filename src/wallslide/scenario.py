"""A scenario: everything that defines a simulation, as typed, validated, immutable objects.

A :class:`Scenario` is what a TOML file (see :mod:`wallslide.config`) turns into, and what the engine
consumes. Cross-checks between its parts (the digital sampling grid, the initial tilt, and the
controller's own: mu0 against the projection bound, the divisor of eq. (8), the initial estimates)
are made once, here, at construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validate import MAGNITUDE, ParameterError, require_finite, require_positive, require_range
from .controllers import AdaptiveController, Controller
from .dynamics import WallContactPlant
from .layout import N_PLANT, StateLayout
from .sensors import MAX_SENSOR_SAMPLES, Sensors
from .trajectories import Reference, Trajectory

DEFAULT_SEED = 1
MAX_SEED = 2**63  #: seeds lie in [0, MAX_SEED): TOML's integers are 64-bit
#: Limits per run, refused up front (each names the keys that set it). Measured (`wallslide run` of `sine`
#: with 1e6 output samples: 790 MB peak resident against 165 MB with the default 2,001): writing a run
#: holds about 630 bytes per output sample (states, derived channels, references, the CSV rows); a
#: digital sample costs about 0.5 us and a plant sub-step about 0.2 us.
MAX_DURATION = 1e6  #: s
MAX_OUTPUT_SAMPLES = 1e6  #: output samples per run (about 0.8 GB while written)
MAX_SAMPLES = 2e7  #: digital-mode controller samples per run (about 10 s)
MAX_PLANT_SUBSTEPS = 1e8  #: digital-mode RK4 sub-steps of the plant per run (about 20 s)


class Mode(str, Enum):
    CONTINUOUS = "continuous"  #: plant and estimators integrated together as one ODE
    DIGITAL = "digital"  #: controller and estimators sampled, commands held between samples


def _range(key: str, value: tuple[float, float]) -> tuple[float, float]:
    lo, hi = value
    require_range(key, lo, -MAGNITUDE, MAGNITUDE)
    require_range(key, hi, -MAGNITUDE, MAGNITUDE)
    if hi < lo:
        raise ParameterError(key, [lo, hi], "needs [low, high] with low <= high")
    return (float(lo), float(hi))


@dataclass(frozen=True)
class InitialConditions:
    """How the initial state is chosen: "random but not too far from the desired initial state".

    Each of y(0), v_y(0), theta(0), omega(0) is the desired value at t = 0 (y_d, v_d, theta_d, 0)
    plus an offset drawn uniformly from its range, unless a fixed value is given. The draws come
    from ``numpy.random.default_rng(seed)`` in the order y, v_y, theta, omega. The controller's
    estimates start at fixed values: ``estimates`` maps names to values; an estimate not named
    starts at the controller's default (0 for the paper's: no prior knowledge of the wall).
    """

    seed: int = DEFAULT_SEED
    y_offset: tuple[float, float] = (-0.2, 0.2)  # m
    vy_offset: tuple[float, float] = (-0.2, 0.2)  # m/s
    theta_offset: tuple[float, float] = (-0.05, 0.05)  # rad
    omega_offset: tuple[float, float] = (-0.2, 0.2)  # rad/s
    y: float | None = None
    vy: float | None = None
    theta: float | None = None
    omega: float | None = None
    estimates: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or not 0 <= self.seed < MAX_SEED:
            raise ParameterError("seed", self.seed, "must be an integer in [0, 2**63)")
        for key in ("y_offset", "vy_offset", "theta_offset", "omega_offset"):
            object.__setattr__(self, key, _range(key, getattr(self, key)))
        for key in ("y", "vy", "theta", "omega"):
            if getattr(self, key) is not None:
                require_range(key, getattr(self, key), -MAGNITUDE, MAGNITUDE)
        est = tuple((str(k), v) for k, v in (self.estimates.items() if isinstance(self.estimates, dict)
                                              else self.estimates))
        for k, v in est:
            require_finite(k, v)
        object.__setattr__(self, "estimates", tuple((k, float(v)) for k, v in est))

    def estimates_for(self, controller: Controller) -> tuple[float, ...]:
        """Initial value of each of the controller's estimates, in its order."""
        given = dict(self.estimates)
        defaults = controller.initial_estimates()
        return tuple(given.get(name, d) for name, d in zip(type(controller).estimates, defaults))

    def draw(self, ref0: Reference, rng: np.random.Generator, controller: Controller,
             size: int | None = None, friction_states: tuple[float, ...] = ()) -> NDArray[np.float64]:
        """Initial state(s) ``(y, v_y, theta, omega, *friction_states, *estimates)``: shape (n,) or
        (size, n); ``friction_states`` are the true wall law's (none for a static law)."""
        k = size if size is not None else 1
        est = tuple(friction_states) + self.estimates_for(controller)
        out = np.empty((k, N_PLANT + len(est)))
        desired = (float(ref0.y_d), float(ref0.v_d), float(ref0.theta_d), 0.0)
        for j, (fixed, rng_range, base) in enumerate(zip(
                (self.y, self.vy, self.theta, self.omega),
                (self.y_offset, self.vy_offset, self.theta_offset, self.omega_offset), desired)):
            out[:, j] = fixed if fixed is not None else base + rng.uniform(rng_range[0], rng_range[1], size=k)
        out[:, N_PLANT:] = est
        return out[0] if size is None else out


#: tolerances the integrator is validated for (looser ones break the projection bound: docs/engine.md)
RTOL_RANGE = (1e-13, 1e-4)
ATOL_RANGE = (1e-15, 1e-4)
#: s: the wall-clock budget of one call of the engine (engine.max_wall_seconds)
WALL_SECONDS_RANGE = (1e-3, 1e7)
#: the range of every other [engine] number, refused up front outside it (key -> (low, high, unit)).
#: A rate of 1 MHz samples every microsecond; steps below 1e-15 s are below the resolution of t near
#: 1 s; 1e9 integrator steps take hours (a 1e6-s run at max_step = 0.1 s takes 1e7); beyond 2**63 an
#: integer no longer fits the compiled engine's int64 at all.
ENGINE_RANGES: dict[str, tuple[float, float, str]] = {
    "rate": (1e-3, 1e6, "Hz"), "output_interval": (1e-9, MAX_DURATION, "s"), "rtol": (*RTOL_RANGE, ""),
    "atol": (*ATOL_RANGE, ""), "plant_substep": (1e-9, 1.0, "s"), "max_steps": (1, 10**9, ""),
    "newton_max_iterations": (1, 50, ""), "initial_step": (1e-15, MAX_DURATION, "s"),
    "max_step": (1e-15, MAX_DURATION, "s"), "min_step": (1e-15, MAX_DURATION, "s"),
}


@dataclass(frozen=True)
class EngineSettings:
    """How to simulate.

    Attributes
    ----------
    mode : Mode
        ``continuous`` (the paper's simulation) or ``digital`` (sampled controller, ZOH).
    rate : float
        Digital mode: controller and estimator sample rate, Hz.
    output_interval : float
        Spacing of the output samples, s (a multiple of 1/rate in digital mode).
    rtol, atol : float
        Continuous mode: error tolerances of the integrator, in [1e-13, 1e-4] and [1e-15, 1e-4]
        (every key has its range, :data:`ENGINE_RANGES`, refused up front outside it).
        At the defaults y stays within 3e-6 m of a tight reference on the paper's scenarios, both
        gain presets, 20 seeds each (the target is 1e-4 m; at rtol = 1e-6, atol = 1e-8 one seed of
        ``sine`` with the paper's gains reached 1.2e-4 m, at rtol = 1e-6, atol = 1e-9 the worst of
        them 1.0e-5 m).
    plant_substep : float
        Digital mode: longest RK4 sub-step of the plant between samples, s.
    max_steps : int
        Continuous mode: most integrator steps in a run (status ``max_steps_reached`` beyond).
    newton_max_iterations : int
        Continuous mode: Newton iterations per step before the step is retried smaller.
    initial_step, max_step, min_step : float
        Continuous mode: first trial step after each breakpoint, largest step, and the step below
        which the run stops (status ``step_size_collapsed``), s.
    max_wall_seconds : float
        Wall-clock budget of one call of the engine (one run, or one batch of runs), s, in
        [1e-3, 1e7]: past it the runs stop with status ``wall_time_exceeded`` at the time they
        reached (the kernels look every few thousand steps: :mod:`wallslide.engine.stop`).
    fixed_step : float or None
        Continuous mode, for verification only (e.g. measuring the integrator's order): take
        constant steps of this size with the error control off. Not available from files.
    """

    mode: Mode = Mode.CONTINUOUS
    rate: float = 1000.0
    output_interval: float = 0.01
    rtol: float = 6e-7
    atol: float = 1e-9
    plant_substep: float = 5e-4
    max_steps: int = 20_000_000
    newton_max_iterations: int = 6
    initial_step: float = 1e-4
    max_step: float = 0.1
    min_step: float = 1e-12
    max_wall_seconds: float = 86400.0
    fixed_step: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", Mode(self.mode))
        for key, (lo, hi, unit) in ENGINE_RANGES.items():
            v = getattr(self, key)
            if key not in ("max_steps", "newton_max_iterations"):
                require_positive(key, v)  # "must be > 0" says more than a range for 0 or -5
            if key in ("max_steps", "newton_max_iterations"):
                if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
                    raise ParameterError(key, v, f"must be an integer in [{lo:g}, {hi:g}]")
            else:
                require_range(key, v, lo, hi, unit)
        if not self.min_step < self.initial_step <= self.max_step:
            raise ParameterError("initial_step", self.initial_step,
                                 f"must satisfy min_step = {self.min_step:g} < initial_step <= max_step = "
                                 f"{self.max_step:g}")
        if not WALL_SECONDS_RANGE[0] <= self.max_wall_seconds <= WALL_SECONDS_RANGE[1]:  # also catches NaN
            raise ParameterError("max_wall_seconds", self.max_wall_seconds,
                                 f"must lie in [{WALL_SECONDS_RANGE[0]:g}, {WALL_SECONDS_RANGE[1]:g}] s")
        if self.fixed_step is not None:
            require_positive("fixed_step", self.fixed_step)
        if self.mode is Mode.DIGITAL:
            ratio = self.output_interval * self.rate
            if abs(ratio - round(ratio)) > 1e-6 * max(1.0, ratio) or round(ratio) < 1:
                raise ParameterError("output_interval", self.output_interval,
                                     f"must be a whole number of sample periods 1/rate = {1.0 / self.rate:g} s")

    @property
    def stride(self) -> int:
        """Digital mode: samples per output interval."""
        return int(round(self.output_interval * self.rate))


@dataclass(frozen=True)
class Scenario:
    """A complete, validated simulation set-up (units: SI; angles in rad).

    ``controller`` is any :class:`~wallslide.Controller` (the paper's two, or a plug-in); it holds
    its gains and its own model of the vehicle and the wall. Cross-checks between the parts are made
    here, at construction: the generic ones (durations, sampling, the initial tilt) and the
    controller's own (:meth:`Controller.check`, e.g. mu0 against the projection bound).
    """

    name: str
    duration: float
    plant: WallContactPlant
    trajectory: Trajectory
    controller: Controller = field(default_factory=AdaptiveController)
    initial: InitialConditions = InitialConditions()
    engine: EngineSettings = EngineSettings()
    description: str = ""
    #: digital mode: what the controller measures (:mod:`wallslide.sensors`); off by default
    sensors: Sensors = Sensors()
    #: a :class:`~wallslide.flightplan.FlightPlan` (``[flight]``): fly to, along and away from the wall
    flight: Any = None
    #: a :class:`~wallslide.space.SpacePlan` (``[space]``): the caged quadrotor in space (docs/space.md)
    space: Any = None

    def __post_init__(self) -> None:
        self._check_sizes()
        self._check_initial_tilt()
        self._check_parts()
        if self.flight is not None:
            self.flight.check_against(self.plant.vehicle.r)

    def with_seed(self, seed: int) -> Scenario:
        """This scenario with ``initial.seed = seed`` and nothing else changed. The seed enters no check, so the
        copy is not validated again (a study builds one per run: ``dataclasses.replace`` would re-run every check,
        about a millisecond a run)."""
        copy = object.__new__(type(self))
        copy.__dict__.update(self.__dict__)
        object.__setattr__(copy, "initial", replace(self.initial, seed=seed))
        return copy

    def _check_sizes(self) -> None:
        """The run's length against its sample counts: each bounded so that a run fits in memory."""
        require_positive("scenario.duration", self.duration)
        if self.duration > MAX_DURATION:
            raise ParameterError("scenario.duration", self.duration, f"must be at most {MAX_DURATION:g} s")
        e = self.engine
        if e.output_interval > self.duration:
            raise ParameterError("engine.output_interval", e.output_interval,
                                 f"is longer than scenario.duration = {self.duration:g} s")
        both = f"with scenario.duration = {self.duration:g} s"
        if self.duration / e.output_interval > MAX_OUTPUT_SAMPLES:
            raise ParameterError("engine.output_interval", e.output_interval,
                                 f"{both} gives {self.duration / e.output_interval:.3g} output samples; at most "
                                 f"{MAX_OUTPUT_SAMPLES:.0e} per run (about 0.8 GB): raise it or shorten the run")
        if e.mode is Mode.DIGITAL and self.duration * e.rate > MAX_SAMPLES:
            raise ParameterError("engine.rate", e.rate, f"{both} gives {self.duration * e.rate:.3g} controller "
                                                         f"samples; at most {MAX_SAMPLES:.0e} per run")
        if e.mode is Mode.DIGITAL and self.duration / min(e.plant_substep, 1.0 / e.rate) > MAX_PLANT_SUBSTEPS:
            raise ParameterError("engine.plant_substep", e.plant_substep,
                                 f"{both} gives {self.duration / min(e.plant_substep, 1.0 / e.rate):.3g} plant "
                                 f"sub-steps; at most {MAX_PLANT_SUBSTEPS:.0e} per run")
        if self.engine.mode is Mode.DIGITAL:
            samples = self.duration * self.engine.rate
            if abs(samples - round(samples)) > 1e-6 * max(1.0, samples):
                raise ParameterError("scenario.duration", self.duration,
                                     f"must be a whole number of sample periods 1/rate = {1.0 / self.engine.rate:g} s "
                                     "in digital mode")
        if self.sensors.enabled:
            if e.mode is not Mode.DIGITAL:
                raise ParameterError("sensors.enabled", True, f"sensors need engine.mode = \"digital\" (engine.mode is "
                                                             f"\"{e.mode.value}\": the controller of continuous mode "
                                                             "reads the true states)")
            if self.duration * e.rate > MAX_SENSOR_SAMPLES:
                raise ParameterError("engine.rate", e.rate, f"{both} gives {self.duration * e.rate:.3g} controller "
                                                             f"samples; with sensors on at most {MAX_SENSOR_SAMPLES:.0e} "
                                                             "per run (their noise is held in memory, 32 bytes a sample)")

    def _check_initial_tilt(self) -> None:
        """theta(0) in (0, pi/4] for every draw: contact and Assumption 1 from the start."""
        theta_d0 = float(self.trajectory.reference(0.0).theta_d)
        ini = self.initial
        lo, hi = (ini.theta, ini.theta) if ini.theta is not None else (
            theta_d0 + ini.theta_offset[0], theta_d0 + ini.theta_offset[1])
        if not (0.0 < lo and hi <= math.pi / 4):
            key, value = ("initial.theta", ini.theta) if ini.theta is not None else (
                "initial.theta_offset", list(ini.theta_offset))
            raise ParameterError(key, value, f"theta(0) could be {lo if lo <= 0.0 else hi:.4g} rad "
                                             f"(theta_d(0) = {theta_d0:g}), outside (0, pi/4]: no contact or "
                                             "Assumption 1 broken from the start")

    def _check_parts(self) -> None:
        """The parts against each other and the engine mode, then the controller's own check."""
        e = self.engine
        law = type(self.plant.law)
        if law.stiff and e.mode is Mode.DIGITAL:
            raise ParameterError("friction.law", law.name, "is stiff (its states change on microsecond time scales): "
                                                         "it needs continuous mode's implicit integrator, "
                                                         "engine.mode = \"continuous\"")
        act = self.plant.actuator
        tau_m = getattr(act, "tau_m", None)
        if type(act).states and tau_m is not None and e.mode is Mode.DIGITAL and e.plant_substep > tau_m:
            raise ParameterError("engine.plant_substep", e.plant_substep,
                                 f"must not exceed actuator.tau_m = {tau_m:g} s (digital mode's RK4 hold "
                                 "integrates the motor lag)")
        if type(self.controller.model.law).states:
            raise ParameterError("controller.model.friction.law", type(self.controller.model.law).name,
                                 "has states: a controller's model of the wall is a static law f(v_rel)")
        known = set(type(self.controller).estimates)
        for name, value in self.initial.estimates:
            if name not in known:
                raise ParameterError(f"initial.{name}", value,
                                     f"is not an estimate of this controller (its estimates: "
                                     f"{', '.join(sorted(known)) or 'none'})")
        self.controller.check(self)

    @property
    def layout(self) -> StateLayout:
        """The state vector of this scenario's runs: the plant's states, then the controller's."""
        return StateLayout(type(self.controller).estimates, type(self.plant.law).states,
                           type(self.plant.actuator).states)

    @property
    def gain_warnings(self) -> list[str]:
        """Conditions the controller's configuration fails that do not stop a run (a run in space: its wall law's
        certificate, :func:`wallslide.space.space_certificate`)."""
        if self.space is not None:
            from .space_certificate import space_gain_warnings

            return space_gain_warnings(self)
        return self.controller.warnings()

    def reference0(self) -> Reference:
        return self.trajectory.reference(0.0)

    def draw_initial_state(self, seed: int | None = None) -> NDArray[np.float64]:
        """The initial state drawn with ``seed`` (default: ``initial.seed``)."""
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))
                                 or not 0 <= seed < MAX_SEED):
            raise ValueError(f"seed = {seed!r}: must be an integer in [0, 2**63)")
        return self.initial_state_from(np.random.default_rng(self.initial.seed if seed is None else seed))

    def initial_state_from(self, rng: np.random.Generator) -> NDArray[np.float64]:
        """The initial state drawn with ``rng`` (:meth:`InitialConditions.draw`), the wall law's states
        at their start and the actuator's at the controller's first command."""
        act = self.plant.actuator
        n_act = len(type(act).states)
        z = self.initial.draw(self.reference0(), rng, self.controller,
                              friction_states=self.plant.law.initial_states() + (0.0,) * n_act)
        if n_act:  # the actuator's states at the controller's first command (e.g. trimmed rotor forces)
            layout = self.layout
            cmd = self.controller.command(0.0, z[layout.plant], tuple(z[layout.estimates]), self.reference0())
            z[layout.actuator_states] = act.initial_states(float(cmd.u1), float(cmd.u2))
        return z

    def output_times(self) -> NDArray[np.float64]:
        """Output sample times 0, dt, 2 dt, ... <= duration (s), rounded to 1e-12 s so that
        ``3 * 0.1`` is 0.3 and the last sample never lies past the end of the run."""
        dt = self.engine.output_interval
        n = int(math.floor(self.duration / dt + 1e-9))
        return np.minimum(np.round(np.arange(n + 1) * dt, 12), self.duration)
