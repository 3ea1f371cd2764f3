"""A run read back from its output directory (``wallslide run`` or ``montecarlo --replay K``), or
taken from a :class:`~wallslide.result.SimulationResult`: the one form that ``animate`` and
``compare`` draw from.

An output directory holds ``trajectory.csv`` (the channels, one row per output sample up to the
end of the run or the moment it stopped), ``config.toml`` (the full resolved configuration) and
``summary.json`` (status, metrics, initial state). Anything else is refused with one line naming
the directory and what is wrong (a :class:`~wallslide.config.ConfigError`).

A flight's directory (its config.toml has ``[flight]``, docs/flight.md) is read the same way: its
columns (``t, x, vx, <the states>, mode, phase, u1, u2, x_d, y_d, theta_ref, normal_force, gap``,
``mode`` and ``phase`` as codes: :data:`~wallslide.layout.MODE_NAMES`,
:data:`~wallslide.layout.PHASE_NAMES`), and the channels that ``compare`` and ``animate`` draw
for a run on the wall, derived from them (:func:`flight_channels`): ``theta_d`` (the supervisor's
tilt reference ``theta_ref``), ``mu0`` (the wall's true mu0 at t), ``v_rel = v_y - r omega``,
``friction_force = -mu0 f(v_rel) N`` in contact and 0 in free flight (eq. (2); for a law with
states its steady-state curve). Its impacts are in ``summary["transitions"]``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .config import ConfigError
from .scenario import Scenario

#: trajectory.csv may be at most this large (a 40 s run at the default 10 ms is about 0.8 MB)
MAX_CSV_BYTES = 2**30
RUN_FILES = ("trajectory.csv", "config.toml", "summary.json")


@dataclass(frozen=True, eq=False)
class RunOutput:
    """One run's channels, configuration and summary.

    Attributes
    ----------
    scenario : Scenario
        The run's full configuration.
    data : dict of str to ndarray
        Every column of ``trajectory.csv`` by name (``t``, the states, the references, the inputs, ...),
        the samples taken before the run stopped.
    summary : dict
        What ``summary.json`` holds (``status``, ``message``, ``metrics``, ``initial_state``, ...).
    path : Path or None
        The output directory it was read from (None for a run taken from a result).
    """

    scenario: Scenario
    data: dict[str, NDArray[np.float64]]
    summary: dict[str, Any]
    path: Path | None = None
    _doc: dict[str, Any] = field(default_factory=dict, repr=False)
    #: the columns of ``trajectory.csv`` in its order (empty for a run taken from a result); ``data`` may hold
    #: more: the channels a flight's columns give (:func:`flight_channels`)
    columns: tuple[str, ...] = ()

    @property
    def t(self) -> NDArray[np.float64]:
        return self.data["t"]

    def channel(self, name: str) -> NDArray[np.float64]:
        try:
            return self.data[name]
        except KeyError:
            raise KeyError(f"no channel '{name}' (channels: {', '.join(self.data)})") from None

    @property
    def is_flight(self) -> bool:
        """A flight (``[flight]``): ``x``, ``gap``, ``mode``, ``phase`` are channels and
        :attr:`impacts` lists its impacts."""
        return self.scenario.flight is not None

    @property
    def is_space(self) -> bool:
        """A run in space (``[space]``): its channels are those of docs/space.md's trajectory.csv."""
        return getattr(self.scenario, "space", None) is not None

    @property
    def impacts(self) -> list[dict[str, Any]]:
        """A flight's impacts (``t``, ``y``, ``vx_before``, ``vx_after``, ``p_n``, ... of summary.json's
        ``transitions``), in time order; none for a run on the wall."""
        return [d for d in self.summary.get("transitions", []) if str(d.get("kind", "")).startswith("impact")]

    @property
    def estimate_names(self) -> tuple[str, ...]:
        return self.scenario.layout.controller

    @property
    def metrics(self) -> dict[str, Any]:
        return dict(self.summary.get("metrics", {}))

    @property
    def status(self) -> str:
        return str(self.summary.get("status", ""))

    @property
    def message(self) -> str:
        return str(self.summary.get("message", self.status))

    @property
    def config(self) -> dict[str, Any]:
        """The full resolved configuration as nested tables, in the scenario-file schema."""
        if not self._doc:
            from .config import scenario_to_dict

            self._doc.update(scenario_to_dict(self.scenario))
        return self._doc


def _show(path: Path) -> str:
    text = str(path)
    return text if len(text) <= 120 else f"{text[:60]}...{text[-30:]}"


def read_run_dir(path: str | Path, what: str = "OUTDIR") -> RunOutput:
    """Read a run's output directory; :class:`ConfigError` (one line, naming ``what`` and the
    directory) when it is not one."""
    from . import config
    from .result import channels_of

    folder = Path(path)
    shown = f"{what} = '{_show(folder)}'"
    if not folder.exists():
        raise ConfigError(f"{shown}: no such directory")
    if not folder.is_dir():
        raise ConfigError(f"{shown}: is not a directory (give the output directory of `wallslide run`)")
    missing = [name for name in RUN_FILES if not (folder / name).is_file()]
    if missing:
        hint = ""
        if (folder / "runs.csv").is_file():
            hint = "; it is a Monte Carlo study: `wallslide montecarlo ... --replay K` writes run K in full"
        elif (folder / "claims.json").is_file():
            hint = "; it is a `wallslide reproduce` output"
        raise ConfigError(f"{shown}: not a wallslide run output (no {', '.join(missing)}){hint}")
    try:
        scenario = config.load(folder / "config.toml")
    except ConfigError as err:
        raise ConfigError(f"{shown}: its config.toml is not valid: {err}") from None
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise ConfigError(f"{shown}: cannot read summary.json ({err})") from None
    if not isinstance(summary, dict) or not isinstance(summary.get("metrics"), dict):
        raise ConfigError(f"{shown}: summary.json is not a run summary (no metrics)")
    csv = folder / "trajectory.csv"
    try:
        size = csv.stat().st_size
        if size > MAX_CSV_BYTES:
            raise ConfigError(f"{shown}: trajectory.csv is {size} bytes; at most {MAX_CSV_BYTES} (1 GiB) are read")
        with open(csv, encoding="utf-8") as fh:
            header = fh.readline().strip().split(",")
            if scenario.space is not None:  # a run in space: the columns its summary.json records
                expected = [str(c) for c in summary.get("columns", [])]
            else:
                expected = list(flight_columns(scenario) if scenario.flight is not None
                                else channels_of(scenario.layout, scenario.sensors.enabled))
            if header != expected:
                raise ConfigError(f"{shown}: trajectory.csv has the columns {','.join(header)[:200]}, "
                                  f"not those of its config.toml ({','.join(expected)})")
            if scenario.flight is not None or scenario.space is not None:
                values = _flight_rows(fh, header, shown)
            else:
                values = np.loadtxt(fh, delimiter=",", ndmin=2, dtype=np.float64)
    except ConfigError:
        raise
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise ConfigError(f"{shown}: cannot read trajectory.csv ({str(err).splitlines()[0][:200]})") from None
    if values.shape[0] == 0:
        raise ConfigError(f"{shown}: trajectory.csv has no samples")
    if values.shape[1] != len(header):
        raise ConfigError(f"{shown}: trajectory.csv has {values.shape[1]} values a row for {len(header)} columns")
    t = values[:, 0]
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise ConfigError(f"{shown}: trajectory.csv's times are not finite and increasing")
    data = {name: np.ascontiguousarray(values[:, k]) for k, name in enumerate(header)}
    if scenario.flight is not None:
        data.update(flight_channels(scenario, data))
    return RunOutput(scenario, data, summary, folder, columns=tuple(header))


def flight_columns(scenario: Scenario) -> tuple[str, ...]:
    """The columns of a flight's trajectory.csv (:func:`wallslide.flight_report.write_flight_csv`)."""
    from .layout import FLIGHT_LEADING, FLIGHT_TRAILING

    return ("t", *FLIGHT_LEADING, *scenario.layout.names, *FLIGHT_TRAILING, "gap")


def _flight_rows(fh: Any, header: list[str], shown: str) -> NDArray[np.float64]:
    """A flight's (or a run in space's) trajectory.csv rows as floats, ``mode`` (and a flight's ``phase``) by name
    to their codes; one line naming the row and the value for a name that is none of them."""
    from .layout import MODE_NAMES, PHASE_NAMES

    named = {header.index(column): (column, {n: str(i) for i, n in enumerate(names)})
             for column, names in (("mode", MODE_NAMES), ("phase", PHASE_NAMES)) if column in header}
    rows = []
    for k, line in enumerate(fh, start=2):
        cells = line.rstrip("\r\n").split(",")
        for j, (column, codes) in named.items():
            if j < len(cells):
                if cells[j] not in codes:
                    raise ConfigError(f"{shown}: trajectory.csv line {k}: {column} = {cells[j][:40]!r} is not one of "
                                      f"{', '.join(codes)}")
                cells[j] = codes[cells[j]]
        if len(cells) != len(header):
            raise ConfigError(f"{shown}: trajectory.csv line {k} has {len(cells)} values for {len(header)} columns")
        rows.append(cells)
    return np.array(rows, dtype=np.float64).reshape(len(rows), len(header))


def flight_channels(scenario: Scenario, data: dict[str, NDArray[np.float64]]) -> dict[str, NDArray[np.float64]]:
    """The channels of a run on the wall that a flight's columns give (see the module's docstring):
    ``theta_d``, ``mu0``, ``v_rel``, ``friction_force``."""
    from .layout import MODE_CONTACT

    t = data["t"]
    r = float(scenario.plant.vehicle.r)
    mu0 = np.asarray(scenario.plant.mu0(t), dtype=float)
    v_rel = data["vy"] - r * data["omega"]
    contact = data["mode"] == MODE_CONTACT
    with np.errstate(all="ignore"):
        friction = np.where(contact, -mu0 * np.asarray(scenario.plant.law(v_rel), dtype=float) * data["normal_force"],
                            0.0)
    return {"theta_d": data["theta_ref"].copy(), "mu0": mu0, "v_rel": v_rel, "friction_force": friction}


def from_result(result: Any) -> RunOutput:
    """A single-run :class:`~wallslide.result.SimulationResult` as a :class:`RunOutput` (the
    summary and metrics as ``wallslide run`` would write them)."""
    from .metrics import run_metrics
    from .outputs import run_summary

    if getattr(result, "batch", False):
        raise ValueError("a batch result: give its runs one by one (result.run(i))")
    valid = result.valid
    data = {name: np.asarray(result.channel(name))[valid] for name in result.channels}
    summary = run_summary(result, run_metrics(result), result.states[0])
    return RunOutput(result.scenario, data, summary, None)


def from_flight(result: Any) -> RunOutput:
    """A one-flight :class:`~wallslide.flight.FlightResult` as a :class:`RunOutput`: its columns as
    trajectory.csv holds them, the derived channels, and a summary with its status, metrics
    (:func:`~wallslide.metrics.flight_metrics`) and transitions."""
    from .metrics import flight_metrics

    if result.n_runs != 1:
        raise ValueError(f"a batch of {result.n_runs} flights: give a one-flight result (wallslide.fly)")
    s = result.scenarios[0]
    valid = np.isfinite(result.rows[0, :, 0])
    data = {"t": np.asarray(result.t)[valid]}
    for j, name in enumerate(result.columns):
        data[name] = np.ascontiguousarray(result.rows[0, valid, j])
    data["gap"] = result.gap(0)[valid]
    data.update(flight_channels(s, data))
    status = result.stop_reason[0]
    summary = {"status": status, "message": "completed" if status == "completed" else
               f"stopped at t = {result.t_stop[0]:g} s ({status})", "metrics": flight_metrics(result, 0),
               "transitions": result.transitions[0], "seed": s.initial.seed}
    return RunOutput(s, data, summary, None)


def as_run(run: Any, what: str = "run") -> RunOutput:
    """A :class:`RunOutput` from an output directory (a path), a result (of a run or of one flight),
    or a RunOutput."""
    if isinstance(run, RunOutput):
        return run
    if isinstance(run, (str, Path)):
        return read_run_dir(run, what)
    if hasattr(run, "channels") and hasattr(run, "scenario"):
        return from_result(run)
    if hasattr(run, "transitions") and hasattr(run, "scenarios"):
        return from_flight(run)
    raise TypeError(f"{what}: expected an output directory, a SimulationResult, a FlightResult or a RunOutput, "
                    f"got {type(run).__name__}")


__all__ = ["RunOutput", "read_run_dir", "from_result", "from_flight", "as_run", "flight_channels"]
