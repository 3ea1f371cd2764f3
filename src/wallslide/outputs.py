"""Writing a run to disk: ``trajectory.csv``, ``config.toml``, ``summary.json`` and figures.

Output directories are written whole or not at all: everything goes to a temporary sibling
directory that replaces the target only at the end. An existing non-empty directory is never
written into unless ``force`` is given.
"""

from __future__ import annotations

import json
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
from .metrics import RunMetrics, run_metrics
from .result import CHANNELS, SimulationResult

CSV_FORMAT = "%.12g"


def check_output_dir(path: Path, force: bool) -> None:
    """Refuse an existing non-empty directory (unless ``force``), or a path that is a file."""
    if path.exists() and not path.is_dir():
        raise ConfigError(f"--out = '{path}': exists and is not a directory")
    if path.is_dir() and any(path.iterdir()) and not force:
        raise ConfigError(f"--out = '{path}': directory exists and is not empty (use --force to replace it)")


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
    cols = np.column_stack([result.channel(c)[valid] for c in CHANNELS])
    np.savetxt(path, cols, fmt=CSV_FORMAT, delimiter=",", header=",".join(CHANNELS), comments="")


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
    return jsonable({
        "status": st.status.value,
        "status_time": st.time,
        "end_time": st.end_time,
        "message": st.message,
        "events": st.events,
        "metrics": metrics.as_dict(),
        "scenario": s.name,
        "controller": s.controller.type.value,
        "gains": s.controller.preset,
        "mode": s.engine.mode.value,
        "seed": s.initial.seed,
        "initial_state": dict(zip(("y", "vy", "theta", "omega", "mu1_hat", "mu2_hat"),
                                  [float(v) for v in initial_state])),
        "certificate_failures": s.gain_warnings,
        "engine": {"backend": backend_name(), "accepted_steps": int(result.counters[0, 0]),
                   "rejected_steps": int(result.counters[0, 1]), "rhs_evaluations": int(result.counters[0, 2]),
                   "jacobians": int(result.counters[0, 3])},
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
                  f"`wallslide run {out.name}/config.toml` reproduces this run exactly.")
        (tmp / "config.toml").write_text(dumps(result.scenario, header=header), encoding="utf-8")
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
        if figures:
            from .plotting import standard_figures

            for name, fig in standard_figures(result).items():
                fig.savefig(tmp / f"{name}.png", dpi=130)
        if extra is not None:
            extra(tmp)
    return summary
