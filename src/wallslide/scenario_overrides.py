"""The command line's overrides of a scenario document (``--controller``, ``--gains``, ``--mode``,
``--rate``, ``--seed``, ``--sensors``), applied before the physics is checked so that a combination
is judged as a whole."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .errors import ConfigError
from .scenario_schema import _resolve_controller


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
