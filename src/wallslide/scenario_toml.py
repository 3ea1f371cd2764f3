"""A scenario's TOML: parsed with one-line errors, and written back as the full resolved
configuration (every value explicit) with tomli-w, so that ``loads(dumps(s)) == s`` and a run's
``config.toml`` reruns it exactly.
"""

from __future__ import annotations

import math
import tomllib
from enum import Enum
from numbers import Integral, Real
from typing import Any

import tomli_w

from .actuators import file_type
from .controllers import controller_spec, gain_fields
from .errors import ConfigError
from .friction import FrictionLaw, Mu0Schedule, law_spec
from .scenario import Scenario
from .scenario_schema import PROJECTION_KEYS, TILT_KEYS, VEHICLE_KEYS, _option_keys
from .sensors import CHANNELS as SENSOR_CHANNELS
from .trajectories import ConstantVelocityTrajectory, PiecewiseTrajectory, SineTrajectory


def _parse_toml(text: str, source: str) -> dict[str, Any]:
    """``tomllib.loads`` with one-line errors, also for nesting too deep for the parser."""
    where = f"{source}: " if source else ""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{where}malformed TOML: {err}") from None
    except RecursionError:
        raise ConfigError(f"{where}malformed TOML: arrays or inline tables nested too deeply") from None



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
        table["contact_delay"] = int(sn.contact_delay)
        out["sensors"] = table
    if s.flight is not None:
        from .flightplan import plan_to_table

        out["flight"] = plan_to_table(s.flight)
    if getattr(s, "space", None) is not None:  # as given (wallslide.spaceplan validates it on loading)
        out["space"] = s.space.table
    return out




def dumps(s: Scenario, header: str = "") -> str:
    """TOML text of the full resolved configuration; ``loads(dumps(s)) == s``. ``header`` becomes
    comment lines at the top."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    text = tomli_w.dumps(_plain(scenario_to_dict(s)))
    return "\n".join(lines) + "\n\n" + text if lines else text


def _plain(value: Any, key: str = "") -> Any:
    """``value`` in the types tomli-w writes: an enum by its value, tuples as lists, numpy scalars as
    Python numbers; a non-finite number is refused (TOML's ``inf`` and ``nan`` would not load back
    into a scenario)."""
    if isinstance(value, dict):
        return {k: _plain(v, f"{key}.{k}" if key else k) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v, key) for v in value]
    if isinstance(value, Enum):
        return _plain(value.value, key)
    if isinstance(value, (bool, str)):
        return value
    if isinstance(value, Integral):
        return int(value)
    if isinstance(value, Real):
        if not math.isfinite(value):
            raise ValueError(f"cannot write non-finite {key} = {float(value)!r} to TOML")
        return float(value)
    raise TypeError(f"cannot write {key} of type {type(value).__name__} to TOML")
