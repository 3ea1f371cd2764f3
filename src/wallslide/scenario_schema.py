"""The scenario file's schema: its sections, their keys and each key's kind, with the keys the
scenario's plug-ins add (:func:`plugin_keys`), and the check of one value against its kind.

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
                  c_quantisation [none]; contact_delay [0 samples: a flight's contact switch, read by the
                  supervisor this many samples late]

Plug-ins (a controller or a friction law in a user's file) are resolved relative to the scenario
file's directory; written configurations record their absolute paths.

Every problem is reported as one :class:`ConfigError` naming the key and the value. A key that belongs
to another built-in part than the one the file names (the Magic Formula's ``A`` left behind by a change
to ``law = "lugre"``, the adaptive controller's ``estimator_form`` under ``type = "known"``) is ignored
with a :class:`ConfigWarning` naming it (:func:`drop_foreign_keys`).
"""

from __future__ import annotations

import json
import math
from dataclasses import fields
from enum import Enum
from pathlib import Path
from typing import Any

from ._validate import _is_number, shown_name
from .actuators import (DEFAULT_ACTUATOR, PRESETS as ACTUATOR_PRESETS, Actuator, LaggedRotors, Rotors, file_type,
                        resolve_actuator)
from .controllers import Controller, gain_fields, resolve_controller
from .errors import ConfigError, PluginError
from .friction import DEFAULT_LAW, FrictionLaw, resolve_law
from .scenario import Mode
from .sensors import CHANNELS as SENSOR_CHANNELS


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
SENSOR_KEYS = {"enabled": BOOLEAN, "seed": INTEGER, "contact_delay": INTEGER,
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



def _resolve_controller(spec: Any, base_dir: Path | None) -> type[Controller]:
    _check_type("controller.type", spec, STRING)
    try:
        return resolve_controller(spec, base_dir).cls
    except PluginError as err:
        raise ConfigError(f"controller.type = {_show(spec)}: {err}") from None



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
