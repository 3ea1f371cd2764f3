"""Desired trajectories along the wall: height y_d(t), its rates v_d and a_d, and the tilt theta_d(t).

The trajectory lies on the wall (its horizontal component is fixed; the paper prints ``e2`` where
``e1`` is meant, docs/paper-errata.md#conventions). The desired angular velocity is 0 and theta_d is piecewise constant.

Every trajectory is stored as a table of segments, one row per time interval
``[t_start, t_end)``, on which, with ``tau = t - t_start``,

    y_d(t)     = c0 + c1 tau + c2 tau^2 + c3 tau^3 + a sin(w tau + phi)
    theta_d(t) = theta_d of the segment

(v_d and a_d are the exact first and second derivatives). The three families of Section 5 are
:class:`SineTrajectory` (simulation 1), :class:`PiecewiseTrajectory` (simulation 2, segments of
constant velocity, hover included, each with its own tilt) and :class:`ConstantVelocityTrajectory`
(simulation 3). Joins between segments may be non-smooth, as in the paper: Assumption 2 is broken
there, and the engine restarts its integrator at each join.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._jit import jitable
from ._validate import MAGNITUDE, ParameterError, require_finite, require_range

#: Columns of a segment table row.
T_START, T_END, C0, C1, C2, C3, AMP, FREQ, PHASE, THETA_D = range(10)
SEGMENT_COLUMNS = 10
THETA_D_MAX = math.pi / 4  # Assumption 1 / Section 2: 0 <= theta_d <= pi/4


class Reference(NamedTuple):
    """Desired height y_d (m), velocity v_d (m/s), acceleration a_d (m/s^2) and tilt theta_d (rad)."""

    y_d: Any
    v_d: Any
    a_d: Any
    theta_d: Any


@jitable
def segment_reference(t, row):  # type: ignore[no-untyped-def]
    """``(y_d, v_d, a_d, theta_d)`` at time ``t`` on one segment ``row`` of a table."""
    tau = t - row[T_START]
    c0, c1, c2, c3 = row[C0], row[C1], row[C2], row[C3]
    a, w, phi = row[AMP], row[FREQ], row[PHASE]
    s = np.sin(w * tau + phi)
    c = np.cos(w * tau + phi)
    y_d = c0 + tau * (c1 + tau * (c2 + tau * c3)) + a * s
    v_d = c1 + tau * (2.0 * c2 + 3.0 * c3 * tau) + a * w * c
    a_d = 2.0 * c2 + 6.0 * c3 * tau - a * w * w * s
    return y_d, v_d, a_d, row[THETA_D] + 0.0 * tau


def reference_from_table(table: NDArray[np.float64], t: ArrayLike) -> Reference:
    """Evaluate a segment table at time(s) ``t``; segments are right-continuous at their joins."""
    t_arr = np.asarray(t, dtype=float)
    starts = table[1:, T_START]
    idx = np.searchsorted(starts, t_arr, side="right")
    rows = table[idx]  # (..., SEGMENT_COLUMNS)
    rows_last = np.moveaxis(rows, -1, 0)
    return Reference(*segment_reference(t_arr, rows_last))


class Trajectory(ABC):
    """A desired trajectory; concrete classes only say how to build their segment table."""

    @abstractmethod
    def table(self) -> NDArray[np.float64]:
        """Segment table, shape (n_segments, 10), rows in time order, the last one open-ended."""

    def reference(self, t: ArrayLike) -> Reference:
        """``Reference(y_d, v_d, a_d, theta_d)`` at a time or an array of times (s)."""
        t_arr = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(t_arr)):
            raise ValueError("t must be finite")
        return reference_from_table(self.table(), t_arr)

    def breakpoints(self) -> tuple[float, ...]:
        """Times of the joins between segments, where the reference is not smooth (s)."""
        return tuple(float(x) for x in self.table()[1:, T_START])

    def theta_d_max(self) -> float:
        return float(self.table()[:, THETA_D].max())


def _check_tilt(key: str, theta_d: float) -> None:
    require_finite(key, theta_d)
    if not 0.0 <= theta_d <= THETA_D_MAX:
        raise ParameterError(key, theta_d, "must lie in [0, pi/4] (Assumption 1: 0 <= theta_d <= pi/4)")
    if theta_d == 0.0:
        raise ParameterError(key, theta_d, "must be > 0: at theta = 0 the normal force u1 sin(theta) vanishes "
                                           "and the vehicle is not pressed against the wall")


def _row(t_start: float, t_end: float, c0: float = 0.0, c1: float = 0.0, amp: float = 0.0, freq: float = 0.0,
         phase: float = 0.0, theta_d: float = 0.0) -> list[float]:
    r = [0.0] * SEGMENT_COLUMNS
    r[T_START], r[T_END], r[C0], r[C1], r[AMP], r[FREQ], r[PHASE], r[THETA_D] = (
        t_start, t_end, c0, c1, amp, freq, phase, theta_d)
    return r


@dataclass(frozen=True)
class SineTrajectory(Trajectory):
    """Simulation 1: ``y_d = mean + amplitude sin(2 pi t / period + phase)``, constant tilt.

    mean, amplitude in m; period in s; phase and theta_d in rad.
    """

    mean: float = 3.0
    amplitude: float = 1.0
    period: float = 6.283185307179586
    theta_d: float = 0.3
    phase: float = 0.0

    def __post_init__(self) -> None:
        require_range("mean", self.mean, -MAGNITUDE, MAGNITUDE, "m")
        require_range("amplitude", self.amplitude, -MAGNITUDE, MAGNITUDE, "m")
        require_range("period", self.period, 1e-3, 1e9, "s")
        require_range("phase", self.phase, -MAGNITUDE, MAGNITUDE, "rad")
        _check_tilt("theta_d", self.theta_d)

    def table(self) -> NDArray[np.float64]:
        w = 2.0 * math.pi / self.period
        return np.array([_row(0.0, math.inf, c0=self.mean, amp=self.amplitude, freq=w, phase=self.phase,
                              theta_d=self.theta_d)])


@dataclass(frozen=True)
class ConstantVelocityTrajectory(Trajectory):
    """Simulation 3: ``y_d = y0 + v t`` (y0 in m, v in m/s), constant tilt theta_d (rad)."""

    y0: float = 15.0
    v: float = -0.3
    theta_d: float = 0.3

    def __post_init__(self) -> None:
        require_range("y0", self.y0, -MAGNITUDE, MAGNITUDE, "m")
        require_range("v", self.v, -MAGNITUDE, MAGNITUDE, "m/s")
        _check_tilt("theta_d", self.theta_d)

    def table(self) -> NDArray[np.float64]:
        return np.array([_row(0.0, math.inf, c0=self.y0, c1=self.v, theta_d=self.theta_d)])


@dataclass(frozen=True)
class Segment:
    """One piece of a :class:`PiecewiseTrajectory`: ``duration`` s at velocity ``v`` m/s and tilt ``theta_d`` rad.

    ``v = 0`` is a hover.
    """

    duration: float
    v: float
    theta_d: float

    def __post_init__(self) -> None:
        require_range("duration", self.duration, 1e-6, 1e9, "s")
        require_range("v", self.v, -MAGNITUDE, MAGNITUDE, "m/s")
        _check_tilt("theta_d", self.theta_d)


@dataclass(frozen=True)
class PiecewiseTrajectory(Trajectory):
    """Simulation 2: consecutive segments of constant velocity starting from height ``y0`` (m).

    The height is continuous; velocity and tilt jump at the joins. After the last segment's
    duration the trajectory keeps the last segment's velocity and tilt.
    """

    y0: float
    segments: tuple[Segment, ...]

    def __post_init__(self) -> None:
        require_range("y0", self.y0, -MAGNITUDE, MAGNITUDE, "m")
        object.__setattr__(self, "segments", tuple(self.segments))
        if not self.segments:
            raise ParameterError("segment", [], "a piecewise trajectory needs at least one segment")

    def table(self) -> NDArray[np.float64]:
        rows = []
        t, y = 0.0, self.y0
        for k, seg in enumerate(self.segments):
            last = k == len(self.segments) - 1
            t_end = math.inf if last else t + seg.duration
            rows.append(_row(t, t_end, c0=y, c1=seg.v, theta_d=seg.theta_d))
            y += seg.v * seg.duration
            t += seg.duration
        return np.array(rows)
