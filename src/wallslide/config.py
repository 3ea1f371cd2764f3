"""Scenario files: TOML in, validated :class:`~wallslide.scenario.Scenario` out, and back.

The schema (every key optional unless marked; defaults in brackets)::

    [scenario]    name, description, duration* (s)
    [vehicle]     m [1.0 kg], J [0.02 kg m^2], r [0.25 m], g [9.81 m/s^2]        the true vehicle
    [friction]    A [10 s/m], C [1.9], E [0.97]                                    eq. (2), the true wall
                  mu0* (number, or list for a schedule), switch_times [[]] (s)
    [trajectory]  type* = "sine" | "piecewise" | "constant_velocity"
                  sine:              mean (m), amplitude (m), period (s), phase (rad), theta_d (rad)
                  constant_velocity: y0 (m), vy (m/s), theta_d (rad)
                  piecewise:         y0 (m), [[trajectory.segment]] duration (s), vy (m/s), theta_d (rad)
    [controller]  type ["adaptive"] | "known", estimator_form ["derived"] | "printed"
    [controller.model]  m, J, r, g, A, C, E, mu0, switch_times: the controller's own copy of the
                  model; each missing key takes the true value (so by default the model is exact)
    [gains]       preset ["certified"] | "paper"; k2, k4, kp, kv, k_theta, k_omega, ke1, ke2
                  override the preset's values
    [projection]  B, varsigma, epsilon, n: override the preset's values (Table 1)
    [initial]     seed [1]; y_offset, vy_offset, theta_offset, omega_offset: [low, high] ranges
                  of the random initial offsets from the desired state; y, vy, theta, omega: fixed
                  initial values instead; mu1_hat, mu2_hat [0.0]
    [engine]      mode ["continuous"] | "digital", rate [1000 Hz], output_interval [0.01 s],
                  rtol [6e-7], atol [1e-9], plant_substep [5e-4 s]

Every problem is reported as one :class:`ConfigError` naming the key and the value.
"""

from __future__ import annotations

import difflib
import json
import math
import os
import stat
import tomllib
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Any

from ._validate import ParameterError, _is_number
from .control import ControllerModel, ControllerType, EstimatorForm
from .dynamics import Vehicle, WallContactPlant
from .friction import MagicFormula, Mu0Schedule
from .gains import DEFAULT_PRESET, PRESETS, Gains
from .projection import Projection
from .scenario import ControllerSpec, EngineSettings, InitialConditions, Mode, Scenario
from .trajectories import ConstantVelocityTrajectory, PiecewiseTrajectory, Segment, SineTrajectory, Trajectory


class ConfigError(Exception):
    """A scenario file or setting that cannot be used. ``str(err)`` is the one-line explanation."""


NUMBER, INTEGER, STRING, RANGE, NUMBER_OR_LIST, LIST, TABLE, TABLES = (
    "a number", "an integer", "a string", "a [low, high] pair of numbers", "a number or a list of numbers",
    "a list of numbers", "a table", "an array of tables")

TRAJECTORY_KEYS = {
    "sine": {"mean": NUMBER, "amplitude": NUMBER, "period": NUMBER, "phase": NUMBER, "theta_d": NUMBER},
    "constant_velocity": {"y0": NUMBER, "vy": NUMBER, "theta_d": NUMBER},
    "piecewise": {"y0": NUMBER, "segment": TABLES},
}
SEGMENT_KEYS = {"duration": NUMBER, "vy": NUMBER, "theta_d": NUMBER}
MODEL_KEYS = {"m": NUMBER, "J": NUMBER, "r": NUMBER, "g": NUMBER, "A": NUMBER, "C": NUMBER, "E": NUMBER,
              "mu0": NUMBER_OR_LIST, "switch_times": LIST}
GAIN_KEYS = ("k2", "k4", "kp", "kv", "k_theta", "k_omega", "ke1", "ke2")
PROJECTION_KEYS = ("B", "varsigma", "epsilon", "n")

SCHEMA: dict[str, dict[str, str]] = {
    "scenario": {"name": STRING, "description": STRING, "duration": NUMBER},
    "vehicle": {"m": NUMBER, "J": NUMBER, "r": NUMBER, "g": NUMBER},
    "friction": {"A": NUMBER, "C": NUMBER, "E": NUMBER, "mu0": NUMBER_OR_LIST, "switch_times": LIST},
    "trajectory": {"type": STRING, **{k: v for keys in TRAJECTORY_KEYS.values() for k, v in keys.items()}},
    "controller": {"type": STRING, "estimator_form": STRING, "model": TABLE},
    "gains": {"preset": STRING, **{k: NUMBER for k in GAIN_KEYS}},
    "projection": {"B": NUMBER, "varsigma": NUMBER, "epsilon": NUMBER, "n": INTEGER},
    "initial": {"seed": INTEGER, "y_offset": RANGE, "vy_offset": RANGE, "theta_offset": RANGE,
                "omega_offset": RANGE, "y": NUMBER, "vy": NUMBER, "theta": NUMBER, "omega": NUMBER,
                "mu1_hat": NUMBER, "mu2_hat": NUMBER},
    "engine": {"mode": STRING, "rate": NUMBER, "output_interval": NUMBER, "rtol": NUMBER, "atol": NUMBER,
               "plant_substep": NUMBER},
}
REQUIRED = (("scenario", "duration"), ("friction", "mu0"), ("trajectory", "type"))
CHOICES = {
    "trajectory.type": tuple(TRAJECTORY_KEYS),
    "controller.type": tuple(c.value for c in ControllerType),
    "controller.estimator_form": tuple(f.value for f in EstimatorForm),
    "gains.preset": tuple(PRESETS),
    "engine.mode": tuple(m.value for m in Mode),
}


def all_keys() -> list[str]:
    """Every valid dotted key (for suggestions and documentation)."""
    keys = [f"{s}.{k}" for s, ks in SCHEMA.items() for k in ks]
    keys += [f"controller.model.{k}" for k in MODEL_KEYS] + [f"trajectory.segment.{k}" for k in SEGMENT_KEYS]
    return keys


def _unknown(dotted: str) -> ConfigError:
    """An unknown key, with the nearest valid one: the same name in another section first
    (``vehicle.kp`` -> ``gains.kp``), else the closest spelling (``gains.kpp`` -> ``gains.kp``)."""
    if "." not in dotted:
        near = difflib.get_close_matches(dotted, list(SCHEMA), n=1, cutoff=0.5)
    else:
        keys = all_keys()
        leaf = dotted.rsplit(".", 1)[-1]
        near = [k for k in keys if k.rsplit(".", 1)[-1] == leaf]
        if not near:
            section = dotted.rsplit(".", 1)[0]
            same_section = [k for k in keys if k.rsplit(".", 1)[0] == section]
            near = difflib.get_close_matches(dotted, same_section, n=1, cutoff=0.6) or difflib.get_close_matches(
                dotted, keys, n=1, cutoff=0.6)
    hint = f" (did you mean '{near[0]}'?)" if near else ""
    return ConfigError(f"unknown key '{dotted}'{hint}")




_TYPE_CHECKS = {
    NUMBER: _is_number,
    INTEGER: lambda v: isinstance(v, int) and not isinstance(v, bool),
    STRING: lambda v: isinstance(v, str),
    RANGE: lambda v: isinstance(v, list) and len(v) == 2 and all(_is_number(x) for x in v),
    NUMBER_OR_LIST: lambda v: _is_number(v) or (isinstance(v, list) and len(v) > 0 and all(_is_number(x) for x in v)),
    LIST: lambda v: isinstance(v, list) and all(_is_number(x) for x in v),
    TABLE: lambda v: isinstance(v, dict),
    TABLES: lambda v: isinstance(v, list) and all(isinstance(x, dict) for x in v),
}


def _check_type(dotted: str, value: Any, kind: str) -> Any:
    if not _TYPE_CHECKS[kind](value):
        raise ConfigError(f"{dotted} = {_show(value)}: must be {kind}")
    for v in (value if isinstance(value, list) and kind != TABLES else (value,)):
        if isinstance(v, float) and not math.isfinite(v):
            raise ConfigError(f"{dotted} = {_show(value)}: must be finite")
    if kind == STRING and dotted in CHOICES and value not in CHOICES[dotted]:
        raise ConfigError(f"{dotted} = {_show(value)}: must be one of {', '.join(CHOICES[dotted])}")
    return value


def _show(value: Any, depth: int = 0) -> str:
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list):
        if depth >= 3 or len(value) > 20:  # a value in a message, not a dump: deep or long lists cut short
            return "[...]"
        return "[" + ", ".join(_show(v, depth + 1) for v in value) + "]"
    if isinstance(value, dict):
        return "{...}"
    return repr(value)


def _check_table(prefix: str, table: dict[str, Any], schema: dict[str, str]) -> None:
    for key, value in table.items():
        dotted = f"{prefix}.{key}"
        if key not in schema:
            raise _unknown(dotted)
        _check_type(dotted, value, schema[key])


def validate_document(doc: dict[str, Any]) -> None:
    """Check keys and types of a parsed TOML document (no physics yet)."""
    for section, table in doc.items():
        if section not in SCHEMA:
            raise _unknown(section)
        if not isinstance(table, dict):
            raise ConfigError(f"{section} = {_show(table)}: must be a table ([{section}])")
        _check_table(section, table, SCHEMA[section])
    traj = doc.get("trajectory", {})
    ttype = traj.get("type")
    if ttype in TRAJECTORY_KEYS:
        for key in traj:
            if key != "type" and key not in TRAJECTORY_KEYS[ttype]:
                raise ConfigError(f"trajectory.{key} does not apply to trajectory.type = \"{ttype}\" "
                                  f"(its keys: {', '.join(TRAJECTORY_KEYS[ttype])})")
        for i, seg in enumerate(traj.get("segment", [])):
            _check_table(f"trajectory.segment[{i}]", seg, SEGMENT_KEYS)
    model = doc.get("controller", {}).get("model", {})
    _check_table("controller.model", model, MODEL_KEYS)
    for section, key in REQUIRED:
        if key not in doc.get(section, {}):
            raise ConfigError(f"{section}.{key} is missing (required)")
    if ttype == "piecewise" and not traj.get("segment"):
        raise ConfigError("trajectory.segment is missing: a piecewise trajectory needs [[trajectory.segment]] tables")


def _build(prefix: str, cls: Any, **kwargs: Any) -> Any:
    try:
        return cls(**{k: v for k, v in kwargs.items() if v is not None})
    except ParameterError as err:
        raise ConfigError(str(err.with_prefix(prefix))) from None


def _schedule(prefix: str, mu0: Any, switch_times: list[float] | None) -> Mu0Schedule:
    values = tuple(mu0) if isinstance(mu0, list) else (mu0,)
    return _build(prefix, Mu0Schedule, values=values, switch_times=tuple(switch_times or ()))


def _trajectory(t: dict[str, Any]) -> Trajectory:
    ttype = t["type"]
    args = {k: float(v) for k, v in t.items() if k not in ("type", "segment")}
    if ttype == "sine":
        return _build("trajectory", SineTrajectory, **args)
    if ttype == "constant_velocity":
        args["v"] = args.pop("vy", None)
        return _build("trajectory", ConstantVelocityTrajectory, **args)
    segments = []
    for i, seg in enumerate(t["segment"]):
        missing = [k for k in SEGMENT_KEYS if k not in seg]
        if missing:
            raise ConfigError(f"trajectory.segment[{i}].{missing[0]} is missing (required)")
        segments.append(_build(f"trajectory.segment[{i}]", Segment, duration=float(seg["duration"]),
                               v=float(seg["vy"]), theta_d=float(seg["theta_d"])))
    return _build("trajectory", PiecewiseTrajectory, y0=float(args.get("y0", 0.0)), segments=tuple(segments))


def scenario_from_dict(doc: dict[str, Any], *, source: str = "") -> Scenario:
    """Validate a parsed TOML document and build the :class:`Scenario` it describes."""
    validate_document(doc)
    sec = {s: doc.get(s, {}) for s in SCHEMA}
    fl = {k: float(v) for k, v in sec["friction"].items() if k not in ("mu0", "switch_times")}
    vehicle = _build("vehicle", Vehicle, **{k: float(v) for k, v in sec["vehicle"].items()})
    law = _build("friction", MagicFormula, **fl)
    mu0 = _schedule("friction", sec["friction"]["mu0"], sec["friction"].get("switch_times"))
    plant = WallContactPlant(vehicle=vehicle, law=law, mu0=mu0)

    ctl = sec["controller"]
    model = ctl.get("model", {})
    c_vehicle = _build("controller.model", Vehicle, **{k: float(model.get(k, getattr(vehicle, k)))
                                                       for k in ("m", "J", "r", "g")})
    c_law = _build("controller.model", MagicFormula, **{k: float(model.get(k, getattr(law, k))) for k in "ACE"})
    if "switch_times" in model and "mu0" not in model:
        raise ConfigError(f"controller.model.switch_times = {_show(model['switch_times'])}: needs "
                          "controller.model.mu0 (the schedule's values)")
    c_mu0 = _schedule("controller.model", model["mu0"], model.get("switch_times")) if "mu0" in model else mu0
    preset = sec["gains"].get("preset", DEFAULT_PRESET)
    base_gains, base_proj = PRESETS[preset]
    gains = _build("gains", Gains, **{k: float(sec["gains"].get(k, getattr(base_gains, k))) for k in GAIN_KEYS})
    proj_args: dict[str, Any] = {k: float(sec["projection"].get(k, getattr(base_proj, k))) for k in PROJECTION_KEYS[:3]}
    proj_args["n"] = sec["projection"].get("n", base_proj.n)
    projection = _build("projection", Projection, **proj_args)
    controller = ControllerSpec(type=ControllerType(ctl.get("type", "adaptive")),
                                form=EstimatorForm(ctl.get("estimator_form", "derived")), gains=gains,
                                projection=projection, model=ControllerModel(c_vehicle, c_law), mu0=c_mu0,
                                preset=preset)
    ini = dict(sec["initial"])
    for key in ("y_offset", "vy_offset", "theta_offset", "omega_offset"):
        if key in ini:
            ini[key] = tuple(float(v) for v in ini[key])
    for key in ("y", "vy", "theta", "omega", "mu1_hat", "mu2_hat"):
        if key in ini:
            ini[key] = float(ini[key])
    initial = _build("initial", InitialConditions, **ini)
    eng = {k: (float(v) if k != "mode" else Mode(v)) for k, v in sec["engine"].items()}
    engine = _build("engine", EngineSettings, **eng)
    scen = sec["scenario"]
    name = scen.get("name", Path(source).stem if source else "custom")
    return _build("", Scenario, name=name, description=scen.get("description", ""),
                  duration=float(scen["duration"]), plant=plant, trajectory=_trajectory(sec["trajectory"]),
                  controller=controller, initial=initial, engine=engine)


def loads(text: str, *, source: str = "", **overrides: Any) -> Scenario:
    """Parse TOML text into a :class:`Scenario`; raises :class:`ConfigError` with one clear line.

    ``overrides`` (``controller``, ``gains``, ``mode``, ``seed``: the command line's) are applied to
    the document before the physics is checked, so a combination is judged as a whole.
    """
    doc = _parse_toml(text, source)
    try:
        validate_document(doc)
        return scenario_from_dict(apply_overrides(doc, **overrides), source=source)
    except RecursionError:
        raise ConfigError(f"{source or 'the scenario'}: nested too deeply to check") from None


def _parse_toml(text: str, source: str) -> dict[str, Any]:
    """``tomllib.loads`` with one-line errors, also for nesting too deep for the parser."""
    where = f"{source}: " if source else ""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{where}malformed TOML: {err}") from None
    except RecursionError:
        raise ConfigError(f"{where}malformed TOML: arrays or inline tables nested too deeply") from None


def apply_overrides(doc: dict[str, Any], *, controller: str | None = None, gains: str | None = None,
                    mode: str | None = None, seed: int | None = None) -> dict[str, Any]:
    """A copy of a scenario document with the command line's overrides: ``--controller``,
    ``--gains`` (the whole preset: every gain and the projection), ``--mode``, ``--seed``."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in doc.items()}
    if controller is not None:
        out.setdefault("controller", {})["type"] = controller
    if gains is not None:
        if gains not in PRESETS:
            raise ConfigError(f"--gains = {gains!r}: must be one of {', '.join(PRESETS)}")
        out["gains"] = {"preset": gains}
        out.pop("projection", None)
    if mode is not None:
        out.setdefault("engine", {})["mode"] = mode
    if seed is not None:
        out.setdefault("initial", {})["seed"] = seed
    return out


BUILTIN = ("sine", "piecewise", "texture")


def builtin_text(name: str) -> str:
    """The TOML text of a built-in scenario."""
    if name not in BUILTIN:
        raise ConfigError(f"unknown scenario '{name}' (built-ins: {', '.join(BUILTIN)}; or give a .toml file)")
    return resources.files("wallslide.scenarios").joinpath(f"{name}.toml").read_text(encoding="utf-8")


def load(name_or_path: str | Path, **overrides: Any) -> Scenario:
    """A built-in scenario by name, or a TOML file by path (``overrides`` as in :func:`loads`)."""
    text, source = read_source(name_or_path)
    return loads(text, source=source, **overrides)


MAX_FILE_BYTES = 2**20  #: a scenario or gains file is at most 1 MiB (the built-ins are about 3 KiB)


def read_source(name_or_path: str | Path) -> tuple[str, str]:
    """``(text, source)`` of a built-in scenario name or a file path: a regular file of at most
    MAX_FILE_BYTES (not a device, FIFO or socket, which could block or never end)."""
    if str(name_or_path) in BUILTIN:
        return builtin_text(str(name_or_path)), str(name_or_path)
    path = Path(name_or_path)
    if not path.exists():
        raise ConfigError(f"no such scenario or file: '{name_or_path}' (built-ins: {', '.join(BUILTIN)})")
    if path.is_dir():
        raise ConfigError(f"'{name_or_path}' is a directory, not a scenario file")
    try:
        mode = path.stat().st_mode
    except OSError as err:
        raise ConfigError(f"cannot read '{name_or_path}': {err.strerror}") from None
    if not stat.S_ISREG(mode):  # a device, a FIFO: not even opened
        raise ConfigError(f"'{name_or_path}' is not a regular file ({_file_kind(mode)})")
    try:  # non-blocking: had it become a FIFO meanwhile, opening it must not wait for a writer
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as err:
        raise ConfigError(f"cannot read '{name_or_path}': {err.strerror}") from None
    with os.fdopen(fd, "rb") as fh:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ConfigError(f"'{name_or_path}' is not a regular file ({_file_kind(info.st_mode)})")
        if info.st_size > MAX_FILE_BYTES:
            raise ConfigError(f"'{name_or_path}' is {info.st_size} bytes; a scenario or gains file may be at "
                              f"most {MAX_FILE_BYTES} (1 MiB)")
        try:
            data = fh.read(MAX_FILE_BYTES + 1)
        except OSError as err:
            raise ConfigError(f"cannot read '{name_or_path}': {err.strerror}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError(f"'{name_or_path}' is more than {MAX_FILE_BYTES} bytes (it grew while read); a "
                          "scenario or gains file may be at most 1 MiB")
    try:
        return data.decode("utf-8"), str(path)
    except UnicodeDecodeError as err:
        raise ConfigError(f"cannot read '{name_or_path}': {err}") from None


def _file_kind(mode: int) -> str:
    for test, kind in ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "not a regular file"


def load_gains(name_or_path: str | Path) -> Gains:
    """A gain preset by name, or the gains of a TOML file: a scenario file, or one with just
    ``[gains]`` (and optionally ``[projection]``, which is checked too)."""
    if str(name_or_path) in PRESETS:
        return PRESETS[str(name_or_path)][0]
    path = Path(name_or_path)
    if not path.exists() or path.is_dir():
        raise ConfigError(f"--gains = '{name_or_path}': neither a preset ({', '.join(PRESETS)}) nor a file")
    try:
        text, source = read_source(path)
    except ConfigError as err:
        raise ConfigError(f"--gains: {err}") from None
    doc = _parse_toml(text, source)
    if "scenario" in doc:
        return loads(text, source=source).controller.gains
    others = [k for k in doc if k not in ("gains", "projection")]
    if others:
        if others[0] in SCHEMA:
            raise ConfigError(f"{source}: has [{others[0]}] but no [scenario]: give a complete scenario file, "
                              "or a file with only [gains] (and [projection])")
        raise _unknown(others[0])
    if "gains" not in doc:
        raise ConfigError(f"{source}: has no [gains] table")
    validate_document({"gains": doc["gains"], "projection": doc.get("projection", {}),
                       "scenario": {"duration": 1.0}, "friction": {"mu0": 0.0}, "trajectory": {"type": "sine"}})
    base, base_proj = PRESETS[doc["gains"].get("preset", DEFAULT_PRESET)]
    proj = doc.get("projection", {})
    proj_args: dict[str, Any] = {k: float(proj.get(k, getattr(base_proj, k))) for k in PROJECTION_KEYS[:3]}
    proj_args["n"] = proj.get("n", base_proj.n)
    _build("projection", Projection, **proj_args)
    return _build("gains", Gains, **{k: float(doc["gains"].get(k, getattr(base, k))) for k in GAIN_KEYS})


def builtin_summary(name: str) -> str:
    """One line describing a built-in scenario."""
    s = load(name)
    return s.description.splitlines()[0] if s.description else s.name


# --- writing -------------------------------------------------------------------------------------

def _toml_string(text: str) -> str:
    """A TOML basic string: quotes, backslashes and every control character TOML forbids escaped."""
    out = []
    for ch in text:
        code = ord(ch)
        if ch in ('"', "\\"):
            out.append("\\" + ch)
        elif code < 0x20 or code == 0x7F:
            out.append(f"\\u{code:04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"cannot write non-finite {v!r} to TOML")
        return repr(v)
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def scenario_to_dict(s: Scenario) -> dict[str, Any]:
    """The full resolved configuration of a scenario, in the file schema (every value explicit)."""
    plant, ctl = s.plant, s.controller
    traj = s.trajectory
    if isinstance(traj, SineTrajectory):
        t: dict[str, Any] = {"type": "sine", "mean": traj.mean, "amplitude": traj.amplitude, "period": traj.period,
                             "phase": traj.phase, "theta_d": traj.theta_d}
    elif isinstance(traj, ConstantVelocityTrajectory):
        t = {"type": "constant_velocity", "y0": traj.y0, "vy": traj.v, "theta_d": traj.theta_d}
    elif isinstance(traj, PiecewiseTrajectory):
        t = {"type": "piecewise", "y0": traj.y0,
             "segment": [{"duration": g.duration, "vy": g.v, "theta_d": g.theta_d} for g in traj.segments]}
    else:  # pragma: no cover - only the three families can be written
        raise TypeError(f"cannot write a {type(traj).__name__} to a scenario file")

    def sched(m: Mu0Schedule) -> dict[str, Any]:
        mu0: Any = m.values[0] if len(m.values) == 1 else list(m.values)
        return {"mu0": mu0, "switch_times": list(m.switch_times)}

    ini = s.initial
    initial: dict[str, Any] = {"seed": int(ini.seed), "y_offset": list(ini.y_offset), "vy_offset": list(ini.vy_offset),
                               "theta_offset": list(ini.theta_offset), "omega_offset": list(ini.omega_offset)}
    for key in ("y", "vy", "theta", "omega"):
        if getattr(ini, key) is not None:
            initial[key] = getattr(ini, key)
    initial.update(mu1_hat=ini.mu1_hat, mu2_hat=ini.mu2_hat)
    e = s.engine
    return {
        "scenario": {"name": s.name, "description": s.description, "duration": s.duration},
        "vehicle": {k: getattr(plant.vehicle, k) for k in ("m", "J", "r", "g")},
        "friction": {"A": plant.law.A, "C": plant.law.C, "E": plant.law.E, **sched(plant.mu0)},
        "trajectory": t,
        "controller": {"type": ctl.type.value, "estimator_form": ctl.form.value,
                       "model": {**{k: getattr(ctl.model.vehicle, k) for k in ("m", "J", "r", "g")},
                                 **{k: getattr(ctl.model.law, k) for k in "ACE"}, **sched(ctl.mu0)}},
        "gains": {"preset": ctl.preset, **{k: getattr(ctl.gains, k) for k in GAIN_KEYS}},
        "projection": {k: getattr(ctl.projection, k) for k in PROJECTION_KEYS},
        "initial": initial,
        "engine": {"mode": e.mode.value, "rate": e.rate, "output_interval": e.output_interval, "rtol": e.rtol,
                   "atol": e.atol, "plant_substep": e.plant_substep},
    }


def dumps(s: Scenario, header: str = "") -> str:
    """TOML text of the full resolved configuration; ``loads(dumps(s)) == s``."""
    doc = scenario_to_dict(s)
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    if lines:
        lines.append("")
    for section, table in doc.items():
        simple = {k: v for k, v in table.items() if not isinstance(v, dict) and not (
            isinstance(v, list) and v and isinstance(v[0], dict))}
        lines.append(f"[{section}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in simple.items()]
        lines.append("")
        for k, v in table.items():
            if isinstance(v, dict):
                lines.append(f"[{section}.{k}]")
                lines += [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
                lines.append("")
            elif isinstance(v, list) and v and isinstance(v[0], dict):
                for item in v:
                    lines.append(f"[[{section}.{k}]]")
                    lines += [f"{kk} = {_toml_value(vv)}" for kk, vv in item.items()]
                    lines.append("")
    return "\n".join(lines)


def with_overrides(s: Scenario, **overrides: Any) -> Scenario:
    """The scenario with the command line's overrides (see :func:`apply_overrides`), checked again."""
    return scenario_from_dict(apply_overrides(scenario_to_dict(s), **overrides), source=s.name)
