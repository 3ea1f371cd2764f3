"""Writing a run to disk: ``trajectory.csv``, ``config.toml``, ``summary.json`` and figures.

Output directories are written whole or not at all: everything goes to a temporary sibling
directory that replaces the target only at the end. An existing non-empty directory is never
written into unless ``force`` is given.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from ._jit import backend_name
from .config import ConfigError, dumps
from .controllers import controller_spec
from .metrics import RunMetrics, run_metrics
from .result import SimulationResult, units_of

CSV_FORMAT = "%.12g"


def check_output_dir(path: Path, force: bool, inputs: tuple[Path, ...] = ()) -> None:
    """Refuse, before any work: a path that is a file or lies under one, a place that cannot be
    written, an existing non-empty directory (unless ``force``), and, even with ``force``, the
    current directory, one of its parents, or a directory holding one of the ``inputs``."""
    if path.exists() and not path.is_dir():
        raise ConfigError(f"--out = '{path}': exists and is not a directory")
    ancestor = path.resolve().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ConfigError(f"--out = '{path}': '{ancestor}' is not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ConfigError(f"--out = '{path}': cannot create it ('{ancestor}' is not writable)")
    if path.is_dir() and any(path.iterdir()):
        if not force:
            raise ConfigError(f"--out = '{path}': directory exists and is not empty (use --force to replace it)")
        target = path.resolve()
        cwd = Path.cwd().resolve()
        if target == cwd or target in cwd.parents:
            raise ConfigError(f"--out = '{path}': is the current directory or one of its parents; "
                              "--force would delete it")
        for item in inputs:
            if item.exists() and target in item.resolve().parents:
                raise ConfigError(f"--out = '{path}': holds the input '{item}'; --force would delete it")


def default_dir_name(name: str) -> str:
    """A scenario name made safe as one directory name (no separators, no '..', never empty)."""
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._")
    return safe or "scenario"


def fresh_default_dir(base: Path) -> Path:
    """``base`` if it is free, else ``base-2``, ``base-3``, ... (the default --out never overwrites)."""
    if not base.exists() or (base.is_dir() and not any(base.iterdir())):
        return base
    k = 2
    while True:
        cand = base.with_name(f"{base.name}-{k}")
        if not cand.exists():
            return cand
        k += 1


@contextmanager
def atomic_dir(target: Path) -> Iterator[Path]:
    """Yield a temporary directory that replaces ``target`` if the block succeeds (else vanishes)."""
    target = target.resolve()
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it private; the result is an ordinary directory
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if target.exists():
        old = target.with_name(f".{target.name}.old-{tmp.name[-8:]}")
        target.rename(old)
    tmp.rename(target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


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
    if isinstance(x, np.generic):
        return jsonable(x.item())
    return x


def run_summary(result: SimulationResult, metrics: RunMetrics, initial_state: np.ndarray) -> dict[str, Any]:
    st = result.status
    s = result.scenario
    units = units_of(result)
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
        "warnings": s.gain_warnings,
        "trajectory_csv_units": {c: units[c] for c in result.channels},
        "engine": {"backend": backend_name(), **result.solver_stats(0)},
        "wallslide_version": __version__,
    })


def write_run(out: Path, result: SimulationResult, *, figures: bool = True,
              extra: Callable[[Path], None] | None = None) -> dict[str, Any]:
    """Write a single run's outputs into ``out`` (atomically). Returns the summary dictionary."""
    metrics = run_metrics(result)
    z0 = result.states[0]
    summary = run_summary(result, metrics, z0)
    with atomic_dir(out) as tmp:
        write_csv(tmp / "trajectory.csv", result)
        header = (f"Full resolved configuration written by wallslide {__version__}.\n"
                  f"`wallslide run {out / 'config.toml'}` reproduces this run exactly.")
        (tmp / "config.toml").write_text(dumps(result.scenario, header=header), encoding="utf-8")
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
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
    if isinstance(v, float):
        return "" if not np.isfinite(v) else repr(v)
    return str(v)


def write_montecarlo(out: Path, mc: "MonteCarloResult", command: str) -> dict[str, Any]:  # noqa: F821
    """runs.csv, envelope.csv, summary.json, base_config.toml and figures of a Monte Carlo study.

    Nothing in these files depends on the machine or the number of workers, so the same command
    and seed give byte-identical files.
    """
    from .metrics import metric_names
    from .montecarlo import quantile_summary
    from .plotting import plot_envelope, plot_histograms

    status_counts: dict[str, int] = {}
    for st in mc.status:
        status_counts[st.value] = status_counts.get(st.value, 0) + 1
    names = metric_names(mc.estimate_names)
    flat = [m.as_dict() for m in mc.metrics]
    metrics = {name: quantile_summary([f[name] for f in flat]) for name in names}
    summary = jsonable({
        "scenario": mc.base.name, "command": command, "runs": mc.n_runs, "seed": mc.seed,
        "vary": [{"key": v.key, "distribution": v.dist, "parameters": list(v.args), "text": v.text} for v in mc.varies],
        "status_counts": status_counts, "metrics": metrics,
        "transient": mc.metrics[0].transient if mc.metrics else None,
        "estimate_tolerance": mc.metrics[0].tolerance if mc.metrics else None,
        "wallslide_version": __version__,
    })
    env = mc.envelope()
    with atomic_dir(out) as tmp:
        header = ["run", "seed", *[v.key for v in mc.varies], "status", "status_time", *names]
        lines = [",".join(header)]
        for k in range(mc.n_runs):
            m = mc.metrics[k]
            row = [str(k), str(mc.seeds[k]), *[_cell(x) for x in mc.drawn[k]], mc.status[k].value,
                   _cell(mc.status_time[k]), *[_cell(flat[k][name]) for name in names]]
            lines.append(",".join(row))
        (tmp / "runs.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
        cols = np.column_stack([mc.t, env["q05"], env["q50"], env["q95"], env["running"]])
        np.savetxt(tmp / "envelope.csv", cols, fmt=CSV_FORMAT, delimiter=",",
                   header="t,y_err_q05,y_err_q50,y_err_q95,runs_running", comments="")
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
        (tmp / "base_config.toml").write_text(
            dumps(mc.base, header=f"Base configuration of `{command}`.\nRun k replaces initial.seed by the seed in "
                                  "runs.csv and the --vary keys by the drawn values."), encoding="utf-8")
        title = f"{mc.base.name}: {mc.base.controller.label} controller, gains '{mc.base.controller.preset}'"
        fig, _ = plot_envelope(mc.t, env, mc.n_runs, title)
        fig.savefig(tmp / "envelope.png", dpi=130)
        columns = {f"max |y - y_d| after {summary['transient']:g} s": ([m.max_abs_y_error for m in mc.metrics], "m")}
        for e in mc.estimate_names:
            columns[f"{e} settle time"] = ([f[f"{e}_settle_time"] for f in flat], "s")
        fig = plot_histograms(columns, f"{title} ({mc.n_runs} runs)")
        fig.savefig(tmp / "histograms.png", dpi=130)
    return summary
