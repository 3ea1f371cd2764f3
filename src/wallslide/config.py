"""Scenario files: TOML in, validated :class:`~wallslide.scenario.Scenario` out, and back.

This module gathers the public names of the modules that do each job, so that
``from wallslide import config`` and ``config.load(...)`` keep working:

- :mod:`wallslide.scenario_schema`: the sections, their keys and kinds (the schema is written out
  in its docstring), the keys the plug-ins add;
- :mod:`wallslide.scenario_validate`: keys and types of a parsed document, foreign keys dropped
  with a warning;
- :mod:`wallslide.scenario_build`: a document into a :class:`~wallslide.scenario.Scenario`;
  :func:`loads` and :func:`load`;
- :mod:`wallslide.scenario_overrides`: the command line's overrides;
- :mod:`wallslide.scenario_toml`: parsing with one-line errors, :func:`scenario_to_dict` and
  :func:`dumps` (tomli-w);
- :mod:`wallslide.scenario_files`: the built-in scenarios, files read safely;
- :mod:`wallslide.scenario_gains`: ``--gains FILE``.

Every problem is reported as one :class:`ConfigError` naming the key and the value
(:mod:`wallslide.errors`).
"""

from __future__ import annotations

from .errors import ConfigError, ConfigWarning
from .scenario_build import builtin_summary, load, loads, scenario_from_dict, with_overrides
from .scenario_files import (ALL_BUILTIN, BUILTIN, FLIGHT_BUILTIN, MAX_FILE_BYTES, SPACE_BUILTIN, builtin_text,
                             read_source)
from .scenario_gains import load_gains
from .scenario_overrides import apply_overrides
from .scenario_schema import (BASE_CONTROLLER_FIELDS, BOOLEAN, CHOICES, ENGINE_KEYS, INITIAL_KEYS, INTEGER, LIST,
                              NUMBER, NUMBER_OR_LIST, PROJECTION_KEYS, RANGE, REQUIRED, SCHEDULE_KEYS, SCHEMA,
                              SEGMENT_KEYS, SENSOR_KEYS, STRING, TABLE, TABLES, TILT_KEYS, TRAJECTORY_KEYS,
                              VEHICLE_KEYS, all_keys, plugin_keys)
from .scenario_toml import dumps, scenario_to_dict
from .scenario_validate import drop_foreign_keys, validate_document

__all__ = [
    "ALL_BUILTIN", "BASE_CONTROLLER_FIELDS", "BOOLEAN", "BUILTIN", "CHOICES", "ENGINE_KEYS", "FLIGHT_BUILTIN",
    "INITIAL_KEYS", "INTEGER", "LIST", "MAX_FILE_BYTES", "NUMBER", "NUMBER_OR_LIST", "PROJECTION_KEYS", "RANGE",
    "REQUIRED", "SCHEDULE_KEYS", "SCHEMA", "SEGMENT_KEYS", "SENSOR_KEYS", "SPACE_BUILTIN", "STRING", "TABLE", "TABLES", "TILT_KEYS",
    "TRAJECTORY_KEYS", "VEHICLE_KEYS", "ConfigError", "ConfigWarning", "all_keys", "apply_overrides",
    "builtin_summary", "builtin_text", "drop_foreign_keys", "dumps", "load", "load_gains", "loads", "plugin_keys",
    "read_source", "scenario_from_dict", "scenario_to_dict", "validate_document", "with_overrides",
]
