"""Where the paper's controller holds and where it breaks: its adaptive law against other walls.

The study runs the three scenarios of Section 5 with the adaptive controller (certified gains),
whose model of the wall stays eq. (2) (the Magic Formula with its default constants), against a true
wall of each built-in friction law, from the initial states of ``n_seeds`` seeds, and tabulates per
law and scenario: how many runs completed (and how the others stopped), the tracking error outside
the transients of the reference (median and worst over seeds), the estimate errors at the end, and
how long the contact was stuck or rolling. The same mu0 as the scenario's is the law's mu0 (for
Stribeck and LuGre, the static coefficient).

Sensors: the same controller, on the eq. (2) wall, sampled at :data:`SENSOR_RATE` (above the rate
the sampled-data certificate asks for on every paper scenario, so the sampling itself is not the
cause) with the datasheet sensors of :mod:`wallslide.sensors` scaled by each of
:data:`SENSOR_LEVELS` (noise std and bias random walk; level 0 is the digital loop without noise).

Data flow: :func:`robustness` -> :class:`Robustness` -> :func:`write_robustness` (robustness.json,
robustness.md). ``wallslide reproduce --robustness`` runs it beside the claims.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .config import load
from .controllers import ControllerModel
from .engine import simulate_runs
from .friction import BUILTIN_LAWS, MagicFormula, resolve_law
from .metrics import run_metrics
from .scenario import Mode, Scenario
from .sensors import Sensors

SCENARIOS = ("sine", "piecewise", "texture")
#: a run "holds" when it completed with its settled height error at most this, m
HOLDS_Y = 0.02
#: Hz: the digital rate of the sensor rows (the certificate asks at most 2140 Hz of the paper scenarios)
SENSOR_RATE = 4000.0
#: multiples of the datasheet noise and bias random walk of the sensor rows
SENSOR_LEVELS = (0.0, 1.0, 3.0, 10.0)


@dataclass(frozen=True)
class Cell:
    """One law x scenario: statistics over the seeds."""

    law: str
    scenario: str
    runs: int
    status_counts: dict[str, int]
    first_events: list[float]  #: time of the first broken assumption of each run that did not complete, s
    y_error_median: float | None  #: settled max |y - y_d| of the completed runs, m
    y_error_worst: float | None
    mu_error_median: float | None  #: max over both estimates of |mu0 - mu_hat| at the end, completed runs
    time_stuck_median: float | None  #: s, all runs
    time_rolling_median: float | None
    holds: int  #: runs that completed with a settled height error <= HOLDS_Y

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class Robustness:
    n_seeds: int
    laws: tuple[str, ...]  #: the rows' names: the wall laws, then one per sensor level
    cells: list[Cell]
    sensor_levels: tuple[float, ...] = ()


def sensor_row(level: float) -> str:
    """The name of a sensor level's row."""
    return f"sensors {level:g}x datasheet @ {SENSOR_RATE:g} Hz"


def _with_law(s: Scenario, law_name: str) -> Scenario:
    """``s`` with the true wall's law replaced (defaults), the controller's model kept at eq. (2)."""
    law = resolve_law(law_name).cls()
    model = ControllerModel(s.controller.model.vehicle, MagicFormula(), s.controller.model.mu0)
    return replace(s, plant=replace(s.plant, law=law), controller=replace(s.controller, model=model))


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def _with_sensors(s: Scenario, level: float) -> Scenario:
    """``s`` in digital mode at SENSOR_RATE with the datasheet sensors scaled by ``level``."""
    k = int(round(s.engine.output_interval * SENSOR_RATE))
    engine = replace(s.engine, mode=Mode.DIGITAL, rate=SENSOR_RATE, output_interval=k / SENSOR_RATE)
    sheet = Sensors.datasheet(SENSOR_RATE)
    sensors = replace(sheet, noise_std=tuple(level * v for v in sheet.noise_std),
                      bias_rw=tuple(level * v for v in sheet.bias_rw))
    return replace(s, engine=engine, sensors=sensors)


def robustness(n_seeds: int = 5, laws: tuple[str, ...] = tuple(BUILTIN_LAWS),
               sensor_levels: tuple[float, ...] = SENSOR_LEVELS) -> Robustness:
    """Simulate every law (then sensor level) x scenario x seed (one batch per row and scenario); no
    files written."""
    cells = []
    rows = [(law, lambda s, law=law: _with_law(s, law)) for law in laws]
    rows += [(sensor_row(v), lambda s, v=v: _with_sensors(s, v)) for v in sensor_levels]
    for law, make in rows:
        for name in SCENARIOS:
            base = make(load(name, gains="certified"))
            seeds = list(range(base.initial.seed, base.initial.seed + n_seeds))
            runs = [base.with_seed(k) for k in seeds]
            batch = simulate_runs(runs, np.stack([r.draw_initial_state() for r in runs]))
            counts: dict[str, int] = {}
            events, y_err, mu_err, stuck, rolling = [], [], [], [], []
            holds = 0
            for i in range(len(runs)):
                r = batch.run(i)
                st = r.status
                counts[st.status.value] = counts.get(st.status.value, 0) + 1
                m = run_metrics(r)
                if m.time_stuck is not None:
                    stuck.append(m.time_stuck)
                    rolling.append(m.time_rolling or 0.0)
                if st.ok:
                    y_err.append(m.max_abs_y_error_settled)
                    errors = [abs(e[1]) for e in m.estimates if e[1] is not None]
                    if errors:
                        mu_err.append(max(errors))
                    holds += int(m.max_abs_y_error_settled is not None and m.max_abs_y_error_settled <= HOLDS_Y)
                elif st.time is not None:
                    events.append(st.time)
            cells.append(Cell(law, name, len(runs), counts, events, _median(y_err), max(y_err) if y_err else None,
                              _median(mu_err), _median(stuck), _median(rolling), holds))
    return Robustness(n_seeds, tuple(r[0] for r in rows), cells, tuple(sensor_levels))


def _fmt(v: float | None, scale: float = 1.0, unit: str = "", digits: int = 3) -> str:
    return "-" if v is None else f"{v * scale:.{digits}g}{unit}"


def markdown(rob: Robustness) -> str:
    """The table and a sentence per law: where the paper's controller holds, where it breaks."""
    lines = [
        "# Robustness: the paper's adaptive controller against other walls",
        "",
        f"Adaptive controller, certified gains, its model of the wall eq. (2) (Magic Formula); the true wall "
        f"each built-in law with its defaults and the scenario's mu0; {rob.n_seeds} initial states (seeds) per "
        f"cell. The sensor rows: the eq. (2) wall, digital mode at {SENSOR_RATE:g} Hz, the datasheet sensors "
        f"(docs/sensors.md) scaled by each level. 'holds': completed with a settled height error (outside 3 s after the start and each join) at "
        f"most {HOLDS_Y * 100:g} cm.",
        "",
        "| wall law | scenario | holds | statuses | settled max abs(y - y_d), median / worst | "
        "abs(mu0 - mu_hat) at the end, median | time stuck / rolling, median | first broken assumption |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in rob.cells:
        statuses = ", ".join(f"{k} {v}" for k, v in sorted(c.status_counts.items()))
        first = f"{min(c.first_events):.2f}-{max(c.first_events):.2f} s" if c.first_events else "-"
        lines.append(f"| {c.law} | {c.scenario} | {c.holds}/{c.runs} | {statuses} | "
                     f"{_fmt(c.y_error_median, 100, ' cm')} / {_fmt(c.y_error_worst, 100, ' cm')} | "
                     f"{_fmt(c.mu_error_median)} | {_fmt(c.time_stuck_median, 1, ' s')} / "
                     f"{_fmt(c.time_rolling_median, 1, ' s')} | {first} |")
    lines += ["", "## Where it holds and where it breaks", ""]
    for law in rob.laws:
        mine = [c for c in rob.cells if c.law == law]
        held = [c.scenario for c in mine if c.holds == c.runs]
        broke = [c.scenario for c in mine if c.holds < c.runs]
        text = f"- **{law}**: holds on {', '.join(held) or 'none'}"
        if broke:
            parts = []
            for c in mine:
                if c.holds == c.runs:
                    continue
                stopped = ", ".join(f"{k} {v}/{c.runs}" for k, v in sorted(c.status_counts.items()) if k != "completed")
                loose = c.status_counts.get("completed", 0) - c.holds
                why = [stopped] if stopped else []
                if loose:
                    why.append(f"{loose}/{c.runs} completed with a settled error above {HOLDS_Y * 100:g} cm "
                               f"(median {_fmt(c.y_error_median, 100, ' cm')})")
                if c.time_stuck_median:
                    why.append(f"stuck {c.time_stuck_median:.2f} s, rolling {c.time_rolling_median:.2f} s")
                parts.append(f"{c.scenario}: {'; '.join(why)}")
            text += f"; breaks on {', '.join(broke)} ({'; '.join(parts)})"
        lines.append(text + ".")
    return "\n".join(lines) + "\n"


def write_robustness(rob: Robustness, out: Path) -> None:
    """robustness.json and robustness.md into the directory ``out``."""
    from .outputs import dumps_json

    (out / "robustness.json").write_text(dumps_json({"n_seeds": rob.n_seeds, "laws": list(rob.laws), "holds_y": HOLDS_Y,
                                                     "sensor_levels": list(rob.sensor_levels),
                                                     "sensor_rate": SENSOR_RATE,
                                                     "cells": [c.as_dict() for c in rob.cells]}), encoding="utf-8")
    (out / "robustness.md").write_text(markdown(rob), encoding="utf-8")
