"""A scenario: everything that defines a simulation, as typed, validated, immutable objects.

A :class:`Scenario` is what a TOML file (see :mod:`wallslide.config`) turns into, and what the engine
consumes. Cross-checks between its parts (mu0 against the projection bound, the divisor of eq. (8),
the initial estimates, the digital sampling grid) are made once, here, at construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from ._validate import ParameterError, require_finite, require_positive
from .control import (AdaptiveController, ControllerModel, ControllerType, EstimatorForm,
                      KnownFrictionController)
from .dynamics import WallContactPlant
from .friction import Mu0Schedule
from .gains import DEFAULT_PRESET, PRESETS, Gains
from .projection import Projection
from .trajectories import Reference, Trajectory

DEFAULT_SEED = 1
MAX_OUTPUT_SAMPLES = 1e7  # per run: 1e7 samples x 6 states x 8 bytes = 480 MB
MAX_SAMPLES = 1e9  # digital-mode controller samples per run


class Mode(str, Enum):
    CONTINUOUS = "continuous"  #: plant and estimators integrated together as one ODE
    DIGITAL = "digital"  #: controller and estimators sampled, commands held between samples


def _range(key: str, value: tuple[float, float]) -> tuple[float, float]:
    lo, hi = value
    require_finite(key, lo)
    require_finite(key, hi)
    if hi < lo:
        raise ParameterError(key, [lo, hi], "needs [low, high] with low <= high")
    return (float(lo), float(hi))


@dataclass(frozen=True)
class InitialConditions:
    """How the initial state is chosen: "random but not too far from the desired initial state".

    Each of y(0), v_y(0), theta(0), omega(0) is the desired value at t = 0 (y_d, v_d, theta_d, 0)
    plus an offset drawn uniformly from its range, unless a fixed value is given. The draws come
    from ``numpy.random.default_rng(seed)`` in the order y, v_y, theta, omega. The estimates start
    at fixed values (default 0: no prior knowledge of the wall).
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
    mu1_hat: float = 0.0
    mu2_hat: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ParameterError("seed", self.seed, "must be a non-negative integer")
        if self.seed >= 2**63:  # a TOML integer is 64-bit signed; config.toml must be able to record it
            raise ParameterError("seed", self.seed, "must be below 2**63")
        for key in ("y_offset", "vy_offset", "theta_offset", "omega_offset"):
            object.__setattr__(self, key, _range(key, getattr(self, key)))
        for key in ("y", "vy", "theta", "omega"):
            if getattr(self, key) is not None:
                require_finite(key, getattr(self, key))
        require_finite("mu1_hat", self.mu1_hat)
        require_finite("mu2_hat", self.mu2_hat)

    def draw(self, ref0: Reference, rng: np.random.Generator, size: int | None = None) -> NDArray[np.float64]:
        """Initial state(s) ``(y, v_y, theta, omega, mu1_hat, mu2_hat)``: shape (6,) or (size, 6)."""
        n = 1 if size is None else size
        out = np.empty((n, 6))
        desired = (float(ref0.y_d), float(ref0.v_d), float(ref0.theta_d), 0.0)
        for k, (fixed, rng_range, base) in enumerate(zip(
                (self.y, self.vy, self.theta, self.omega),
                (self.y_offset, self.vy_offset, self.theta_offset, self.omega_offset), desired)):
            out[:, k] = fixed if fixed is not None else base + rng.uniform(rng_range[0], rng_range[1], size=n)
        out[:, 4] = self.mu1_hat
        out[:, 5] = self.mu2_hat
        return out[0] if size is None else out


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
        Continuous mode: error tolerances of the integrator. At the defaults y stays within 3e-6 m
        of a tight reference on the paper's scenarios, both gain presets, 20 seeds each (the target
        is 1e-4 m; at rtol = 1e-6, atol = 1e-8 one seed of ``sine`` with the paper's gains reached
        1.2e-4 m, at rtol = 1e-6, atol = 1e-9 the worst of them 1.0e-5 m).
    plant_substep : float
        Digital mode: longest RK4 sub-step of the plant between samples, s.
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
    fixed_step: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", Mode(self.mode))
        for key in ("rate", "output_interval", "rtol", "atol", "plant_substep"):
            require_positive(key, getattr(self, key))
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
class ControllerSpec:
    """Which controller, with which gains and which (possibly wrong) model of the vehicle and wall.

    ``mu0`` is what the known-friction controller believes mu0 to be (by default, the truth);
    the adaptive controller ignores it. ``preset`` records the gain preset the values came from.
    """

    type: ControllerType = ControllerType.ADAPTIVE
    form: EstimatorForm = EstimatorForm.DERIVED
    gains: Gains = field(default_factory=lambda: PRESETS[DEFAULT_PRESET][0])
    projection: Projection = field(default_factory=lambda: PRESETS[DEFAULT_PRESET][1])
    model: ControllerModel = ControllerModel()
    mu0: Mu0Schedule = Mu0Schedule(values=(0.3,))
    preset: str = DEFAULT_PRESET

    def __post_init__(self) -> None:
        object.__setattr__(self, "type", ControllerType(self.type))
        object.__setattr__(self, "form", EstimatorForm(self.form))

    def build(self) -> AdaptiveController | KnownFrictionController:
        """The controller object this specification describes."""
        if self.type is ControllerType.ADAPTIVE:
            return AdaptiveController(gains=self.gains, projection=self.projection, model=self.model, form=self.form)
        return KnownFrictionController(gains=self.gains, mu0=self.mu0, model=self.model)


@dataclass(frozen=True)
class Scenario:
    """A complete, validated simulation set-up (units: SI; angles in rad)."""

    name: str
    duration: float
    plant: WallContactPlant
    trajectory: Trajectory
    controller: ControllerSpec
    initial: InitialConditions = InitialConditions()
    engine: EngineSettings = EngineSettings()
    description: str = ""

    def __post_init__(self) -> None:
        require_positive("scenario.duration", self.duration)
        if self.engine.output_interval > self.duration:
            raise ParameterError("engine.output_interval", self.engine.output_interval,
                                 f"is longer than scenario.duration = {self.duration:g} s")
        if self.duration / self.engine.output_interval > MAX_OUTPUT_SAMPLES:
            raise ParameterError("engine.output_interval", self.engine.output_interval,
                                 f"gives {self.duration / self.engine.output_interval:.3g} output samples; "
                                 f"at most {MAX_OUTPUT_SAMPLES:.0e} per run")
        if self.engine.mode is Mode.DIGITAL and self.duration * self.engine.rate > MAX_SAMPLES:
            raise ParameterError("engine.rate", self.engine.rate,
                                 f"gives {self.duration * self.engine.rate:.3g} samples; at most {MAX_SAMPLES:.0e}")
        if self.engine.mode is Mode.DIGITAL:
            samples = self.duration * self.engine.rate
            if abs(samples - round(samples)) > 1e-6 * max(1.0, samples):
                raise ParameterError("scenario.duration", self.duration,
                                     f"must be a whole number of sample periods 1/rate = {1.0 / self.engine.rate:g} s "
                                     "in digital mode")
        pr = self.controller.projection
        bound = pr.B + pr.varsigma
        if self.controller.type is ControllerType.ADAPTIVE and self.plant.mu0.max > pr.B:
            raise ParameterError("friction.mu0", _scalar_or_list(self.plant.mu0.values),
                                 f"exceeds the projection's B = {pr.B:g}; property 2 of the projection "
                                 "(and the stability proof) then fails")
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
        theta_max = self.trajectory.theta_d_max()
        if self.controller.type is ControllerType.ADAPTIVE and bound * math.tan(theta_max) >= 1.0:
            raise ParameterError("projection.B", pr.B,
                                 f"(B + varsigma) tan(theta_max) = {bound:g} * tan({theta_max:g}) = "
                                 f"{bound * math.tan(theta_max):.4g} >= 1: the divisor of eq. (8) can vanish")
        if self.controller.type is ControllerType.KNOWN and self.controller.mu0.max * math.tan(theta_max) >= 1.0:
            raise ParameterError("controller.model.mu0", _scalar_or_list(self.controller.mu0.values),
                                 f"mu0 tan(theta_max) >= 1 with theta_max = {theta_max:g}: "
                                 "the divisor of eq. (5) can vanish")
        for key in ("mu1_hat", "mu2_hat"):
            v = getattr(self.initial, key)
            if self.controller.type is ControllerType.ADAPTIVE and abs(v) > bound:
                raise ParameterError(f"initial.{key}", v,
                                     f"lies outside the projection bound B + varsigma = {bound:g}")

    @property
    def gain_warnings(self) -> list[str]:
        """Certificate conditions the gains fail (the run still goes ahead)."""
        return self.controller.gains.certificate_failures()

    def reference0(self) -> Reference:
        return self.trajectory.reference(0.0)

    def draw_initial_state(self, seed: int | None = None) -> NDArray[np.float64]:
        """The initial state drawn with ``seed`` (default: ``initial.seed``)."""
        rng = np.random.default_rng(self.initial.seed if seed is None else seed)
        return self.initial.draw(self.reference0(), rng)

    def output_times(self) -> NDArray[np.float64]:
        """Output sample times 0, dt, 2 dt, ... <= duration (s), rounded to 1e-12 s so that
        ``3 * 0.1`` is 0.3 and the last sample never lies past the end of the run."""
        dt = self.engine.output_interval
        n = int(math.floor(self.duration / dt + 1e-9))
        return np.minimum(np.round(np.arange(n + 1) * dt, 12), self.duration)


def _scalar_or_list(values: tuple[float, ...]) -> float | list[float]:
    return values[0] if len(values) == 1 else list(values)
