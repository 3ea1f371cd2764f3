"""Scalar metrics of a run, the quantities Section 5 makes claims about.

All metrics are computed on the output samples (``engine.output_interval`` apart) taken before the
run stopped; ``wallslide run`` and ``wallslide montecarlo`` use this same function, so a replayed
run reproduces its Monte Carlo row exactly.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

from .control import ControllerType
from .result import SimulationResult

TRANSIENT = 3.0  #: s; the paper's "after a brief transient" and "within 3 s"
ESTIMATE_TOLERANCE = 0.05  #: the paper's "an error of less than 0.05"


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run (None where not applicable, e.g. estimates of the known-friction controller).

    Attributes
    ----------
    max_abs_y_error : float
        max |y - y_d| after ``transient`` s, m.
    max_abs_theta_error : float
        max |theta - theta_d| after ``transient`` s, rad.
    final_mu1_error, final_mu2_error : float
        The paper's estimate errors ``mu0 - mu_i_hat`` at the last sample (before a stop, if any).
    mu1_settle_time, mu2_settle_time : float
        Time from which |mu_i_hat - mu0(t)| <= ``tolerance`` up to the end of the run, s (None: not
        within at the end, or the run stopped before its end).
    max_abs_mu_hat : float
        max over both estimates and all samples of |mu_i_hat|.
    """

    max_abs_y_error: float | None
    max_abs_theta_error: float | None
    final_mu1_error: float | None
    final_mu2_error: float | None
    mu1_settle_time: float | None
    mu2_settle_time: float | None
    max_abs_mu_hat: float | None
    transient: float = TRANSIENT
    tolerance: float = ESTIMATE_TOLERANCE

    def as_dict(self) -> dict[str, float | None]:
        return asdict(self)


def settle_time(t: NDArray[np.float64], error: NDArray[np.float64], tolerance: float) -> float | None:
    """First sample time from which ``|error| <= tolerance`` holds until the end (None if it ends outside)."""
    inside = np.abs(error) <= tolerance
    if inside.size == 0 or not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    return float(t[0]) if outside.size == 0 else float(t[outside[-1] + 1])


def _max_or_none(x: NDArray[np.float64]) -> float | None:
    return float(np.max(x)) if x.size else None


def run_metrics(result: SimulationResult, transient: float = TRANSIENT,
                tolerance: float = ESTIMATE_TOLERANCE) -> RunMetrics:
    """Metrics of a single-run result (samples after a stop are ignored)."""
    if result.batch:
        raise ValueError("run_metrics takes one run; use result.run(i)")
    valid = result.valid
    t = result.t[valid]
    after = t >= transient - 1e-9
    y_err = np.abs(result.y[valid] - result.y_d[valid])[after]
    th_err = np.abs(result.theta[valid] - result.theta_d[valid])[after]
    if result.scenario.controller.type is ControllerType.KNOWN or t.size == 0:
        est: list[float | None] = [None] * 5
    else:
        mu0 = result.mu0[valid]
        e1 = mu0 - result.mu1_hat[valid]
        e2 = mu0 - result.mu2_hat[valid]
        reached_end = result.status.end_time >= result.scenario.duration - 1e-9
        s1 = settle_time(t, e1, tolerance) if reached_end else None
        s2 = settle_time(t, e2, tolerance) if reached_end else None
        est = [float(e1[-1]), float(e2[-1]), s1, s2,
               float(max(np.max(np.abs(result.mu1_hat[valid])), np.max(np.abs(result.mu2_hat[valid]))))]
    return RunMetrics(_max_or_none(y_err), _max_or_none(th_err), *est, transient=transient, tolerance=tolerance)


def format_value(v: float | None, unit: str = "", digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    return f"{v:.{digits}g}{(' ' + unit) if unit else ''}"
