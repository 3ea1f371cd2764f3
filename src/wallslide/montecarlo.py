"""Monte Carlo: many closed-loop runs of one scenario, with any configuration key drawn at random.

Reproducibility. Run ``k`` of ``--runs N --seed S`` gets its own seed,
``run_seed(S, k)``; its initial state is drawn from ``initial.seed = run_seed(S, k)`` exactly as
``wallslide run`` would, and its ``--vary`` values from an independent stream of the same seed.
Every run is therefore a complete configuration of its own (``run_config``), independent of how
the runs are split among threads: the same command and seed give the same files whatever
``--workers``, and ``--replay k`` (or ``wallslide run`` of the replayed ``config.toml``) gives back
exactly run k's row of ``runs.csv``.

``--vary KEY=DIST`` draws a key of the resolved configuration (the schema of
:mod:`wallslide.config`, dotted, with ``[i]`` for list entries and segments) per run. Bare names
are looked up in the plant first: ``m`` is ``vehicle.m``, ``mu0`` is ``friction.mu0`` (the true
values; the controller keeps its nominal model), ``controller.model.m`` is the controller's belief.
Distributions: ``uniform(low, high)``, ``normal(mean, std)``, ``loguniform(low, high)``,
``choice(v1, v2, ...)``.

Flights (a scenario with a ``[flight]`` table, e.g. ``approach``) are studied the same way, by the
same loop: their keys are those of ``[flight]`` (``flight.restitution``; bare ``restitution`` too),
a phase's field is ``flight.phase[i].FIELD`` with ``i`` the phase's place in the file from 0
(``flight.phase[1].speed``: the approach speed of ``approach``), the rotors' lag ``actuator.tau_m``
where the scenario has lagged rotors. A run is flown by :func:`~wallslide.flight.fly_runs` from the
state :func:`~wallslide.flight.draw_flight_state` draws with its seed, and its row of runs.csv holds
the metrics of :func:`~wallslide.metrics.flight_metrics` (impacts, first impact and contact, time in
contact, peak normal force, slide tracking error, ...); its envelope is that of y - y_d.

Runs in space (a scenario with a ``[space]`` table, e.g. ``oblique-bump``) too: their keys are those of
``[space]`` (``space.surface[0].restitution``, ``space.approach.velocity[0]``; a surface's ``mu0`` and the
quad-X's rotor keys may vary where the file leaves them out: DEFAULTED), a batch is flown by
:func:`~wallslide.space.fly_spaces` from the states :func:`~wallslide.space.draw_space_state` draws, its row holds
:func:`~wallslide.space_metrics.space_metrics` and its envelope is that of b - b_d
(:func:`~wallslide.space_metrics.surface_error`: z - z_d on a wall; sine-3d's is the plane's sine's y - y_d).

Constant memory. The runs are drawn, validated and simulated batch by batch, and each batch is
reduced as it comes back: its rows go to ``runs.csv`` in run order (``on_batch``), its error traces
into an :class:`EnvelopeSketch`, its metrics into a float64 array (8 bytes a metric a run: what
their exact quantiles need). Nothing else of a run is kept, so the peak memory does not grow with
``--runs`` but for those few floats. The metrics' quantiles in ``summary.json`` are exact; the
envelope's quantiles are approximate, within the bound :class:`EnvelopeSketch` states; its minimum,
maximum and count of runs still running are exact.
"""

from __future__ import annotations

import difflib
import math
import re
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .config import ConfigError, all_keys, scenario_from_dict, scenario_to_dict
from .engine import simulate_runs
from .metrics import SLIDE_TRANSIENT, RunMetrics, flight_metric_names, flight_metrics, metric_names, \
    run_metrics
from .result import Status
from .scenario import Mode, Scenario
from .spatial.quadx import REALISTIC
from .space_metrics import SETTLE_WINDOW, space_metric_names, space_metrics, surface_error

#: sections whose keys cannot vary between runs of one batch
FIXED_SECTIONS = ("engine",)
FIXED_KEYS = ("scenario.duration", "scenario.name", "scenario.description", "trajectory.type",
              "controller.type", "controller.estimator_form", "friction.law", "controller.model.friction.law",
              "gains.preset", "initial.seed", "space.contacts", "space.path.surface")
#: keys a configuration may leave out, that a study may still vary: the key (its list indices as 0) and what it
#: is when left out: another key (a surface's mu0 is ``friction.mu0`` unless given) or a number (the quad-X's
#: rotors are :data:`wallslide.spatial.quadx.REALISTIC`'s)
DEFAULTED: dict[tuple[str | int, ...], tuple[str | int, ...] | float] = {
    ("space", "surface", 0, "mu0"): ("friction", "mu0"),
    **{("space", "vehicle", k): getattr(REALISTIC, k) for k in ("l", "kappa", "f_min", "f_max", "tau_m")}}
#: where a bare key is looked for, in order
BARE_ORDER = ("vehicle", "friction", "trajectory", "gains", "projection", "initial", "controller.model", "engine",
              "scenario", "sensors", "flight", "actuator")
DISTRIBUTIONS = {"uniform": 2, "normal": 2, "loguniform": 2, "choice": -1}
ENVELOPE_QUANTILES = (0.05, 0.5, 0.95)
CHUNK = 64
#: runs validated before the study and kept for it; the later ones are built again from their seed
#: when their batch runs (validated first all the same: see :func:`run_montecarlo`)
PREBUILT = 2048
#: memory at the peak of a study, for :func:`estimate_memory`. Per run: its metrics as float64 (8
#: bytes each, about 13 a run). Per output sample: the envelope's counts (uint32, one per bin of
#: :class:`EnvelopeSketch`) and its exact minimum, maximum and count (24). Per run and sample of a
#: batch being simulated: its states (48, twice that in digital mode, plus the 64 of its per-sample
#: sums there), the channels derived for its
#: metrics (about 150) and its y - y_d as float32 (4) while the batch is reduced. The scenarios kept
#: from the validation (PREBUILT of them, about 4.5 KiB each); the interpreter, kernels and figures.
BYTES_PER_METRIC = 8
BYTES_PER_SAMPLE_KEPT = 24
BYTES_PER_SAMPLE_CHUNK = 200
BYTES_PER_SCENARIO = 4608
BYTES_FIXED = 256 * 2**20
#: per flight and output sample of a batch of flights being simulated (CHUNK at a time): its rows
#: (the flight's columns, 8 bytes each, 18 for ``approach``) and the columns its metrics derive
#: (measured: a peak of 87.7 MB for 128 flights of 2501 samples, 274 bytes)
BYTES_PER_FLIGHT_SAMPLE = 320
#: per run in space and output sample of a batch (CHUNK at a time): its states and channels (8 bytes each, 34
#: to 38 of them), twice (the engine's arrays and the rows made of them), and the columns its metrics derive
BYTES_PER_SPACE_SAMPLE = 700
#: a cell of runs.csv, its comma included, at most (a float's repr: up to 24 characters)
BYTES_PER_CELL = 25


@dataclass(frozen=True)
class Vary:
    """One ``--vary KEY=DIST(args)``: the full key path, the distribution and its parameters."""

    text: str
    path: tuple[str | int, ...]
    dist: str
    args: tuple[float, ...]
    integer: bool = False  #: the key takes integers (e.g. projection.n): only choice() of integers

    @property
    def key(self) -> str:
        out = ""
        for p in self.path:
            out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
        return out

    def draw(self, rng: np.random.Generator) -> float | int:
        if self.integer:
            return int(self.args[int(rng.integers(len(self.args)))])
        a = self.args
        if self.dist == "uniform":
            return float(rng.uniform(a[0], a[1]))
        if self.dist == "normal":
            return float(rng.normal(a[0], a[1]))
        if self.dist == "loguniform":
            return float(math.exp(rng.uniform(math.log(a[0]), math.log(a[1]))))
        return float(a[int(rng.integers(len(a)))])


_VARY = re.compile(r"^\s*([A-Za-z_][\w.\[\]]*)\s*=\s*([a-z]+)\s*\((.*)\)\s*$")
_PART = re.compile(r"([A-Za-z_]\w*)((?:\[\d+\])*)")


def _split_path(key: str) -> tuple[str | int, ...]:
    path: list[str | int] = []
    for part in key.split("."):
        m = _PART.fullmatch(part)
        if not m:
            raise ConfigError(f"--vary key '{key}': not a configuration key")
        path.append(m.group(1))
        path += [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
    return tuple(path)


def _lookup(doc: dict[str, Any], path: Sequence[str | int]) -> Any:
    node: Any = doc
    for p in path:
        if isinstance(p, int):
            if not isinstance(node, list) or p >= len(node):
                raise KeyError(p)
            node = node[p]
        else:
            if not isinstance(node, dict) or p not in node:
                raise KeyError(p)
            node = node[p]
    return node


def _value(doc: dict[str, Any], path: Sequence[str | int]) -> Any:
    """The value at ``path``, or for a key of DEFAULTED left out of its table, the value it defaults to."""
    try:
        return _lookup(doc, path)
    except KeyError:
        pattern = tuple(0 if isinstance(p, int) else p for p in path)
        if pattern in DEFAULTED and isinstance(_lookup(doc, path[:-1]), dict):
            default = DEFAULTED[pattern]
            return _lookup(doc, default) if isinstance(default, tuple) else default
        raise


def _with_value(node: Any, path: Sequence[str | int], value: float) -> Any:
    """A copy of ``node`` with ``path`` set to ``value`` (its last key added if left out); only the containers
    along the path are copied."""
    if not path:
        return value
    head, rest = path[0], path[1:]
    copy_ = list(node) if isinstance(node, list) else dict(node)
    copy_[head] = value if not rest else _with_value(node[head], rest, value)  # type: ignore[index]
    return copy_


def parse_vary(text: str, base: dict[str, Any]) -> Vary:
    """Parse ``KEY=DIST(args)`` against a resolved configuration; one clear error for anything wrong."""
    m = _VARY.match(text)
    if not m:
        raise ConfigError(f"--vary '{text}': expected KEY=DIST(args), e.g. mu0=uniform(0.1,0.45)")
    key, dist, arg_text = m.groups()
    if dist not in DISTRIBUTIONS:
        raise ConfigError(f"--vary '{text}': unknown distribution '{dist}' (use {', '.join(DISTRIBUTIONS)})")
    try:
        args = tuple(float(x) for x in arg_text.split(",")) if arg_text.strip() else ()
    except ValueError:
        raise ConfigError(f"--vary '{text}': the parameters of {dist}(...) must be numbers") from None
    n_args = DISTRIBUTIONS[dist]
    if (n_args > 0 and len(args) != n_args) or (n_args < 0 and not args):
        want = f"{n_args} numbers" if n_args > 0 else "at least one value"
        raise ConfigError(f"--vary '{text}': {dist}(...) takes {want}")
    if not all(math.isfinite(a) for a in args):
        raise ConfigError(f"--vary '{text}': parameters must be finite")
    if any(abs(a) > 1e150 for a in args):  # uniform(-1e308, 1e308) overflows: no configuration value is that large
        raise ConfigError(f"--vary '{text}': parameters must lie within +-1e150")
    if dist in ("uniform", "loguniform") and not args[0] < args[1]:
        raise ConfigError(f"--vary '{text}': {dist}(low, high) needs low < high")
    if dist == "loguniform" and args[0] <= 0:
        raise ConfigError(f"--vary '{text}': loguniform(low, high) needs low > 0")
    if dist == "normal" and args[1] < 0:
        raise ConfigError(f"--vary '{text}': normal(mean, std) needs std >= 0")
    path = _resolve_key(key, base, text)
    integer = isinstance(_value(base, path), int)
    if integer and (dist != "choice" or not all(a == int(a) for a in args)):
        raise ConfigError(f"--vary '{text}': {'.'.join(str(p) for p in path)} takes integers: use "
                          "choice(...) of whole numbers")
    return Vary(text.strip(), path, dist, args, integer)


def _resolve_key(key: str, base: dict[str, Any], text: str) -> tuple[str | int, ...]:
    path = _split_path(key)
    candidates = [path] if (isinstance(path[0], str) and path[0] in base) else [
        _split_path(f"{section}.{key}") for section in BARE_ORDER]
    for cand in candidates:
        try:
            value = _value(base, cand)
        except KeyError:
            continue
        dotted = ".".join(str(p) for p in cand if isinstance(p, str))
        if dotted == "initial.seed":
            raise ConfigError(f"--vary '{text}': initial.seed is set for each run from --seed")
        if cand[0] in FIXED_SECTIONS or dotted in FIXED_KEYS:
            raise ConfigError(f"--vary '{text}': {dotted} is shared by all runs of a batch and cannot vary")
        if isinstance(value, list) and all(isinstance(v, (int, float)) for v in value):
            raise ConfigError(f"--vary '{text}': {dotted} is a list; vary one entry, e.g. {key}[0]")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"--vary '{text}': {dotted} is not a number")
        return cand
    for section, table, what in (("flight", "phase", "this flight has phases"),
                                 ("space", "surface", "this scenario has surfaces")):
        if path[:2] == (section, table) and isinstance(base.get(section), dict):
            n_rows = len(base[section].get(table, ()))
            if len(path) > 2 and isinstance(path[2], int) and path[2] >= n_rows:
                raise ConfigError(f"--vary '{text}': {what} {section}.{table}[0] to {section}.{table}[{n_rows - 1}] "
                                  f"(in the order of the file's [[{section}.{table}]] tables)")
    leaf = str([p for p in path if isinstance(p, str)][-1])
    keys = all_keys(base) + [k for section in ("flight", "space") if isinstance(base.get(section), dict)
                             for k in _doc_keys(base[section], section)]
    leaves = sorted({k.rsplit(".", 1)[-1] for k in keys})
    if leaf in leaves:
        raise ConfigError(f"--vary '{text}': this scenario has no key '{key}'")
    near = difflib.get_close_matches(key, keys, n=1, cutoff=0.6) or difflib.get_close_matches(
        leaf, leaves, n=1, cutoff=0.6)
    hint = f" (did you mean '{near[0]}'?)" if near else ""
    raise ConfigError(f"--vary '{text}': unknown key '{key}'{hint}")


def _doc_keys(node: Any, prefix: str) -> list[str]:
    """The dotted keys of a table's numbers (lists of tables by their first entry, ``[0]``), for hints."""
    if isinstance(node, dict):
        return [k for key, v in node.items() for k in _doc_keys(v, f"{prefix}.{key}")]
    if isinstance(node, list) and node and isinstance(node[0], dict):
        return _doc_keys(node[0], f"{prefix}[0]")
    return [prefix] if isinstance(node, (int, float)) and not isinstance(node, bool) else []


def run_seed(seed: int, k: int) -> int:
    """The seed of run ``k`` (a non-negative 63-bit integer derived from the Monte Carlo seed)."""
    state = np.random.SeedSequence([seed, k]).generate_state(2, dtype=np.uint32)
    return int((int(state[0]) << 31) ^ int(state[1]))


def run_draws(varies: Sequence[Vary], seed: int, k: int) -> list[float | int]:
    """The values run ``k`` draws for ``varies`` (in their order), from its own stream of ``run_seed(seed, k)``."""
    rng = np.random.default_rng([run_seed(seed, k), 1])
    return [v.draw(rng) for v in varies]


def run_config(base: dict[str, Any], varies: Sequence[Vary], seed: int, k: int) -> tuple[dict[str, Any], list[float]]:
    """The resolved configuration of run ``k`` and the values it drew (in the order of ``varies``)."""
    drawn = run_draws(varies, seed, k)
    doc = _with_value(base, ("initial", "seed"), run_seed(seed, k))
    for v, value in zip(varies, drawn):
        doc = _with_value(doc, v.path, value)
    return doc, drawn  # type: ignore[return-value]


def build_run(base: dict[str, Any], varies: Sequence[Vary], seed: int, k: int) -> tuple[Scenario, list[float]]:
    """Run ``k`` as a validated scenario, and the values it drew."""
    doc, drawn = run_config(base, varies, seed, k)
    try:
        return scenario_from_dict(doc), drawn
    except ConfigError as err:
        values = ", ".join(f"{v.key} = {x!r}" for v, x in zip(varies, drawn))
        raise ConfigError(f"run {k} drew {values}: {err}") from None


class EnvelopeSketch:
    """Quantiles over runs, at each time of a fixed grid, computed online in memory that does not
    depend on the number of runs (the envelope of y - y_d of a study).

    Every value ``x`` goes to a bin by its sign and magnitude: ``|x| < SMALLEST`` to the zero bin;
    otherwise to ``[e_j, e_j+1)`` with ``e_j = SMALLEST * gamma**j``, ``gamma = (1 + ACCURACY) /
    (1 - ACCURACY)``, up to ``e_m >= LARGEST``; beyond it to an overflow bin of its sign. A bin is
    read as ``2 e_j e_j+1 / (e_j + e_j+1)``, which lies within ``ACCURACY`` (relative) of every value
    in the bin, the zero bin as 0 (within ``SMALLEST``), an overflow bin as the exact extreme of its
    time. The minimum, the maximum and the count of each time are kept exactly.

    What is exact and what approximate:

    * ``low``, ``high`` (the smallest and largest value at each time) and ``count`` (how many runs
      had a value there) are exact, and so is the k-th smallest value for k = 1 and k = count.
    * Any other k-th smallest value ``x_(k)`` is read within ``ACCURACY * |x_(k)| + SMALLEST``
      (1 % and 1e-9 m for y - y_d), as long as ``|x_(k)| < e_m`` (about 1e3 m; ``beyond`` counts
      the values past it, normally none). A quantile, numpy's linear interpolation between the two
      order statistics ``x_(lo)`` and ``x_(hi)`` around it (``np.nanquantile``'s default), is then
      within ``ACCURACY * max(|x_(lo)|, |x_(hi)|) + SMALLEST`` of the exact one.

    The counts are integers and the extremes exact, so the sketch is the same bit for bit whatever
    the order and grouping of the runs added (the batches of a cluster come back in any order). Its
    memory: ``N_BINS`` uint32 counts per time (2767: 10.8 KiB), 44 MiB for 4001 output samples.
    """

    ACCURACY = 0.01
    SMALLEST = 1e-9
    LARGEST = 1e3
    GAMMA = (1.0 + ACCURACY) / (1.0 - ACCURACY)
    PER_SIGN = math.ceil(math.log(LARGEST / SMALLEST) / math.log(GAMMA))  #: bins of each sign below e_m
    EDGES = SMALLEST * GAMMA ** np.arange(PER_SIGN + 1)
    ZERO = PER_SIGN + 1  #: index of the zero bin (bins go by value: negative overflow first)
    N_BINS = 2 * PER_SIGN + 3
    BLOCK = 256  #: times read at once by :meth:`quantiles` (its temporaries: BLOCK x N_BINS int64)

    def __init__(self, n_times: int) -> None:
        if n_times < 0:
            raise ValueError(f"n_times = {n_times!r}: must be >= 0")
        self.counts = np.zeros((n_times, self.N_BINS), dtype=np.uint32)
        self.count = np.zeros(n_times, dtype=np.int64)
        self.low = np.full(n_times, np.nan)
        self.high = np.full(n_times, np.nan)
        rep = 2.0 * self.EDGES[:-1] * self.EDGES[1:] / (self.EDGES[:-1] + self.EDGES[1:])
        self._value = np.concatenate([[np.nan], -rep[::-1], [0.0], rep, [np.nan]])

    @property
    def n_times(self) -> int:
        return int(self.count.size)

    @property
    def beyond(self) -> int:
        """Values added with ``|x| >= e_m`` (about LARGEST): read as the extreme of their time."""
        return int(self.counts[:, 0].sum(dtype=np.int64) + self.counts[:, -1].sum(dtype=np.int64))

    def bins(self, x: NDArray[np.float64]) -> NDArray[np.intp]:
        """The bin of each (non-NaN) value of ``x``."""
        j = np.searchsorted(self.EDGES, np.abs(x), side="right") - 1  # -1: below SMALLEST; PER_SIGN: beyond
        return np.where(j < 0, self.ZERO, np.where(x > 0, self.ZERO + 1 + j, self.ZERO - 1 - j))

    def add(self, rows: NDArray[np.floating]) -> None:
        """Add runs: ``rows`` of shape (runs, times), NaN where a run has no value (after its stop)."""
        x = np.asarray(rows, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.n_times:
            raise ValueError(f"rows of shape {x.shape}: expected (runs, {self.n_times})")
        if not x.size:
            return
        ok = ~np.isnan(x)
        self.count += ok.sum(axis=0)
        self.low = np.fmin(self.low, np.fmin.reduce(x, axis=0))  # fmin/fmax skip NaN
        self.high = np.fmax(self.high, np.fmax.reduce(x, axis=0))
        run, time = np.nonzero(ok)
        np.add.at(self.counts.reshape(-1), time * self.N_BINS + self.bins(x[run, time]), 1)

    def quantiles(self, qs: Sequence[float]) -> NDArray[np.float64]:
        """(len(qs), times): the ``qs`` quantiles at each time (NaN where no run had a value), within
        the bound of the class's docstring."""
        out = np.full((len(qs), self.n_times), np.nan)
        for a in range(0, self.n_times, self.BLOCK):
            b = min(a + self.BLOCK, self.n_times)
            cum = np.cumsum(self.counts[a:b], axis=1, dtype=np.int64)
            n, low, high = self.count[a:b], self.low[a:b], self.high[a:b]
            for i, q in enumerate(qs):
                pos = q * np.maximum(n - 1, 0)
                lo = np.floor(pos).astype(np.int64)
                hi = np.minimum(lo + 1, np.maximum(n - 1, 0))
                va, vb = self._order(cum, lo, n, low, high), self._order(cum, hi, n, low, high)
                out[i, a:b] = np.where(n > 0, va + (pos - lo) * (vb - va), np.nan)
        return out

    def _order(self, cum: NDArray[np.int64], rank: NDArray[np.int64], n: NDArray[np.int64],
               low: NDArray[np.float64], high: NDArray[np.float64]) -> NDArray[np.float64]:
        """The value of 0-based ``rank`` at each time of a block (``cum``: its cumulated counts)."""
        b = np.count_nonzero(cum <= rank[:, None], axis=1)  # the first bin whose cumulated count exceeds rank
        v = self._value[np.minimum(b, self.N_BINS - 1)]
        v = np.where(b == 0, low, np.where(b == self.N_BINS - 1, high, v))
        v = np.clip(v, low, high)  # every value lies within the exact extremes
        return np.where(rank == 0, low, np.where(rank == n - 1, high, v))


@dataclass
class MonteCarloResult:
    """What a study keeps: the metrics of every run (for their exact quantiles), the counts per
    status, and the envelope of y - y_d as an :class:`EnvelopeSketch`. Each run's row (seed, drawn
    values, status, metrics) goes to ``on_batch`` of :func:`run_montecarlo` and is not kept."""

    base: Scenario
    varies: list[Vary]
    seed: int
    n_runs: int
    status_counts: dict[str, int]  #: runs per status, in the order of the first run of each
    metric_names: tuple[str, ...]
    metric_values: NDArray[np.float64]  #: (N, len(metric_names)), NaN where a run has no value
    t: NDArray[np.float64]
    sketch: EnvelopeSketch
    transient: float | None = None
    tolerance: float | None = None
    seconds: float = 0.0  #: wall time of the study: validation and simulation, not the files

    @property
    def estimate_names(self) -> tuple[str, ...]:
        """The estimates the metrics report on (those of a controller that estimates mu0)."""
        return _estimate_names(self.base)

    def metric(self, name: str) -> NDArray[np.float64]:
        """One metric of every run, in run order (NaN where a run has none)."""
        if name not in self.metric_names:
            raise KeyError(f"no metric '{name}' (metrics: {', '.join(self.metric_names)})")
        return self.metric_values[:, self.metric_names.index(name)]

    def envelope(self) -> dict[str, NDArray[np.float64]]:
        """At each output time: quantiles over runs of y - y_d (``q05``, ``q50``, ``q95``,
        approximate: see :class:`EnvelopeSketch`), their exact ``min`` and ``max``, and ``running``:
        how many runs had not stopped by then (the quantiles are over those)."""
        q = self.sketch.quantiles(ENVELOPE_QUANTILES)
        out = {f"q{int(p * 100):02d}": q[i] for i, p in enumerate(ENVELOPE_QUANTILES)}
        out["running"] = self.sketch.count.astype(float)
        out["min"], out["max"] = self.sketch.low.copy(), self.sketch.high.copy()
        return out


def _estimate_names(base: Scenario) -> tuple[str, ...]:
    ctl = type(base.controller)
    return ctl.estimates if ctl.estimates_mu0 else ()


def study_metric_names(base: Scenario) -> tuple[str, ...]:
    """The metrics of every run of a study of ``base``, in runs.csv's order: a slide's
    (:func:`~wallslide.metrics.metric_names`), a flight's (:func:`~wallslide.metrics.flight_metric_names`) or
    a run in space's (:func:`~wallslide.space_metrics.space_metric_names`)."""
    if base.space is not None:
        return space_metric_names(base)
    return flight_metric_names(base) if base.flight is not None else metric_names(_estimate_names(base))


@dataclass(frozen=True)
class FlightMetrics:
    """A flight's metrics (:func:`~wallslide.metrics.flight_metrics`) as a study reduces them: the same
    ``as_dict``, ``transient`` and ``tolerance`` as :class:`~wallslide.metrics.RunMetrics`."""

    values: dict[str, Any]
    transient: float = SLIDE_TRANSIENT  #: s after a slide phase starts left out of its tracking error
    tolerance: float | None = None

    def as_dict(self) -> dict[str, Any]:
        return self.values


@dataclass
class ChunkResult:
    """What a study keeps of a batch of runs: per run, its metrics, status and y - y_d."""

    metrics: list[RunMetrics] | list[FlightMetrics]
    status: list[Status]
    status_time: list[float | None]
    y_error: NDArray[np.float32]  # (n, T), y - y_d on the output grid (NaN after a stop)


def simulate_chunk(scenarios: Sequence[Scenario]) -> ChunkResult:
    """Simulate one batch of a study and keep what the study keeps. Every number is per run: the
    same run gives the same numbers in any batch (``tests/test_cluster.py`` checks it), so the
    runs may be split into batches, threads or cluster tasks at will."""
    if scenarios[0].space is not None:
        return _space_chunk(scenarios)
    if scenarios[0].flight is not None:
        return _fly_chunk(scenarios)
    z0 = np.stack([s.draw_initial_state() for s in scenarios])
    batch = simulate_runs(scenarios, z0)
    out = ChunkResult([], [], [], np.full((len(scenarios), batch.t.size), np.nan, dtype=np.float32))
    for i in range(len(scenarios)):
        r = batch.run(i)
        out.metrics.append(run_metrics(r))
        out.status.append(r.status.status)
        out.status_time.append(r.status.time)
        out.y_error[i] = np.where(r.valid, r.y - r.y_d, np.nan)
    return out


def _fly_chunk(scenarios: Sequence[Scenario]) -> ChunkResult:
    """:func:`simulate_chunk` of flights: each drawn as ``wallslide run`` draws it
    (:func:`~wallslide.flight.draw_flight_state` with ``initial.seed``), flown by
    :func:`~wallslide.flight.fly_runs`, reduced to its metrics, its stop reason and its y - y_d."""
    from .flight import draw_flight_state, fly_runs

    states = [draw_flight_state(s, np.random.default_rng(s.initial.seed)) for s in scenarios]
    res = fly_runs(scenarios, np.stack([z for z, _ in states]), np.stack([w for _, w in states]))
    out = ChunkResult([], [], [], np.full((len(scenarios), res.t.size), np.nan, dtype=np.float32))
    for i in range(len(scenarios)):
        out.metrics.append(FlightMetrics(flight_metrics(res, i)))  # type: ignore[arg-type]
        out.status.append(Status(res.stop_reason[i]))
        out.status_time.append(None if res.stop_reason[i] == "completed" else float(res.t_stop[i]))
        out.y_error[i] = res.column("y", i) - res.column("y_d", i)  # NaN after a stop
    return out


def _space_chunk(scenarios: Sequence[Scenario]) -> ChunkResult:
    """:func:`simulate_chunk` of runs in space: each started as ``wallslide run`` starts it
    (:func:`~wallslide.space.draw_space_state` with ``initial.seed``), flown by
    :func:`~wallslide.space.fly_spaces`, reduced to its metrics (:func:`~wallslide.space_metrics.space_metrics`),
    its stop reason and its ``b - b_d`` (:func:`~wallslide.space_metrics.surface_error`)."""
    from .space import draw_space_state, fly_spaces

    z0 = np.stack([draw_space_state(s, np.random.default_rng(s.initial.seed)) for s in scenarios])
    res = fly_spaces(scenarios, z0)
    out = ChunkResult([], [], [], np.full((len(scenarios), res.t.size), np.nan, dtype=np.float32))
    for i in range(len(scenarios)):
        run = res.run(i)
        out.metrics.append(FlightMetrics(space_metrics(run), transient=SETTLE_WINDOW))  # type: ignore[arg-type]
        out.status.append(Status(run.stop_reason))
        out.status_time.append(None if run.stop_reason == "completed" else float(run.t_stop))
        out.y_error[i] = surface_error(run)  # NaN after a stop
    return out


@dataclass(frozen=True)
class Batch:
    """A batch of runs as :func:`run_montecarlo` hands it to ``on_batch``, in run order: the index
    of its first run, the seed and drawn values of each of its runs, and what came back (its
    ``y_error`` already added to the envelope and dropped)."""

    start: int
    seeds: list[int]
    drawn: list[list[float | int]]
    result: ChunkResult


#: runs batches and yields ``(index of the batch, its result)``, in any order
ChunkMap = Callable[[Sequence[Sequence[Scenario]]], Iterable[tuple[int, ChunkResult]]]


def map_chunks_here(chunks: Sequence[Sequence[Scenario]]) -> Iterator[tuple[int, ChunkResult]]:
    """Run the batches one after the other in this process (each with the kernels' threads)."""
    for i, chunk in enumerate(chunks):
        yield i, simulate_chunk(chunk)


class StudyBatches(Sequence[list[Scenario]]):
    """The batches of a study, each built when it is asked for (its scenarios are not kept): batch
    ``i`` holds runs ``i * chunk`` to ``(i + 1) * chunk - 1``. The first ``len(prebuilt)`` runs are
    those given; the others are built from ``run_seed(seed, k)`` as :func:`build_run` builds them."""

    def __init__(self, base: Scenario, varies: Sequence[Vary], seed: int, n_runs: int, chunk: int,
                 prebuilt: Sequence[Scenario] = ()) -> None:
        self.base, self.varies, self.seed, self.n_runs, self.chunk = base, list(varies), seed, n_runs, chunk
        self.base_doc = scenario_to_dict(base) if varies else None
        self.prebuilt = list(prebuilt)

    def __len__(self) -> int:
        return -(-self.n_runs // self.chunk)

    def runs(self, i: int) -> range:
        return range(i * self.chunk, min(self.n_runs, (i + 1) * self.chunk))

    def scenario(self, k: int) -> Scenario:
        if k < len(self.prebuilt):
            return self.prebuilt[k]
        if self.base_doc is None:  # only the seed changes: no need to rebuild and re-validate the scenario
            return self.base.with_seed(run_seed(self.seed, k))
        return build_run(self.base_doc, self.varies, self.seed, k)[0]

    def __getitem__(self, i: int) -> list[Scenario]:  # type: ignore[override]
        if not isinstance(i, (int, np.integer)) or isinstance(i, bool):
            raise TypeError(f"batch index {i!r}: expected an integer")
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(f"batch {i}: the study has {len(self)} batches")
        return [self.scenario(k) for k in self.runs(int(i))]


def run_montecarlo(base: Scenario, n_runs: int, seed: int, varies: Sequence[Vary],
                   progress: Callable[[int, int], None] | None = None, map_chunks: ChunkMap | None = None,
                   chunk: int = CHUNK, on_batch: Callable[[Batch], None] | None = None) -> MonteCarloResult:
    """Simulate ``n_runs`` runs in batches of ``chunk`` runs, run by ``map_chunks`` (default: here,
    one after the other; :mod:`wallslide.cluster` runs them on a Dask cluster), in memory that does
    not grow with ``n_runs`` but for the metrics (see the module's docstring).

    With ``--vary``, every run is built and validated before any simulation (a draw outside the
    physics stops the study before it starts, naming the run); the first PREBUILT are kept for the
    simulation, the others built again when their batch runs. Each batch, as it comes back, is
    added to the envelope and to ``progress(done, n_runs)``; then, in run order, to the metrics, the
    status counts and ``on_batch`` (which writes runs.csv)."""
    if isinstance(n_runs, bool) or not isinstance(n_runs, (int, np.integer)) or not 1 <= n_runs < 2**32:
        raise ValueError(f"n_runs = {n_runs!r}: must be an integer in [1, 2**32) (the envelope counts runs as uint32)")
    start = time.perf_counter()
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ValueError(f"chunk = {chunk!r}: must be an integer >= 1")
    prebuilt: list[Scenario] = []
    if varies:
        base_doc = scenario_to_dict(base)
        for k in range(n_runs):
            s, _ = build_run(base_doc, varies, seed, k)
            if k < PREBUILT:
                prebuilt.append(s)
    batches = StudyBatches(base, varies, seed, n_runs, chunk, prebuilt)
    names = study_metric_names(base)
    t = base.output_times()
    sketch = EnvelopeSketch(t.size)
    values = np.empty((n_runs, len(names)))  # each row written once, in run order: its pages as the runs come
    status_counts: dict[str, int] = {}
    limits: list[float] = []
    held: dict[int, ChunkResult] = {}
    written = done = 0
    for i, res in (map_chunks or map_chunks_here)(batches):
        runs = batches.runs(i)
        if i < written or i in held or len(res.metrics) != len(runs) or res.y_error.shape != (len(runs), t.size):
            raise RuntimeError(f"batch {i} came back twice or with {len(res.metrics)} of its {len(runs)} runs")
        sketch.add(res.y_error)
        held[i] = replace(res, y_error=np.empty((0, t.size), dtype=np.float32))  # not a view: frees the traces
        done += len(runs)
        if progress is not None:
            progress(done, n_runs)
        while written in held:  # the batches that can now go out in run order
            res = held.pop(written)
            runs = batches.runs(written)
            for k, m, st in zip(runs, res.metrics, res.status):
                flat = m.as_dict()
                values[k] = [np.nan if flat[name] is None else float(flat[name]) for name in names]
                status_counts[st.value] = status_counts.get(st.value, 0) + 1
                if not limits:
                    limits = [m.transient, m.tolerance]
            if on_batch is not None:
                on_batch(Batch(runs.start, [run_seed(seed, k) for k in runs],
                               [run_draws(varies, seed, k) if varies else [] for k in runs], res))
            written += 1
    if written != len(batches):
        missing = n_runs - sum(len(batches.runs(i)) for i in range(written))
        raise RuntimeError(f"{missing} of {n_runs} runs came back without results")
    return MonteCarloResult(base, list(varies), seed, n_runs, status_counts, names, values, t, sketch,
                            *(limits or [None, None]), seconds=time.perf_counter() - start)


def _samples(base: Scenario) -> int:
    return math.floor(base.duration / base.engine.output_interval + 1e-9) + 1


def estimate_memory(base: Scenario, n_runs: int) -> int:
    """Bytes that a study of ``n_runs`` runs of ``base`` (:func:`run_montecarlo` and writing its
    files; a flight study if ``base`` has a ``[flight]`` table) needs at its peak, about, from the
    counts alone (see BYTES_PER_METRIC and the constants beside it). A cluster adds, in this
    process, the batches it has in flight (cluster.WINDOW_PER_THREAD a worker thread, chunk x
    samples x 4 bytes each)."""
    samples = _samples(base)
    if base.space is not None:
        per_sample = BYTES_PER_SPACE_SAMPLE + 4
    elif base.flight is not None:
        per_sample = BYTES_PER_FLIGHT_SAMPLE + 4
    else:
        per_sample = BYTES_PER_SAMPLE_CHUNK + 4 + (48 + 64 if base.engine.mode is Mode.DIGITAL else 0)
    metrics = len(study_metric_names(base))
    return (n_runs * metrics * BYTES_PER_METRIC + min(n_runs, CHUNK) * samples * per_sample
            + samples * (EnvelopeSketch.N_BINS * 4 + BYTES_PER_SAMPLE_KEPT)
            + EnvelopeSketch.BLOCK * EnvelopeSketch.N_BINS * 16
            + min(n_runs, PREBUILT) * BYTES_PER_SCENARIO + BYTES_FIXED)


def estimate_disk(base: Scenario, n_runs: int, n_vary: int = 0) -> int:
    """Bytes of the study's runs.csv, at most about (BYTES_PER_CELL a cell); the other files are
    small and do not grow with the runs."""
    cells = 4 + n_vary + len(study_metric_names(base))  # run, seed, status, status_time
    return n_runs * cells * BYTES_PER_CELL


def check_study(base: Scenario, n_runs: int, out: Path | None, n_vary: int = 0) -> None:
    """Refuse, in a moment and before any work, a study of ``n_runs`` runs that would not fit: in
    memory (:func:`estimate_memory`) or on the disk that holds ``out`` (:func:`estimate_disk`;
    ``out`` None: the current directory). One line naming ``--runs``."""
    from ._resources import check_disk, check_memory

    what = f"--runs = {n_runs}"
    check_memory(what, estimate_memory(base, n_runs))
    if n_runs >= 2**32:
        raise ConfigError(f"{what}: a study takes fewer than 2**32 runs (its envelope counts them as uint32)")
    check_disk(what, estimate_disk(base, n_runs, n_vary), Path.cwd() if out is None else Path(out))


def quantile_summary(values: Sequence[float | None] | NDArray[np.float64]) -> dict[str, Any]:
    """Exact quantiles (numpy's linear interpolation), minimum, maximum and mean of the finite
    values; ``n`` counts them all, ``n_missing`` those that are None or not finite."""
    if isinstance(values, np.ndarray):
        finite = values[np.isfinite(values)].astype(float)
    else:
        finite = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    out: dict[str, Any] = {"n": len(values), "n_missing": len(values) - int(finite.size)}
    if finite.size:
        for name, q in (("min", 0.0), ("q05", 0.05), ("q25", 0.25), ("median", 0.5), ("q75", 0.75),
                        ("q95", 0.95), ("max", 1.0)):
            out[name] = float(np.quantile(finite, q))
        out["mean"] = float(finite.mean())
    return out
