"""Kernels specialised on a scenario's parts: the controller's law, the two friction laws and the actuator.

The engine's loops (:mod:`.continuous`, :mod:`.digital`) are generic: they call the parts through
a :class:`~.closed_loop.System` of functions, so numba compiles one kernel per combination of
parts, with every call inlined as if the law were written into the engine. Which parts run is
decided once, here, by that compile-time specialisation.

numba caches a compiled kernel on disk only if it is a module-level function of a real file
(closures and kernels taking functions as arguments are recompiled in every process). So for each
combination this module writes a small Python module, named by a digest of the package's sources
that the kernels reach by import (:func:`~wallslide._jit.reached_sources_digest`), the parts' names
and their source files, into the kernel cache directory (``$WALLSLIDE_KERNEL_DIR``,
default ``~/.cache/wallslide/kernels``), imports it and calls its kernels; numba caches them beside
it. An edit to a module the kernels import, or to a plug-in's file, gives a new digest and so new
kernels; an edit of the command line, the reports or the plots recompiles nothing.

A law that numba cannot compile runs as plain Python through the same generic code (a
:class:`PythonFallbackWarning` says so, once per law, naming the plug-in's file, line and numba's
reason; the decision is kept in the kernel directory until a plug-in's file changes: see
:mod:`.notices`); with numba missing or disabled everything runs as plain Python.
"""

from __future__ import annotations

import functools
import hashlib
import math
import importlib.util
import os
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

try:
    import fcntl
except ImportError:  # pragma: no cover - not on POSIX: no lock, each process compiles
    fcntl = None  # type: ignore[assignment]

from .._version import __version__
from .._jit import (HAVE_NUMBA, NUMBA_IMPORT_ERROR, as_jitable, compile_kernel, jitable, reached_sources_digest,
                    threads)
from ..actuators import BUILTIN_ACTUATORS, Actuator, Ideal
from ..controllers import Controller, controller_spec
from .closed_loop import System
from ..layout import FREE_STATES, N_PLANT
from ..friction import BUILTIN_LAWS, FrictionLaw
from ..plugins import resolve, spec_of
from .notices import Rejection, rejection as read_rejection, remember, remembered, watch
from .stop import new_flag, run_supervised

#: u1, u2, divisor, v_rel, normal force, friction force, mu, f1, f2, rotor_saturated (closed_loop.output_channels)
N_CHANNELS = 10


class PythonFallbackWarning(UserWarning):
    """A plug-in's law could not be compiled with numba and runs as plain Python (slower)."""


@dataclass(frozen=True)
class Parts:
    """What a kernel is specialised on: the controller class, the two friction-law classes, whether
    the controller's torque goes through the tilt saturation (:mod:`wallslide.controllers.tilt_guard`),
    and the actuator class."""

    controller: type[Controller]
    plant_law: type[FrictionLaw]
    model_law: type[FrictionLaw]
    tilt_guard: bool = False
    actuator: type[Actuator] = Ideal
    #: a flight's free-flight controller class (None: a slide); a flight's state vector carries x and v_x after
    #: the actuator's states (:mod:`.hybrid`)
    flight_controller: type | None = None
    #: a run in space (:mod:`.spatial`): "" for the plane, "ideal" or "quadx" (the 3D vehicle's actuator)
    spatial: str = ""

    @classmethod
    def of(cls, scenario: Any) -> "Parts":
        plan = getattr(scenario, "flight", None)
        return cls(type(scenario.controller), type(scenario.plant.law), type(scenario.controller.model.law),
                   scenario.controller.tilt_guard is not None, type(scenario.plant.actuator),
                   None if plan is None else type(plan.controller))

    @property
    def flight(self) -> bool:
        """Whether these are a flight's kernels."""
        return self.flight_controller is not None

    @property
    def n_free(self) -> int:
        """States a flight adds to the plant's (x, v_x), 0 for a slide."""
        return len(FREE_STATES) if self.flight else 0

    def actuator_code(self) -> str:
        """``actuate``, ``actuator_flow`` and ``rotor_forces`` for the actuator, written out state by state.

        For a pass-through actuator (the paper's ideal vehicle) ``actuate`` returns the command as it
        is and there is no flow: the kernels are those of eq. (1) without an actuator."""
        n_fric = len(self.plant_law.states)
        n_act = len(self.actuator.states)
        idx = [N_PLANT + n_fric + k for k in range(n_act)]
        states = "(" + "".join(f"z[{i}], " for i in idx) + ")"
        if self.actuator.passthrough:
            lines = ["@jitable", "def actuate(z, u1, u2, params):", "    return u1, u2, ()", ""]
        else:
            lines = ["@jitable", "def actuate(z, u1, u2, params):",
                     f"    return actuator_apply(u1, u2, {states}, params.actuator)", ""]
        lines += ["", "@jitable", "def actuator_flow(rates, dz):"]
        lines += [f"    dz[{i}] = rates[{k}]" for k, i in enumerate(idx)]
        lines += ["    return None", "", "", "@jitable", "def rotor_forces(z, u1, u2, params):",
                  f"    return actuator_forces(u1, u2, {states}, params.actuator)", ""]
        return "\n".join(lines)

    def estimate_code(self) -> str:
        """``estimates_of``, ``estimate_flow`` and ``estimate_step`` for this controller, and
        ``plant_friction``, ``loop_friction``, ``friction_flow`` for the wall's law, written out state by
        state (see :mod:`.closed_loop`); in space, :func:`.spatial.spatial_code`."""
        if self.spatial:
            from .spatial import spatial_code

            return spatial_code(len(self.controller.estimates), self.controller.projected, self.spatial == "quadx")
        n = len(self.controller.estimates)
        n_fric = len(self.plant_law.states)
        n_act = len(self.actuator.states)
        rate, update = ("projected_rate", "projected_update") if self.controller.projected else (
            "plain_rate", "plain_update")
        n_plant = N_PLANT + n_fric + n_act + self.n_free
        idx = [n_plant + k for k in range(n)]
        lines = ["@jitable", "def estimates_of(z):", "    return (" + "".join(f"z[{i}], " for i in idx) + ")", "",
                 "", "@jitable", "def resting_rates():", "    return (" + "0.0, " * n + ")", "",
                 "", "@jitable", "def estimate_flow(rates, estimates, projection, dz):"]
        lines += [f"    dz[{i}] = _cl.{rate}(rates[{k}], estimates[{k}], projection)" for k, i in enumerate(idx)]
        lines += ["    return None", "", "", "@jitable", "def estimate_step(z, rates, dt, projection):"]
        lines += [f"    z[{i}] = _cl.{update}(z[{i}], rates[{k}], dt, projection)" for k, i in enumerate(idx)]
        lines += ["    return None", "", "", "@jitable", "def n_plant():", f"    return {n_plant}", "", "",
                  "@jitable", "def n_states():", f"    return {n_plant + n}", "", "",
                  "@jitable", "def n_friction():", f"    return {n_fric}", "", "",
                  f"tilt = _cl.{'tilt_guarded' if self.tilt_guard else 'unguarded'}", ""]
        v_rel = "_cl.relative_velocity(z[1], z[3], params.vehicle.r)"
        if not n_fric:  # a static law: f alone, shared with the model's when they are the same
            lines += ["@jitable", "def plant_friction(z, params):", f"    return plant_shape({v_rel}, params.friction), ()",
                      "", "", "@jitable", "def loop_friction(z, f_model, params):",
                      "    if params.same_friction:", "        return f_model, ()",
                      f"    return plant_shape({v_rel}, params.friction), ()", "", "",
                      "@jitable", "def friction_flow(rates, dz):", "    return None", ""]
        else:
            states = "(" + "".join(f"z[{N_PLANT + k}], " for k in range(n_fric)) + ")"
            lines += ["@jitable", "def plant_friction(z, params):",
                      f"    return plant_dynamic({v_rel}, {states}, params.friction)", "", "",
                      "@jitable", "def loop_friction(z, f_model, params):", "    return plant_friction(z, params)", "", "",
                      "@jitable", "def friction_flow(rates, dz):"]
            lines += [f"    dz[{N_PLANT + k}] = rates[{k}]" for k in range(n_fric)]
            lines += ["    return None", ""]
        return "\n".join(lines) + "\n\n" + self.actuator_code()

    def specs(self) -> tuple[str, str, str, str]:
        """The names that find the four classes again from anywhere."""
        return (controller_spec(self.controller), spec_of(self.plant_law, BUILTIN_LAWS),
                spec_of(self.model_law, BUILTIN_LAWS), spec_of(self.actuator, BUILTIN_ACTUATORS))

    def flight_spec(self) -> str:
        """The name that finds the free-flight controller's class again ("" for a slide)."""
        from ..controllers.free_flight import BUILTIN_FLIGHT_CONTROLLERS

        return "" if self.flight_controller is None else spec_of(self.flight_controller, BUILTIN_FLIGHT_CONTROLLERS)

    def describe(self) -> str:
        c, p, m, a = self.specs()
        if self.spatial:
            return f"space ({self.spatial} quad-X): wall law (W1)-(W8), wall {p}, model {m}"
        flight = f"flight (free flight {self.flight_spec()}): " if self.flight else ""
        return (f"{flight}controller {c}{' with tilt saturation' if self.tilt_guard else ''}, "
                f"wall {p}, model {m}, actuator {a}")


@dataclass(frozen=True)
class Kernels:
    """The kernels of one combination of parts.

    ``run_continuous(batch, start, stop, t_out, t_final, settings, z_out, events, stats)`` and
    ``run_digital(batch, start, stop, settings, sensors, z_out, m_out, events, stats, sums)`` simulate runs
    ``start`` to ``stop - 1`` of a batch (digital mode's ``sensors``, a
    :class:`~wallslide.sensors.SensorArrays` whose noise is (N, 0, 4) when they are off, and what they
    read into ``m_out``; the per-sample sums of :func:`~.digital.sample_run` into ``sums``); ``channels(batch, start, stop, t, states, measured, out)`` derives the
    channels of their output samples ((N, T, N_CHANNELS); ``measured`` (N, T, 4) with sensors, else
    (N, 0, 4)). They release the GIL: :func:`run_in_threads` runs
    chunks of a batch in parallel threads.
    ``rhs(batch, i, t, z, row, mu0_plant, mu0_model) -> dz`` (the closed loop of run i),
    ``hold_sample(batch, i, z, u1, u2, k, settings) -> n_substeps`` (digital mode's plant over sample
    period k of run i with u1, u2 held; z's plant states updated in place),
    ``control_sample(batch, i, z, k, settings, out)`` (digital mode's controller at sample k of run i:
    ``out[:3] = (u1, u2, divisor)``, then z's estimates updated over the period).
    """

    run_continuous: Callable[..., None]
    run_digital: Callable[..., None]
    channels: Callable[..., None]
    rhs: Callable[..., Any]
    hold_sample: Callable[..., Any]
    compiled: bool
    parts: Parts
    control_sample: Callable[..., None]
    #: ``run_flight(batch, start, stop, plan, phases, flight_gains, sv, settings, sensors, z_out, m_out, events, stats,
    #: sums, log, info, channels, modes)`` (``modes`` (N, >= contact_delay + 1): the contact switch's history): flights of runs ``start`` to ``stop - 1`` in digital mode (:func:`.digital.sample_run`
    #: with a :class:`.hybrid.Flight`; kernels of ``Parts(..., flight=True)``)
    run_flight: Callable[..., None] | None = None
    #: ``run_flight_continuous(batch, start, stop, plan, phases, flight_gains, sv, t_out, t_final, settings, z_out,
    #: events, stats, log, info, channels)``: flights in continuous mode (:func:`.continuous.integrate_run`)
    run_flight_continuous: Callable[..., None] | None = None
    #: ``flight_hold_sample(batch, i, plan, phases, flight_gains, sv, log, info, z, u1, u2, k, settings)`` and
    #: ``flight_control_sample(batch, i, plan, phases, flight_gains, sv, log, info, z, k, settings, out)``: one sample
    #: period of a flight's plant, one sample of its supervisor and controller, from outside the engine
    #: (:func:`.digital.hold_sample`, :func:`.digital.control_sample`; ``out[:6]`` = u1, u2, divisor, x_d, y_d,
    #: theta_ref)
    flight_hold_sample: Callable[..., Any] | None = None
    flight_control_sample: Callable[..., None] | None = None
    #: ``run_space(batch, start, stop, plan, surf, along, sv, settings, sensors, z_out, m_out, events, stats, sums,
    #: log, info, channels)`` and ``run_space_continuous(batch, start, stop, plan, surf, along, sv, t_out, t_final,
    #: settings, z_out, events, stats, log, info, channels)``: runs in space (:mod:`.spatial`; ``Parts.spatial``)
    run_space: Callable[..., None] | None = None
    run_space_continuous: Callable[..., None] | None = None
    #: ``space_start(batch, i, plan, surf, along, sv, log, info, channels, z)``,
    #: ``space_hold_sample(..., channels, z, u1, u2, k, settings)`` (u2 the body moment, a 3-tuple) and
    #: ``space_control_sample(..., channels, z, k, settings, out)`` (``out[:8]`` = u1, mx, my, mz, divisor, a_d,
    #: b_d, press): a run in space started, one sample period of its plant, one sample of its supervisor and wall
    #: law, from outside the engine (the Gymnasium environment: :mod:`wallslide.interop.gym3d`)
    space_start: Callable[..., None] | None = None
    space_hold_sample: Callable[..., Any] | None = None
    space_control_sample: Callable[..., None] | None = None


# --- the kernels, written once: a generated module, an exec'd namespace, or plain Python ----------------
MODULE_HEADER = '''"""wallslide {version} kernels for {describe}.

Generated by wallslide.engine.kernels; do not edit (any change of a module it reaches or of a plug-in's
file gives a new module).
"""
from wallslide._jit import as_jitable, compile_kernel, jitable
from wallslide.engine.kernels import load_part

_controller = load_part({controller!r}, "controller")
_plant = load_part({plant!r}, "friction law")
_model = load_part({model!r}, "friction law")
_actuator = load_part({actuator!r}, "actuator")
_flight = load_part({flight!r}, "flight controller") if {flight!r} else None
CACHE = True
'''

#: each kernel's System: the generated module defines one function (or value) per field, of the field's name
SYSTEM = "_cl.System(" + ", ".join(System._fields) + ")"

KERNELS = '''
import numpy as _np
from wallslide.engine import closed_loop as _cl
from wallslide.engine import continuous as _continuous
from wallslide.engine import digital as _digital
from wallslide.engine import hybrid as _hybrid
from wallslide.engine import loop_rates as _rates
from wallslide._jit import borrowed_view as _view
from wallslide.layout import N_FLIGHT_CHANNELS as _N_CHANNELS

law = as_jitable(_controller.law)
plant_shape = as_jitable(_plant.shape)
plant_dynamic = as_jitable(_plant.friction) if _plant.states else None
model_shape = as_jitable(_model.shape)
actuator_apply = as_jitable(_actuator.actuate)
actuator_forces = as_jitable(_actuator.rotor_forces)
flight_law = as_jitable(_flight.law) if _flight is not None else None


{estimate_code}


@compile_kernel(cache=CACHE)
def run_continuous(batch, start, stop, t_out, t_final, settings, z_out, events, stats):
    for i in range(start, stop):
        system = {system}
        _cl.with_run(_continuous.integrate_run, system, batch, i, batch.z0[i], t_out, t_final, settings, z_out[i],
                     events[i], stats[i], None)


@compile_kernel(cache=CACHE)
def run_digital(batch, start, stop, settings, sensors, z_out, m_out, events, stats, sums):
    for i in range(start, stop):
        system = {system}
        _cl.with_run(_digital.sample_run, system, batch, i, batch.z0[i], settings, sensors.noise[i], sensors.delay[i],
                     sensors.step[i], z_out[i], m_out[i], events[i], stats[i], sums[i], None)


@compile_kernel(cache=CACHE)
def channels(batch, start, stop, t, states, measured, out):
    for i in range(start, stop):
        system = {system}
        _cl.with_run(_cl.run_channels, system, batch, i, t, states[i], measured[i], out[i])


@compile_kernel(cache=CACHE)
def rhs(batch, i, t, z, row, mu0p, mu0c):
    system = {system}
    return _cl.with_run(_rates.rhs, system, batch, i, t, z, row, mu0p, mu0c)


@compile_kernel(cache=CACHE)
def run_flight(batch, start, stop, plan, phases, flight_gains, sv, settings, sensors, z_out, m_out, events, stats, sums, log, info,
               channels, modes):
    for i in range(start, stop):
        system = {system}
        flight = _hybrid.Flight(plan[i], _view(phases[i]), _view(batch.traj[i]), flight_gains[i], sv[i], _view(log[i]),
                                _view(info[i]), _view(channels[i]), sensors.contact_delay[i], _view(modes[i]))
        _cl.with_run(_digital.sample_run, system, batch, i, batch.z0[i], settings, sensors.noise[i], sensors.delay[i],
                     sensors.step[i], z_out[i], m_out[i], events[i], stats[i], sums[i], flight)


@compile_kernel(cache=CACHE)
def run_flight_continuous(batch, start, stop, plan, phases, flight_gains, sv, t_out, t_final, settings, z_out, events, stats, log,
                          info, channels):
    modes = _np.zeros((stop, 1))  # no contact switch in continuous mode (named: it outlives the views of its rows)
    for i in range(start, stop):
        system = {system}
        flight = _hybrid.Flight(plan[i], _view(phases[i]), _view(batch.traj[i]), flight_gains[i], sv[i], _view(log[i]),
                                _view(info[i]), _view(channels[i]), 0, _view(modes[i]))
        _cl.with_run(_continuous.integrate_run, system, batch, i, batch.z0[i], t_out, t_final, settings, z_out[i],
                     events[i], stats[i], flight)


@compile_kernel(cache=CACHE)
def hold_sample(batch, i, z, u1, u2, k, settings):
    system = {system}
    return _cl.with_run(_digital.hold_sample, system, batch, i, z, u1, u2, k, settings, None)


@compile_kernel(cache=CACHE)
def control_sample(batch, i, z, k, settings, out):
    system = {system}
    _cl.with_run(_digital.control_sample, system, batch, i, z, k, settings, out, None)


@compile_kernel(cache=CACHE)
def flight_hold_sample(batch, i, plan, phases, flight_gains, sv, log, info, z, u1, u2, k, settings):
    system = {system}
    flight = _hybrid.Flight(plan[i], phases[i], batch.traj[i], flight_gains[i], sv[i], log[i], info[i],
                            _np.empty((1, _N_CHANNELS)), 0, _np.zeros(1))
    return _cl.with_run(_digital.hold_sample, system, batch, i, z, u1, u2, k, settings, flight)


@compile_kernel(cache=CACHE)
def flight_control_sample(batch, i, plan, phases, flight_gains, sv, log, info, z, k, settings, out):
    system = {system}
    flight = _hybrid.Flight(plan[i], phases[i], batch.traj[i], flight_gains[i], sv[i], log[i], info[i],
                            _np.empty((1, _N_CHANNELS)), 0, _np.zeros(1))
    _cl.with_run(_digital.control_sample, system, batch, i, z, k, settings, out, flight)
'''


def _kernels_from(namespace: dict[str, Any], parts: Parts, compiled: bool) -> Kernels:
    return Kernels(namespace["run_continuous"], namespace["run_digital"], namespace["channels"], namespace["rhs"],
                   namespace["hold_sample"], compiled, parts, namespace["control_sample"], namespace["run_flight"],
                   namespace["run_flight_continuous"], namespace["flight_hold_sample"],
                   namespace["flight_control_sample"], namespace.get("run_space"), namespace.get("run_space_continuous"),
                   namespace.get("space_start"), namespace.get("space_hold_sample"),
                   namespace.get("space_control_sample"))


def kernel_namespace(parts: Parts, compiled: bool, title: str = "wallslide kernels") -> tuple[dict[str, Any], str]:
    """The kernels' module of ``parts`` executed in a namespace of its own, and its source: compiled but not
    cached, or (``compiled`` False) plain Python, as the firmware's translator reads it too."""
    identity = lambda f=None, **_: f if f is not None else (lambda g: g)  # noqa: E731
    namespace: dict[str, Any] = {
        "_controller": parts.controller, "_plant": parts.plant_law, "_model": parts.model_law,
        "_actuator": parts.actuator, "_flight": parts.flight_controller, "CACHE": False,
        "as_jitable": as_jitable if compiled else (lambda f: f), "jitable": jitable if compiled else (lambda f: f),
        "compile_kernel": compile_kernel if compiled else identity,
    }
    source = kernel_source(parts)
    exec(compile(source, f"<{title} for {parts.describe()}>", "exec"), namespace)
    return namespace, source


def kernel_source(parts: Parts) -> str:
    """The kernels' source for ``parts``: :data:`KERNELS`, and a run in space's (:data:`.spatial.SPATIAL_KERNELS`)."""
    source = KERNELS.format(estimate_code=parts.estimate_code(), system=SYSTEM)
    if parts.spatial:
        from .spatial import SPATIAL_KERNELS

        source += SPATIAL_KERNELS.format(system=SYSTEM)
    return source


def _exec_kernels(parts: Parts, compiled: bool) -> Kernels:
    """The kernels in a namespace of their own: compiled but not cached (parts a generated module cannot
    import, e.g. classes defined in ``__main__``), or plain Python."""
    return _kernels_from(kernel_namespace(parts, compiled)[0], parts, compiled)


def python_kernels(parts: Parts) -> Kernels:
    """The same kernels as plain Python (numba missing or disabled, or a law it cannot compile)."""
    return _exec_kernels(parts, compiled=False)


def load_part(spec: str, kind: str) -> type:
    """The class a generated module names (built-in name, ``module:Class`` or ``file.py:Class``)."""
    from ..actuators import ENTRY_POINT_GROUP as ACTUATORS
    from ..controllers import BUILTIN_CONTROLLERS, ENTRY_POINT_GROUP as CONTROLLERS
    from ..friction import BUILTIN_LAWS, ENTRY_POINT_GROUP as LAWS

    if kind == "controller":
        return resolve(spec, kind, BUILTIN_CONTROLLERS, CONTROLLERS).cls
    if kind == "actuator":
        return resolve(spec, kind, BUILTIN_ACTUATORS, ACTUATORS).cls
    if kind == "flight controller":
        from ..controllers.free_flight import resolve_flight_controller

        return resolve_flight_controller(spec)
    return resolve(spec, kind, BUILTIN_LAWS, LAWS).cls


def kernel_dir() -> Path:
    """Where generated kernel modules (and numba's caches of them) live."""
    env = os.environ.get("WALLSLIDE_KERNEL_DIR")
    if env:
        return Path(env)
    return Path.home() / ".cache" / "wallslide" / "kernels"


def _importable(cls: type, spec: str) -> bool:
    """Whether a generated module can find ``cls`` again by ``spec`` (not for classes defined in
    ``__main__`` or inside a function)."""
    return "<locals>" not in cls.__qualname__ and not spec.startswith("__main__:")


def _source_digest(cls: type) -> str:
    module = sys.modules.get(cls.__module__)
    file = getattr(module, "__file__", None)
    if file is None or cls.__module__.split(".")[0] == "wallslide":
        return ""
    try:
        return hashlib.sha256(Path(file).read_bytes()).hexdigest()
    except OSError:
        return ""


def _module_source(parts: Parts) -> tuple[str, str]:
    """(module name, source) of the generated kernels of ``parts``."""
    c, p, m, a = parts.specs()
    estimate_code = parts.estimate_code()
    src = MODULE_HEADER.format(version=__version__, describe=parts.describe(), controller=c, plant=p,
                               model=m, actuator=a, flight=parts.flight_spec()) + kernel_source(parts)
    classes = (parts.controller, parts.plant_law, parts.model_law, parts.actuator) + (
        (parts.flight_controller,) if parts.flight_controller is not None else ())
    reached = reached_sources_digest(src, (__name__, *(k.__module__ for k in classes
                                                       if k.__module__.split(".")[0] == "wallslide")))
    key = "\n".join([__version__, reached, c, p, m, a, parts.flight_spec(), parts.spatial, estimate_code, sys.version,
                     *(_source_digest(k) for k in classes)])
    name = "wallslide_kernels_" + hashlib.sha256(key.encode()).hexdigest()[:20]
    return name, src


def _write_module(directory: Path, name: str, src: str) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{name}.py"
    if not path.exists() or path.read_text(encoding="utf-8") != src:
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{name}.", suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(src)
        os.replace(tmp, path)  # atomic: a concurrent process sees the old file or the new one
    return path


def _import_generated(path: Path, name: str) -> Any:
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def compiled_kernels(parts: Parts) -> Kernels:
    specs = parts.specs() + ((parts.flight_spec(),) if parts.flight else ())
    classes = (parts.controller, parts.plant_law, parts.model_law, parts.actuator) + (
        (parts.flight_controller,) if parts.flight_controller is not None else ())
    if not all(_importable(k, s) for k, s in zip(classes, specs)):
        return _exec_kernels(parts, compiled=True)
    name, src = _module_source(parts)
    try:
        path = _write_module(kernel_dir(), name, src)
    except OSError:  # an unwritable cache directory: a private temporary one
        path = _write_module(Path(tempfile.gettempdir()) / f"wallslide-kernels-{os.getuid()}", name, src)
    return _kernels_from(vars(_import_generated(path, name)), parts, True)


_FAILED: dict[Parts, str] = {}  #: parts numba rejected in this process -> the notice's first line


@functools.lru_cache(maxsize=None)
def kernels_for(parts: Parts) -> Kernels:
    """The kernels of a combination of parts: compiled when numba is available and the laws compile
    (see :func:`fall_back`; a rejection kept in the kernel directory by an earlier process counts until
    a plug-in's file changes), else plain Python. A compile of them is announced (:func:`.notices.watch`)."""
    if not HAVE_NUMBA or parts in _FAILED:
        _numba_missing_notice()
        return python_kernels(parts)
    kept = _kept_rejection(parts)
    if kept is not None:
        _FAILED[parts] = kept.first_line(parts.describe())
        warnings.warn(kept.notice(parts.describe(), remembered=True), PythonFallbackWarning, stacklevel=3)
        return python_kernels(parts)
    ks = compiled_kernels(parts)
    watch(ks, kernel_dir())
    return ks


def _kept_name(parts: Parts) -> str | None:
    """The name under which a rejection of ``parts`` is kept across processes (the generated module's:
    it changes with any of the parts' files), or None for parts a generated module cannot import."""
    classes = (parts.controller, parts.plant_law, parts.model_law, parts.actuator)
    if not all(_importable(k, s) for k, s in zip(classes, parts.specs())):
        return None
    from numba import __version__ as numba_version

    return f"{_module_source(parts)[0]}-numba-{numba_version}"


def _kept_rejection(parts: Parts) -> Rejection | None:
    name = _kept_name(parts)
    return None if name is None else remembered(kernel_dir(), name)


def _part_files(parts: Parts) -> dict[str, str]:
    """Each plug-in's source file (absolute) -> what it is, e.g. ``controller /x/pd.py:PD``."""
    c, p, m, a = parts.specs()
    out: dict[str, str] = {}
    for cls, kind, spec in ((parts.actuator, "actuator", a), (parts.model_law, "model's friction law", m),
                            (parts.plant_law, "friction law", p), (parts.controller, "controller", c)):
        module = sys.modules.get(cls.__module__)
        file = getattr(module, "__file__", None)
        if file is not None and cls.__module__.split(".")[0] != "wallslide":
            out[str(Path(file).resolve())] = f"{kind} {spec}"
    return out


_WARM: set[Any] = set()  # kernels that have run in this process (compiled or loaded from the cache)


def run_in_threads(kernel: Callable[..., Any], n: int, *args: Any, stop: Any = None,
                   max_wall_seconds: float = math.inf, label: str = "the engine") -> None:
    """``kernel(batch, start, stop, *rest)`` over runs 0..n-1 in chunks, on up to ``wallslide._jit.threads()``
    worker threads (the kernels release the GIL) while this thread waits for them, interruptibly and
    with the wall-clock budget ``max_wall_seconds`` (s): see :mod:`.stop` (``stop`` is the call's flag,
    the one in its settings; a fresh one if None). The first time a kernel runs in a process its first
    chunk runs alone, so that it is compiled or loaded from the cache by one thread. Every run is
    computed alike whatever the chunking."""
    batch, rest = args[0], args[1:]
    workers = min(threads(), n)
    first = 0
    stages: list[list[Callable[[], None]]] = []
    if workers <= 1 or kernel not in _WARM:
        first = n if workers <= 1 else max(1, min(n, 4))
        call = functools.partial(kernel, batch, 0, first, *rest)
        stages.append([call if kernel in _WARM else functools.partial(_first_call, kernel, call)])
    if first < n:
        size = max(1, min(16, (n - first) // (4 * workers) or 1))  # several chunks per thread: balance the load
        stages.append([functools.partial(kernel, batch, a, min(n, a + size), *rest) for a in range(first, n, size)])
    overloads = getattr(kernel, "overloads", None)  # a numba dispatcher's compiled versions (none: compiling)
    run_supervised(stages, workers, new_flag() if stop is None else stop, max_wall_seconds, label,
                   (lambda: not overloads) if overloads is not None else (lambda: False))
    _WARM.add(kernel)


#: how long a process waits for another one compiling the same kernel before it compiles it too (s)
COMPILE_WAIT_SECONDS = 900.0


def _first_call(kernel: Any, call: "functools.partial[Any]") -> None:
    """``call`` (the first call of ``kernel`` in this process), the kernel compiled first under a lock
    file beside its generated module: processes that need the same new kernel at once (the workers of
    pytest-xdist or of a Dask cluster, two commands) compile it once, the others wait and load it from
    numba's cache, instead of each compiling it on the same cores. Only numba's compile is locked,
    never the run: a kernel stuck in a part's loop holds no lock."""
    module = sys.modules.get(getattr(getattr(kernel, "py_func", None), "__module__", ""), None)
    file = getattr(module, "__file__", None)
    if getattr(kernel, "overloads", None) != {} or file is None or fcntl is None:
        call()
        return
    sig = tuple(kernel.typeof_pyval(a) for a in (*call.args, *call.keywords.values()))
    lock = Path(file).with_name(f".{Path(file).stem}.{kernel.py_func.__name__}.lock")
    try:
        fh = open(lock, "a+b")
    except OSError:  # an unwritable directory: compile without the lock
        call()
        return
    with fh:
        deadline = time.monotonic() + COMPILE_WAIT_SECONDS
        while True:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError:
                if time.monotonic() > deadline:
                    break
                time.sleep(0.05)
        try:
            kernel.compile(sig)  # compiled here, or loaded from the cache another process just wrote
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
    call()


_NOTICED: list[bool] = []


def _numba_missing_notice() -> None:
    """Once per process: numba could not be imported, so everything runs as plain Python."""
    if NUMBA_IMPORT_ERROR is not None and not _NOTICED:
        _NOTICED.append(True)
        warnings.warn(f"numba cannot be imported ({NUMBA_IMPORT_ERROR}), so the simulation runs as plain Python "
                      "(much slower); `pip install numba` brings it back", PythonFallbackWarning, stacklevel=4)


def run_guarded(parts: Parts, run: Callable[[], Any]) -> Any:
    """``run()`` (the kernels of ``parts`` over a batch), with an exception raised by a part where it was
    raised (a plug-in's law that raises, also ``sys.exit``, in compiled code or in plain Python) turned into
    one :class:`~wallslide.plugins.PluginError` line naming the parts and the file and line of the raise.
    The engine's own errors, numba's compile errors and interrupts pass as they are."""
    from ..plugins import PluginError, one_line, plugin_frame
    from .stop import KernelStuck

    try:
        return run()
    except (KernelStuck, PluginError, MemoryError):
        raise
    except (Exception, SystemExit) as err:
        if HAVE_NUMBA and isinstance(err, compile_error()):
            raise
        where = plugin_frame(err)
        if where is None:
            raise
        raise PluginError(f"{parts.describe()}: a part raised {type(err).__name__}: {one_line(err)} at {where}") from None


def compile_error() -> tuple[type[Exception], ...]:
    """The exception classes numba raises when it cannot compile a kernel (for ``except`` and
    ``isinstance``): its errors, and its refusal of a construct of the bytecode (e.g. a format spec in
    an f-string), which is not one of them."""
    from numba.core.errors import NumbaError, UnsupportedBytecodeError

    return (NumbaError, UnsupportedBytecodeError)


def fall_back(parts: Parts, err: Exception) -> Kernels:
    """Record that numba cannot compile ``parts`` (in this process and, in the kernel directory, for the
    next ones until a plug-in's file changes) and return their plain-Python kernels, with one
    :class:`PythonFallbackWarning` whose first line names the plug-in's file, line and numba's reason
    (numba's full text after it with ``WALLSLIDE_NUMBA_VERBOSE=1``)."""
    rejection = read_rejection(err, _part_files(parts))
    _FAILED[parts] = rejection.first_line(parts.describe())
    name = _kept_name(parts)
    if name is not None:
        remember(kernel_dir(), name, rejection)
    kernels_for.cache_clear()
    warnings.warn(rejection.notice(parts.describe()), PythonFallbackWarning, stacklevel=3)
    return kernels_for(parts)
