"""``wallslide compare``: several runs overlaid, and their metrics side by side.

From Python::

    import wallslide as ws
    from wallslide.compare import compare_runs

    a = ws.simulate(ws.load_scenario("sine"))
    b = ws.simulate(ws.load_scenario("sine", gains="paper"))
    cmp = compare_runs([a, b])           # or output directories: compare_runs(["out/a", "out/b"])
    cmp.labels                           # ['gains.preset = certified, gains.k2 = 1.0', ...]
    cmp.figures["errors"].savefig("errors.png")
    print(cmp.table.to_markdown())

Each run is an output directory (of ``wallslide run`` or ``montecarlo --replay K``), a single-run
:class:`~wallslide.result.SimulationResult`, or a :class:`~wallslide.rundir.RunOutput`. Labels are,
unless given, what differs between the runs' full resolved configurations, as ``key = value`` in
the scenario file's dotted keys (``gains.k2 = 10.0``). The metrics are those of each run's
``summary.json`` (for a result: the ones ``wallslide run`` would write), unchanged.

Flights (``[flight]``, docs/flight.md) compare like runs on the wall, with each other or with runs
on the wall: their states against the supervisor's references (``theta_ref`` as theta_d; a flight
records no v_y reference), their errors and estimates, and one more figure, ``path``: the x-y path
of each flight (solid in contact, thin in free flight), its wall, and its impacts marked.

Nothing here prints or shows: figures are returned, and :func:`write_comparison` writes files.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from .config import ConfigError
from .rundir import RunOutput, as_run

MAX_RUNS = 20
#: a default label names at most this many differing keys when more differ (then "+N more")
MAX_LABEL_KEYS = 3
#: distinct colours: matplotlib's tab10, then the light halves of tab20
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
           "#17becf", "#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5", "#c49c94", "#f7b6d2", "#c7c7c7",
           "#dbdb8d", "#9edae5")
_MISSING = object()


class CompareError(ConfigError):
    """Runs that cannot be compared (too few, too many, labels that do not fit): one line."""


# --- labels from the configurations ------------------------------------------------------------------

def flatten(doc: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables as dotted keys (``gains.k2``); arrays of tables as ``trajectory.segment[1].vy``."""
    out: dict[str, Any] = {}
    for key, value in doc.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, dict):
            out.update(flatten(value, name))
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for i, item in enumerate(value):
                out.update(flatten(item, f"{name}[{i}]"))
        else:
            out[name] = value
    return out


def config_differences(configs: Sequence[dict[str, Any]]) -> list[str]:
    """The dotted keys whose values are not the same in every configuration (a key missing from
    some counts as different), in the order of the scenario file."""
    flats = [flatten(c) for c in configs]
    keys: list[str] = []
    seen: set[str] = set()
    for f in flats:
        for k in f:
            if k not in seen:
                seen.add(k)
                keys.append(k)
    return [k for k in keys if any(_norm(f.get(k, _MISSING)) != _norm(flats[0].get(k, _MISSING)) for f in flats[1:])]


def _norm(v: Any) -> Any:
    return tuple(_norm(x) for x in v) if isinstance(v, (list, tuple)) else v


def value_text(v: Any) -> str:
    """A configuration value as it reads in a label: ``1.0``, ``paper``, ``[0.1, 0.3]``, ``true``."""
    if v is _MISSING:
        return "(not set)"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(value_text(x) for x in v) + "]"
    return str(v)


def default_labels(runs: Sequence[RunOutput]) -> list[str]:
    """One label per run: the configuration keys that differ between the runs, ``key = value``
    joined by ", " (all of them when at most MAX_LABEL_KEYS differ; else the fewest, in file order,
    that tell the runs apart, and "+N more"). Runs with the same configuration are told apart by
    their directory names. Keys that only some of the runs have (those of another controller, say)
    are left out when others differ."""
    flats = [flatten(r.config) for r in runs]
    diff = config_differences([r.config for r in runs])
    everywhere = [k for k in diff if all(k in f for f in flats)]
    diff = everywhere or diff  # keys only some runs have follow from others (a different controller's gains)
    if len(diff) <= MAX_LABEL_KEYS:
        keys = diff
    else:
        target = len({tuple(_norm(f.get(k, _MISSING)) for k in diff) for f in flats})
        keys = []
        for k in diff:
            trial = keys + [k]
            before = len({tuple(_norm(f.get(j, _MISSING)) for j in keys) for f in flats}) if keys else 1
            after = len({tuple(_norm(f.get(j, _MISSING)) for j in trial) for f in flats})
            if after > before:
                keys = trial
            if after == target:
                break
    more = len(diff) - len(keys)
    labels = []
    for f in flats:
        text = ", ".join(f"{k} = {value_text(f.get(k, _MISSING))}" for k in keys)
        if more:
            text += f" (+{more} more)"
        labels.append(text)
    return _told_apart(labels, runs)


def _told_apart(labels: list[str], runs: Sequence[RunOutput]) -> list[str]:
    """Labels made unique with the runs' directory names (or positions), where they are equal."""
    def names(kind: str) -> list[str]:
        out = []
        for i, r in enumerate(runs):
            if kind == "name" and r.path is not None:
                out.append(r.path.name)
            elif kind == "path" and r.path is not None:
                out.append(str(r.path))
            else:
                out.append(f"run {i + 1}")
        return out

    if len(set(labels)) == len(labels):
        return labels
    for kind in ("name", "path", "index"):
        tags = names(kind)
        trial = [f"{lab} ({tag})" if lab and labels.count(lab) > 1 else (lab or tag)
                 for lab, tag in zip(labels, tags)]
        if len(set(trial)) == len(trial):
            return trial
    return [f"run {i + 1}" for i in range(len(runs))]  # pragma: no cover - positions are unique


# --- the metrics table -------------------------------------------------------------------------------

@dataclass(frozen=True)
class MetricsTable:
    """Metrics side by side: ``rows[i] = (metric, [value of each run])``; a value is what the
    run's summary.json holds (None where a run has no such metric or it does not exist)."""

    labels: tuple[str, ...]
    rows: tuple[tuple[str, tuple[Any, ...]], ...]

    def value(self, metric: str, label: str) -> Any:
        for name, values in self.rows:
            if name == metric:
                return values[self.labels.index(label)]
        raise KeyError(f"no metric '{metric}' (metrics: {', '.join(n for n, _ in self.rows)})")

    def as_dict(self) -> dict[str, dict[str, Any]]:
        """``{metric: {label: value}}``."""
        return {name: dict(zip(self.labels, values)) for name, values in self.rows}

    def to_csv(self) -> str:
        """One row per metric, one column per run; numbers exactly as in summary.json (repr), empty for none."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["metric", *self.labels])
        for name, values in self.rows:
            w.writerow([name, *("" if v is None else repr(v) if isinstance(v, float) else str(v) for v in values)])
        return buf.getvalue()

    def to_markdown(self, digits: int = 4) -> str:
        """A Markdown table (numbers to ``digits`` significant digits; ``-`` for none)."""
        def cell(x: Any) -> str:
            return _fmt(x, digits).replace("|", "\\|")

        lines = ["| metric | " + " | ".join(cell(lab) for lab in self.labels) + " |",
                 "|---|" + "---|" * len(self.labels)]
        lines += ["| " + name + " | " + " | ".join(cell(v) for v in values) + " |" for name, values in self.rows]
        return "\n".join(lines) + "\n"


def _fmt(x: Any, digits: int = 4) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.{digits}g}" if math.isfinite(x) else str(x)
    return str(x)


def metrics_table(runs: Sequence[RunOutput], labels: Sequence[str]) -> MetricsTable:
    """The status and every metric of the runs (in the order the first run that has it lists them)."""
    names: list[str] = []
    for r in runs:
        for k in r.metrics:
            if k not in names:
                names.append(k)
    rows = [("status", tuple(r.status for r in runs))]
    rows += [(k, tuple(r.metrics.get(k) for r in runs)) for k in names]
    return MetricsTable(tuple(labels), tuple(rows))


# --- figures --------------------------------------------------------------------------------------------

def _figure(n_rows: int, height: float) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(9.0, height), layout="constrained")
    axs = list(np.atleast_1d(fig.subplots(n_rows, 1, sharex=True)))
    return fig, axs


def _legend(fig: Figure, runs: Sequence[RunOutput], labels: Sequence[str],
            extra: Sequence[tuple[Any, str]] = ()) -> None:
    """One legend for the whole figure, above the axes (outside the data)."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=PALETTE[i % len(PALETTE)], lw=1.6) for i in range(len(runs))]
    texts = [lab if r.status in ("", "completed") else f"{lab} [{r.status}]" for lab, r in zip(labels, runs)]
    for h, t in extra:
        handles.append(h)
        texts.append(t)
    ncol = 1 if max(len(t) for t in texts) > 45 else min(len(texts), 3)
    fig.legend(handles, texts, loc="outside upper center", ncol=ncol, fontsize=8, frameon=False)


def _same(runs: Sequence[RunOutput], name: str) -> bool:
    first = runs[0]
    return all(r.t.shape == first.t.shape and np.array_equal(r.t, first.t) and
               np.array_equal(r.channel(name), first.channel(name), equal_nan=True) for r in runs[1:])


def _check_axes(axes: Sequence[Axes] | None, n: int, what: str) -> list[Axes] | None:
    if axes is None:
        return None
    axs = list(axes)
    if len(axs) != n:
        raise ValueError(f"{what} draws on {n} axes, got {len(axs)}")
    return axs


def plot_states(runs: Sequence[Any], labels: Sequence[str] | None = None,
                axes: Sequence[Axes] | None = None) -> tuple[Figure, list[Axes]]:
    """Height, velocity, tilt and angular velocity of every run, with the references (one dashed
    black line when the runs share it, else dashed in each run's colour)."""
    runs = [as_run(r) for r in runs]
    labels = list(labels) if labels is not None else default_labels(runs)
    given = _check_axes(axes, 4, "plot_states")
    fig, axs = (given[0].figure, given) if given else _figure(4, 7.6)
    rows = [("y", "y_d", "height y [m]"), ("vy", "vy_d", "velocity $v_y$ [m/s]"),
            ("theta", "theta_d", r"tilt $\theta$ [rad]"), ("omega", None, r"$\omega$ [rad/s]")]
    from matplotlib.lines import Line2D

    shared = True
    for ax, (name, ref, ylabel) in zip(axs, rows):
        everyone = ref is not None and all(ref in r.data for r in runs)  # a flight records no vy_d
        same = ref is None or (everyone and _same(runs, ref))
        shared = shared and same
        for i, r in enumerate(runs):
            color = PALETTE[i % len(PALETTE)]
            ax.plot(r.t, r.channel(name), color=color, lw=1.2)
            if ref is not None and not same and ref in r.data:
                ax.plot(r.t, r.channel(ref), color=color, lw=0.9, ls="--", alpha=0.7)
        if ref is None:
            ax.axhline(0.0, color="black", lw=0.9, ls="--")
        elif same:
            ax.plot(runs[0].t, runs[0].channel(ref), color="black", lw=0.9, ls="--")
        ax.set_ylabel(ylabel)
        ax.grid(True, lw=0.4, alpha=0.6)
    axs[-1].set_xlabel("time t [s]")
    if given is None:
        ref_text = "desired (dashed)" if shared else "desired: dashed, in each run's colour"
        _legend(fig, runs, labels, [(Line2D([], [], color="black", lw=0.9, ls="--"), ref_text)])
    return fig, axs  # type: ignore[return-value]


def plot_tracking_errors(runs: Sequence[Any], labels: Sequence[str] | None = None,
                         axes: Sequence[Axes] | None = None) -> tuple[Figure, list[Axes]]:
    """abs(y - y_d) and abs(theta - theta_d) of every run, on a log scale (exact zeros are not drawn)."""
    runs = [as_run(r) for r in runs]
    labels = list(labels) if labels is not None else default_labels(runs)
    given = _check_axes(axes, 2, "plot_tracking_errors")
    fig, axs = (given[0].figure, given) if given else _figure(2, 5.2)
    for ax, (name, ref, ylabel) in zip(axs, [("y", "y_d", r"$|y - y_d|$ [m]"),
                                            ("theta", "theta_d", r"$|\theta - \theta_d|$ [rad]")]):
        for i, r in enumerate(runs):
            err = np.abs(r.channel(name) - r.channel(ref))
            ax.plot(r.t, np.where(err > 0, err, np.nan), color=PALETTE[i % len(PALETTE)], lw=1.1)
        ax.set_yscale("log")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", lw=0.4, alpha=0.5)
    axs[-1].set_xlabel("time t [s]")
    if given is None:
        _legend(fig, runs, labels)
    return fig, axs  # type: ignore[return-value]


def estimate_names(runs: Sequence[RunOutput]) -> list[str]:
    """Every estimate any of the runs has, in order of first appearance."""
    names: list[str] = []
    for r in runs:
        for e in r.estimate_names:
            if e not in names:
                names.append(e)
    return names


def plot_estimates(runs: Sequence[Any], labels: Sequence[str] | None = None,
                   axes: Sequence[Axes] | None = None) -> tuple[Figure, list[Axes]] | None:
    """One panel per estimate (of any run), each run that has it in its colour, with the true
    mu0 (one dashed black line when the runs share it) and the projection bounds; None when no
    run has estimates."""
    from matplotlib.lines import Line2D

    runs = [as_run(r) for r in runs]
    labels = list(labels) if labels is not None else default_labels(runs)
    names = estimate_names(runs)
    if not names:
        return None
    given = _check_axes(axes, len(names), "plot_estimates")
    fig, axs = (given[0].figure, given) if given else _figure(len(names), 1.2 + 2.4 * len(names))
    same_mu0 = _same(runs, "mu0")
    bounds = sorted({float(r.scenario.controller.projection.bound) for r in runs
                     if r.scenario.controller.projection is not None and r.estimate_names})
    for ax, name in zip(axs, names):
        for i, r in enumerate(runs):
            if name in r.estimate_names:
                ax.plot(r.t, r.channel(name), color=PALETTE[i % len(PALETTE)], lw=1.2)
                if not same_mu0:
                    ax.step(r.t, r.channel("mu0"), where="post", color=PALETTE[i % len(PALETTE)], lw=0.9, ls="--",
                            alpha=0.7)
        if same_mu0:
            ax.step(runs[0].t, runs[0].channel("mu0"), where="post", color="black", lw=0.9, ls="--")
        for b in bounds:
            ax.axhline(b, color="0.5", lw=0.8, ls=":")
            ax.axhline(-b, color="0.5", lw=0.8, ls=":")
        ax.set_ylabel(name)
        ax.grid(True, lw=0.4, alpha=0.6)
    axs[-1].set_xlabel("time t [s]")
    if given is None:
        extra = [(Line2D([], [], color="black", lw=0.9, ls="--"),
                  "true $\\mu_0$" if same_mu0 else "true $\\mu_0$: dashed, in each run's colour")]
        if bounds:
            extra.append((Line2D([], [], color="0.5", lw=0.8, ls=":"), r"projection bound $\pm(B+\varsigma)$"))
        _legend(fig, runs, labels, extra)
    return fig, axs  # type: ignore[return-value]


def plot_paths(runs: Sequence[Any], labels: Sequence[str] | None = None,
               ax: Axes | None = None) -> tuple[Figure, Axes] | None:
    """The x-y path of every flight among ``runs`` (the cage centre; solid in contact, thin in free
    flight), each flight's wall ``x = x_wall`` (one black line when they share it), and its impacts
    marked ``x`` where the cage touched (x_wall + r, y); None when no run is a flight."""
    from matplotlib.lines import Line2D

    from .layout import MODE_CONTACT

    runs = [as_run(r) for r in runs]
    labels = list(labels) if labels is not None else default_labels(runs)
    if not any(r.is_flight for r in runs):
        return None
    if ax is None:
        fig = Figure(figsize=(7.0, 6.0), layout="constrained")
        ax = fig.subplots()
        given = False
    else:
        fig, given = ax.figure, True  # type: ignore[assignment]
    walls = sorted({float(r.scenario.flight.x_wall) for r in runs if r.is_flight})
    for i, r in enumerate(runs):
        if not r.is_flight:
            continue
        color = PALETTE[i % len(PALETTE)]
        x, y, contact = r.channel("x"), r.channel("y"), r.channel("mode") == MODE_CONTACT
        ax.plot(x, y, color=color, lw=0.9, alpha=0.8)
        ax.plot(np.where(contact, x, np.nan), np.where(contact, y, np.nan), color=color, lw=2.4)
        hits = r.impacts
        if hits:
            xc = float(r.scenario.flight.x_wall + r.scenario.plant.vehicle.r)
            ax.plot([xc] * len(hits), [float(d["y"]) for d in hits], ls="", marker="x", ms=7, mew=1.6, color=color)
        if len(walls) > 1:
            ax.axvline(float(r.scenario.flight.x_wall), color=color, lw=1.2, ls="-.")
    if len(walls) == 1:
        ax.axvline(walls[0], color="black", lw=1.4)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("height y [m]")
    ax.grid(True, lw=0.4, alpha=0.6)
    if not given:
        extra = [(Line2D([], [], color="black", lw=1.4), "wall x = x_wall" if len(walls) == 1 else
                  "walls: dash-dot, in each run's colour"),
                 (Line2D([], [], color="0.3", lw=2.4), "in contact"),
                 (Line2D([], [], color="0.3", ls="", marker="x", ms=7, mew=1.6), "impacts")]
        _legend(fig, runs, labels, extra)
    return fig, ax


# --- the whole comparison ------------------------------------------------------------------------------

@dataclass
class Comparison:
    """What :func:`compare_runs` made: the runs, their labels, the configuration keys that differ,
    the figures (``states``, ``errors`` and, when a run has estimates, ``estimates``; when a run is
    a flight, ``path``; for runs in space, ``path`` in 3D and ``timelines``,
    :mod:`wallslide.compare_space`) and the table."""

    runs: list[RunOutput]
    labels: list[str]
    differences: list[str]
    table: MetricsTable
    figures: dict[str, Figure] = field(default_factory=dict)


def compare_runs(runs: Sequence[Any], labels: Sequence[str] | None = None, *, figures: bool = True) -> Comparison:
    """Compare two or more runs (output directories, results or :class:`RunOutput`); ``labels``
    (one per run, distinct) replace the default ones (see :func:`default_labels`).
    :class:`CompareError` (a :class:`~wallslide.config.ConfigError`) for what cannot be compared."""
    if isinstance(runs, (str, Path)):
        raise CompareError("give a list of runs, not one")
    items = list(runs)
    if len(items) < 2:
        raise CompareError(f"compare needs at least 2 runs, got {len(items)}")
    if len(items) > MAX_RUNS:
        raise CompareError(f"compare draws at most {MAX_RUNS} runs in distinct colours, got {len(items)}")
    if labels is not None:
        labels = [str(x) for x in labels]
        if len(labels) != len(items):
            raise CompareError(f"--label is given {len(labels)} times for {len(items)} runs: once per run")
        dup = next((x for x in labels if labels.count(x) > 1), None)
        if dup is not None:
            raise CompareError(f"--label = {dup!r} is given twice: the labels must tell the runs apart")
    outs = [as_run(r, "DIR") for r in items]
    spaces = [r.is_space for r in outs]
    if any(spaces) and not all(spaces):
        shown = next(r.path or f"run {i + 1}" for i, r in enumerate(outs) if not r.is_space)
        raise CompareError(f"'{shown}' is a run in the plane and the others include runs in space: compare takes "
                           "runs of one kind (the plane's, or in space)")
    final = list(labels) if labels is not None else default_labels(outs)
    cmp = Comparison(outs, final, config_differences([r.config for r in outs]), metrics_table(outs, final))
    if figures and all(spaces):
        from .compare_space import space_figures

        cmp.figures.update(space_figures(outs, final, PALETTE))
    elif figures:
        cmp.figures["states"] = plot_states(outs, final)[0]
        cmp.figures["errors"] = plot_tracking_errors(outs, final)[0]
        est = plot_estimates(outs, final)
        if est is not None:
            cmp.figures["estimates"] = est[0]
        path = plot_paths(outs, final)
        if path is not None:
            cmp.figures["path"] = path[0]
    return cmp


def write_comparison(cmp: Comparison, folder: str | Path, dpi: int = 120) -> list[str]:
    """Write the figures (PNG), ``metrics.csv``, ``metrics.md`` and ``comparison.json`` (labels,
    directories, differing keys, metrics) into the existing ``folder``; returns the file names."""
    folder = Path(folder)
    names = []
    for name, fig in cmp.figures.items():
        fig.savefig(folder / f"{name}.png", dpi=dpi)
        names.append(f"{name}.png")
    (folder / "metrics.csv").write_text(cmp.table.to_csv(), encoding="utf-8")
    (folder / "metrics.md").write_text(cmp.table.to_markdown(), encoding="utf-8")
    from .outputs import dumps_json

    doc = {"runs": [{"label": lab, "dir": None if r.path is None else str(r.path), "status": r.status}
                    for lab, r in zip(cmp.labels, cmp.runs)],
           "differences": cmp.differences, "metrics": cmp.table.as_dict()}
    (folder / "comparison.json").write_text(dumps_json(doc), encoding="utf-8")
    return names + ["metrics.csv", "metrics.md", "comparison.json"]


def format_table(cmp: Comparison, digits: int = 4) -> str:
    """The metrics table as aligned text, for a terminal."""
    header = ["metric", *cmp.labels]
    body = [[name, *(_fmt(v, digits) for v in values)] for name, values in cmp.table.rows]
    widths = [max(len(row[j]) for row in [header, *body]) for j in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in [header, *body]]
    return "\n".join(lines)


__all__ = ["Comparison", "CompareError", "MetricsTable", "compare_runs", "config_differences", "default_labels",
           "metrics_table", "plot_estimates", "plot_paths", "plot_states", "plot_tracking_errors", "write_comparison",
           "format_table"]
