"""Writing a run to disk: ``trajectory.csv``, ``config.toml``, ``summary.json`` and figures.

Output directories are written whole or not at all: everything goes to a temporary sibling
directory that replaces the target only at the end. An existing non-empty directory is never
written into unless ``force`` is given, and one process at a time writes a directory (see
:mod:`wallslide._outdir`).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ._version import __version__
from ._jit import backend_name
from ._outdir import (OutputBusy, OutputError, OutputExists, Reservation, atomic_dir, check_output_dir,  # noqa: F401
                      default_dir_name, fresh_default_dir, reserve_default, reserve_output)
from .config import dumps
from .controllers import controller_spec
from .metrics import RunMetrics, run_metrics
from .result import SimulationResult, units_of

CSV_FORMAT = "%.12g"


def write_csv(path: Path, result: SimulationResult) -> None:
    """One header row, then one row per output sample taken before the run stopped."""
    valid = result.valid
    names = result.channels
    cols = np.column_stack([result.channel(c)[valid] for c in names])
    np.savetxt(path, cols, fmt=CSV_FORMAT, delimiter=",", header=",".join(names), comments="")


def jsonable(x: Any) -> Any:
    """Plain JSON types; NaN and infinities become null."""
    if isinstance(x, float) and not np.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, np.generic):
        return jsonable(x.item())
    return x


def write_run_config(tmp: Path, out: Path, scenario: Any) -> None:
    """A run's ``config.toml`` in ``tmp`` (the directory being written, to become ``out``): the full resolved
    configuration, headed by the command that reproduces the run from it."""
    header = (f"Full resolved configuration written by wallslide {__version__}.\n"
              f"`wallslide run {out / 'config.toml'}` reproduces this run exactly.")
    (tmp / "config.toml").write_text(dumps(scenario, header=header), encoding="utf-8")


def dumps_json(x: Any) -> str:
    """Strict JSON text (non-finite numbers as null, never NaN or Infinity tokens), indented, with
    a final newline: what every JSON file and ``--json`` output of wallslide is."""
    return json.dumps(jsonable(x), indent=2, allow_nan=False) + "\n"


def run_summary(result: SimulationResult, metrics: RunMetrics, initial_state: np.ndarray) -> dict[str, Any]:
    from .sampling import oscillation, run_warnings

    st = result.status
    s = result.scenario
    units = units_of(result)
    extra: dict[str, Any] = {}
    osc = None
    if s.engine.mode.value == "digital":  # the oscillation measures of the judged windows (docs/sampling.md)
        osc = oscillation(result)
        extra["oscillation"] = osc.as_dict()
    if s.sensors.enabled:
        extra["sensors"] = {"seed": s.sensors.seed, "derived_from_initial_seed": s.sensors.seed is None}
    return jsonable({
        "status": st.status.value,
        "status_time": st.time,
        "end_time": st.end_time,
        "message": st.message,
        "events": st.events,
        "metrics": metrics.as_dict(),
        "scenario": s.name,
        "controller": controller_spec(type(s.controller)),
        "gains": s.controller.preset,
        "mode": s.engine.mode.value,
        "seed": s.initial.seed,
        "initial_state": dict(zip(result.layout.names, [float(v) for v in initial_state])),
        "warnings": s.gain_warnings + run_warnings(result, measures=osc),
        **extra,
        "trajectory_csv_units": {c: units[c] for c in result.channels},
        "engine": {"backend": backend_name(), **result.solver_stats(0)},
        "wallslide_version": __version__,
    })


def write_run(out: Path, result: SimulationResult, *, figures: bool = True,
              extra: Callable[[Path], None] | None = None,
              reservation: Reservation | None = None) -> dict[str, Any]:
    """Write a single run's outputs into ``out`` (atomically; into the reserved directory if a
    ``reservation`` is given, see :func:`atomic_dir`). Returns the summary dictionary."""
    metrics = run_metrics(result)
    z0 = result.states[0]
    summary = run_summary(result, metrics, z0)
    with atomic_dir(out, reservation=reservation) as tmp:
        write_csv(tmp / "trajectory.csv", result)
        write_run_config(tmp, out, result.scenario)
        (tmp / "summary.json").write_text(dumps_json(summary), encoding="utf-8")
        if figures:
            from .plotting import standard_figures

            for name, fig in standard_figures(result).items():
                fig.savefig(tmp / f"{name}.png", dpi=130)
        if extra is not None:
            extra(tmp)
    return summary


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, (float, np.floating)):
        return repr(float(v)) if np.isfinite(v) else ""
    return str(v)


class RunsCsv:
    """runs.csv of a Monte Carlo study, written as the study goes (an ``on_batch`` of
    :func:`~wallslide.montecarlo.run_montecarlo`): a header, then one row per run in run order:
    ``run, seed, <the --vary keys>, status, status_time, <the metrics>``."""

    def __init__(self, fh: Any, varies: Any, names: tuple[str, ...]) -> None:
        self.fh, self.names = fh, names
        fh.write(",".join(["run", "seed", *[v.key for v in varies], "status", "status_time", *names]) + "\n")

    def __call__(self, batch: "Batch") -> None:  # noqa: F821
        res = batch.result
        lines = []
        for i, m in enumerate(res.metrics):
            flat = m.as_dict()
            row = [str(batch.start + i), str(batch.seeds[i]), *[_cell(x) for x in batch.drawn[i]], res.status[i].value,
                   _cell(res.status_time[i]), *[_cell(flat[name]) for name in self.names]]
            lines.append(",".join(row) + "\n")
        self.fh.write("".join(lines))


def write_montecarlo(out: Path, base: Any, n_runs: int, seed: int, varies: Any, command: str, *,
                     progress: Callable[[int, int], None] | None = None, map_chunks: Any = None,
                     reservation: Reservation | None = None) -> tuple["MonteCarloResult", dict[str, Any]]:  # noqa: F821
    """Run a Monte Carlo study (:func:`~wallslide.montecarlo.run_montecarlo`) and write its files:
    runs.csv (streamed, a batch at a time, in run order), envelope.csv, summary.json,
    base_config.toml and figures. Returns the result and the summary.

    Nothing in these files depends on the machine or the number of workers, so the same command
    and seed give byte-identical files. summary.json's metric quantiles are exact; the envelope's
    quantiles are approximate within the bound of :class:`~wallslide.montecarlo.EnvelopeSketch`
    (recorded in summary.json), its minimum, maximum and runs_running exact.
    """
    from .metrics import FLIGHT_FLAGS
    from .montecarlo import EnvelopeSketch, quantile_summary, run_montecarlo, study_metric_names
    from .plotting import plot_envelope, plot_histograms

    flight, space = base.flight is not None, base.space is not None
    flags = FLIGHT_FLAGS if flight else ()  # yes/no metrics: counted, not quantiles
    error = ("b - b_d: the cage centre's coordinate up the path's surface less the path's (m; z - z_d on a wall)"
             if space else "y - y_d (m)")
    with atomic_dir(out, reservation=reservation) as tmp:
        with open(tmp / "runs.csv", "w", encoding="utf-8", newline="") as fh:
            rows = RunsCsv(fh, varies, study_metric_names(base))
            mc = run_montecarlo(base, n_runs, seed, varies, progress, map_chunks, on_batch=rows)
        env = mc.envelope()
        summary = jsonable({
            "scenario": mc.base.name, "command": command, "runs": mc.n_runs, "seed": mc.seed,
            "vary": [{"key": v.key, "distribution": v.dist, "parameters": list(v.args), "text": v.text}
                     for v in mc.varies],
            "status_counts": mc.status_counts,
            **{name: int(np.sum(mc.metric(name) == 1.0)) for name in flags},
            "metrics": {name: quantile_summary(mc.metric(name)) for name in mc.metric_names if name not in flags},
            "transient": mc.transient, "estimate_tolerance": mc.tolerance,
            "envelope": {"of": error, "quantiles": "approximate", "relative_accuracy": EnvelopeSketch.ACCURACY,
                         "absolute_accuracy": EnvelopeSketch.SMALLEST, "values_beyond_range": mc.sketch.beyond,
                         "exact": ["y_err_min", "y_err_max", "runs_running"]},
            "wallslide_version": __version__,
        })
        cols = np.column_stack([mc.t, env["q05"], env["q50"], env["q95"], env["running"], env["min"], env["max"]])
        np.savetxt(tmp / "envelope.csv", cols, fmt=CSV_FORMAT, delimiter=",",
                   header="t,y_err_q05,y_err_q50,y_err_q95,runs_running,y_err_min,y_err_max", comments="")
        (tmp / "summary.json").write_text(dumps_json(summary), encoding="utf-8")
        (tmp / "base_config.toml").write_text(
            dumps(mc.base, header=f"Base configuration of `{command}`.\nRun k replaces initial.seed by the seed in "
                                  "runs.csv and the --vary keys by the drawn values."), encoding="utf-8")
        title = f"{mc.base.name}: {mc.base.controller.label} controller, gains '{mc.base.controller.preset}'"
        fig, _ = plot_envelope(mc.t, env, mc.n_runs, title, ylabel=r"$b - b_d$ [m]" if space else r"$y - y_d$ [m]")
        fig.savefig(tmp / "envelope.png", dpi=130)
        if space:
            columns = {"impacts": (mc.metric("impacts"), "count"),
                       "first impact speed": (mc.metric("first_impact_speed"), "m/s"),
                       "time in contact": (mc.metric("time_in_contact"), "s"),
                       "peak normal force": (mc.metric("peak_normal_force"), "N"),
                       "max path error settled": (mc.metric("max_path_error_settled"), "m")}
        elif flight:
            columns = {"impacts": (mc.metric("impacts"), "count"), "first impact speed": (mc.metric("first_impact_speed"),
                       "m/s"), "time in contact": (mc.metric("time_in_contact"), "s"),
                       "peak normal force": (mc.metric("peak_normal_force"), "N"),
                       "max |y - y_d| sliding": (mc.metric("max_abs_y_error_slide_settled"), "m")}
        else:
            columns = {"max |y - y_d| settled": (mc.metric("max_abs_y_error_settled"), "m")}  # NaN: none
            for e in mc.estimate_names:
                columns[f"{e} settle time"] = (mc.metric(f"{e}_settle_time"), "s")
        fig = plot_histograms(columns, f"{title} ({mc.n_runs} runs)")
        fig.savefig(tmp / "histograms.png", dpi=130)
    return mc, summary
