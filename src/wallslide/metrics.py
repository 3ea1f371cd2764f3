"""Scalar metrics of a run, the quantities Section 5 makes claims about.

All metrics are computed on the output samples (``engine.output_interval`` apart) taken before the
run stopped; ``wallslide run`` and ``wallslide montecarlo`` use this same function, so a replayed
run reproduces its Monte Carlo row exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .result import SimulationResult
from .scenario import Scenario

TRANSIENT = 3.0  #: s; the paper's "after a brief transient" and "within 3 s"
ESTIMATE_TOLERANCE = 0.05  #: the paper's "an error of less than 0.05"
#: the contact counts as stuck while |v_rel| <= STICK_SPEED (m/s): a sticking law (LuGre) holds it near
#: 1e-7 m/s, a sliding one (eq. (2) in the hover) slips at 1e-2
STICK_SPEED = 1e-4
#: stuck while the cage still moves along the wall (|v_y| above this, m/s): it rolls, v_y = r omega
ROLL_SPEED = 1e-3


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run (None where not applicable, e.g. a run that stopped before its end).

    Attributes
    ----------
    max_abs_y_error_settled : float
        max |y - y_d| outside the transient windows: the first ``transient`` s after the start and
        after every discontinuity of the reference (a join of a piecewise trajectory), m. This is
        the tracking error proper: the reference's own jumps are not counted as error.
    max_abs_theta_error_settled : float
        The same for |theta - theta_d|, rad.
    max_abs_y_error_after_start, max_abs_theta_error_after_start : float
        max |y - y_d| and |theta - theta_d| after the first ``transient`` s only (the paper's "after
        a brief transient"; includes the transients after each join), m and rad.
    estimates : tuple of (name, final_error, settle_time)
        For each of the controller's estimates of mu0: the paper's estimate error ``mu0 - mu_hat``
        at the last sample (before a stop, if any), and the time from which
        ``|mu_hat - mu0(t)| <= tolerance`` up to the end of the run, s (None: not within at the
        end, or the run stopped before its end). Empty for a controller without estimates.
    max_abs_estimate : float
        max over the estimates and all samples of |mu_hat| (None without estimates).
    time_stuck : float
        Time during which the contact was stuck, |v_rel| <= STICK_SPEED, s (sample-and-hold on the
        output grid).
    time_rolling : float
        The part of it during which the cage rolled along the wall (|v_y| > ROLL_SPEED), s.
    stick_slip_transitions : int
        Number of changes between stuck and slipping.
    time_rotor_saturated : float
        Time during which any rotor's force was held at a limit because the command asked for more
        (the channel ``rotor_saturated``), s (sample-and-hold on the output grid); 0 for an actuator
        without limits (the paper's ideal vehicle).
    """

    max_abs_y_error_settled: float | None
    max_abs_theta_error_settled: float | None
    max_abs_y_error_after_start: float | None = None
    max_abs_theta_error_after_start: float | None = None
    estimates: tuple[tuple[str, float | None, float | None], ...] = ()
    max_abs_estimate: float | None = None
    time_stuck: float | None = None
    time_rolling: float | None = None
    stick_slip_transitions: int | None = None
    time_rotor_saturated: float | None = None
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
        """Flat: the tracking errors, ``<estimate>_final_error``, ``<estimate>_settle_time``,
        ``max_abs_estimate``, ``transient``, ``tolerance`` (see :func:`metric_names`)."""
        out: dict[str, float | None] = {
            "max_abs_y_error_settled": self.max_abs_y_error_settled,
            "max_abs_theta_error_settled": self.max_abs_theta_error_settled,
            "max_abs_y_error_after_start": self.max_abs_y_error_after_start,
            "max_abs_theta_error_after_start": self.max_abs_theta_error_after_start,
        }
        for name, final, settle in self.estimates:
            out[f"{name}_final_error"] = final
            out[f"{name}_settle_time"] = settle
        out["max_abs_estimate"] = self.max_abs_estimate
        out["time_stuck"] = self.time_stuck
        out["time_rolling"] = self.time_rolling
        out["stick_slip_transitions"] = self.stick_slip_transitions
        out["time_rotor_saturated"] = self.time_rotor_saturated
        out["transient"] = self.transient
        out["tolerance"] = self.tolerance
        return out


TRACKING_METRICS = ("max_abs_y_error_settled", "max_abs_theta_error_settled", "max_abs_y_error_after_start",
                    "max_abs_theta_error_after_start")
CONTACT_METRICS = ("time_stuck", "time_rolling", "stick_slip_transitions")
ACTUATOR_METRICS = ("time_rotor_saturated",)


def metric_names(estimates: tuple[str, ...]) -> tuple[str, ...]:
    """Names of the flat metrics of a run whose controller has these estimates (see :meth:`RunMetrics.as_dict`)."""
    return (*TRACKING_METRICS, *(f"{e}_settle_time" for e in estimates),
            *(f"{e}_final_error" for e in estimates), *(("max_abs_estimate",) if estimates else ()), *CONTACT_METRICS,
            *ACTUATOR_METRICS)


def settle_time(t: NDArray[np.float64], error: NDArray[np.float64], tolerance: float) -> float | None:
    """First sample time from which ``|error| <= tolerance`` holds until the end (None if it ends outside)."""
    inside = np.abs(error) <= tolerance
    if inside.size == 0 or not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    return float(t[0]) if outside.size == 0 else float(t[outside[-1] + 1])


def _max_or_none(x: NDArray[np.float64]) -> float | None:
    return float(np.max(x)) if x.size else None


def reference_discontinuities(scenario: Scenario) -> tuple[float, ...]:
    """Times during the run at which the reference jumps (y_d, v_d, a_d or theta_d), s: the joins of a
    piecewise trajectory where something changes."""
    traj = scenario.trajectory
    out = []
    for tb in traj.breakpoints():
        if not 0.0 < tb < scenario.duration:
            continue
        before, after = traj.reference(tb - 1e-9), traj.reference(tb)
        if any(abs(float(a) - float(b)) > 1e-6 for a, b in zip(before, after)):
            out.append(tb)
    return tuple(out)


def settled_mask(t: NDArray[np.float64], scenario: Scenario, transient: float = TRANSIENT) -> NDArray[np.bool_]:
    """Samples outside the transient windows [t_k, t_k + transient) after the start and after every
    discontinuity t_k of the reference."""
    mask = t >= transient - 1e-9
    for tb in reference_discontinuities(scenario):
        mask &= ~((t >= tb - 1e-9) & (t < tb + transient - 1e-9))
    return mask


def run_metrics(result: SimulationResult, transient: float = TRANSIENT,
                tolerance: float = ESTIMATE_TOLERANCE) -> RunMetrics:
    """Metrics of a single-run result (samples after a stop are ignored)."""
    if not isinstance(result, SimulationResult):
        raise TypeError(f"run_metrics takes a SimulationResult, got {type(result).__name__}")
    if result.batch:
        raise ValueError("run_metrics takes one run; use result.run(i)")
    if not (math.isfinite(transient) and transient >= 0.0):
        raise ValueError(f"transient = {transient!r}: must be a finite number >= 0 (s)")
    if not (math.isfinite(tolerance) and tolerance > 0.0):
        raise ValueError(f"tolerance = {tolerance!r}: must be a finite number > 0")
    valid = result.valid
    t = result.t[valid]
    after = t >= transient - 1e-9
    settled = settled_mask(t, result.scenario, transient)
    y_err = np.abs(result.y[valid] - result.y_d[valid])
    th_err = np.abs(result.theta[valid] - result.theta_d[valid])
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
    stuck, rolling, transitions = stick_slip(result.t[valid], result.vy[valid], result.omega[valid],
                                             result.scenario.plant.vehicle.r)
    return RunMetrics(_max_or_none(y_err[settled]), _max_or_none(th_err[settled]), _max_or_none(y_err[after]),
                      _max_or_none(th_err[after]), tuple(rows), largest, stuck, rolling, transitions,
                      time_saturated(result), transient=transient, tolerance=tolerance)


def time_saturated(result: SimulationResult) -> float | None:
    """Time any rotor was held at a limit (channel ``rotor_saturated``), s, each output sample held to
    the next; 0.0 without limits (not derived then: the ideal vehicle never saturates)."""
    valid = result.valid
    t = result.t[valid]
    if t.size < 2:
        return None
    if not type(result.scenario.plant.actuator).limited:
        return 0.0
    saturated = result.rotor_saturated[valid] > 0.5
    return float(np.sum(np.diff(t)[saturated[:-1]]))


def stick_slip(t: NDArray[np.float64], vy: NDArray[np.float64], omega: NDArray[np.float64],
               r: float) -> tuple[float | None, float | None, int | None]:
    """(time stuck, time rolling, stick-slip transitions) of sampled v_y (m/s), omega (rad/s) with cage
    radius r (m): stuck while |v_rel| = |v_y - r omega| <= STICK_SPEED, each sample held to the next."""
    if t.size < 2:
        return None, None, None
    stuck = np.abs(vy - r * omega) <= STICK_SPEED
    rolling = stuck & (np.abs(vy) > ROLL_SPEED)
    dt = np.diff(t)
    return (float(np.sum(dt[stuck[:-1]])), float(np.sum(dt[rolling[:-1]])),
            int(np.count_nonzero(stuck[1:] != stuck[:-1])))


def format_value(v: float | None, unit: str = "", digits: int = 4, missing: str = "n/a") -> str:
    """A metric for the console; ``missing`` stands for None (e.g. "never" for a time that never came)."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return missing
    return f"{v:.{digits}g}{(' ' + unit) if unit else ''}"


# --- flights ------------------------------------------------------------------------------------------
SLIDE_TRANSIENT = 2.0  #: s after the start of a slide phase left out of the tracking-error metric
#: a flight's metrics (:func:`flight_metrics`), in the order of runs.csv's columns; the last two only
#: where the last phase makes them (:func:`flight_metric_names`)
FLIGHT_METRICS = ("reached_end", "min_gap", "impacts", "rebounds", "first_impact_time", "first_impact_speed",
                  "max_impact_speed", "max_impact_impulse", "contact_time", "detach_time", "time_in_contact",
                  "peak_normal_force", "contact_lost_in_wall_phase", "max_abs_y_error_slide_settled",
                  "max_theta_ref_step_at_switch")
FLIGHT_FINAL_METRICS = ("final_gap_error", "final_x_error")
FLIGHT_FLAGS = ("reached_end",)  #: a flight's yes/no metrics (runs.csv: True/False; summary.json: a count)


def _nanmax(a: NDArray[np.float64]) -> float | None:
    a = a[np.isfinite(a)]
    return float(a.max()) if a.size else None


def flight_metric_names(scenario: Scenario) -> tuple[str, ...]:
    """The metrics of every flight of ``scenario`` (:func:`flight_metrics`; those it cannot measure are
    None): FLIGHT_METRICS, then ``final_gap_error`` if the last phase is a leave, ``final_x_error`` if
    it is a hover at a given x. A study's runs.csv has these columns (the phases' kinds cannot vary)."""
    last = scenario.flight.phases[-1]
    final = (("final_gap_error",) if last.kind == "leave" else ()) + (
        ("final_x_error",) if last.kind == "hover" and last.x is not None else ())
    return FLIGHT_METRICS + final


def flight_metrics(result: Any, run: int = 0) -> dict[str, Any]:
    """Numbers of one flight of a :class:`~wallslide.flight.FlightResult`, by the names of
    :func:`flight_metric_names` (None: not measurable on this flight, e.g. no impact).

    ``reached_end``: the flight ran to its duration. ``min_gap``: the smallest x - r - x_wall on the
    output samples, m (< 0: penetration). ``impacts``, ``rebounds``: impacts (reset maps of the impact
    law, docs/flight.md) and those with a rebound. ``first_impact_time`` (s), ``first_impact_speed``
    and ``max_impact_speed``: |v_x-| at the first and the fastest impact, m/s. ``max_impact_impulse``:
    the largest normal impulse p_n of an impact, N s (the rigid impact's force is an impulse; divide by
    a cage's contact time for a force). ``contact_time``: when the cage settled into contact (the first
    plastic impact that keeps it on the wall; 0 for a start in contact), s. ``detach_time``: the last
    detachment, s. ``time_in_contact``: output samples in contact mode times the output interval, s.
    ``peak_normal_force``: the largest N = u1 sin(theta) (eq. (1)) on the samples in contact, N.
    ``contact_lost_in_wall_phase``: contact lost while a wall phase flew. ``max_abs_y_error_slide_settled``:
    max |y - y_d| in the last slide phase, SLIDE_TRANSIENT s after its start, m.
    ``max_theta_ref_step_at_switch``: the tilt reference's largest change over one output interval
    across a phase switch (Assumption 2), rad. ``final_gap_error`` (m): |gap - distance| at the end of
    a leave phase; ``final_x_error`` (m): |x - x| at the end of a hover at a given x.
    """
    from .layout import MODE_CONTACT, PHASE_LEAVE, PHASE_NAMES, PHASE_SLIDE

    s = result.scenarios[run]
    plan = s.flight
    t = result.t
    valid = np.isfinite(result.rows[run, :, 0])
    gap = result.gap(run)[valid]
    mode = result.column("mode", run)[valid]
    phase = result.column("phase", run)[valid]
    tr = result.transitions[run]
    impacts = [d for d in tr if d["kind"].startswith("impact")]
    contacts = [d for d in tr if d["kind"] == "impact_contact"]
    detaches = [d for d in tr if d["kind"] == "detach"]
    dt = s.engine.output_interval
    y_err = np.abs(result.column("y", run) - result.column("y_d", run))[valid]
    slide_err = None
    starts = [d["t"] for d in tr if d["kind"] == "phase" and d["phase_kind"] == "slide"]
    if plan.start == "contact" and plan.phases[0].kind == "slide":
        starts = [0.0] + starts
    if starts:
        tv = t[valid]
        settled = (phase == PHASE_SLIDE) & (tv >= starts[-1] + SLIDE_TRANSIENT)
        slide_err = _nanmax(y_err[settled]) if settled.any() else None
    final: dict[str, Any] = {name: None for name in flight_metric_names(s)[len(FLIGHT_METRICS):]}
    last = plan.phases[-1]
    if valid[-1]:
        if last.kind == PHASE_NAMES[PHASE_LEAVE]:
            final["final_gap_error"] = float(abs(gap[-1] - last.distance))
        if last.kind == "hover" and last.x is not None:
            final["final_x_error"] = float(abs(result.column("x", run)[-1] - last.x))
    theta_ref = result.column("theta_ref", run)[valid]
    steps = np.abs(np.diff(theta_ref))
    switch_steps = [float(steps[k - 1]) for d in tr if d["kind"] == "phase"
                    for k in [int(np.searchsorted(t[valid], d["t"], side="right"))] if 0 < k < len(theta_ref)]
    in_contact = mode == MODE_CONTACT
    return {
        "reached_end": bool(valid[-1]),
        "min_gap": float(gap.min()),
        "impacts": len(impacts),
        "rebounds": sum(d["kind"] == "impact_rebound" for d in impacts),
        "first_impact_time": impacts[0]["t"] if impacts else None,
        "first_impact_speed": abs(impacts[0]["vx_before"]) if impacts else None,
        "max_impact_speed": max(abs(d["vx_before"]) for d in impacts) if impacts else None,
        "max_impact_impulse": max(d["p_n"] for d in impacts) if impacts else None,
        "contact_time": contacts[0]["t"] if contacts else (0.0 if plan.start == "contact" else None),
        "detach_time": detaches[-1]["t"] if detaches else None,
        "time_in_contact": float(np.sum(in_contact) * dt),
        "peak_normal_force": _nanmax(result.column("normal_force", run)[valid][in_contact]),
        "contact_lost_in_wall_phase": sum(d["kind"] == "contact_lost" for d in tr),
        "max_abs_y_error_slide_settled": slide_err,
        "max_theta_ref_step_at_switch": max(switch_steps) if switch_steps else None,
        **final,
    }


def flight_end_time(result: Any, run: int = 0) -> float:
    """When the flight ended, s: the scenario's duration for a completed flight (as for a slide, whatever
    the output spacing: 5.308 s, not the last output sample 5.30 s), else the time it stopped."""
    if result.stop_reason[run] == "completed":
        return float(result.scenarios[run].duration)
    return float(result.t_stop[run])
