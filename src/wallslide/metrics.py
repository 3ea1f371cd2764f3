"""Scalar metrics of a run, the quantities Section 5 makes claims about.

All metrics are computed on the output samples (``engine.output_interval`` apart) taken before the
run stopped; ``wallslide run`` and ``wallslide montecarlo`` use this same function, so a replayed
run reproduces its Monte Carlo row exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .result import SimulationResult

TRANSIENT = 3.0  #: s; the paper's "after a brief transient" and "within 3 s"
ESTIMATE_TOLERANCE = 0.05  #: the paper's "an error of less than 0.05"


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run (None where not applicable, e.g. a run that stopped before its end).

    Attributes
    ----------
    max_abs_y_error : float
        max |y - y_d| after ``transient`` s, m.
    max_abs_theta_error : float
        max |theta - theta_d| after ``transient`` s, rad.
    estimates : tuple of (name, final_error, settle_time)
        For each of the controller's estimates of mu0: the paper's estimate error ``mu0 - mu_hat``
        at the last sample (before a stop, if any), and the time from which
        ``|mu_hat - mu0(t)| <= tolerance`` up to the end of the run, s (None: not within at the
        end, or the run stopped before its end). Empty for a controller without estimates.
    max_abs_estimate : float
        max over the estimates and all samples of |mu_hat| (None without estimates).
    """

    max_abs_y_error: float | None
    max_abs_theta_error: float | None
    estimates: tuple[tuple[str, float | None, float | None], ...] = ()
    max_abs_estimate: float | None = None
    transient: float = TRANSIENT
    tolerance: float = ESTIMATE_TOLERANCE

    def settle_time(self, name: str) -> float | None:
        return self._estimate(name)[2]

    def final_error(self, name: str) -> float | None:
        return self._estimate(name)[1]

    def _estimate(self, name: str) -> tuple[str, float | None, float | None]:
        for row in self.estimates:
            if row[0] == name:
                return row
        raise KeyError(f"no estimate '{name}' (estimates: {', '.join(r[0] for r in self.estimates) or 'none'})")

    def as_dict(self) -> dict[str, float | None]:
        """Flat: ``max_abs_y_error``, ``max_abs_theta_error``, ``<estimate>_final_error``,
        ``<estimate>_settle_time``, ``max_abs_estimate``, ``transient``, ``tolerance``."""
        out: dict[str, float | None] = {"max_abs_y_error": self.max_abs_y_error,
                                        "max_abs_theta_error": self.max_abs_theta_error}
        for name, final, settle in self.estimates:
            out[f"{name}_final_error"] = final
            out[f"{name}_settle_time"] = settle
        out["max_abs_estimate"] = self.max_abs_estimate
        out["transient"] = self.transient
        out["tolerance"] = self.tolerance
        return out


def metric_names(estimates: tuple[str, ...]) -> tuple[str, ...]:
    """Names of the flat metrics of a run whose controller has these estimates (see :meth:`RunMetrics.as_dict`)."""
    return ("max_abs_y_error", "max_abs_theta_error", *(f"{e}_settle_time" for e in estimates),
            *(f"{e}_final_error" for e in estimates), *(("max_abs_estimate",) if estimates else ()))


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
    names = result.estimate_names if type(result.scenario.controller).estimates_mu0 else ()
    rows: list[tuple[str, float | None, float | None]] = []
    largest = None
    if names and t.size:
        mu0 = result.mu0[valid]
        reached_end = result.status.end_time >= result.scenario.duration - 1e-9
        for name in names:
            e = mu0 - result.channel(name)[valid]
            rows.append((name, float(e[-1]), settle_time(t, e, tolerance) if reached_end else None))
        largest = float(np.max(np.abs(result.estimates[valid])))
    elif names:
        rows = [(name, None, None) for name in names]
    return RunMetrics(_max_or_none(y_err), _max_or_none(th_err), tuple(rows), largest, transient=transient,
                      tolerance=tolerance)


def format_value(v: float | None, unit: str = "", digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    return f"{v:.{digits}g}{(' ' + unit) if unit else ''}"
