"""The quantitative claims of Section 5, each turned into a measurement on a run.

Each claim has the paper's words, the paper's value, and a function that measures the claim on one
single-run result and says whether it holds. Where the paper's words leave a threshold open, the
choice is a named constant here and is printed in the report next to the claim.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .metrics import ESTIMATE_TOLERANCE, TRANSIENT, settle_time
from .result import SimulationResult
from .trajectories import AMP, C1, C2, C3, T_END, T_START

#: "stabilized": |y - y_d| <= SETTLE_Y m and |theta - theta_d| <= SETTLE_THETA rad (not stated in the paper)
SETTLE_Y = 0.02
SETTLE_THETA = 0.01
#: "reaches the bound": an estimate gets within BOUND_MARGIN of B + varsigma
BOUND_MARGIN = 0.005
#: "a slight surge": at most the 0.1 m the paper allows in simulation 1, from a settled loop
SLIGHT_SURGE = 0.1
#: the window before the friction change over which the loop must be settled for a surge to be judged, s
SURGE_BASELINE = 5.0


@dataclass(frozen=True)
class Measurement:
    value: float | None  #: None when the quantity does not exist (e.g. an estimate that never settles)
    passed: bool


NOT_MEASURABLE = Measurement(None, False)  #: the run stopped before the part the claim is about


def _lower(v: float | None) -> float:
    return math.inf if v is None else v


def _higher(v: float | None) -> float:
    return math.inf if v is None else -v


@dataclass(frozen=True)
class Claim:
    id: str
    scenario: str
    claim: str  #: the paper's statement, in its words where possible
    paper_value: str
    unit: str
    measure: Callable[[SimulationResult], Measurement]
    about_estimates: bool = False  #: evaluated for the printed form of (15) too
    badness: Callable[[float | None], float] = _lower  #: ranks seeds, for "worst over seeds"
    criterion: str = ""  #: how "passed" is decided, for the report


def _window(r: SimulationResult, t0: float, t1: float) -> NDArray[np.bool_]:
    """Samples in [t0, t1), or [t0, t1] when t1 is the end of the run."""
    upper = (r.t <= t1 + 1e-9) if t1 >= r.scenario.duration - 1e-9 else (r.t < t1 - 1e-9)
    return (r.t >= t0 - 1e-9) & upper


def _complete(r: SimulationResult, w: NDArray[np.bool_]) -> bool:
    """The window has samples and the run had not stopped in it."""
    return bool(w.any() and r.valid[w].all())


def _sample_before(r: SimulationResult, t: float) -> int | None:
    """Index of the last sample before ``t`` if the run was still going then."""
    k = int(np.searchsorted(r.t, t - 1e-9)) - 1
    return k if k >= 0 and r.valid[k] else None


def _tracking_settle(r: SimulationResult, t0: float, t1: float) -> float | None:
    """Time after t0 from which the trajectory stays settled until t1 (None if it never does)."""
    w = _window(r, t0, t1)
    if not _complete(r, w):
        return None
    err = np.maximum(np.abs(r.y - r.y_d)[w] / SETTLE_Y, np.abs(r.theta - r.theta_d)[w] / SETTLE_THETA)
    ts = settle_time(r.t[w], err, 1.0)
    return None if ts is None else ts - t0


def _estimate_settle(r: SimulationResult, name: str, t0: float = 0.0) -> float | None:
    w = _window(r, t0, r.scenario.duration)
    if not _complete(r, w):
        return None
    ts = settle_time(r.t[w], r.channel(name)[w] - r.mu0[w], ESTIMATE_TOLERANCE)
    return None if ts is None else ts - t0


def _le(value: float | None, limit: float) -> Measurement:
    return Measurement(value, value is not None and value <= limit + 1e-12)


def _transitions(r: SimulationResult) -> list[float]:
    """Start, joins of the trajectory and switches of mu0 that happen during the run."""
    s = r.scenario
    times = {0.0, *s.trajectory.breakpoints(), *s.plant.mu0.switch_times}
    return sorted(t for t in times if t < s.duration)


def position_error_after_transient(r: SimulationResult) -> Measurement:
    w = _window(r, TRANSIENT, r.scenario.duration)
    if not _complete(r, w):
        return NOT_MEASURABLE
    return _le(float(np.max(np.abs(r.y - r.y_d)[w])), 0.1)


def estimate_within_3s(name: str) -> Callable[[SimulationResult], Measurement]:
    def measure(r: SimulationResult) -> Measurement:
        return _le(_estimate_settle(r, name), 3.0)
    return measure


def never_exceeds_bound(r: SimulationResult) -> Measurement:
    est = np.abs(r.estimates[r.valid])
    value = float(est.max()) if est.size else None
    return _le(value, r.scenario.controller.projection.bound)


def stabilized_after_each_transition(r: SimulationResult) -> Measurement:
    times = _transitions(r) + [r.scenario.duration]
    worst: float | None = 0.0
    for t0, t1 in zip(times[:-1], times[1:]):
        ts = _tracking_settle(r, t0, t1)
        worst = None if ts is None or worst is None else max(worst, ts)
    return _le(worst, 3.0)


def bound_episodes(r: SimulationResult) -> int:
    """Number of separate episodes during which some estimate is within BOUND_MARGIN of B + varsigma."""
    bound = r.scenario.controller.projection.bound
    at = (np.max(np.abs(r.estimates), axis=1) >= bound - BOUND_MARGIN) & r.valid
    return int(np.count_nonzero(at[1:] & ~at[:-1]) + int(at[0]))


def reaches_bound_twice(r: SimulationResult) -> Measurement:
    if not r.status.end_time >= r.scenario.duration - 1e-9:
        return NOT_MEASURABLE
    n = bound_episodes(r)
    return Measurement(float(n), n == 2)


def hover_window(r: SimulationResult) -> tuple[float, float]:
    """The first segment of zero desired velocity (simulation 2: 10-15 s)."""
    for row in r.scenario.trajectory.table():
        if row[C1] == 0.0 and row[C2] == 0.0 and row[C3] == 0.0 and row[AMP] == 0.0 and math.isfinite(row[T_END]):
            return float(row[T_START]), float(row[T_END])
    raise ValueError("this trajectory has no hover")


def hover_estimates_do_not_converge(r: SimulationResult) -> Measurement:
    t0, t1 = hover_window(r)
    k = _sample_before(r, t1)
    if k is None:
        return NOT_MEASURABLE
    err = max(abs(r.mu1_hat[k] - r.mu0[k]), abs(r.mu2_hat[k] - r.mu0[k]))
    return Measurement(float(err), bool(err > ESTIMATE_TOLERANCE))


def hover_tracking_unaffected(r: SimulationResult) -> Measurement:
    t0, t1 = hover_window(r)
    w = _window(r, t0 + TRANSIENT, t1)
    if not _complete(r, w):
        return NOT_MEASURABLE
    return _le(float(np.max(np.abs(r.y - r.y_d)[w])), SETTLE_Y)


def first_estimator_slower(r: SimulationResult) -> Measurement:
    """After the last transition, how much later mu1_hat settles than mu2_hat (s); an estimate that
    never settles counts as settling at the end of the run."""
    t_last = _transitions(r)[-1]
    if not r.status.end_time >= r.scenario.duration - 1e-9:
        return NOT_MEASURABLE
    never = r.scenario.duration - t_last
    a = _estimate_settle(r, "mu1_hat", t_last)
    b = _estimate_settle(r, "mu2_hat", t_last)
    diff = (never if a is None else a) - (never if b is None else b)
    return Measurement(float(diff), diff > 0.0)


def converges_within_3s(r: SimulationResult) -> Measurement:
    return _le(_tracking_settle(r, 0.0, _next_after(r, 0.0)), 3.0)


def _next_after(r: SimulationResult, t: float) -> float:
    later = [x for x in _transitions(r) if x > t]
    return later[0] if later else r.scenario.duration


def _change_time(r: SimulationResult) -> float | None:
    times = [t for t in r.scenario.plant.mu0.switch_times if t < r.scenario.duration]
    return times[0] if times else None


def slight_surge_after_change(r: SimulationResult) -> Measurement:
    """The surge after the friction change: max |y - y_d| after it (the value reported), judged against
    the settled behaviour before it. A surge is 'slight' only where there was something settled to surge
    from: the loop must be settled (|y - y_d| <= SETTLE_Y, |theta - theta_d| <= SETTLE_THETA) over the
    SURGE_BASELINE s before the change, and the error after it at most SLIGHT_SURGE."""
    t_change = _change_time(r)
    if t_change is None:
        return NOT_MEASURABLE
    w = _window(r, t_change, r.scenario.duration)
    before = _window(r, t_change - SURGE_BASELINE, t_change)
    if not (_complete(r, w) and _complete(r, before)):
        return NOT_MEASURABLE
    settled_before = bool(np.max(np.abs(r.y - r.y_d)[before]) <= SETTLE_Y
                          and np.max(np.abs(r.theta - r.theta_d)[before]) <= SETTLE_THETA)
    surge = float(np.max(np.abs(r.y - r.y_d)[w]))
    return Measurement(surge, settled_before and surge <= SLIGHT_SURGE + 1e-12)


def estimates_before_change(r: SimulationResult) -> Measurement:
    t_change = _change_time(r)
    k = _sample_before(r, t_change) if t_change is not None else None
    if k is None:
        return NOT_MEASURABLE
    err = max(abs(r.mu1_hat[k] - r.mu0[k]), abs(r.mu2_hat[k] - r.mu0[k]))
    return _le(float(err), ESTIMATE_TOLERANCE)


def estimates_follow_change(r: SimulationResult) -> Measurement:
    t_change = _change_time(r)
    if t_change is None:
        return NOT_MEASURABLE
    a, b = _estimate_settle(r, "mu1_hat", t_change), _estimate_settle(r, "mu2_hat", t_change)
    value = None if a is None or b is None else max(a, b)
    return Measurement(value, value is not None)


def _distance_from_two(v: float | None) -> float:
    return math.inf if v is None else abs(v - 2.0)


CLAIMS: tuple[Claim, ...] = (
    Claim("S1-position", "sine", "after a brief transient, the vehicle follows the desired trajectory with a maximum "
          "error of 0.1 m in position", "0.1 m", "m", position_error_after_transient,
          criterion=f"max |y - y_d| for t >= {TRANSIENT:g} s is at most 0.1 m"),
    Claim("S1-mu1", "sine", "the position-channel estimate mu1_hat converges to mu0 = 0.3 with an error below 0.05 "
          "in 3 s", "3 s", "s", estimate_within_3s("mu1_hat"), about_estimates=True,
          criterion="|mu1_hat - mu0| <= 0.05 from at most 3 s to the end"),
    Claim("S1-mu2", "sine", "the attitude-channel estimate mu2_hat converges to mu0 = 0.3 with an error below 0.05 "
          "in 3 s", "3 s", "s", estimate_within_3s("mu2_hat"), about_estimates=True,
          criterion="|mu2_hat - mu0| <= 0.05 from at most 3 s to the end"),
    Claim("S1-bound", "sine", "the projection keeps the estimates within B + varsigma = 0.5", "0.5", "1",
          never_exceeds_bound, about_estimates=True, criterion="max |mu_hat| <= B + varsigma"),
    Claim("S2-transitions", "piecewise", "the trajectory is stabilized within 3 seconds after each transition", "3 s",
          "s", stabilized_after_each_transition,
          criterion=f"after t = 0 and each join, |y - y_d| <= {SETTLE_Y:g} m and |theta - theta_d| <= "
                    f"{SETTLE_THETA:g} rad within 3 s, until the next join (worst join reported)"),
    Claim("S2-two-cutoffs", "piecewise", "there are two cutoffs when the estimates reach the bound 0.5", "2", "episodes",
          reaches_bound_twice, about_estimates=True, badness=_distance_from_two,
          criterion=f"number of episodes with an estimate within {BOUND_MARGIN:g} of B + varsigma equals 2"),
    Claim("S2-bound", "piecewise", "the projection keeps the estimates within B + varsigma = 0.5", "0.5", "1",
          never_exceeds_bound, about_estimates=True, criterion="max |mu_hat| <= B + varsigma"),
    Claim("S2-hover-estimates", "piecewise", "during the hover the estimators fail to converge to the correct value "
          "(no friction without relative motion)", "> 0.05", "1", hover_estimates_do_not_converge,
          about_estimates=True, badness=_higher,
          criterion="at the end of the hover, some |mu_hat - mu0| exceeds 0.05"),
    Claim("S2-hover-tracking", "piecewise", "the failure of the estimation during the hover does not affect the flight "
          "control", "unaffected", "m", hover_tracking_unaffected,
          criterion=f"max |y - y_d| over the hover after its first {TRANSIENT:g} s is at most {SETTLE_Y:g} m"),
    Claim("S2-mu1-slower", "piecewise", "the first estimator usually takes more time to converge than the second",
          "> 0 s", "s", first_estimator_slower, about_estimates=True, badness=_higher,
          criterion="after the last join, mu1_hat settles (within 0.05) later than mu2_hat (difference "
                    "reported; never settling counts as settling at the end of the run)"),
    Claim("S3-converge", "texture", "the trajectory converges to the desired one in 3 seconds", "3 s", "s",
          converges_within_3s,
          criterion=f"|y - y_d| <= {SETTLE_Y:g} m and |theta - theta_d| <= {SETTLE_THETA:g} rad within 3 s"),
    Claim("S3-before", "texture", "the estimators converge to the true value mu0 = 0.1 before the texture change",
          "0.05", "1", estimates_before_change, about_estimates=True,
          criterion="just before t = 20 s, both |mu_hat - 0.1| <= 0.05"),
    Claim("S3-surge", "texture", "only a slight surge after the friction coefficient changes", "slight", "m",
          slight_surge_after_change,
          criterion=f"settled over the {SURGE_BASELINE:g} s before the change (|y - y_d| <= {SETTLE_Y:g} m, "
                    f"|theta - theta_d| <= {SETTLE_THETA:g} rad), and max |y - y_d| after it at most {SLIGHT_SURGE:g} m "
                    "(the value reported)"),
    Claim("S3-follow", "texture", "the estimators reveal the change of friction coefficient and converge to the true "
          "value mu0 = 0.3", "converge", "s", estimates_follow_change, about_estimates=True,
          criterion="both estimates settle within 0.05 of 0.3 after the change (time after the change reported)"),
    Claim("S3-bound", "texture", "the projection keeps the estimates within B + varsigma = 0.5", "0.5", "1",
          never_exceeds_bound, about_estimates=True, criterion="max |mu_hat| <= B + varsigma"),
)
