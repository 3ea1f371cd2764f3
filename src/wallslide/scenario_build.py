"""Building a :class:`~wallslide.scenario.Scenario` from a scenario document: each section into its
typed part (vehicle, actuator, friction law and schedule, trajectory, controller and its model,
initial conditions, engine settings, sensors, flight plan), each failure one
:class:`~wallslide.errors.ConfigError` naming the key and the value.

:func:`loads` and :func:`load` are the whole way in: text or file, parsed
(:mod:`wallslide.scenario_toml`), checked (:mod:`wallslide.scenario_validate`), the command line's
overrides applied (:mod:`wallslide.scenario_overrides`), built.
"""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Any

from ._validate import ParameterError
from .actuators import PRESETS as ACTUATOR_PRESETS, Actuator, LaggedRotors, Rotors, resolve_actuator
from .controllers import Controller, ControllerModel
from .controllers.tilt_guard import TiltGuard
from .dynamics import Vehicle, WallContactPlant
from .errors import ConfigError
from .friction import DEFAULT_LAW, FrictionLaw, Mu0Schedule, check_law
from .projection import Projection
from .scenario import EngineSettings, InitialConditions, Mode, Scenario
from .scenario_files import ALL_BUILTIN, read_source
from .scenario_overrides import apply_overrides
from .scenario_schema import (ENGINE_KEYS, INITIAL_KEYS, INTEGER, PROJECTION_KEYS, SCHEMA, SEGMENT_KEYS, TILT_KEYS,
                              VEHICLE_KEYS, _actuator_spec, _gain_keys, _option_keys, _resolve_controller, _resolve_law,
                              _show)
from .scenario_toml import _parse_toml, scenario_to_dict
from .scenario_validate import drop_foreign_keys, validate_document
from .sensors import CHANNELS as SENSOR_CHANNELS, DATASHEET_BIAS_RW, Sensors, datasheet_noise_std
from .trajectories import ConstantVelocityTrajectory, PiecewiseTrajectory, Segment, SineTrajectory, Trajectory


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
            plan = plan_from_table(flight, base_dir)
        except ParameterError as err:
            raise ConfigError(str(err)) from None
    scenario = _build("", Scenario, name=name, description=scen.get("description", ""),
                      duration=float(scen["duration"]), plant=plant, trajectory=_trajectory(sec["trajectory"]),
                      controller=controller, initial=initial, engine=engine, sensors=sensors, flight=plan)
    if space is not None:  # the caged quadrotor in space (wallslide.space): the path's b replaces [trajectory]
        from .spaceplan import SpaceError, plan_from_table as space_plan_from_table

        try:
            space_plan, trajectory = space_plan_from_table(space, scenario)
            scenario = _build("", Scenario, **{**{f: getattr(scenario, f) for f in scenario.__dataclass_fields__},
                                               "trajectory": trajectory, "space": space_plan})
        except SpaceError as err:
            raise ConfigError(str(err)) from None
    return scenario


def _space_table(doc: dict[str, Any]) -> dict[str, Any] | None:
    """``[space]`` taken out of ``doc`` (:func:`wallslide.spaceplan.prepare_document`), one line on error."""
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
        "contact_delay": table.get("contact_delay", 0),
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



def load(name_or_path: str | Path, **overrides: Any) -> Scenario:
    """A built-in scenario by name, or a TOML file by path (``overrides`` as in :func:`loads`)."""
    text, source = read_source(name_or_path)
    base_dir = None if str(name_or_path) in ALL_BUILTIN else Path(name_or_path).resolve().parent
    return loads(text, source=source, base_dir=base_dir, **overrides)



def builtin_summary(name: str) -> str:
    """One line describing a built-in scenario."""
    s = load(name)
    return s.description.splitlines()[0] if s.description else s.name



def with_overrides(s: Scenario, **overrides: Any) -> Scenario:
    """The scenario with the command line's overrides (see :func:`apply_overrides`), checked again."""
    return scenario_from_dict(apply_overrides(scenario_to_dict(s), **overrides), source=s.name)
