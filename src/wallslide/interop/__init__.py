"""wallslide where users already work: python-control systems and a Gymnasium environment.

The submodules need optional dependencies and are not imported here:

- :mod:`wallslide.interop.control` (extra ``control``): the plant, any controller and the closed
  loop of a scenario as ``control.nlsys`` systems;
- :mod:`wallslide.interop.gym` (extra ``gym``): ``wallslide/WallSlide-v0``, a Gymnasium environment
  that steps the plant as digital mode does (and ``wallslide/WallApproach-v0``, the approach task);
- :mod:`wallslide.interop.gym3d` (extra ``gym``): ``wallslide/WallSlide3D-v0``, a run in space flown by its
  four rotor forces.

See ``docs/interop.md``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__: list[str] = []


def scenario_of(scenario: Any, bridge: str, flight: bool = False, space: bool = False) -> Any:
    """The :class:`~wallslide.Scenario` a bridge is built from: a Scenario as it is, a built-in name
    or a TOML file through :func:`wallslide.load_scenario` (a ``ConfigError``, a ``ValueError``,
    names an unknown scenario or a bad key).

    Both bridges model the wall slide, eq. (1), and nothing of a flight: a scenario with a
    ``[flight]`` table (``approach``, ``bump``; docs/flight.md) is refused with a ``ValueError``
    naming the key, rather than its flight being silently dropped. ``flight=True`` (the Gymnasium
    approach task): the scenario must have one, and one that starts in free flight. ``space=True`` (the 3D
    environment): the scenario must have a ``[space]`` table.
    """
    from ..config import load
    from ..scenario import Scenario

    if isinstance(scenario, (str, Path)):
        scenario = load(scenario)
    elif not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a built-in scenario name, a .toml path or a wallslide.Scenario "
                        f"(e.g. wallslide.load_scenario('sine')), got {type(scenario).__name__}")
    if space:  # the 3D environment: a run in space, nothing else
        if getattr(scenario, "space", None) is None:
            raise ValueError(f"scenario {scenario.name!r}: space: {bridge} flies a run in space, so it needs a "
                             "[space] table (e.g. the built-in wall-raster, sine-3d or oblique-bump)")
        return scenario
    if flight:
        if scenario.flight is None or scenario.flight.start != "free":
            raise ValueError(f"scenario {scenario.name!r}: flight: {bridge} starts in free flight, so it needs a "
                             "[flight] table with start = \"free\" (e.g. the built-in approach)")
        return scenario
    if scenario.flight is not None:
        raise ValueError(f"scenario {scenario.name!r}: flight: {bridge} models the wall slide only, not a [flight] "
                         "(free flight, impact, contact); remove the [flight] table or fly it with `wallslide run`")
    if getattr(scenario, "space", None) is not None:
        raise ValueError(f"scenario {scenario.name!r}: space: {bridge} models the plane only, not a run in space "
                         "([space]); fly it with `wallslide run`")
    return scenario


def reset_arguments(env: Any, seed: int | None, options: dict[str, Any] | None) -> tuple[int | None, Any]:
    """What a Gymnasium environment's ``reset`` of a scenario starts from: the seed (the given one, or on the first
    reset without one the scenario's ``initial.seed``) and ``options["initial_state"]`` (None when not given); a
    ValueError naming any other option. Marks ``env`` as seeded."""
    if seed is None and not env._seeded:
        seed = int(env.scenario.initial.seed)
    env._seeded = True
    options = dict(options or {})
    state = options.pop("initial_state", None)
    if options:
        raise ValueError(f"options: unknown key(s) {sorted(options)} (known: initial_state)")
    return seed, state

