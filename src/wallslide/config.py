"""Scenario files: TOML in, validated :class:`~wallslide.scenario.Scenario` out, and back.

The schema (every key optional unless marked; defaults in brackets)::

    [scenario]    name, description, duration* (s)
    [vehicle]     m [1.0 kg], J [0.02 kg m^2], r [0.25 m], g [9.81 m/s^2]        the true vehicle
    [actuator]    type ["ideal"] | "rotors" | "file.py:Class", preset ("ideal" | "realistic"), and the
                  actuator's parameters (rotors: f_min [0 N], f_max [9.81 N], l [0.17 m],
                  tau_m [0 s: no lag]; ideal: l [0.17 m], for the reported rotor forces only)
    [friction]    law ["magic_formula"] | "smoothed_coulomb" | "file.py:Class"     the true wall
                  mu0* (number, or list for a schedule), switch_times [[]] (s),
                  and the law's parameters (magic_formula: A [10 s/m], C [1.9], E [0.97];
                  smoothed_coulomb: v_s [0.01 m/s])
    [trajectory]  type* = "sine" | "piecewise" | "constant_velocity"
                  sine:              mean (m), amplitude (m), period (s), phase (rad), theta_d (rad)
                  constant_velocity: y0 (m), vy (m/s), theta_d (rad)
                  piecewise:         y0 (m), blend [0 s: the paper's non-smooth joins; T > 0: C2
                                     blends of T s centred on each join, docs/tilt-and-joins.md],
                                     [[trajectory.segment]] duration (s), vy (m/s), theta_d (rad)
    [controller]  type ["adaptive"] | "known" | "module:Class" | "file.py:Class", and the
                  controller's options (adaptive: estimator_form ["derived"] | "printed");
                  tilt saturation of any controller (docs/tilt-and-joins.md): tilt_limits
                  [none: off] = [theta_min, theta_max] rad with 0 < min < max < pi/4,
                  tilt_rate [30 1/s], tilt_mu_bound [1.0]
    [controller.model]  m, J, r, g: the controller's own copy of the vehicle; each missing key
                  takes the true value
    [controller.model.friction]  law ["magic_formula"], mu0, switch_times and the law's parameters:
                  the controller's own model of the wall (as [friction] is the true wall's). A model
                  that names no law is eq. (2), the paper's, whatever the wall's law; missing mu0 and
                  switch_times take the true schedule, missing parameters the true wall's when it has
                  the same law (so by default the model of the paper's wall is exact), else the law's
                  defaults
    [gains]       preset ["certified"] | "paper" (the paper's controllers); the controller's
                  gains (paper: k2, k4, kp, kv, k_theta, k_omega, ke1, ke2) override the preset's
    [projection]  B, varsigma, epsilon, n: controllers with projected estimates; override the preset's
    [initial]     seed [1]; y_offset, vy_offset, theta_offset, omega_offset: [low, high] ranges
                  of the random initial offsets from the desired state; y, vy, theta, omega: fixed
                  initial values instead; the controller's estimates by name (adaptive:
                  mu1_hat [0.0], mu2_hat [0.0])
    [engine]      mode ["continuous"] | "digital", rate [1000 Hz], output_interval [0.01 s],
                  rtol [6e-7], atol [1e-9], plant_substep [5e-4 s], max_steps [2e7],
                  newton_max_iterations [6], initial_step [1e-4 s], max_step [0.1 s], min_step [1e-12 s],
                  max_wall_seconds [86400 s: past it, status wall_time_exceeded]
    [sensors]     digital mode: what the controller measures (wallslide.sensors); given, it is on unless
                  enabled = false; seed [from initial.seed]; per channel c = y, vy, theta, omega:
                  c_noise_std, c_bias_rw [datasheet values at engine.rate], c_delay [0 samples],
                  c_quantisation [none]

Plug-ins (a controller or a friction law in a user's file) are resolved relative to the scenario
file's directory; written configurations record their absolute paths.

Every problem is reported as one :class:`ConfigError` naming the key and the value. A key that belongs
to another built-in part than the one the file names (the Magic Formula's ``A`` left behind by a change
to ``law = "lugre"``, the adaptive controller's ``estimator_form`` under ``type = "known"``) is ignored
with a :class:`ConfigWarning` naming it (:func:`drop_foreign_keys`).
"""

from __future__ import annotations

import difflib
import functools
import json
import math
import os
import stat
import tomllib
from dataclasses import fields
from enum import Enum
from importlib import resources
from pathlib import Path
from typing import Any

from ._validate import ParameterError, _is_number, shown_name
from .actuators import (DEFAULT_ACTUATOR, PRESETS as ACTUATOR_PRESETS, Actuator, LaggedRotors, Rotors, file_type,
                        resolve_actuator)
from .controllers import Controller, ControllerModel, controller_spec, gain_fields, resolve_controller
from .controllers.tilt_guard import TiltGuard
from .dynamics import Vehicle, WallContactPlant
from .friction import DEFAULT_LAW, FrictionLaw, Mu0Schedule, check_law, law_spec, resolve_law
from .plugins import PluginError
from .projection import Projection
from .scenario import MAX_SEED, EngineSettings, InitialConditions, Mode, Scenario
from .sensors import CHANNELS as SENSOR_CHANNELS, DATASHEET_BIAS_RW, Sensors, datasheet_noise_std
from .trajectories import ConstantVelocityTrajectory, PiecewiseTrajectory, Segment, SineTrajectory, Trajectory


class ConfigError(ValueError):
    """A scenario file or setting that cannot be used. ``str(err)`` is the one-line explanation."""


NUMBER, INTEGER, STRING, RANGE, NUMBER_OR_LIST, LIST, TABLE, TABLES, BOOLEAN = (
    "a number", "an integer", "a string", "a [low, high] pair of numbers", "a number or a list of numbers",
    "a list of numbers", "a table", "an array of tables", "true or false")

TRAJECTORY_KEYS = {
    "sine": {"mean": NUMBER, "amplitude": NUMBER, "period": NUMBER, "phase": NUMBER, "theta_d": NUMBER},
    "constant_velocity": {"y0": NUMBER, "vy": NUMBER, "theta_d": NUMBER},
    "piecewise": {"y0": NUMBER, "blend": NUMBER, "segment": TABLES},
}
SEGMENT_KEYS = {"duration": NUMBER, "vy": NUMBER, "theta_d": NUMBER}
VEHICLE_KEYS = ("m", "J", "r", "g")
SCHEDULE_KEYS = {"mu0": NUMBER_OR_LIST, "switch_times": LIST}
PROJECTION_KEYS = ("B", "varsigma", "epsilon", "n")
ENGINE_KEYS = {"mode": STRING, "rate": NUMBER, "output_interval": NUMBER, "rtol": NUMBER, "atol": NUMBER,
               "plant_substep": NUMBER, "max_steps": INTEGER, "newton_max_iterations": INTEGER,
               "initial_step": NUMBER, "max_step": NUMBER, "min_step": NUMBER, "max_wall_seconds": NUMBER}
SENSOR_KEYS = {"enabled": BOOLEAN, "seed": INTEGER,
               **{f"{c}_{k}": kind for c in SENSOR_CHANNELS
                  for k, kind in (("noise_std", NUMBER), ("bias_rw", NUMBER), ("delay", INTEGER),
                                  ("quantisation", NUMBER))}}
INITIAL_KEYS = {"seed": INTEGER, "y_offset": RANGE, "vy_offset": RANGE, "theta_offset": RANGE,
                "omega_offset": RANGE, "y": NUMBER, "vy": NUMBER, "theta": NUMBER, "omega": NUMBER}

#: the sections with a fixed set of keys; [friction], [controller], [gains], [projection] and
#: [initial] also take the keys of the scenario's plug-ins
SCHEMA: dict[str, dict[str, str]] = {
    "scenario": {"name": STRING, "description": STRING, "duration": NUMBER},
    "vehicle": {k: NUMBER for k in VEHICLE_KEYS},
    "actuator": {"type": STRING, "preset": STRING},
    "friction": {"law": STRING, **SCHEDULE_KEYS},
    "trajectory": {"type": STRING, **{k: v for keys in TRAJECTORY_KEYS.values() for k, v in keys.items()}},
    "controller": {"type": STRING, "model": TABLE, "tilt_limits": RANGE, "tilt_rate": NUMBER,
                   "tilt_mu_bound": NUMBER},
    "gains": {"preset": STRING},
    "projection": {"B": NUMBER, "varsigma": NUMBER, "epsilon": NUMBER, "n": INTEGER},
    "initial": INITIAL_KEYS,
    "engine": ENGINE_KEYS,
    "sensors": SENSOR_KEYS,
}
REQUIRED = (("scenario", "duration"), ("friction", "mu0"), ("trajectory", "type"))
CHOICES = {
    "trajectory.type": tuple(TRAJECTORY_KEYS),
    "engine.mode": tuple(m.value for m in Mode),
    "actuator.preset": tuple(ACTUATOR_PRESETS),
}
BASE_CONTROLLER_FIELDS = {f.name for f in fields(Controller)}
#: [controller] keys of the tilt saturation -> TiltGuard field
TILT_KEYS = {"tilt_rate": "rate", "tilt_mu_bound": "mu_bound"}


def _tilt_guard(ctl: dict[str, Any]) -> TiltGuard | None:
    """The tilt saturation of a [controller] table (None without ``tilt_limits``)."""
    if "tilt_limits" not in ctl:
        extra = next((k for k in TILT_KEYS if k in ctl), None)
        if extra is not None:
            raise ConfigError(f"controller.{extra} = {_show(ctl[extra])}: needs controller.tilt_limits "
                              "(the saturation is off without it)")
        return None
    lo, hi = (float(v) for v in ctl["tilt_limits"])
    args = {field: float(ctl[key]) for key, field in TILT_KEYS.items() if key in ctl}
    try:
        return TiltGuard(theta_min=lo, theta_max=hi, **args)
    except ParameterError as err:
        key = err.key if err.key.startswith("tilt_") else f"tilt_{err.key}"
        value = err.value if key != "tilt_limits" else ctl["tilt_limits"]
        raise ConfigError(f"controller.{key} = {_show(value)}: {err.reason}") from None


def _law_keys(cls: type[FrictionLaw]) -> dict[str, str]:
    return {name: NUMBER for name in cls.parameter_names()}


def _gain_keys(cls: type[Controller]) -> dict[str, str]:
    out = {}
    defaults = cls.Gains()
    for name in gain_fields(cls.Gains):
        value = getattr(defaults, name, 0.0)
        out[name] = INTEGER if isinstance(value, int) and not isinstance(value, bool) else NUMBER
    return out


def _option_keys(cls: type[Controller]) -> dict[str, Any]:
    """[controller] options: the controller class's own dataclass fields -> their default value."""
    return {f.name: f.default for f in fields(cls) if f.name not in BASE_CONTROLLER_FIELDS}


def plugin_keys(doc: dict[str, Any], base_dir: Path | None = None) -> dict[str, dict[str, str]]:
    """The full schema for a document: the fixed sections with the keys its plug-ins add."""
    law = _resolve_law(doc.get("friction", {}).get("law", DEFAULT_LAW), "friction.law", base_dir)
    ctl = _resolve_controller(doc.get("controller", {}).get("type", "adaptive"), base_dir)
    model_wall = _table(_table(_table(doc.get("controller")).get("model")).get("friction"))
    model_law = _resolve_law(model_wall.get("law", DEFAULT_LAW), "controller.model.friction.law", base_dir)
    schema = {k: dict(v) for k, v in SCHEMA.items()}
    schema["friction"].update(_law_keys(law))
    schema["actuator"].update({k: NUMBER for k in _actuator_class(doc.get("actuator", {}), base_dir)
                               .parameter_names()})
    schema["controller"].update({k: STRING if isinstance(v, (str, Enum)) else NUMBER
                                 for k, v in _option_keys(ctl).items()})
    schema["controller.model"] = {**{k: NUMBER for k in VEHICLE_KEYS}, "friction": TABLE}
    schema["controller.model.friction"] = {"law": STRING, **SCHEDULE_KEYS, **_law_keys(model_law)}
    schema["gains"].update(_gain_keys(ctl))
    if not ctl.projected:
        del schema["projection"]
    schema["initial"].update({name: NUMBER for name in ctl.estimates})
    return schema


def _table(value: Any) -> dict[str, Any]:
    """``value`` if it is a table, else an empty one (its type is refused by name later)."""
    return value if isinstance(value, dict) else {}


def all_keys(doc: dict[str, Any] | None = None) -> list[str]:
    """Every valid dotted key for a document (the built-in plug-ins' by default), for suggestions."""
    schema = plugin_keys(doc or {})
    keys = [f"{s}.{k}" for s, ks in schema.items() for k in ks]
    return keys + [f"trajectory.segment.{k}" for k in SEGMENT_KEYS]


def _resolve_law(spec: Any, key: str, base_dir: Path | None) -> type[FrictionLaw]:
    _check_type(key, spec, STRING)
    try:
        return resolve_law(spec, base_dir).cls
    except PluginError as err:
        raise ConfigError(f"{key} = {_show(spec)}: {err}") from None


def _actuator_spec(table: dict[str, Any]) -> Any:
    """The ``type`` of an ``[actuator]`` table: its own, else its preset's, else ideal."""
    preset = table.get("preset")
    if preset is not None:
        _check_type("actuator.preset", preset, STRING)
        return table.get("type", file_type(ACTUATOR_PRESETS[preset])["type"])
    return table.get("type", DEFAULT_ACTUATOR)


def _actuator_class(table: dict[str, Any], base_dir: Path | None) -> type[Actuator]:
    """The actuator class whose keys an ``[actuator]`` table takes (``"rotors"`` takes ``tau_m`` too)."""
    spec = _actuator_spec(table)
    _check_type("actuator.type", spec, STRING)
    try:
        cls: type[Actuator] = resolve_actuator(spec, base_dir).cls
    except PluginError as err:
        raise ConfigError(f"actuator.type = {_show(spec)}: {err}") from None
    return LaggedRotors if cls is Rotors else cls


def _actuator(table: dict[str, Any], base_dir: Path | None) -> Actuator:
    """The actuator of an ``[actuator]`` table: the preset's parameters (if any) overridden by the
    table's. ``type = "rotors"`` is the static :class:`Rotors` with ``tau_m = 0`` (the default) and
    :class:`LaggedRotors` with ``tau_m > 0``."""
    spec = _actuator_spec(table)
    cls: type[Actuator] = resolve_actuator(spec, base_dir).cls  # checked by the schema already
    preset = ACTUATOR_PRESETS[table["preset"]] if "preset" in table else None
    family = (Rotors, LaggedRotors)
    same = preset is not None and (type(preset) is cls or (cls in family and type(preset) in family))
    if cls not in family:
        args: dict[str, float | None] = {k: float(table[k]) if k in table else (getattr(preset, k) if same else None)
                                         for k in cls.parameter_names()}
        return _build("actuator", cls, **args)  # type: ignore[no-any-return]
    args = {k: float(table[k]) if k in table else (getattr(preset, k, None) if same else None)
            for k in LaggedRotors.parameter_names()}
    tau_m = args["tau_m"]
    if tau_m is None:
        tau_m = args["tau_m"] = 0.0 if cls is Rotors else LaggedRotors.tau_m
    if tau_m < 0.0:
        raise ConfigError(f"actuator.tau_m = {_show(tau_m)}: must be >= 0 s (0: no motor lag)")
    if cls is Rotors and tau_m == 0.0:
        del args["tau_m"]
        return _build("actuator", Rotors, **args)  # type: ignore[no-any-return]
    return _build("actuator", LaggedRotors, **args)  # type: ignore[no-any-return]


def _resolve_controller(spec: Any, base_dir: Path | None) -> type[Controller]:
    _check_type("controller.type", spec, STRING)
    try:
        return resolve_controller(spec, base_dir).cls
    except PluginError as err:
        raise ConfigError(f"controller.type = {_show(spec)}: {err}") from None


def _unknown(dotted: str, keys: list[str] | None = None) -> ConfigError:
    """An unknown key, with the nearest valid one: the same name in another section first
    (``vehicle.kp`` -> ``gains.kp``), else the closest spelling (``gains.kpp`` -> ``gains.kp``)."""
    if "." not in dotted:
        near = difflib.get_close_matches(dotted, list(SCHEMA), n=1, cutoff=0.5)
    else:
        keys = keys if keys is not None else all_keys()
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
    BOOLEAN: lambda v: isinstance(v, bool),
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
    if isinstance(value, str):  # a value in a message: a long string cut in the middle
        return json.dumps(shown_name(value, 120))
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list):
        if depth >= 3 or len(value) > 20:  # a value in a message, not a dump: deep or long lists cut short
            return "[...]"
        return "[" + ", ".join(_show(v, depth + 1) for v in value) + "]"
    if isinstance(value, dict):
        return "{...}"
    return repr(value)


def _check_table(prefix: str, table: dict[str, Any], schema: dict[str, str], keys: list[str]) -> None:
    for key, value in table.items():
        dotted = f"{prefix}.{key}"
        if key not in schema:
            raise _unknown(dotted, keys)
        _check_type(dotted, value, schema[key])


class ConfigWarning(UserWarning):
    """A key of a scenario file that is ignored (it belongs to another part than the one the file names)."""


@functools.lru_cache(maxsize=None)
def _builtin_law_keys() -> dict[str, tuple[str, ...]]:
    from .friction import BUILTIN_LAWS

    return {name: resolve_law(name).cls.parameter_names() for name in BUILTIN_LAWS}


@functools.lru_cache(maxsize=None)
def _builtin_controller_keys() -> dict[str, tuple[tuple[str, ...], tuple[str, ...]]]:
    """Built-in controller name -> (its [controller] options, its estimates: keys of [initial])."""
    from .controllers import BUILTIN_CONTROLLERS

    out = {}
    for name in BUILTIN_CONTROLLERS:
        cls = resolve_controller(name).cls
        out[name] = (tuple(_option_keys(cls)), tuple(cls.estimates))
    return out


@functools.lru_cache(maxsize=None)
def _builtin_actuator_keys() -> dict[str, tuple[str, ...]]:
    from .actuators import BUILTIN_ACTUATORS

    return {name: resolve_actuator(name).cls.parameter_names() for name in BUILTIN_ACTUATORS}


def drop_foreign_keys(doc: dict[str, Any], base_dir: Path | None = None) -> dict[str, Any]:
    """The document without the keys that belong to another built-in part than the one it names (what
    a one-line change of ``friction.law``, ``controller.type`` or ``actuator.type`` leaves behind: the
    Magic Formula's ``A`` under ``law = "lugre"``, the adaptive controller's ``estimator_form`` and
    ``initial.mu1_hat`` under ``type = "known"``). Each is dropped with a :class:`ConfigWarning` naming
    it; any other unknown key is left for :func:`validate_document` to refuse."""
    import warnings

    for section, table in doc.items():  # what plugin_keys reads must be tables (refused by name later)
        if section in SCHEMA and not isinstance(table, dict):
            return doc
    schema = plugin_keys(doc, base_dir)
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in doc.items()}
    ctl = out.get("controller", {})
    if isinstance(ctl.get("model"), dict):
        ctl["model"] = dict(ctl["model"])
        if isinstance(ctl["model"].get("friction"), dict):
            ctl["model"]["friction"] = dict(ctl["model"]["friction"])
    model_wall = _table(_table(ctl.get("model")).get("friction"))
    ctl_type = ctl.get("type", "adaptive")
    controllers = _builtin_controller_keys()

    def drop(dotted: str, table: dict[str, Any], key: str, why: str) -> None:
        warnings.warn(f"{dotted}.{key} = {_show(table.pop(key))} {why}: ignored; remove it", ConfigWarning,
                      stacklevel=3)

    for dotted, table, law in (("friction", out.get("friction", {}), out.get("friction", {}).get("law", DEFAULT_LAW)),
                               ("controller.model.friction", model_wall, model_wall.get("law", DEFAULT_LAW))):
        own = schema[dotted]
        params = ", ".join(k for k in own if k not in SCHEMA["friction"])
        for key in [k for k in table if k not in own]:
            owner = next((n for n, ks in _builtin_law_keys().items() if key in ks), None)
            if owner is not None:
                drop(dotted, table, key, f"is a parameter of the {owner} law, not of {dotted}.law = {_show(law)} "
                                          f"(its parameters: {params})")
    for key in [k for k in ctl if k not in schema["controller"]]:
        owner = next((n for n, (opts, _) in controllers.items() if key in opts), None)
        if owner is not None:
            drop("controller", ctl, key, f"applies to the {owner} controller only (controller.type = "
                                         f"{_show(ctl_type)})")
    initial = out.get("initial", {})
    for key in [k for k in initial if k not in schema["initial"]]:
        owner = next((n for n, (_, est) in controllers.items() if key in est), None)
        if owner is not None:
            mine = [k for k in schema["initial"] if k not in INITIAL_KEYS]
            drop("initial", initial, key, f"is an estimate of the {owner} controller; controller.type = "
                                          f"{_show(ctl_type)} has {', '.join(mine) if mine else 'none'}")
    act = out.get("actuator", {})
    for key in [k for k in act if k not in schema["actuator"]]:
        owner = next((n for n, ks in _builtin_actuator_keys().items() if key in ks), None)
        if owner is not None:
            drop("actuator", act, key, f"applies to the {owner} actuator only (actuator.type = "
                                       f"{_show(_actuator_spec(act))})")
    return out


def validate_document(doc: dict[str, Any], base_dir: Path | None = None) -> None:
    """Check keys and types of a parsed TOML document, with the keys its plug-ins add (no physics yet)."""
    for section, table in doc.items():
        if section not in SCHEMA:
            raise _unknown(section)
        if not isinstance(table, dict):
            raise ConfigError(f"{section} = {_show(table)}: must be a table ([{section}])")
    schema = plugin_keys(doc, base_dir)
    keys = [f"{s}.{k}" for s, ks in schema.items() for k in ks]
    for section, table in doc.items():
        if section not in schema:  # [projection] for a controller without projected estimates
            raise ConfigError(f"[{section}] does not apply to controller.type = "
                              f"{_show(doc.get('controller', {}).get('type', 'adaptive'))} (it has no projection)")
        _check_table(section, table, schema[section], keys)
    traj = doc.get("trajectory", {})
    ttype = traj.get("type")
    if ttype in TRAJECTORY_KEYS:
        for key in traj:
            if key != "type" and key not in TRAJECTORY_KEYS[ttype]:
                raise ConfigError(f"trajectory.{key} does not apply to trajectory.type = \"{ttype}\" "
                                  f"(its keys: {', '.join(TRAJECTORY_KEYS[ttype])})")
        for i, seg in enumerate(traj.get("segment", [])):
            _check_table(f"trajectory.segment[{i}]", seg, SEGMENT_KEYS, keys)
    model = doc.get("controller", {}).get("model", {})
    for key, value in model.items():  # the model's wall has its own table, as the true wall has [friction]
        if key not in schema["controller.model"] and (key in schema["controller.model.friction"]
                                                      or any(key in ks for ks in _builtin_law_keys().values())):
            raise ConfigError(f"controller.model.{key} = {_show(value)}: the controller's model of the wall is the "
                              f"table [controller.model.friction] (law, mu0, switch_times and the law's parameters, "
                              f"as in [friction]): write controller.model.friction.{key}")
    _check_table("controller.model", model, schema["controller.model"], keys)
    _check_table("controller.model.friction", model.get("friction", {}), schema["controller.model.friction"], keys)
    for section, key in REQUIRED:
        if key not in doc.get(section, {}):
            raise ConfigError(f"{section}.{key} is missing (required)")
    if ttype == "piecewise" and not traj.get("segment"):
        raise ConfigError("trajectory.segment is missing: a piecewise trajectory needs [[trajectory.segment]] tables")
    seed = doc.get("initial", {}).get("seed")
    if seed is not None and not 0 <= seed < MAX_SEED:
        raise ConfigError(f"initial.seed = {seed!r}: must be an integer in [0, 2**63)")


def _build(prefix: str, cls: Any, **kwargs: Any) -> Any:
    try:
        return cls(**{k: v for k, v in kwargs.items() if v is not None})
    except ParameterError as err:
        raise ConfigError(str(err.with_prefix(prefix))) from None


def _schedule(prefix: str, mu0: Any, switch_times: list[float] | None) -> Mu0Schedule:
    values = tuple(mu0) if isinstance(mu0, list) else (mu0,)
    return _build(prefix, Mu0Schedule, values=values, switch_times=tuple(switch_times or ()))


def _named_v(prefix: str, cls: Any, **kwargs: Any) -> Any:
    """:func:`_build` of a class whose field ``v`` is the file's key ``vy``: errors name ``vy``."""
    try:
        return cls(**{k: v for k, v in kwargs.items() if v is not None})
    except ParameterError as err:
        key = "vy" if err.key == "v" else err.key
        raise ConfigError(str(ParameterError(key, err.value, err.reason).with_prefix(prefix))) from None


def _trajectory(t: dict[str, Any]) -> Trajectory:
    ttype = t["type"]
    args = {k: float(v) for k, v in t.items() if k not in ("type", "segment")}
    if ttype == "sine":
        return _build("trajectory", SineTrajectory, **args)
    if ttype == "constant_velocity":
        args["v"] = args.pop("vy", None)
        return _named_v("trajectory", ConstantVelocityTrajectory, **args)
    segments = []
    for i, seg in enumerate(t["segment"]):
        missing = [k for k in SEGMENT_KEYS if k not in seg]
        if missing:
            raise ConfigError(f"trajectory.segment[{i}].{missing[0]} is missing (required)")
        segments.append(_named_v(f"trajectory.segment[{i}]", Segment, duration=float(seg["duration"]),
                                 v=float(seg["vy"]), theta_d=float(seg["theta_d"])))
    blend = float(args.get("blend", 0.0))
    return _build("trajectory", PiecewiseTrajectory, y0=float(args.get("y0", 0.0)), segments=tuple(segments),
                  blend=blend)


def _law(prefix: str, cls: type[FrictionLaw], table: dict[str, Any], base: FrictionLaw | None = None,
         model: bool = False) -> FrictionLaw:
    """A friction law from a table's parameter keys; missing ones from ``base`` (same class) or defaults.
    A controller's ``model`` law is checked to be static and bounded (|f| <= 1)."""
    names = cls.parameter_names()
    args = {k: float(table[k]) if k in table else (getattr(base, k) if base is not None else None) for k in names}
    law = _build(prefix, cls, **args)
    if model and cls.states:
        raise ConfigError(f"{prefix}.law = {_show(cls.name)}: has states; a controller's model of the wall is a "
                          "static law f(v_rel) (e.g. \"magic_formula\", \"stribeck\")")
    try:
        check_law(law, f"{prefix}.law", bounded=model)
    except ParameterError as err:
        raise ConfigError(str(err)) from None
    return law


def _controller(doc: dict[str, Any], plant: WallContactPlant, base_dir: Path | None) -> Controller:
    ctl = doc.get("controller", {})
    cls = _resolve_controller(ctl.get("type", "adaptive"), base_dir)
    model = ctl.get("model", {})
    vehicle = plant.vehicle
    c_vehicle = _build("controller.model", Vehicle, **{k: float(model.get(k, getattr(vehicle, k))) for k in VEHICLE_KEYS})
    # The model's wall: the law it names, else eq. (2), the paper's (never silently the true wall's
    # law: the paper's controllers model eq. (2), the wall is the truth). Its parameters missing from
    # the table are the true wall's when the law is the wall's, else the law's defaults.
    wall = model.get("friction", {})
    prefix = "controller.model.friction"
    c_cls = _resolve_law(wall.get("law", DEFAULT_LAW), f"{prefix}.law", base_dir)
    c_law = _law(prefix, c_cls, wall, plant.law if type(plant.law) is c_cls else None, model=True)
    if "switch_times" in wall and "mu0" not in wall:
        raise ConfigError(f"{prefix}.switch_times = {_show(wall['switch_times'])}: needs {prefix}.mu0 (the "
                          "schedule's values)")
    c_mu0 = _schedule(prefix, wall["mu0"], wall.get("switch_times")) if "mu0" in wall else plant.mu0
    gains_table = doc.get("gains", {})
    preset = gains_table.get("preset")
    if preset is None:
        preset = cls.default_preset
    if preset is not None and preset not in cls.presets:
        raise ConfigError(f"gains.preset = {_show(preset)}: must be one of {', '.join(cls.presets)}"
                          if cls.presets else f"gains.preset = {_show(preset)}: {cls.__name__} has no presets")
    base_gains, base_proj = cls.presets[preset] if preset is not None else (cls.Gains(), None)
    kinds = _gain_keys(cls)
    gain_args = {k: (int(gains_table[k]) if kinds[k] == INTEGER else float(gains_table[k])) if k in gains_table
                 else getattr(base_gains, k) for k in kinds}
    gains = _build("gains", cls.Gains, **gain_args)
    projection = None
    if cls.projected:
        base_proj = base_proj if base_proj is not None else Projection()
        table = doc.get("projection", {})
        proj_args: dict[str, Any] = {k: float(table.get(k, getattr(base_proj, k))) for k in PROJECTION_KEYS[:3]}
        proj_args["n"] = table.get("n", base_proj.n)
        projection = _build("projection", Projection, **proj_args)
    options = {}
    for key, default in _option_keys(cls).items():
        if key in ctl:
            value = ctl[key]
            if isinstance(default, Enum):
                choices = [m.value for m in type(default)]
                if value not in choices:
                    raise ConfigError(f"controller.{key} = {_show(value)}: must be one of {', '.join(choices)}")
                value = type(default)(value)
            options[key] = value
    return _build("controller", cls, gains=gains, model=ControllerModel(c_vehicle, c_law, c_mu0),
                  projection=projection, preset=preset, tilt_guard=_tilt_guard(ctl), **options)


def scenario_from_dict(doc: dict[str, Any], *, source: str = "", base_dir: Path | None = None) -> Scenario:
    """Validate a parsed TOML document and build the :class:`Scenario` it describes. Plug-ins named
    by relative paths are looked for in ``base_dir`` (default: the current directory). A ``[flight]``
    table makes it a flight (:mod:`wallslide.flightplan`)."""
    doc = dict(doc)
    flight = doc.pop("flight", None)
    space = _space_table(doc)
    doc = drop_foreign_keys(doc, base_dir)
    validate_document(doc, base_dir)
    sec = {s: doc.get(s, {}) for s in SCHEMA}
    vehicle = _build("vehicle", Vehicle, **{k: float(v) for k, v in sec["vehicle"].items()})
    actuator = _actuator(sec["actuator"], base_dir)
    law_cls = _resolve_law(sec["friction"].get("law", DEFAULT_LAW), "friction.law", base_dir)
    law = _law("friction", law_cls, sec["friction"])
    mu0 = _schedule("friction", sec["friction"]["mu0"], sec["friction"].get("switch_times"))
    plant = WallContactPlant(vehicle=vehicle, law=law, mu0=mu0, actuator=actuator)
    controller = _controller(doc, plant, base_dir)
    ini = {k: v for k, v in sec["initial"].items() if k in INITIAL_KEYS}
    for key in ("y_offset", "vy_offset", "theta_offset", "omega_offset"):
        if key in ini:
            ini[key] = tuple(float(v) for v in ini[key])
    for key in ("y", "vy", "theta", "omega"):
        if key in ini:
            ini[key] = float(ini[key])
    ini["estimates"] = tuple((k, float(v)) for k, v in sec["initial"].items() if k in type(controller).estimates)
    initial = _build("initial", InitialConditions, **ini)
    eng = {k: (int(v) if ENGINE_KEYS[k] == INTEGER else float(v)) if k != "mode" else Mode(v)
           for k, v in sec["engine"].items()}
    engine = _build("engine", EngineSettings, **eng)
    sensors = _sensors(doc["sensors"], engine) if "sensors" in doc else Sensors()
    scen = sec["scenario"]
    name = scen.get("name", Path(source).stem if source else "custom")
    plan = None
    if flight is not None:
        from .flightplan import plan_from_table

        try:
            plan = plan_from_table(flight)
        except ParameterError as err:
            raise ConfigError(str(err)) from None
    scenario = _build("", Scenario, name=name, description=scen.get("description", ""),
                      duration=float(scen["duration"]), plant=plant, trajectory=_trajectory(sec["trajectory"]),
                      controller=controller, initial=initial, engine=engine, sensors=sensors, flight=plan)
    if space is not None:  # the caged quadrotor in space (wallslide.space): the path's b replaces [trajectory]
        from .spaceplan import SpaceError, plan_from_table

        try:
            space_plan, trajectory = plan_from_table(space, scenario)
            scenario = _build("", Scenario, **{**{f: getattr(scenario, f) for f in scenario.__dataclass_fields__},
                                               "trajectory": trajectory, "space": space_plan})
        except SpaceError as err:
            raise ConfigError(str(err)) from None
    return scenario


def _space_table(doc: dict[str, Any]) -> dict[str, Any] | None:
    """``[space]`` taken out of ``doc`` (:func:`wallslide.space.prepare_document`), one line on error."""
    from .spaceplan import SpaceError, prepare_document

    try:
        return prepare_document(doc)
    except SpaceError as err:
        raise ConfigError(str(err)) from None


def _sensors(table: dict[str, Any], engine: EngineSettings) -> Sensors:
    """``[sensors]``: on unless ``enabled = false``; each channel's missing values from the datasheet
    defaults at ``engine.rate`` (:mod:`wallslide.sensors`)."""
    if not table.get("enabled", True):
        return Sensors()
    noise = datasheet_noise_std(engine.rate)
    args: dict[str, Any] = {
        "enabled": True, "seed": table.get("seed"),
        "noise_std": tuple(table.get(f"{c}_noise_std", d) for c, d in zip(SENSOR_CHANNELS, noise)),
        "bias_rw": tuple(table.get(f"{c}_bias_rw", d) for c, d in zip(SENSOR_CHANNELS, DATASHEET_BIAS_RW)),
        "delay": tuple(table.get(f"{c}_delay", 0) for c in SENSOR_CHANNELS),
        "quantisation": tuple(table.get(f"{c}_quantisation") for c in SENSOR_CHANNELS),
    }
    for c in SENSOR_CHANNELS:  # a step <= 0 is refused by name (None would mean "none")
        q = table.get(f"{c}_quantisation")
        if q is not None and not q > 0:
            raise ConfigError(f"sensors.{c}_quantisation = {_show(q)}: must be a step > 0 (leave it out for none)")
    return _build("sensors", Sensors, **args)


def loads(text: str, *, source: str = "", base_dir: Path | None = None, **overrides: Any) -> Scenario:
    """Parse TOML text into a :class:`Scenario`; raises :class:`ConfigError` with one clear line.

    ``overrides`` (``controller``, ``gains``, ``mode``, ``seed``: the command line's) are applied to
    the document before the physics is checked, so a combination is judged as a whole.
    """
    if not isinstance(text, str):
        raise TypeError(f"loads() takes the TOML text as a str, got {type(text).__name__}")
    doc = _parse_toml(text, source)
    try:
        flight = doc.pop("flight", None)
        space = _space_table(doc)
        doc = drop_foreign_keys(doc, base_dir)
        validate_document(doc, base_dir)
        doc = apply_overrides(doc, base_dir=base_dir, **overrides)
        if flight is not None:
            doc["flight"] = flight
        if space is not None:
            doc["space"] = space
        return scenario_from_dict(doc, source=source, base_dir=base_dir)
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
                    mode: str | None = None, seed: int | None = None, rate: float | None = None,
                    sensors: bool | None = None, base_dir: Path | None = None) -> dict[str, Any]:
    """A copy of a scenario document with the command line's overrides: ``--controller`` (any
    controller name; the gains and options of the file's controller are dropped when it changes),
    ``--gains`` (the whole preset: every gain and the projection), ``--mode``, ``--rate`` (digital mode),
    ``--seed``."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in doc.items()}
    if controller is not None:
        old = out.get("controller", {})
        if old.get("type", "adaptive") != controller:
            old_cls = _resolve_controller(old.get("type", "adaptive"), base_dir)
            new_cls = _resolve_controller(controller, base_dir)
            out["controller"] = {k: v for k, v in old.items() if k == "model" or k.startswith("tilt_")}
            out["controller"]["type"] = controller
            # what belonged to the file's controller and not to the new one
            initial = out.get("initial", {})
            for name in set(old_cls.estimates) - set(new_cls.estimates):
                initial.pop(name, None)
            if new_cls.Gains is not old_cls.Gains:
                preset = out.get("gains", {}).get("preset")
                out["gains"] = {"preset": preset} if preset in new_cls.presets else {}
            if not new_cls.projected:
                out.pop("projection", None)
    if gains is not None:
        out["gains"] = {"preset": gains}
        out.pop("projection", None)
    if mode is not None:
        out.setdefault("engine", {})["mode"] = mode
    if rate is not None:
        if out.get("engine", {}).get("mode", "continuous") != "digital":
            raise ConfigError(f"--rate = {rate:g}: applies to digital mode (engine.mode is "
                              f"\"{out.get('engine', {}).get('mode', 'continuous')}\"; add --mode digital)")
        out.setdefault("engine", {})["rate"] = float(rate)
    if seed is not None:
        out.setdefault("initial", {})["seed"] = seed
    if sensors:  # --sensors: on, the file's values or the datasheet defaults
        out.setdefault("sensors", {})["enabled"] = True
    return out


BUILTIN = ("sine", "piecewise", "texture", "tilt-guard", "rotor-limits")
#: built-in flights (a [flight] table: free flight, impact, contact; wallslide.supervisor)
FLIGHT_BUILTIN = ("approach", "bump")
#: built-in runs in space (a [space] table: the caged quadrotor on walls, ceilings, corners; wallslide.space)
SPACE_BUILTIN = ("sine-3d", "wall-raster", "oblique-bump", "ceiling", "corner")
ALL_BUILTIN = BUILTIN + FLIGHT_BUILTIN + SPACE_BUILTIN


def builtin_text(name: str) -> str:
    """The TOML text of a built-in scenario."""
    if name not in ALL_BUILTIN:
        raise ConfigError(f"unknown scenario '{name}' (built-ins: {', '.join(ALL_BUILTIN)}; or give a .toml file)")
    return resources.files("wallslide.scenarios").joinpath(f"{name}.toml").read_text(encoding="utf-8")


def load(name_or_path: str | Path, **overrides: Any) -> Scenario:
    """A built-in scenario by name, or a TOML file by path (``overrides`` as in :func:`loads`)."""
    text, source = read_source(name_or_path)
    base_dir = None if str(name_or_path) in ALL_BUILTIN else Path(name_or_path).resolve().parent
    return loads(text, source=source, base_dir=base_dir, **overrides)


MAX_FILE_BYTES = 2**20  #: a scenario or gains file is at most 1 MiB (the built-ins are about 3 KiB)


def read_source(name_or_path: str | Path) -> tuple[str, str]:
    """``(text, source)`` of a built-in scenario name or a file path: a regular file of at most
    MAX_FILE_BYTES (not a device, FIFO or socket, which could block or never end)."""
    if str(name_or_path) in ALL_BUILTIN:
        return builtin_text(str(name_or_path)), str(name_or_path)
    path = Path(name_or_path)
    mode = _stat_mode(path, "")
    if stat.S_ISDIR(mode):
        raise ConfigError(f"'{shown_name(name_or_path)}' is a directory, not a scenario file")
    if not stat.S_ISREG(mode):  # a device, a FIFO: not even opened
        raise ConfigError(f"'{shown_name(name_or_path)}' is not a regular file ({_file_kind(mode)})")
    try:  # non-blocking: had it become a FIFO meanwhile, opening it must not wait for a writer
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as err:
        raise ConfigError(f"cannot read '{shown_name(name_or_path)}': {err.strerror}") from None
    with os.fdopen(fd, "rb") as fh:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ConfigError(f"'{shown_name(name_or_path)}' is not a regular file ({_file_kind(info.st_mode)})")
        if info.st_size > MAX_FILE_BYTES:
            raise ConfigError(f"'{shown_name(name_or_path)}' is {info.st_size} bytes; a scenario or gains file may "
                              f"be at most {MAX_FILE_BYTES} (1 MiB)")
        try:
            data = fh.read(MAX_FILE_BYTES + 1)
        except OSError as err:
            raise ConfigError(f"cannot read '{shown_name(name_or_path)}': {err.strerror}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError(f"'{shown_name(name_or_path)}' is more than {MAX_FILE_BYTES} bytes (it grew while read); a "
                          "scenario or gains file may be at most 1 MiB")
    try:
        return data.decode("utf-8"), str(path)
    except UnicodeDecodeError as err:
        raise ConfigError(f"cannot read '{shown_name(name_or_path)}': {err}") from None


def _stat_mode(path: Path, what: str) -> int:
    """``os.stat(path).st_mode``, following symbolic links, or one line saying why there is no such file:
    missing, a symbolic-link loop, a name too long for the file system, no permission."""
    import errno

    where = f"{what}'{shown_name(path)}'"
    try:
        return os.stat(path).st_mode
    except OSError as err:
        if err.errno in (errno.ENOENT, errno.ENOTDIR):
            if os.path.islink(path):
                raise ConfigError(f"{where}: a symbolic link to a file that does not exist "
                                  f"('{shown_name(os.readlink(path))}')") from None
            raise ConfigError(f"no such scenario or file: {where} (built-ins: {', '.join(ALL_BUILTIN)})") from None
        if err.errno == errno.ELOOP:
            raise ConfigError(f"{where}: a loop of symbolic links (it never reaches a file)") from None
        if err.errno == errno.ENAMETOOLONG:
            raise ConfigError(f"{where}: file name too long for the file system (at most 255 bytes a name, "
                              "4096 a path)") from None
        raise ConfigError(f"cannot read {where}: {err.strerror}") from None


def _file_kind(mode: int) -> str:
    for test, kind in ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "not a regular file"


def load_gains(name_or_path: str | Path) -> Any:
    """A gain preset of the paper's controllers by name, or the gains of a TOML file: a scenario
    file, or one with just ``[gains]`` (and optionally ``[projection]``, which is checked too)."""
    from .gains import DEFAULT_PRESET, PRESETS, Gains

    if str(name_or_path) in PRESETS:
        return PRESETS[str(name_or_path)][0]
    path = Path(name_or_path)
    try:
        is_file = not stat.S_ISDIR(_stat_mode(path, ""))
    except ConfigError as err:
        if os.path.lexists(path):  # there is something, e.g. a loop of symbolic links: say what
            raise ConfigError(f"--gains: {err}") from None
        is_file = False
    if not is_file:
        raise ConfigError(f"--gains = '{shown_name(name_or_path)}': neither a preset ({', '.join(PRESETS)}) nor a file")
    try:
        text, source = read_source(path)
    except ConfigError as err:
        raise ConfigError(f"--gains: {err}") from None
    doc = _parse_toml(text, source)
    if "scenario" in doc:
        return loads(text, source=source, base_dir=path.resolve().parent).controller.gains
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
    preset = doc["gains"].get("preset", DEFAULT_PRESET)
    if preset not in PRESETS:
        raise ConfigError(f"gains.preset = {_show(preset)}: must be one of {', '.join(PRESETS)}")
    base, base_proj = PRESETS[preset]
    proj = doc.get("projection", {})
    proj_args: dict[str, Any] = {k: float(proj.get(k, getattr(base_proj, k))) for k in PROJECTION_KEYS[:3]}
    proj_args["n"] = proj.get("n", base_proj.n)
    _build("projection", Projection, **proj_args)
    return _build("gains", Gains, **{k: float(doc["gains"].get(k, getattr(base, k))) for k in gain_fields(Gains)})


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
    if isinstance(v, Enum):
        return _toml_value(v.value)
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


def _law_table(law: FrictionLaw) -> dict[str, Any]:
    return {"law": law_spec(law), **law.parameters()}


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
        t = {"type": "piecewise", "y0": traj.y0, **({"blend": traj.blend} if traj.blend else {}),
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
    initial.update(zip(type(ctl).estimates, ini.estimates_for(ctl)))
    e = s.engine
    model = ctl.model
    controller: dict[str, Any] = {"type": controller_spec(type(ctl)),
                                  **{k: getattr(ctl, k) for k in _option_keys(type(ctl))},
                                  **({"tilt_limits": [ctl.tilt_guard.theta_min, ctl.tilt_guard.theta_max],
                                      **{k: getattr(ctl.tilt_guard, f) for k, f in TILT_KEYS.items()}}
                                     if ctl.tilt_guard is not None else {}),
                                  "model": {**{k: getattr(model.vehicle, k) for k in VEHICLE_KEYS},
                                            "friction": {**_law_table(model.law), **sched(model.mu0)}}}
    gains: dict[str, Any] = {} if ctl.preset is None else {"preset": ctl.preset}
    gains.update({k: getattr(ctl.gains, k) for k in gain_fields(type(ctl).Gains)})
    out: dict[str, Any] = {
        "scenario": {"name": s.name, "description": s.description, "duration": s.duration},
        "vehicle": {k: getattr(plant.vehicle, k) for k in VEHICLE_KEYS},
        "actuator": file_type(plant.actuator),
        "friction": {**_law_table(plant.law), **sched(plant.mu0)},
        "trajectory": t,
        "controller": controller,
        "gains": gains,
    }
    if ctl.projection is not None:
        out["projection"] = {k: getattr(ctl.projection, k) for k in PROJECTION_KEYS}
    out["initial"] = initial
    out["engine"] = {"mode": e.mode.value, "rate": e.rate, "output_interval": e.output_interval, "rtol": e.rtol,
                     "atol": e.atol, "plant_substep": e.plant_substep, "max_steps": e.max_steps,
                     "newton_max_iterations": e.newton_max_iterations, "initial_step": e.initial_step,
                     "max_step": e.max_step, "min_step": e.min_step, "max_wall_seconds": e.max_wall_seconds}
    if s.sensors.enabled:
        sn = s.sensors
        table: dict[str, Any] = {"enabled": True}
        if sn.seed is not None:
            table["seed"] = int(sn.seed)
        for i, c in enumerate(SENSOR_CHANNELS):
            table[f"{c}_noise_std"] = sn.noise_std[i]
            table[f"{c}_bias_rw"] = sn.bias_rw[i]
            table[f"{c}_delay"] = sn.delay[i]
            if sn.quantisation[i] is not None:
                table[f"{c}_quantisation"] = sn.quantisation[i]
        out["sensors"] = table
    if s.flight is not None:
        from .flightplan import plan_to_table

        out["flight"] = plan_to_table(s.flight)
    if getattr(s, "space", None) is not None:  # as given (wallslide.space validates it on loading)
        out["space"] = s.space.table
    return out


def dumps(s: Scenario, header: str = "") -> str:
    """TOML text of the full resolved configuration; ``loads(dumps(s)) == s``."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    if lines:
        lines.append("")
    for section, table in scenario_to_dict(s).items():
        lines += _toml_table(section, table, array=False)
    return "\n".join(lines)


def _toml_table(name: str, table: dict[str, Any], array: bool) -> list[str]:
    """``[name]`` (``[[name]]`` for an entry of an array of tables) with its values, then its sub-tables
    and arrays of tables at any depth, each under its full dotted name."""
    def is_tables(v: Any) -> bool:
        return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)

    lines = [f"[[{name}]]" if array else f"[{name}]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in table.items() if not isinstance(v, dict) and not is_tables(v)]
    lines.append("")
    for k, v in table.items():
        if isinstance(v, dict):
            lines += _toml_table(f"{name}.{k}", v, array=False)
        elif is_tables(v):
            for item in v:
                lines += _toml_table(f"{name}.{k}", item, array=True)
    return lines


def with_overrides(s: Scenario, **overrides: Any) -> Scenario:
    """The scenario with the command line's overrides (see :func:`apply_overrides`), checked again."""
    return scenario_from_dict(apply_overrides(scenario_to_dict(s), **overrides), source=s.name)


