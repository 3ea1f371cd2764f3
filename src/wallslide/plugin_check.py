"""``wallslide check PLUGIN_SPEC``: one plug-in compiled alone, with the built-in other parts, in one screen.

The plug-in (a controller, a friction law or an actuator, named as a scenario names it:
``file.py:Class``, ``module:Class`` or a built-in name) takes its slot in a one-second run of
Simulation 1 of the paper (the built-in ``sine``: y_d = 3 + sin(2 pi t / 6) m, theta_d = 0.3 rad,
mu0 = 0.3, continuous mode, seed 1); the other parts are the built-in ones (the known-friction
controller of eqs. (5)-(6) when the plug-in is not a controller, the wall of eq. (2), the ideal
actuator). The answer says what the plug-in is, its states and parameters, whether numba compiles
it (if not: the file, line and numba's reason) and how the smoke run ended. Exit status 0 when it
compiles and the run completes, 1 otherwise; 2 for a spec that names no plug-in.
"""

from __future__ import annotations

import json
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .plugins import PluginError, one_line, resolve

#: the smoke run: Simulation 1 (the built-in ``sine``'s trajectory, wall and vehicle) for 1 s
SMOKE_SECONDS = 1.0


@dataclass(frozen=True)
class Kind:
    name: str  #: "controller", "friction law", "actuator"
    base: type
    builtins: dict[str, str]
    group: str


def _kinds() -> list[Kind]:
    from .actuators import BUILTIN_ACTUATORS, ENTRY_POINT_GROUP as ACTUATORS, Actuator
    from .controllers import BUILTIN_CONTROLLERS, ENTRY_POINT_GROUP as CONTROLLERS, Controller
    from .friction import BUILTIN_LAWS, ENTRY_POINT_GROUP as LAWS, FrictionLaw

    return [Kind("controller", Controller, BUILTIN_CONTROLLERS, CONTROLLERS),
            Kind("friction law", FrictionLaw, BUILTIN_LAWS, LAWS),
            Kind("actuator", Actuator, BUILTIN_ACTUATORS, ACTUATORS)]


def identify(spec: str) -> tuple[Kind, type, str, Path | None]:
    """(kind, class, canonical spec, source file) of ``spec``; :class:`PluginError` (one line) if it
    names no controller, friction law or actuator."""
    kinds = _kinds()
    if not isinstance(spec, str) or not spec.strip():
        raise PluginError("a plug-in spec is 'file.py:Class', 'module:Class' or a built-in name, got nothing")
    spec = spec.strip()
    if ":" not in spec:
        for kind in kinds:
            if spec in kind.builtins:
                res = resolve(spec, kind.name, kind.builtins, kind.group)
                return kind, res.cls, res.spec, res.source
        known = sorted(n for k in kinds for n in k.builtins)
        raise PluginError(f"'{spec}': not a plug-in spec ('file.py:Class' or 'module:Class') nor a built-in part "
                          f"({', '.join(known)})")
    res = resolve(spec, "plug-in", {}, "wallslide.plugins", Path.cwd())
    for kind in kinds:
        if isinstance(res.cls, type) and issubclass(res.cls, kind.base):
            return kind, res.cls, res.spec, res.source
    raise PluginError(f"'{spec}': {getattr(res.cls, '__name__', res.cls)!s} is not a controller, friction law or "
                      "actuator (a subclass of wallslide.Controller, wallslide.FrictionLaw or wallslide.Actuator)")


def _scenario_text(kind: Kind, spec: str) -> str:
    """The smoke run's scenario: the built-in ``sine`` for :data:`SMOKE_SECONDS`, the plug-in in its slot."""
    q = json.dumps(spec)  # a TOML basic string
    controller = q if kind.name == "controller" else '"known"'
    friction = f"law = {q}\n" if kind.name == "friction law" else ""
    actuator = f"[actuator]\ntype = {q}\n" if kind.name == "actuator" else ""
    return (f'[scenario]\nname = "check"\nduration = {SMOKE_SECONDS}\n\n'
            f"[friction]\n{friction}mu0 = 0.3\n\n"
            '[trajectory]\ntype = "sine"\nmean = 3.0\namplitude = 1.0\nperiod = 6.0\ntheta_d = 0.3\n\n'
            f"[controller]\ntype = {controller}\n\n{actuator}"
            '[engine]\nmode = "continuous"\n')


def _names(values: tuple[str, ...], units: tuple[str, ...]) -> str:
    if not values:
        return "none"
    return ", ".join(f"{v} [{u}]" for v, u in zip(values, units or ("1",) * len(values)))


def _parameters(kind: Kind, cls: type) -> str:
    try:
        obj = cls()
    except Exception as err:  # noqa: BLE001 - a plug-in's constructor: say why
        return f"(cannot build it with its defaults: {type(err).__name__}: {one_line(err, 200)})"
    params = obj.parameters()
    if not params:
        return "none"
    return ", ".join(f"{k} = {v:g}" if isinstance(v, (int, float)) else f"{k} = {v!r}" for k, v in params.items())


def report(spec: str) -> tuple[int, list[str]]:
    """Check ``spec``: (exit status 0/1, the lines of the answer). :class:`PluginError` for a spec that
    names no plug-in (the caller's exit 2)."""
    from . import config
    from ._jit import backend_name
    from .engine import PythonFallbackWarning, simulate
    from .engine.kernels import Parts, kernels_for

    kind, cls, canonical, source = identify(spec)
    doc = (cls.__doc__ or "").strip().splitlines()
    where = f"{cls.__qualname__} in {source}" if source else f"{cls.__module__}.{cls.__qualname__}"
    lines = [f"plug-in      {canonical}", f"kind         {kind.name} ({where})"]
    if doc and not doc[0].startswith(f"{cls.__name__}("):  # not the signature a dataclass writes for itself
        lines.append(f"what         {doc[0][:120]}")
    if kind.name == "controller":
        lines.append(f"estimates    {_names(tuple(cls.estimates), tuple(getattr(cls, 'estimate_units', ())))}"
                     + (" (through the projection (10)-(11))" if getattr(cls, "projected", False) else ""))
        lines.append(f"gains        {_parameters(kind, cls)}")
    else:
        lines.append(f"states       {_names(tuple(cls.states), tuple(getattr(cls, 'state_units', ())))}")
        lines.append(f"parameters   {_parameters(kind, cls)}")
    try:
        scenario = config.loads(_scenario_text(kind, canonical), source="wallslide check",
                                base_dir=source.parent if source else None)
    except (PluginError, config.ConfigError, ValueError, TypeError) as err:
        lines.append(f"protocol     FAILED: {one_line(err, 600)}")
        return 1, lines
    parts = Parts.of(scenario)
    lines.append(f"checked with {parts.describe()}; Simulation 1 (sine) for {SMOKE_SECONDS:g} s, continuous, seed 1")
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result = simulate(scenario)
        except (PluginError, ValueError, TypeError, ArithmeticError) as err:
            lines.append(f"smoke run    FAILED: {one_line(err, 600)}")
            return 1, lines
    seconds = time.perf_counter() - start
    fallback = [str(w.message) for w in caught if issubclass(w.category, PythonFallbackWarning)]
    compiled = kernels_for(parts).compiled and not fallback
    if compiled:
        lines.append(f"numba        compiles (this check took {seconds:.1f} s, compile or cache load included)")
    elif not fallback:  # numba missing, or NUMBA_DISABLE_JIT=1: nothing to check
        lines.append(f"numba        not in use ({backend_name()}): the plug-in ran as plain Python, its compile is "
                     "not checked")
    else:
        first, _, rest = fallback[0].partition("\n")
        lines.append(f"numba        REJECTED: {first}")
        if rest.strip():  # WALLSLIDE_NUMBA_VERBOSE=1: numba's full text
            lines.extend(rest.rstrip().splitlines())
    status = result.status
    err = abs(float(result.states[-1, 0]) - float(scenario.trajectory.reference(float(result.t[-1])).y_d))
    lines.append(f"smoke run    {status.status.value} at t = {status.time:.3f} s; |y - y_d| at the end {err:.4f} m"
                 if not status.ok else
                 f"smoke run    completed {SMOKE_SECONDS:g} s; |y - y_d| at the end {err:.4f} m")
    ok = compiled and status.ok
    why = [] if compiled else ["numba rejects it" if fallback else "not compiled"]
    why += [] if status.ok else [f"the run stopped: {status.status.value}"]
    lines.append("result       OK" if ok else f"result       FAILED ({'; '.join(why)})")
    return (0 if ok else 1), lines
