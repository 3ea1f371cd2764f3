"""Sensors of digital mode: what the controller measures of ``(y, v_y, theta, omega)``.

With sensors on (``[sensors]`` in a scenario file; digital mode only), the controller no longer
reads the true plant states. At sample k it reads, channel by channel (c = y, vy, theta, omega)::

    m_c[k] = Q_c( x_c[k - d_c] + b_c[k] + n_c[k] )

- ``n_c[k]``: white noise, normal with std ``noise_std[c]`` per sample;
- ``b_c[k]``: a bias random walk, ``b_c[0] = 0``, ``b_c[k+1] = b_c[k] + bias_rw[c] sqrt(T) w``
  with ``w`` standard normal and ``T = 1 / engine.rate`` (``bias_rw`` is an intensity in units
  per sqrt(s));
- ``d_c``: a delay of whole samples (before sample ``d_c`` the sensor reports the initial state);
- ``Q_c``: rounding to a multiple of the quantisation step (none by default).

The estimates stay the controller's own states (not measured). The noise sequences of a run are drawn
in Python, before the kernel runs, from ``numpy.random.default_rng`` seeded by ``sensors.seed`` or,
by default, by a seed derived from ``initial.seed`` (so Monte Carlo runs differ and a replay draws
the same noise again); they reach the kernel as arrays, so a run's numbers do not depend on the
threads or batches it runs in.

Defaults (:meth:`Sensors.datasheet`), per sample at the scenario's ``engine.rate``:

- **y** (motion capture): std 7e-5 m, the largest per-plane noise standard deviation, 0.02 to
  0.07 mm, that Krumpek, Kroeger and Mohr measured on an OptiTrack PrimeX 22 system
  ("Reproducible Optical Tracking Precision: Evaluating a Static, Near-Parallel Support Structure
  for OptiTrack PrimeX22 Cameras", Fraunhofer IPK, arXiv:2502.21189, 2025; their accuracy figure,
  +-0.12 mm orthogonal to the line of sight, is of the same order). No bias drift (an absolute
  measurement).
- **vy** (motion capture, first difference of two frames at 240 Hz, the frame rate of OptiTrack's
  latency example, docs.optitrack.com "Latency Measurements"): std sqrt(2) * 7e-5 m * 240 Hz =
  0.0238 m/s. No bias drift.
- **theta** (motion capture, two markers 0.2 m apart, an assumed baseline): std
  sqrt(2) * 7e-5 m / 0.2 m = 4.95e-4 rad. No bias drift.
- **omega** (MEMS gyroscope, Bosch Sensortec BMI088 data sheet, BST-BMI088-DS001, gyroscope
  specification: rate noise density 0.014 deg/s/sqrt(Hz), bias stability 2 deg/h): white noise of
  density ``ND = 0.014 deg/s/sqrt(Hz) = 2.443e-4 rad/s/sqrt(Hz)``, per sample
  ``ND * sqrt(rate)`` (the discrete-time equivalent of continuous white noise sampled at
  ``rate``, as in the Kalibr IMU noise model): 7.73e-3 rad/s at 1 kHz, 3.46e-3 rad/s at 200 Hz. Bias
  random-walk intensity ``2 deg/h / sqrt(100 s) = 9.70e-7 rad/s/sqrt(s)``: the 1-sigma drift over
  100 s equals the data sheet's bias stability.
- Delays 0 and no quantisation. A motion-capture latency of about 6-7 ms (Qualisys, measured at
  ETH Zurich at 200 Hz) is ``y_delay = vy_delay = theta_delay = ceil(latency * rate)`` samples; the
  BMI088's 16-bit output at +-2000 deg/s is a step of 2000/32767 deg/s = 1.065e-3 rad/s
  (``omega_quantisation``). Rounding is to the nearest multiple, halves up: ``q floor(x / q + 1/2)``.

The resolved configuration (``config.toml`` of a run) records the per-sample values in force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ._jit import jitable
from ._validate import ParameterError

CHANNELS = ("y", "vy", "theta", "omega")
UNITS = ("m", "m/s", "rad", "rad/s")
MEASURED = tuple(f"{c}_meas" for c in CHANNELS)  #: the result's channels (columns of trajectory.csv)

#: datasheet numbers the defaults come from (see the module docstring)
MOCAP_NOISE_STD = 7e-5  #: m, OptiTrack PrimeX 22, largest per-plane noise std (arXiv:2502.21189)
MOCAP_FRAME_RATE = 240.0  #: Hz, frames differenced for v_y
MARKER_BASELINE = 0.2  #: m, assumed distance of the two markers that give theta
GYRO_NOISE_DENSITY = math.radians(0.014)  #: rad/s/sqrt(Hz), BMI088
GYRO_BIAS_STABILITY = math.radians(2.0) / 3600.0  #: rad/s, BMI088
BIAS_HORIZON = 100.0  #: s, the random walk drifts by the bias stability over this long
GYRO_LSB = math.radians(2000.0 / 32767.0)  #: rad/s, BMI088 at +-2000 deg/s (an example, not a default)

MAX_DELAY = 10_000  #: samples
#: with sensors on, a run's noise is held in memory: 32 bytes per sample (4 channels, float64)
MAX_SENSOR_SAMPLES = 5e6
#: the sensors' own stream of the run's seed (so that they never share draws with the initial state)
SEED_STREAM = 0x5E4505


def datasheet_noise_std(rate: float) -> tuple[float, float, float, float]:
    """Per-sample noise std of y, vy, theta, omega at ``rate`` (Hz) from the datasheet numbers."""
    return (MOCAP_NOISE_STD, math.sqrt(2.0) * MOCAP_NOISE_STD * MOCAP_FRAME_RATE,
            math.sqrt(2.0) * MOCAP_NOISE_STD / MARKER_BASELINE, GYRO_NOISE_DENSITY * math.sqrt(rate))


DATASHEET_BIAS_RW = (0.0, 0.0, 0.0, GYRO_BIAS_STABILITY / math.sqrt(BIAS_HORIZON))


def _four(key: str, value: Any) -> tuple[Any, ...]:
    v = tuple(value)
    if len(v) != 4:
        raise ParameterError(key, list(v), "needs one value per channel (y, vy, theta, omega)")
    return v


@dataclass(frozen=True)
class Sensors:
    """The sensor model of digital mode (see the module docstring). Off by default.

    Attributes
    ----------
    enabled : bool
        False: the controller reads the true states (the paper's perfect measurement).
    seed : int or None
        Seed of the noise; None: derived from the run's ``initial.seed``.
    noise_std : 4 floats
        White-noise std per sample of y (m), vy (m/s), theta (rad), omega (rad/s), >= 0.
    bias_rw : 4 floats
        Bias random-walk intensity per channel (units per sqrt(s)), >= 0.
    delay : 4 ints
        Delay of each channel in whole samples, >= 0.
    quantisation : 4 floats or None
        Quantisation step per channel (> 0), or None for none.
    contact_delay : int
        A flight's contact switch: the supervisor learns the contact mode this many whole samples late
        (>= 0; 0: an ideal switch). The controllers and the plant are not delayed by it.
    """

    enabled: bool = False
    seed: int | None = None
    noise_std: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    bias_rw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    delay: tuple[int, int, int, int] = (0, 0, 0, 0)
    quantisation: tuple[float | None, float | None, float | None, float | None] = (None, None, None, None)
    contact_delay: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, (bool, np.bool_)):
            raise ParameterError("enabled", self.enabled, "must be true or false")
        object.__setattr__(self, "enabled", bool(self.enabled))
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer))
                                      or not 0 <= self.seed < 2**63):
            raise ParameterError("seed", self.seed, "must be an integer in [0, 2**63)")
        noise = _four("noise_std", self.noise_std)
        rw = _four("bias_rw", self.bias_rw)
        delay = _four("delay", self.delay)
        quant = _four("quantisation", self.quantisation)
        for name, values in (("noise_std", noise), ("bias_rw", rw)):
            for c, v in zip(CHANNELS, values):
                if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not (
                        math.isfinite(v) and 0.0 <= v <= 1e6):
                    raise ParameterError(f"{c}_{name}", v, "must be a number in [0, 1e6]")
        for c, v in zip(CHANNELS, delay):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v <= MAX_DELAY:
                raise ParameterError(f"{c}_delay", v, f"must be a whole number of samples in [0, {MAX_DELAY}]")
        for c, v in zip(CHANNELS, quant):
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating))
                                  or not (math.isfinite(v) and 1e-12 <= v <= 1e6)):
                raise ParameterError(f"{c}_quantisation", v, "must be a step > 0 (at least 1e-12, at most 1e6)")
        if (isinstance(self.contact_delay, bool) or not isinstance(self.contact_delay, (int, np.integer))
                or not 0 <= self.contact_delay <= MAX_DELAY):
            raise ParameterError("contact_delay", self.contact_delay,
                                 f"must be a whole number of samples in [0, {MAX_DELAY}]")
        object.__setattr__(self, "contact_delay", int(self.contact_delay))
        object.__setattr__(self, "noise_std", tuple(float(v) for v in noise))
        object.__setattr__(self, "bias_rw", tuple(float(v) for v in rw))
        object.__setattr__(self, "delay", tuple(int(v) for v in delay))
        object.__setattr__(self, "quantisation", tuple(None if v is None else float(v) for v in quant))

    @classmethod
    def datasheet(cls, rate: float, **changes: Any) -> "Sensors":
        """Sensors on, with the datasheet defaults at ``rate`` (Hz); ``changes`` override fields."""
        args: dict[str, Any] = {"enabled": True, "noise_std": datasheet_noise_std(rate),
                                "bias_rw": DATASHEET_BIAS_RW}
        args.update(changes)
        return cls(**args)

    def run_seed(self, initial_seed: int) -> np.random.SeedSequence:
        """The seed sequence of a run's noise: ``seed``, or derived from ``initial.seed``."""
        base = self.seed if self.seed is not None else int(initial_seed)
        return np.random.SeedSequence([SEED_STREAM, base, 0 if self.seed is None else 1])

    def draw(self, initial_seed: int, n_samples: int, rate: float) -> NDArray[np.float64]:
        """The additive part ``b[k] + n[k]`` of each channel for samples 0..n_samples, (n_samples + 1, 4).

        Drawn with one ``numpy.random.Generator`` per run: first the white noise (standard normal,
        (n_samples + 1, 4), scaled per channel), then the bias increments (the same shape)."""
        rng = np.random.default_rng(self.run_seed(initial_seed))
        n = n_samples + 1
        white = rng.standard_normal((n, 4)) * np.asarray(self.noise_std)
        steps = rng.standard_normal((n, 4)) * (np.asarray(self.bias_rw) * math.sqrt(1.0 / rate))
        steps[0] = 0.0  # b[0] = 0
        return np.ascontiguousarray(white + np.cumsum(steps, axis=0))

    def kernel_arrays(self) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """``(delay, step)`` for the kernel: int64 (4,) and float64 (4,), step 0.0 for no quantisation."""
        return (np.array(self.delay, dtype=np.int64),
                np.array([0.0 if q is None else q for q in self.quantisation], dtype=float))


@jitable
def read(x, noise, step):  # type: ignore[no-untyped-def]
    """What a sensor reports of the (delayed) true value ``x`` with the additive ``noise``: rounded to
    the nearest multiple of ``step`` (halves up), none if ``step <= 0``. Used by digital mode's kernel,
    :func:`measure` and the Gymnasium environment alike."""
    m = x + noise
    if step > 0.0:
        return step * math.floor(m / step + 0.5)
    return m


def measure(true: NDArray[np.float64], additive: NDArray[np.float64], delay: Any, step: Any) -> NDArray[np.float64]:
    """The model in plain Python, for checks: measured (K, 4) from true plant states (K, 4) at every
    sample and the additive noise (K, 4), as the kernel computes it."""
    out = np.empty_like(true)
    for k in range(true.shape[0]):
        for c in range(4):
            out[k, c] = read(float(true[max(k - int(delay[c]), 0), c]), float(additive[k, c]), float(step[c]))
    return out


class SensorArrays(NamedTuple):
    """What the sensed kernels read of N runs: the additive noise (N, samples + 1, 4), the delays
    (N, 4) int64, the quantisation steps (N, 4), 0 for none, and a flight's contact-switch delay (N,) int64."""

    noise: NDArray[np.float64]
    delay: NDArray[np.int64]
    step: NDArray[np.float64]
    contact_delay: NDArray[np.int64]


def pack_sensors(scenarios: Any, n_samples: int) -> SensorArrays:
    """The sensor arrays of a batch, each run's noise drawn from its own seed (independent of the
    batch); with sensors off (every run of a batch alike), noise of shape (N, 0, 4): the controller
    reads the true states."""
    if not scenarios[0].sensors.enabled:
        n = len(scenarios)
        return SensorArrays(np.empty((n, 0, 4)), np.zeros((n, 4), dtype=np.int64), np.zeros((n, 4)),
                            np.zeros(n, dtype=np.int64))
    noise = np.empty((len(scenarios), n_samples + 1, 4))
    delay = np.empty((len(scenarios), 4), dtype=np.int64)
    step = np.empty((len(scenarios), 4))
    for i, s in enumerate(scenarios):
        noise[i] = s.sensors.draw(s.initial.seed, n_samples, s.engine.rate)
        delay[i], step[i] = s.sensors.kernel_arrays()
    return SensorArrays(noise, delay, step, np.array([s.sensors.contact_delay for s in scenarios], dtype=np.int64))
