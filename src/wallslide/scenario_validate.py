"""Checking a parsed scenario document against the schema (:mod:`wallslide.scenario_schema`):
keys and types, before any physics.

Every problem is one :class:`~wallslide.errors.ConfigError` naming the key and the value, with the
nearest valid key for a misspelt one. A key that belongs to another built-in part than the one the
file names (the Magic Formula's ``A`` left behind by a change to ``law = "lugre"``, the adaptive
controller's ``estimator_form`` under ``type = "known"``) is ignored with a
:class:`~wallslide.errors.ConfigWarning` naming it (:func:`drop_foreign_keys`).
"""

from __future__ import annotations

import difflib
import functools
from pathlib import Path
from typing import Any

from .controllers import resolve_controller
from .errors import ConfigError, ConfigWarning
from .friction import DEFAULT_LAW, resolve_law
from .actuators import resolve_actuator
from .scenario import MAX_SEED
from .scenario_schema import (INITIAL_KEYS, REQUIRED, SCHEMA, SEGMENT_KEYS, TRAJECTORY_KEYS, _actuator_spec,
                              _check_type, _option_keys, _show, _table, all_keys, plugin_keys)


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



def _check_table(prefix: str, table: dict[str, Any], schema: dict[str, str], keys: list[str]) -> None:
    for key, value in table.items():
        dotted = f"{prefix}.{key}"
        if key not in schema:
            raise _unknown(dotted, keys)
        _check_type(dotted, value, schema[key])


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
