"""A gains file (``--gains FILE``): the gains of a scenario file, or of a file with just
``[gains]`` (and optionally ``[projection]``), or a preset of the paper's controllers by name."""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

from ._validate import shown_name
from .controllers import gain_fields
from .errors import ConfigError
from .projection import Projection
from .scenario_build import _build, loads
from .scenario_files import _stat_mode, read_source
from .scenario_schema import PROJECTION_KEYS, SCHEMA, _show
from .scenario_toml import _parse_toml
from .scenario_validate import _unknown, validate_document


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
