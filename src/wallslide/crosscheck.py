"""The MuJoCo cross-check: the same scenario and controller in MuJoCo and in the wallslide engine.

Extra ``mujoco`` (``pip install "wallslide[mujoco]"``, ``mujoco >= 3.1``); see ``docs/crosscheck.md``.

Both sides sample the controller identically: digital mode at ``engine.rate`` (default 1 kHz), the
command held over each sample period (zero-order hold), the estimates updated once per sample by
the engine's own digital-mode step (:func:`wallslide.projection.projected_euler_step` for a
projected controller). On the MuJoCo side the controller is evaluated by the compiled kernel
``control_sample`` of the scenario's parts (the engine's ``closed_loop.control`` and
``estimate_step``), so any controller of the protocol runs, at the engine's speed.

The MuJoCo model (:func:`model_xml`) is planar: a sphere of radius ``r`` (the cage; a cylinder
touches a plane at 2-4 points and loses the wall) on three joints, ``slide`` along x (e1, away
from the wall), ``slide`` along z (e2, up: ``y``) and a ``hinge`` about -y (so that theta is
counter-clockwise positive in the (e1, e2) plane); the wall is the plane x = 0 with normal +x, on
the vehicle's left, touching the cage at ``-r e1`` from its centre. The thrust u1 is a motor on a
site at the centre along the body's z axis, world direction ``(-sin theta, cos theta)``; the torque
u2 a motor on the hinge. Gravity ``-g e2``. Two modes:

``model``
    A frictionless contact (``condim = 1``) holds the cage against the wall; the scenario's
    friction law is applied as an external force, ``xfrc_applied`` of the cage body: ``-mu N e2``
    at the contact point, i.e. that force at the centre and the torque ``+r mu N`` about the
    hinge, with ``mu = mu0(t) f(v_rel)``, ``v_rel = v_y - r omega``, evaluated at the start of
    every MuJoCo step and held over it. ``N`` is ``u1 sin(theta)`` by default (``normal =
    "thrust"``: the engine's definition, exact when the horizontal position is fixed, and known
    at the start of the step) or MuJoCo's contact normal force (``normal = "contact"``:
    :func:`mujoco.mj_contactForce` of the contact that the previous step left in ``mjData``).
``native``
    MuJoCo's own Coulomb contact (``condim = 3``) with friction coefficient ``mu0(t)``, and no
    applied friction force: the cone (``pyramidal`` or ``elliptic``) and the contact softness
    ``solref``, ``solimp`` are in the model file.

The run stops where the engine's digital mode would (contact lost by ``u1 sin(theta) <= 0``, the
controller's divisor, divergence: :func:`wallslide.engine.closed_loop.record_events`), and also when
the cage has left the wall (its gap to the wall beyond :data:`LEFT_WALL_GAP`), which only MuJoCo can
do. A tilt outside [0, pi/4] is recorded and the run goes on, as in the engine.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .config import ConfigError
from .engine.closed_loop import record_events
from .layout import EVENT_NAMES, N_EVENTS, N_PLANT, OMEGA, THETA, VY, Y
from .scenario import MAX_OUTPUT_SAMPLES, Mode, Scenario

__all__ = ["CrossCheck", "INSTALL_HINT", "LEFT_WALL_GAP", "MODES", "MujocoOptions", "MujocoRun", "crosscheck",
           "default_options", "digital_scenario", "format_report", "friction_wrench", "model_xml", "options_for",
           "plot_crosscheck", "require_mujoco", "run_mujoco", "write_crosscheck"]

MODES = ("model", "native")
NORMAL_SOURCES = ("thrust", "contact")
INTEGRATORS = ("RK4", "implicitfast", "implicit", "Euler")
CONES = ("pyramidal", "elliptic")
MUJOCO_MINIMUM = (3, 1)
INSTALL_HINT = "the MuJoCo cross-check needs mujoco >= 3.1: pip install \"wallslide[mujoco]\""
#: the cage has left the wall when its gap to the wall exceeds this, m (the contact's own make-and-break
#: chatter of native mode stays below 1 mm; see docs/crosscheck.md)
LEFT_WALL_GAP = 0.01
#: MuJoCo's default contact softness (solref: time constant s, damping ratio; solimp: dmin, dmax, width m,
#: midpoint, power)
MUJOCO_SOLREF = (0.02, 1.0)
MUJOCO_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)


def require_mujoco() -> Any:
    """The ``mujoco`` module; :class:`~wallslide.config.ConfigError` (one line, how to install) if it
    is missing or older than 3.1."""
    try:
        import mujoco
    except ImportError:
        raise ConfigError(INSTALL_HINT) from None
    try:
        version = tuple(int(p) for p in str(mujoco.__version__).split(".")[:2])
    except ValueError:  # pragma: no cover - a development build
        version = MUJOCO_MINIMUM
    if version < MUJOCO_MINIMUM:
        raise ConfigError(f"{INSTALL_HINT} (found mujoco {mujoco.__version__})")
    return mujoco


@dataclass(frozen=True)
class MujocoOptions:
    """How MuJoCo simulates the cross-check (see the module docstring and ``docs/crosscheck.md``).

    Attributes
    ----------
    integrator : str
        MuJoCo's integrator: ``"RK4"`` (default), ``"implicitfast"``, ``"implicit"`` or ``"Euler"``.
    substeps : int
        MuJoCo steps per controller sample: the time step is ``1 / (rate * substeps)`` s.
    cone : str
        Native mode: the friction cone, ``"pyramidal"`` or ``"elliptic"`` (MuJoCo's default is
        pyramidal; ``"elliptic"`` is the exact Coulomb cone).
    solref : tuple of float
        Contact softness: time constant (s, at least two time steps) and damping ratio.
    solimp : tuple of float
        Contact impedance: dmin, dmax (in (0, 1)), width (m), midpoint, power.
    normal : str
        Model mode: where the friction force's ``N`` comes from, ``"thrust"`` (``u1 sin(theta)``,
        default) or ``"contact"`` (MuJoCo's contact normal force).
    """

    integrator: str = "RK4"
    substeps: int = 1
    cone: str = "pyramidal"
    solref: tuple[float, float] = MUJOCO_SOLREF
    solimp: tuple[float, float, float, float, float] = MUJOCO_SOLIMP
    normal: str = "thrust"

    def __post_init__(self) -> None:
        for key, value, choices in (("integrator", self.integrator, INTEGRATORS), ("cone", self.cone, CONES),
                                    ("normal", self.normal, NORMAL_SOURCES)):
            if value not in choices:
                raise ConfigError(f"mujoco.{key} = {value!r}: must be one of {', '.join(choices)}")
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, (int, np.integer)) or not (
                1 <= self.substeps <= 1000):
            raise ConfigError(f"mujoco.substeps = {self.substeps!r}: must be an integer in [1, 1000]")
        solref = tuple(float(v) for v in self.solref)
        solimp = tuple(float(v) for v in self.solimp)
        if len(solref) != 2 or not all(math.isfinite(v) and v > 0 for v in solref):
            raise ConfigError(f"mujoco.solref = {list(self.solref)!r}: must be two numbers > 0 (time constant s, "
                              "damping ratio)")
        if len(solimp) != 5 or not (0 < solimp[0] < 1 and 0 < solimp[1] < 1 and solimp[2] > 0
                                    and 0 < solimp[3] < 1 and solimp[4] >= 1):
            raise ConfigError(f"mujoco.solimp = {list(self.solimp)!r}: must be dmin, dmax in (0, 1), width > 0 m, "
                              "midpoint in (0, 1), power >= 1")
        object.__setattr__(self, "solref", solref)
        object.__setattr__(self, "solimp", solimp)

    def timestep(self, rate: float) -> float:
        """MuJoCo's time step for a controller sampled at ``rate`` (Hz), s."""
        return 1.0 / (rate * self.substeps)

    def as_dict(self) -> dict[str, Any]:
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v)
                for f in dataclasses.fields(self)}


def default_options(mode: str) -> MujocoOptions:
    """The options ``wallslide crosscheck`` uses for ``mode``: RK4 at one step per sample, MuJoCo's
    default contact softness, and in native mode MuJoCo's default (pyramidal) cone."""
    _check_mode(mode)
    return MujocoOptions()


def _check_mode(mode: str) -> None:
    if mode not in MODES:
        raise ConfigError(f"--mode = {mode!r}: must be one of {', '.join(MODES)}")


def _num(x: float) -> str:
    return repr(float(x))


def model_xml(scenario: Scenario, mode: str = "model", options: MujocoOptions | None = None) -> str:
    """The MJCF text of the cross-check's MuJoCo model of ``scenario`` (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        Its true vehicle (m kg, J kg m^2, r m, g m/s^2) and, in native mode, ``mu0`` at t = 0 (the
        run updates the friction at the schedule's switches).
    mode : str
        ``"model"`` or ``"native"``.
    options : MujocoOptions, optional
        Integrator, time step (``engine.rate`` times ``substeps``), cone, solref, solimp.
    """
    _check_mode(mode)
    act = scenario.plant.actuator
    if not type(act).passthrough:  # the MuJoCo side applies the commanded u1, u2 to the body
        raise ConfigError(f"actuator.type = \"{type(act).name or type(act).__name__}\": the cross-check models the "
                          "ideal vehicle only (MuJoCo applies the commanded thrust and torque)")
    opt = options or default_options(mode)
    v = scenario.plant.vehicle
    h = opt.timestep(scenario.engine.rate)
    if opt.solref[0] < 2.0 * h * (1 - 1e-12):
        raise ConfigError(f"mujoco.solref = {list(opt.solref)!r}: the time constant must be at least two time "
                          f"steps ({2 * h:g} s)")
    native = mode == "native"
    condim = 3 if native else 1
    x_wall = float(scenario.flight.x_wall) if scenario.flight is not None else 0.0  # qpos[0] is the gap
    mu0 = float(scenario.plant.mu0(0.0))
    contact = (f'condim="{condim}" friction="{_num(mu0) if native else "0"} 0 0" '
               f'solref="{" ".join(map(_num, opt.solref))}" solimp="{" ".join(map(_num, opt.solimp))}"')
    what = ("MuJoCo's own Coulomb contact with friction mu0" if native else
            "a frictionless contact; the friction law is applied as xfrc_applied on the cage")
    return f"""<mujoco model="wallslide {scenario.name} ({mode} mode)">
  <!-- written by wallslide.crosscheck: {what}.
       e1 = x (away from the wall), e2 = z (up), theta about -y (counter-clockwise positive). -->
  <compiler angle="radian"/>
  <option timestep="{_num(h)}" integrator="{opt.integrator}" cone="{opt.cone}" gravity="0 0 {_num(-v.g)}"/>
  <worldbody>
    <!-- the wall: the plane x = {_num(x_wall)}, normal +x, on the vehicle's left -->
    <geom name="wall" type="plane" pos="{_num(x_wall)} 0 0" zaxis="1 0 0" size="0 0 0.1" {contact}/>
    <body name="cage" pos="{_num(x_wall + v.r)} 0 0">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 0 1"/>
      <joint name="theta" type="hinge" axis="0 -1 0"/>
      <inertial pos="0 0 0" mass="{_num(v.m)}" diaginertia="{_num(v.J)} {_num(v.J)} {_num(v.J)}"/>
      <geom name="cage" type="sphere" size="{_num(v.r)}" {contact}/>
      <site name="thrust" pos="0 0 0"/>
    </body>
  </worldbody>
  <actuator>
    <!-- u1 along the body's z axis, world direction (-sin theta, 0, cos theta); u2 about the hinge -->
    <motor name="u1" site="thrust" gear="0 0 1 0 0 0"/>
    <motor name="u2" joint="theta" gear="1"/>
  </actuator>
</mujoco>
"""


@dataclass
class MujocoRun:
    """The MuJoCo side of a cross-check, at the engine's output samples.

    Attributes
    ----------
    t : ndarray (T,)
        Sample times, s.
    states : ndarray (T, n)
        ``(y, vy, theta, omega)`` (m, m/s, rad, rad/s) then the controller's estimates, as the
        controller read them at each sample (NaN after the run stopped).
    u1, u2 : ndarray (T,)
        The command computed at each sample, N and N m.
    gap : ndarray (T,)
        Distance of the cage from the wall (negative: MuJoCo's contact penetration), m.
    contact_normal : ndarray (T,)
        MuJoCo's contact normal force (:func:`mujoco.mj_contactForce`) left in ``mjData`` by the
        step before the sample, N (0 without contact).
    contact_tangential : ndarray (T,)
        The vertical (e2) component of MuJoCo's contact force on the cage, N (native mode's friction).
    events : dict
        First time (s) of each event seen: the engine's names, and ``"left_wall"``.
    in_contact : float
        Fraction of MuJoCo steps at whose start the cage touched the wall (gap <= 0).
    steps : int
        MuJoCo steps taken.
    seconds : float
        Wall-clock time of the MuJoCo loop (model compiled), s.
    warnings : dict
        MuJoCo's warning counters that are not zero.
    """

    t: NDArray[np.float64]
    states: NDArray[np.float64]
    u1: NDArray[np.float64]
    u2: NDArray[np.float64]
    gap: NDArray[np.float64]
    contact_normal: NDArray[np.float64]
    contact_tangential: NDArray[np.float64]
    events: dict[str, float]
    in_contact: float
    steps: int
    seconds: float
    warnings: dict[str, int] = field(default_factory=dict)

    @property
    def end_time(self) -> float:
        """Time of the last sample the run reached, s."""
        ok = np.isfinite(self.states[:, 0])
        return float(self.t[ok][-1]) if ok.any() else 0.0


def friction_wrench(mu: float, normal: float, r: float) -> tuple[float, float]:
    """The wall's friction on the cage as MuJoCo's ``xfrc_applied`` of the cage body (at its centre).

    The force ``-mu N e2`` acts at the contact point ``-r e1`` from the centre: at the centre it is
    the same force plus the torque ``(-r e1) x (-mu N e2) = -r mu N e_y``, i.e. ``+r mu N`` about the
    hinge axis -y (counter-clockwise positive), eq. (1d).

    Parameters
    ----------
    mu : float
        Friction coefficient ``mu0(t) f(v_rel)``.
    normal : float
        Normal force N, N.
    r : float
        Cage radius, m.

    Returns
    -------
    (float, float)
        ``xfrc_applied[body, 2]`` (force along z = e2, N) and ``xfrc_applied[body, 4]`` (torque about
        +y, N m).
    """
    force = -mu * normal
    return force, r * force


def digital_scenario(scenario: Scenario) -> Scenario:
    """``scenario`` in digital mode at its own rate, with an output at every sample (or every few
    samples, to stay within the engine's output limit): what both sides of the cross-check run."""
    e = scenario.engine
    n_samples = int(round(scenario.duration * e.rate))
    stride = max(1, math.ceil(n_samples / MAX_OUTPUT_SAMPLES))
    try:
        return dataclasses.replace(scenario, engine=dataclasses.replace(e, mode=Mode.DIGITAL,
                                                                        output_interval=stride / e.rate))
    except ValueError as err:
        raise ConfigError(f"{scenario.name}: cannot run in digital mode: {err}") from None


def _kernels(scenario: Scenario) -> tuple[Any, Any]:
    from .engine.inputs import pack
    from .engine.kernels import Parts, kernels_for

    ks = kernels_for(Parts.of(scenario))
    return ks, pack([scenario], np.zeros((1, scenario.layout.size)), ks.compiled)


def run_mujoco(scenario: Scenario, mode: str = "model", options: MujocoOptions | None = None,
               initial_state: NDArray[np.float64] | None = None, xml: str | None = None) -> MujocoRun:
    """Run ``scenario``'s controller on MuJoCo's model of the vehicle (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        Its engine settings give the sample rate and the output samples (use
        :func:`digital_scenario` for an output at every sample).
    mode : str
        ``"model"`` or ``"native"``.
    options : MujocoOptions, optional
        Default :func:`default_options`.
    initial_state : ndarray, optional
        ``(y, vy, theta, omega, estimates...)``; default the scenario's draw (``initial.seed``). The
        cage starts touching the wall (gap 0) at rest horizontally.
    xml : str, optional
        The model text (default :func:`model_xml`).
    """
    mujoco = require_mujoco()
    _check_mode(mode)
    opt = options or default_options(mode)
    s = scenario
    rate = float(s.engine.rate)
    n_samples = int(round(s.duration * rate))
    stride = max(1, int(round(s.engine.output_interval * rate)))
    m = mujoco.MjModel.from_xml_string(xml if xml is not None else model_xml(s, mode, opt))
    d = mujoco.MjData(m)
    z = np.array(s.draw_initial_state() if initial_state is None else initial_state, dtype=float)
    if z.shape != (s.layout.size,):
        raise ValueError(f"initial_state must have {s.layout.size} entries ({', '.join(s.layout.names)})")
    d.qpos[:] = (0.0, z[Y], z[THETA])
    d.qvel[:] = (0.0, z[VY], z[OMEGA])
    mujoco.mj_forward(m, d)
    from .engine.inputs import solver_settings

    control = _Control(s, solver_settings(s))
    trace = _Trace.empty(n_samples // stride + 1, z.size)
    wall = _Wall(mujoco, m, d, s, mode, opt, opt.timestep(rate))
    events = np.full(N_EVENTS, np.nan)
    left_wall = math.nan
    start = time.perf_counter()
    for k in range(n_samples + 1):
        t = k / rate
        z[Y], z[VY], z[THETA], z[OMEGA] = d.qpos[1], d.qvel[1], d.qpos[2], d.qvel[2]
        gap = float(d.qpos[0])
        record = k % stride == 0
        if record:
            trace.record(k // stride, z, gap, wall.contact_force())
        u1, u2, u3 = control.sample(z, k)
        if record:
            trace.u1[k // stride], trace.u2[k // stride] = u1, u2
        stop = bool(record_events(t, z, u1, u3, events))
        if gap > LEFT_WALL_GAP:
            left_wall = t
            stop = True
        if stop or k == n_samples:
            break
        wall.step(t, u1, u2)
    seconds = time.perf_counter() - start
    seen = {EVENT_NAMES[i]: float(v) for i, v in enumerate(events) if not np.isnan(v)}
    if not math.isnan(left_wall):
        seen["left_wall"] = left_wall
    warn = {str(mujoco.mjtWarning(i).name): int(w.number) for i, w in enumerate(d.warning) if w.number}
    t_out = np.arange(trace.u1.size) * stride / rate
    return MujocoRun(t_out, trace.states, trace.u1, trace.u2, trace.gaps, trace.normals, trace.tangentials, seen,
                     wall.touching / max(1, wall.steps), wall.steps, seconds, warn)


@dataclass
class _Trace:
    """The output samples of a MuJoCo run, filled as the run goes (NaN where it stopped early)."""

    states: NDArray[np.float64]
    u1: NDArray[np.float64]
    u2: NDArray[np.float64]
    gaps: NDArray[np.float64]
    normals: NDArray[np.float64]
    tangentials: NDArray[np.float64]

    @classmethod
    def empty(cls, n_out: int, size: int) -> "_Trace":
        return cls(np.full((n_out, size), np.nan), *(np.full(n_out, np.nan) for _ in range(5)))

    def record(self, j: int, z: NDArray[np.float64], gap: float, force: tuple[float, float]) -> None:
        self.states[j] = z
        self.gaps[j] = gap
        self.normals[j], self.tangentials[j] = force


class _Control:
    """The scenario's controller, one sample at a time, from the engine's kernels (plain Python if
    numba cannot compile one of its parts, as the engine itself falls back)."""

    def __init__(self, s: Scenario, settings: Any) -> None:
        from .engine.kernels import compile_error, fall_back

        self.s = s
        self.settings = settings
        self.ks, self.batch = _kernels(s)
        self.out = np.zeros(3)
        self.compile_error, self.fall_back = compile_error, fall_back

    def sample(self, z: NDArray[np.float64], k: int) -> tuple[float, float, float]:
        """``(u1, u2, the third output of control_sample)`` at sample ``k`` of state ``z``."""
        try:
            self.ks.control_sample(self.batch, 0, z, k, self.settings, self.out)
        except self.compile_error() as err:  # a law numba cannot compile: the same code as plain Python
            if not self.ks.compiled:
                raise
            from .engine.inputs import pack

            self.ks = self.fall_back(self.ks.parts, err)
            self.batch = pack([self.s], np.zeros((1, self.s.layout.size)), False)
            self.ks.control_sample(self.batch, 0, z, k, self.settings, self.out)
        return float(self.out[0]), float(self.out[1]), float(self.out[2])


class _Wall:
    """MuJoCo's sub-steps of one sample period with the command held: mu0's schedule as the sub-steps
    reach its switch times (native mode: MuJoCo's own friction coefficient follows it) and, in model
    mode, the scenario's friction law applied as a wrench on the cage."""

    def __init__(self, mujoco: Any, m: Any, d: Any, s: Scenario, mode: str, opt: MujocoOptions, h: float) -> None:
        self.mujoco, self.m, self.d, self.h = mujoco, m, d, h
        self.r, self.law = s.plant.vehicle.r, s.plant.law
        self.shape = type(self.law).shape
        self.switches, self.values = list(s.plant.mu0.switch_times), list(s.plant.mu0.values)
        self.next_switch = 0
        while self.next_switch < len(self.switches) and self.switches[self.next_switch] <= 0.0:
            self.next_switch += 1
        self.mu0 = self.values[self.next_switch]
        self.xfrc = d.xfrc_applied[m.body("cage").id]
        self.friction_geoms = [m.geom("wall").id, m.geom("cage").id]
        self.model_mode = mode == "model"
        self.from_contact = opt.normal == "contact"
        self.n_sub = opt.substeps
        self.f6 = np.zeros(6)
        self.touching = 0
        self.steps = 0

    def contact_force(self) -> tuple[float, float]:
        """(normal, tangential along the wall) of the first contact, N; zeros without contact."""
        d = self.d
        if not d.ncon:
            return 0.0, 0.0
        f6 = self.f6
        self.mujoco.mj_contactForce(self.m, d, 0, f6)
        frame = d.contact.frame[0]
        return f6[0], f6[0] * frame[2] + f6[1] * frame[5] + f6[2] * frame[8]

    def step(self, t: float, u1: float, u2: float) -> None:
        """The sample period from ``t`` with the command ``(u1, u2)`` held."""
        mujoco, m, d = self.mujoco, self.m, self.d
        qpos, qvel = d.qpos, d.qvel
        d.ctrl[0] = u1
        d.ctrl[1] = u2
        for i in range(self.n_sub):
            ts = t + i * self.h
            while (self.next_switch < len(self.switches)
                   and self.switches[self.next_switch] <= ts + 1e-9 * max(1.0, ts)):
                self.next_switch += 1
                self.mu0 = self.values[self.next_switch]
                if not self.model_mode:
                    for g in self.friction_geoms:
                        m.geom_friction[g, 0] = self.mu0
            if qpos[0] <= 0.0:
                self.touching += 1
            if self.model_mode:
                if self.from_contact:
                    normal = 0.0
                    if d.ncon:
                        mujoco.mj_contactForce(m, d, 0, self.f6)
                        normal = float(self.f6[0])
                else:
                    normal = u1 * math.sin(qpos[2])
                self.xfrc[2], self.xfrc[4] = friction_wrench(
                    self.mu0 * float(self.shape(qvel[1] - self.r * qvel[2], self.law)), normal, self.r)
            mujoco.mj_step(m, d)
            self.steps += 1



#: the rows of the table of differences: (state name, unit)
def _rows(scenario: Scenario) -> list[tuple[str, str]]:
    units = {"y": "m", "vy": "m/s", "theta": "rad", "omega": "rad/s"}
    return [(name, units.get(name, "")) for name in scenario.layout.names]


@dataclass
class CrossCheck:
    """A cross-check: the engine's digital-mode run and MuJoCo's, of the same scenario and controller.

    Attributes
    ----------
    scenario : Scenario
        The digital-mode scenario both ran (:func:`digital_scenario`).
    mode : str
        ``"model"`` or ``"native"``.
    options : MujocoOptions
    xml : str
        The MuJoCo model.
    engine : SimulationResult
        The engine's run.
    mujoco : MujocoRun
        MuJoCo's run, at the same samples.
    differences : list of dict
        Per state (``quantity``): ``max_abs_difference`` (MuJoCo minus engine, its unit) over the
        samples both runs reached, and ``at_t`` (s) where it is largest.
    engine_seconds : float
        Wall-clock time of the engine's run, s.
    warnings : list of str
        The engine side's oscillation warning (:func:`wallslide.sampling.run_warnings`): its digital
        loop limit-cycles at the scenario's rate (then so, usually, does MuJoCo's, which runs the same
        controller).
    """

    scenario: Scenario
    mode: str
    options: MujocoOptions
    xml: str
    engine: Any
    mujoco: MujocoRun
    differences: list[dict[str, Any]]
    engine_seconds: float
    #: the engine side's oscillation warning (:func:`wallslide.sampling.run_warnings`), if it limit-cycles
    warnings: list[str] = field(default_factory=list)

    def max_difference(self, name: str) -> float:
        """The largest |MuJoCo - engine| of state ``name`` over the compared samples."""
        for row in self.differences:
            if row["quantity"] == name:
                return float(row["max_abs_difference"])
        raise KeyError(f"no state '{name}' (states: {', '.join(r['quantity'] for r in self.differences)})")

    @property
    def compared_until(self) -> float:
        """The last sample time both runs reached, s."""
        return min(self.mujoco.end_time, float(self.engine.status.end_time))

    def summary(self) -> dict[str, Any]:
        """What ``summary.json`` holds: settings, statuses, events, the differences, timings."""
        import mujoco

        mj = self.mujoco
        e = self.engine
        ok = np.isfinite(mj.gap)
        return {
            "scenario": self.scenario.name,
            "mode": self.mode,
            "rate_hz": float(self.scenario.engine.rate),
            "mujoco_version": str(mujoco.__version__),
            "mujoco": {**self.options.as_dict(), "timestep_s": self.options.timestep(self.scenario.engine.rate),
                       "friction": "applied (xfrc_applied), N = " + ("u1 sin(theta)" if self.options.normal ==
                                                                      "thrust" else "MuJoCo's contact normal force")
                       if self.mode == "model" else "MuJoCo's Coulomb contact, mu = mu0"},
            "seed": self.scenario.initial.seed,
            "initial_state": dict(zip(self.scenario.layout.names, map(float, e.states[0]))),
            "engine_status": e.status.message,
            "engine_end_time_s": float(e.status.end_time),
            "mujoco_events": mj.events,
            "mujoco_end_time_s": mj.end_time,
            "compared_until_s": self.compared_until,
            "differences": self.differences,
            "mujoco_in_contact_fraction": mj.in_contact,
            "mujoco_max_gap_m": float(np.max(mj.gap[ok])) if ok.any() else None,
            "mujoco_max_penetration_m": float(-np.min(mj.gap[ok])) if ok.any() else None,
            "mujoco_warnings": mj.warnings,
            "mujoco_steps": mj.steps,
            "mujoco_seconds": mj.seconds,
            "engine_seconds": self.engine_seconds,
            "warnings": list(self.warnings),
        }


def differences(scenario: Scenario, engine_states: NDArray[np.float64], mj: MujocoRun) -> list[dict[str, Any]]:
    """The table of differences (see :class:`CrossCheck`), over the samples both runs reached."""
    ok = np.isfinite(engine_states[:, 0]) & np.isfinite(mj.states[:, 0])
    rows = []
    for i, (name, unit) in enumerate(_rows(scenario)):
        diff = np.abs(mj.states[ok, i] - engine_states[ok, i])
        k = int(np.argmax(diff)) if diff.size else 0
        rows.append({"quantity": name, "unit": unit,
                     "max_abs_difference": float(diff[k]) if diff.size else math.nan,
                     "at_t": float(mj.t[ok][k]) if diff.size else math.nan})
    return rows


def crosscheck(scenario: Scenario, mode: str = "model", options: MujocoOptions | None = None) -> CrossCheck:
    """Run ``scenario`` in MuJoCo and in the engine (digital mode at its rate, same initial state).

    Parameters
    ----------
    scenario : Scenario
        Any scenario (its ``engine.mode`` is replaced by digital mode at ``engine.rate``).
    mode : str
        ``"model"`` (the scenario's friction law applied in MuJoCo) or ``"native"`` (MuJoCo's
        Coulomb contact with friction ``mu0``).
    options : MujocoOptions, optional
        Default :func:`default_options`.
    """
    if getattr(scenario, "flight", None) is not None:
        return crosscheck_flight(scenario, mode, options)  # type: ignore[return-value]
    require_mujoco()
    _check_mode(mode)
    opt = options or default_options(mode)
    s = digital_scenario(scenario)
    xml = model_xml(s, mode, opt)
    from .engine import simulate

    z0 = s.draw_initial_state()
    start = time.perf_counter()
    engine = simulate(s, z0)
    engine_seconds = time.perf_counter() - start
    mj = run_mujoco(s, mode, opt, z0, xml)
    from .sampling import run_warnings

    return CrossCheck(s, mode, opt, xml, engine, mj, differences(s, engine.states, mj), engine_seconds,
                      run_warnings(engine))


def plot_crosscheck(check: CrossCheck) -> Any:
    """The cross-check's figure: y, theta and the estimates of both runs (left), their differences
    MuJoCo - engine (right)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    s = check.scenario
    e = check.engine
    mj = check.mujoco
    names = list(s.layout.names)
    shown = ["y", "theta"] + names[N_PLANT:]
    fig, axes = plt.subplots(len(shown), 2, figsize=(11, 2.3 * len(shown) + 0.6), sharex=True, squeeze=False)
    t = mj.t
    for row, name in enumerate(shown):
        i = names.index(name)
        unit = dict(_rows(s))[name]
        ax, dx = axes[row]
        ax.plot(t, e.states[:, i], lw=1.2, label="wallslide engine")
        ax.plot(t, mj.states[:, i], lw=1.0, ls="--", label="MuJoCo")
        if name == "y":
            ax.plot(t, e.channel("y_d"), lw=0.8, color="0.6", label="y_d")
        ax.set_ylabel(f"{name} ({unit})" if unit else name)
        dx.plot(t, mj.states[:, i] - e.states[:, i], lw=0.9, color="C3")
        dx.set_ylabel(f"MuJoCo - engine ({unit})" if unit else "MuJoCo - engine")
        dx.axhline(0.0, color="0.7", lw=0.6)
        if row == 0:
            ax.legend(loc="best", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    friction = ("friction law applied, N = u1 sin(theta)" if check.options.normal == "thrust" else
                "friction law applied, N from MuJoCo's contact") if check.mode == "model" else (
        f"MuJoCo Coulomb contact, {check.options.cone} cone, solref {list(check.options.solref)}")
    fig.suptitle(f"{s.name}: MuJoCo ({check.mode} mode: {friction}; {check.options.integrator}, "
                 f"{check.options.timestep(s.engine.rate) * 1e3:g} ms) vs the engine (digital, "
                 f"{s.engine.rate:g} Hz)", fontsize=9)
    fig.tight_layout()
    return fig


def format_report(check: CrossCheck) -> str:
    """The cross-check in a few lines of text (what ``wallslide crosscheck`` prints)."""
    if getattr(check, "is_flight", False):
        return check.report()  # type: ignore[attr-defined, no-any-return]
    s = check.scenario
    mj = check.mujoco
    opt = check.options
    sm = check.summary()
    c = s.controller
    preset = f", gains '{c.preset}'" if c.preset else ""
    how = (f"frictionless contact + the friction law applied, N = "
           f"{'u1 sin(theta)' if opt.normal == 'thrust' else 'the contact normal force'}" if check.mode == "model"
           else f"MuJoCo's Coulomb contact, mu = mu0, {opt.cone} cone")
    events = ", ".join(f"{k} at {v:g} s" for k, v in mj.events.items()) or "no event"
    lines = [
        f"scenario: {s.name} ({c.label} controller{preset}, seed {s.initial.seed}); both sides digital at "
        f"{s.engine.rate:g} Hz",
        f"MuJoCo {sm['mujoco_version']}, {check.mode} mode: {how}; {opt.integrator}, "
        f"{opt.timestep(s.engine.rate) * 1e3:g} ms steps, solref {list(opt.solref)}, solimp {list(opt.solimp)}",
        f"engine: {check.engine.status.message}; MuJoCo: {events} (stopped at {mj.end_time:g} s)",
        f"compared from 0 to {check.compared_until:g} s:",
    ]
    width = max(len(r["quantity"]) for r in check.differences)
    lines.append(f"  {'quantity':<{width}}  {'max |MuJoCo - engine|':>22}  at t (s)")
    for r in check.differences:
        value = f"{r['max_abs_difference']:.3g} {r['unit']}".rstrip()
        lines.append(f"  {r['quantity']:<{width}}  {value:>22}  {r['at_t']:g}")
    gap, pen = sm["mujoco_max_gap_m"], sm["mujoco_max_penetration_m"]
    lines.append(f"MuJoCo's cage touched the wall at the start of {100 * mj.in_contact:.1f} % of its steps (largest gap "
                 f"{max(gap, 0.0) * 1e3:.3g} mm, deepest penetration {max(pen, 0.0) * 1e3:.3g} mm)"
                 + (f"; MuJoCo warnings: {mj.warnings}" if mj.warnings else ""))
    lines.append(f"time: MuJoCo {mj.seconds:.2f} s for {mj.steps} steps, engine {check.engine_seconds:.2f} s")
    return "\n".join(lines)


def options_for(cone: str | None = None, solref: tuple[float, float] | None = None) -> MujocoOptions:
    """:func:`default_options` with the command line's ``--cone`` and ``--solref`` applied."""
    base = MujocoOptions()
    return dataclasses.replace(base, cone=cone or base.cone, solref=solref or base.solref)


def write_crosscheck(out: Path, check: CrossCheck, *, reservation: Any = None) -> dict[str, Any]:
    """Write the cross-check into ``out`` atomically (see :func:`wallslide.outputs.atomic_dir`):
    ``crosscheck.png``, ``differences.csv``, ``trajectories.csv`` (both runs, every output sample
    of the scenario's ``output_interval``... of the compared samples), ``model.xml``, ``config.toml``
    and ``summary.json``. Returns the summary."""
    import matplotlib.pyplot as plt

    from ._version import __version__
    from .config import dumps
    from .outputs import atomic_dir, dumps_json

    summary = check.summary()
    s = check.scenario
    e = check.engine
    mj = check.mujoco
    flight = getattr(check, "is_flight", False)
    with atomic_dir(out, reservation=reservation) as tmp:
        lines = ["phase,quantity,unit,max_abs_difference,at_t" if flight else "quantity,unit,max_abs_difference,at_t"]
        lines += [(f"{r['phase']}," if flight else "") + f"{r['quantity']},{r['unit']},{r['max_abs_difference']!r},"
                  f"{r['at_t']!r}" for r in check.differences]
        (tmp / "differences.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
        (tmp / "model.xml").write_text(check.xml, encoding="utf-8")
        header = (f"Configuration of a MuJoCo cross-check written by wallslide {__version__} ({check.mode} mode):\n"
                  f"the engine's side is `wallslide run` of this file.")
        (tmp / "config.toml").write_text(dumps(s, header=header), encoding="utf-8")
        (tmp / "summary.json").write_text(dumps_json(summary), encoding="utf-8")
        if flight:
            head, table = check.trajectory_table()  # type: ignore[attr-defined]
            np.savetxt(tmp / "trajectories.csv", table, fmt="%.12g", delimiter=",", header=",".join(head), comments="")
            fig = check.figure()  # type: ignore[attr-defined]
            fig.savefig(tmp / "crosscheck.png", dpi=120)
            plt.close(fig)
            return summary
        names = s.layout.names
        every = max(1, int(round(0.01 * s.engine.rate / max(1, s.engine.stride))))  # about 10 ms apart
        cols = [mj.t] + [e.states[:, i] for i in range(len(names))] + [mj.states[:, i] for i in range(len(names))]
        cols += [mj.u1, mj.u2, mj.gap, mj.contact_normal, mj.contact_tangential]
        table = np.column_stack(cols)[::every]
        table = table[np.isfinite(table[:, 1]) | np.isfinite(table[:, 1 + len(names)])]
        head = ["t"] + [f"engine_{n}" for n in names] + [f"mujoco_{n}" for n in names] + [
            "mujoco_u1", "mujoco_u2", "mujoco_gap", "mujoco_contact_normal", "mujoco_contact_vertical"]
        np.savetxt(tmp / "trajectories.csv", table, fmt="%.12g", delimiter=",", header=",".join(head), comments="")
        fig = plot_crosscheck(check)
        fig.savefig(tmp / "crosscheck.png", dpi=120)
        plt.close(fig)
    return summary



# --- flights ----------------------------------------------------------------------------------------------
#: MuJoCo's cage counts as on the wall (the supervisor's contact signal) while its gap is at most this, m
FLIGHT_CONTACT_GAP = 1e-3
#: a flight's differences are reported per phase of the engine's run, and over the whole run ("all")
ALL_PHASES = "all"


def restitution_dampratio(e: float) -> float:
    """The damping ratio of a linear spring-damper contact that rebounds at ``v+ = -e v-``:
    ``zeta = -ln(e) / sqrt(pi^2 + ln(e)^2)`` (1 for e = 0: critically damped, no rebound; e = 1 is
    given 1e-3, MuJoCo's damping must be > 0). A flight's MuJoCo contact uses it in its ``solref``
    unless ``--solref`` sets one (MuJoCo's soft contact, with its impedance, rebounds near e, not at
    e exactly: the cross-check reports both sides' impacts)."""
    if e <= 0.0:
        return 1.0
    if e >= 1.0:
        return 1e-3
    ln = math.log(e)
    return -ln / math.sqrt(math.pi ** 2 + ln * ln)


def flight_options(scenario: Scenario, options: MujocoOptions | None, mode: str) -> MujocoOptions:
    """The options of a flight's cross-check: ``options`` (default :func:`default_options`) with
    MuJoCo's default solref replaced by ``(0.02 s, restitution_dampratio(e))``."""
    opt = options or default_options(mode)
    if opt.solref == MUJOCO_SOLREF:
        opt = dataclasses.replace(opt, solref=(MUJOCO_SOLREF[0], restitution_dampratio(scenario.flight.restitution)))
    return opt


@dataclass
class MujocoFlight:
    """The MuJoCo side of a flight's cross-check, at every controller sample.

    ``states`` (T, n): ``(y, vy, theta, omega)`` and the estimates as the controller read them;
    ``x``, ``vx`` (m, m/s); ``u1``, ``u2`` (N, N m); ``gap`` (m, negative: MuJoCo's penetration);
    ``contact_normal``, ``contact_tangential`` (N); ``mode`` (0 free, 1 contact: gap <=
    FLIGHT_CONTACT_GAP) and ``phase`` (the supervisor's phase kind) per sample; ``impacts``: each
    arrival on the wall (``t``, ``y``, ``vx_before``, and ``vx_after`` when the cage left it again:
    a rebound); ``transitions``: the supervisor's log (phase switches, contact lost)."""

    t: NDArray[np.float64]
    states: NDArray[np.float64]
    x: NDArray[np.float64]
    vx: NDArray[np.float64]
    u1: NDArray[np.float64]
    u2: NDArray[np.float64]
    gap: NDArray[np.float64]
    contact_normal: NDArray[np.float64]
    contact_tangential: NDArray[np.float64]
    mode: NDArray[np.float64]
    phase: NDArray[np.float64]
    impacts: list[dict[str, Any]]
    transitions: list[dict[str, Any]]
    stop_reason: str
    steps: int
    seconds: float
    warnings: dict[str, int] = field(default_factory=dict)

    @property
    def end_time(self) -> float:
        ok = np.isfinite(self.states[:, 0])
        return float(self.t[ok][-1]) if ok.any() else 0.0


def run_mujoco_flight(scenario: Scenario, mode: str, options: MujocoOptions, z0: NDArray[np.float64],
                      w0: NDArray[np.float64], xml: str) -> MujocoFlight:
    """Fly ``scenario`` (digital mode) on MuJoCo's model: at every sample the engine's own per-sample flight
    kernel ``flight_control_sample`` (the supervisor, then the controller of its phase, then the estimates'
    step in wall phases: :func:`wallslide.engine.digital.control_sample`) reads MuJoCo's state, with the
    contact mode, its start and the approach's first touch as MuJoCo's contact gives them (the
    supervisor's record fields ``mode``, ``contact_since``, ``pressed``, which the engine's hold sets at
    its impacts); the command is held over the sample."""
    mujoco = require_mujoco()
    from .engine.inputs import solver_settings
    from .engine.kernels import Parts, kernels_for
    from .flight import _log_rows, engine_state, pack_flights
    from .layout import MODE_CONTACT, MODE_FREE

    s = scenario
    layout = s.layout
    xi = layout.n_plant_states  # the flight's x and v_x follow the plant's (and actuator's) states
    state = engine_state(layout, np.asarray(z0, dtype=float)[None, :], np.asarray(w0, dtype=float)[None, :])
    ks = kernels_for(Parts.of(s))
    packed = pack_flights([s], state, ks.compiled)
    settings = solver_settings(s)
    rate = float(s.engine.rate)
    dt = 1.0 / rate
    n_samples = int(settings.n_samples)
    h = options.timestep(rate)
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    veh = s.plant.vehicle
    r, x_wall = float(veh.r), float(s.flight.x_wall)
    z = state[0].copy()
    start_contact = s.flight.start == "contact"
    qpos, qvel, ctrl = d.qpos, d.qvel, d.ctrl
    qpos[:] = (0.0 if start_contact else float(z[xi]) - x_wall - r, z[Y], z[THETA])
    qvel[:] = (0.0 if start_contact else float(z[xi + 1]), z[VY], z[OMEGA])
    mujoco.mj_forward(m, d)
    out = np.zeros(6)
    n_out = n_samples + 1
    states = np.full((n_out, layout.size), np.nan)
    xs, vxs, u1s, u2s, gaps, normals, tangentials, modes, phase_kinds = (np.full(n_out, np.nan) for _ in range(9))
    model_mode = mode == "model"
    impacts: list[dict[str, Any]] = []
    touching_before = start_contact
    vx_last = float(qvel[0])
    stop_reason = "completed"
    steps = 0
    start = time.perf_counter()
    for k in range(n_samples + 1):
        t = k * dt
        batch, plan, phases, gains, sv, log, info = packed
        z[Y], z[VY], z[THETA], z[OMEGA] = qpos[1], qvel[1], qpos[2], qvel[2]
        gap = float(qpos[0])
        z[xi], z[xi + 1] = x_wall + r + gap, float(qvel[0])
        x, vx = float(z[xi]), float(z[xi + 1])
        touching = gap <= FLIGHT_CONTACT_GAP
        if k > 0:  # the flight starts (its supervisor's record) at the first sample
            _mujoco_contact(sv, t, touching, touching_before, float(z[Y]), vx, vx_last, impacts)
        touching_before = touching
        vx_last = vx
        states[k] = np.concatenate([z[:xi], z[xi + 2:]])
        ks, packed = _flight_control(ks, packed, s, state, z, k, settings, out)
        sv = packed[4]
        u1, u2 = float(out[0]), float(out[1])
        xs[k], vxs[k], gaps[k] = x, vx, gap
        modes[k], phase_kinds[k] = (MODE_CONTACT if touching else MODE_FREE), float(sv["kind"][0])
        u1s[k], u2s[k] = u1, u2
        normals[k], tangentials[k] = _contact_forces(mujoco, m, d)
        if not (abs(u1) < 1e8 and abs(u2) < 1e8 and np.all(np.abs(z) < 1e8)):
            stop_reason = "diverged"
            break
        if k == n_samples:
            break
        ctrl[0], ctrl[1] = u1, u2
        steps += _mujoco_flight_hold(mujoco, m, d, s, options, t, h, model_mode)
    seconds = time.perf_counter() - start
    warn = {str(mujoco.mjtWarning(i).name): int(w.number) for i, w in enumerate(d.warning) if w.number}
    t_out = np.arange(n_out) * dt
    log, info = packed[5], packed[6]
    return MujocoFlight(t_out, states, xs, vxs, u1s, u2s, gaps, normals, tangentials, modes, phase_kinds, impacts,
                        _log_rows(log[0], int(info[0, 0])), stop_reason, steps, seconds, warn)


def _flight_control(ks: Any, packed: tuple[Any, ...], s: Scenario, state: NDArray[np.float64],
                    z: NDArray[np.float64], k: int, settings: Any, out: NDArray[np.float64]) -> tuple[Any, tuple[Any, ...]]:
    """The engine's ``flight_control_sample`` at sample ``k`` on ``z`` into ``out``; a part numba cannot compile
    (at the first call) runs as plain Python, with the inputs packed for it. Returns the kernels and inputs."""
    from .engine.kernels import compile_error, fall_back
    from .flight import pack_flights

    batch, plan, phases, gains, sv, log, info = packed
    try:
        ks.flight_control_sample(batch, 0, plan, phases, gains, sv, log, info, z, k, settings, out)
    except compile_error() as err:
        if not ks.compiled or k > 0:
            raise
        ks = fall_back(ks.parts, err)
        packed = pack_flights([s], state, False)
        batch, plan, phases, gains, sv, log, info = packed
        ks.flight_control_sample(batch, 0, plan, phases, gains, sv, log, info, z, k, settings, out)
    return ks, packed


def _mujoco_contact(sv: Any, t: float, touching: bool, touching_before: bool, y: float, vx: float, vx_last: float,
                    impacts: list[dict[str, Any]]) -> None:
    """The engine's supervisor record told of MuJoCo's contact at sample time ``t``: its mode, and at an arrival
    on the wall (an impact, logged in ``impacts``) its start and the approach's first touch, as the engine's
    impact sets them; a departure completes the last impact's log (a rebound, or a detachment)."""
    from .layout import MODE_CONTACT, MODE_FREE, PHASE_APPROACH

    sv["mode"][0] = MODE_CONTACT if touching else MODE_FREE
    if touching and not touching_before:
        impacts.append({"t": t, "y": y, "vx_before": vx_last})
        sv["contact_since"][0] = t
        if int(sv["kind"][0]) == PHASE_APPROACH:
            sv["pressed"][0] = 1.0
    elif touching_before and not touching and impacts and "vx_after" not in impacts[-1]:
        impacts[-1]["vx_after"] = vx


def _contact_forces(mujoco: Any, m: Any, d: Any) -> tuple[float, float]:
    """MuJoCo's normal and tangential (along y) contact force on the cage now (N), 0 without contact."""
    if not d.ncon:
        return 0.0, 0.0
    f6 = np.zeros(6)
    mujoco.mj_contactForce(m, d, 0, f6)
    frame = d.contact.frame[0]
    return float(f6[0]), float(f6[0] * frame[2] + f6[1] * frame[5] + f6[2] * frame[8])


def _mujoco_flight_hold(mujoco: Any, m: Any, d: Any, s: Scenario, options: MujocoOptions, t: float, h: float,
                        model_mode: bool) -> int:
    """MuJoCo over one sample period from ``t`` with the command in ``d.ctrl`` held, in sub-steps of ``h`` (s):
    the wall's mu0 at each (native mode: as the contact's friction; model mode: the scenario's law applied as a
    force, with N from MuJoCo's contact, impacts included) and the flight's drag. Returns the steps taken."""
    r, drag = float(s.plant.vehicle.r), float(s.flight.drag)
    law, shape, mu0 = s.plant.law, type(s.plant.law).shape, s.plant.mu0
    xfrc = d.xfrc_applied[m.body("cage").id]
    qvel = d.qvel
    friction_geoms = [m.geom("wall").id, m.geom("cage").id]
    f6 = np.zeros(6)
    for i in range(options.substeps):
        mu0_now = float(mu0(t + i * h))
        if not model_mode:
            for g in friction_geoms:
                m.geom_friction[g, 0] = mu0_now
        friction = 0.0
        if model_mode and d.ncon:
            mujoco.mj_contactForce(m, d, 0, f6)
            friction = friction_wrench(mu0_now * float(shape(qvel[1] - r * qvel[2], law)), float(f6[0]), r)[0]
        xfrc[0] = -drag * qvel[0]
        xfrc[2] = friction - drag * qvel[1]
        xfrc[4] = r * friction
        mujoco.mj_step(m, d)
    return int(options.substeps)


_FLIGHT_UNITS = {"x": "m", "vx": "m/s", "y": "m", "vy": "m/s", "theta": "rad", "omega": "rad/s"}


@dataclass
class FlightCrossCheck:
    """A flight's cross-check: the engine's digital flight (a one-run :class:`~wallslide.flight.FlightResult`,
    every sample) and MuJoCo's (:class:`MujocoFlight`), from the same initial state.

    ``differences``: rows ``phase, quantity, unit, max_abs_difference, at_t`` for x, vx and the
    engine's states: first over the whole run (phase ``"all"``), then per phase of the engine's run
    (the samples where the engine flew it; MuJoCo's supervisor may switch at other times)."""

    scenario: Scenario
    mode: str
    options: MujocoOptions
    xml: str
    engine: Any
    mujoco: MujocoFlight
    differences: list[dict[str, Any]]
    engine_seconds: float
    warnings: list[str] = field(default_factory=list)
    is_flight: bool = True

    def max_difference(self, name: str, phase: str = ALL_PHASES) -> float:
        for row in self.differences:
            if row["quantity"] == name and row["phase"] == phase:
                return float(row["max_abs_difference"])
        raise KeyError(f"no row for {name!r} in phase {phase!r}")

    def engine_column(self, name: str) -> NDArray[np.float64]:
        return self.engine.column(name, 0)

    @property
    def compared_until(self) -> float:
        ok = np.isfinite(self.engine.rows[0, :, 0])
        return min(self.mujoco.end_time, float(self.engine.t[ok][-1]) if ok.any() else 0.0)

    def engine_impacts(self) -> list[dict[str, Any]]:
        return [d for d in self.engine.transitions[0] if d["kind"].startswith("impact")]

    def summary(self) -> dict[str, Any]:
        import mujoco

        mj = self.mujoco
        ok = np.isfinite(mj.gap)
        e_imp = self.engine_impacts()
        return {
            "scenario": self.scenario.name, "mode": self.mode, "flight": True,
            "rate_hz": float(self.scenario.engine.rate), "mujoco_version": str(mujoco.__version__),
            "mujoco": {**self.options.as_dict(), "timestep_s": self.options.timestep(self.scenario.engine.rate),
                       "friction": "applied (xfrc_applied), N = MuJoCo's contact normal force" if self.mode == "model"
                       else "MuJoCo's Coulomb contact, mu = mu0",
                       "contact_gap_m": FLIGHT_CONTACT_GAP,
                       "restitution": self.scenario.flight.restitution},
            "seed": self.scenario.initial.seed,
            "engine_status": self.engine.stop_reason[0], "mujoco_status": mj.stop_reason,
            "compared_until_s": self.compared_until,
            "differences": self.differences,
            "impacts": {"engine": [{k: d[k] for k in ("t", "y", "vx_before", "vx_after")} for d in e_imp],
                        "mujoco": mj.impacts},
            "phase_switches": {"engine": [d for d in self.engine.transitions[0] if d["kind"] == "phase"],
                               "mujoco": [d for d in mj.transitions if d["kind"] == "phase"]},
            "mujoco_max_penetration_m": float(-np.min(mj.gap[ok])) if ok.any() else None,
            "mujoco_warnings": mj.warnings, "mujoco_steps": mj.steps, "mujoco_seconds": mj.seconds,
            "engine_seconds": self.engine_seconds, "warnings": list(self.warnings),
        }

    def report(self) -> str:
        s, mj, opt = self.scenario, self.mujoco, self.options
        e_imp = self.engine_impacts()

        def impact_text(imps: list[dict[str, Any]]) -> str:
            if not imps:
                return "no impact"
            first = imps[0]
            after = first.get("vx_after")
            ratio = f", rebound {-after / first['vx_before']:.3g} of it" if after is not None and first["vx_before"] else ""
            return f"{len(imps)} impacts, the first at {first['t']:.4g} s, {abs(first['vx_before']):.4g} m/s{ratio}"
        lines = [
            f"scenario: {s.name} (flight: {' -> '.join(p.kind for p in s.flight.phases)}; {s.controller.label} "
            f"controller on the wall, seed {s.initial.seed}); both sides digital at {s.engine.rate:g} Hz",
            f"MuJoCo {self.summary()['mujoco_version']}, {self.mode} mode: "
            + ("frictionless contact + the friction law applied, N = MuJoCo's contact force" if self.mode == "model"
               else f"MuJoCo's Coulomb contact, mu = mu0, {opt.cone} cone")
            + f"; {opt.integrator}, {opt.timestep(s.engine.rate) * 1e3:g} ms steps, solref {list(opt.solref)} "
              f"(e = {s.flight.restitution:g})",
            f"engine: {self.engine.stop_reason[0]}, {impact_text(e_imp)}",
            f"MuJoCo: {mj.stop_reason}, {impact_text(mj.impacts)}",
            f"compared from 0 to {self.compared_until:g} s, max |MuJoCo - engine| per phase of the engine's run:",
        ]
        phases = [ALL_PHASES] + [p for p in dict.fromkeys(r["phase"] for r in self.differences) if p != ALL_PHASES]
        names = list(dict.fromkeys(r["quantity"] for r in self.differences))
        table = {(r["phase"], r["quantity"]): r for r in self.differences}
        lines.append("  " + f"{'phase':<9}" + "".join(f"{n:>13}" for n in names))
        for ph in phases:
            cells = [table.get((ph, n)) for n in names]
            lines.append("  " + f"{ph:<9}" + "".join(
                f"{c['max_abs_difference']:>13.3g}" if c else f"{'-':>13}" for c in cells))
        lines.append(f"time: MuJoCo {mj.seconds:.2f} s for {mj.steps} steps, engine {self.engine_seconds:.2f} s")
        return "\n".join(lines)

    def trajectory_table(self) -> tuple[list[str], NDArray[np.float64]]:
        """trajectories.csv: both runs every 10 ms or so."""
        e, mj = self.engine, self.mujoco
        names = ["x", "vx", *self.scenario.layout.names]
        every = max(1, int(round(0.01 * self.scenario.engine.rate)))
        n = min(e.t.size, mj.t.size)
        cols = [mj.t[:n]] + [e.column(c, 0)[:n] for c in names] + [e.column("mode", 0)[:n], e.column("phase", 0)[:n]]
        cols += [mj.x[:n], mj.vx[:n]] + [mj.states[:n, i] for i in range(mj.states.shape[1])]
        cols += [mj.mode[:n], mj.phase[:n], mj.u1[:n], mj.u2[:n], mj.gap[:n], mj.contact_normal[:n],
                 mj.contact_tangential[:n]]
        head = (["t"] + [f"engine_{c}" for c in names] + ["engine_mode", "engine_phase"]
                + [f"mujoco_{c}" for c in names] + ["mujoco_mode", "mujoco_phase", "mujoco_u1", "mujoco_u2",
                                                    "mujoco_gap", "mujoco_contact_normal", "mujoco_contact_vertical"])
        table = np.column_stack(cols)[::every]
        return head, table[np.isfinite(table[:, 1]) | np.isfinite(table[:, 1 + len(names) + 2])]

    def figure(self) -> Any:
        """x, y, theta of both runs (left) and their differences (right), the x-y paths, impacts marked."""
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        e, mj = self.engine, self.mujoco
        n = min(e.t.size, mj.t.size)
        t = mj.t[:n]
        shown = [("x", mj.x), ("y", mj.states[:, 0]), ("theta", mj.states[:, 2])]
        fig, axes = plt.subplots(len(shown) + 1, 2, figsize=(11, 9.5), squeeze=False)
        for row, (name, mine) in enumerate(shown):
            ax, dx = axes[row]
            ax.plot(t, e.column(name, 0)[:n], lw=1.2, label="wallslide engine")
            ax.plot(t, mine[:n], lw=1.0, ls="--", label="MuJoCo")
            ax.set_ylabel(f"{name} ({_FLIGHT_UNITS[name]})")
            dx.plot(t, mine[:n] - e.column(name, 0)[:n], lw=0.9, color="C3")
            dx.axhline(0.0, color="0.7", lw=0.6)
            dx.set_ylabel(f"MuJoCo - engine ({_FLIGHT_UNITS[name]})")
            if row == 0:
                ax.legend(loc="best", fontsize=8)
        ax, dx = axes[-1]
        ax.plot(e.column("x", 0), e.column("y", 0), lw=1.2, label="engine")
        ax.plot(mj.x, mj.states[:, 0], lw=1.0, ls="--", label="MuJoCo")
        wall = self.scenario.flight.x_wall + self.scenario.plant.vehicle.r
        ax.plot([wall] * len(self.engine_impacts()), [d["y"] for d in self.engine_impacts()], "x", color="C0", ms=7)
        ax.plot([wall] * len(mj.impacts), [d["y"] for d in mj.impacts], "+", color="C1", ms=9)
        ax.axvline(self.scenario.flight.x_wall, color="k", lw=1.2)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title("path (x: engine's impacts, +: MuJoCo's)", fontsize=8)
        ax.legend(loc="best", fontsize=8)
        dx.plot(t, mj.phase[:n], lw=1.0, ls="--", color="C1", label="MuJoCo's supervisor")
        dx.plot(t, e.column("phase", 0)[:n], lw=1.2, color="C0", label="engine's")
        from .layout import PHASE_NAMES

        dx.set_yticks(range(len(PHASE_NAMES)))
        dx.set_yticklabels(PHASE_NAMES, fontsize=7)
        dx.set_xlabel("t (s)")
        dx.legend(loc="best", fontsize=8)
        fig.suptitle(f"{self.scenario.name}: MuJoCo ({self.mode} mode, solref {list(self.options.solref)}) vs the "
                     f"engine (digital, {self.scenario.engine.rate:g} Hz)", fontsize=9)
        fig.tight_layout()
        return fig


def flight_differences(s: Scenario, engine: Any, mj: MujocoFlight) -> list[dict[str, Any]]:
    """The rows of :class:`FlightCrossCheck` ``differences``: the whole run, then each phase kind the
    engine's run flew (in the order of PHASE_NAMES)."""
    from .layout import PHASE_NAMES

    names = ["x", "vx", *s.layout.names]
    n = min(engine.t.size, mj.t.size)
    mine = {"x": mj.x[:n], "vx": mj.vx[:n], **{c: mj.states[:n, i] for i, c in enumerate(s.layout.names)}}
    theirs = {c: engine.column(c, 0)[:n] for c in names}
    ok = np.isfinite(theirs["x"]) & np.isfinite(mine["x"])
    phase = engine.column("phase", 0)[:n]
    rows = []
    groups = [(ALL_PHASES, ok)] + [(PHASE_NAMES[p], ok & (phase == p)) for p in range(len(PHASE_NAMES))
                                   if np.any(ok & (phase == p))]
    for label, mask in groups:
        for c in names:
            diff = np.abs(mine[c][mask] - theirs[c][mask])
            k = int(np.argmax(diff)) if diff.size else 0
            rows.append({"phase": label, "quantity": c, "unit": _FLIGHT_UNITS.get(c, ""),
                         "max_abs_difference": float(diff[k]) if diff.size else math.nan,
                         "at_t": float(mj.t[:n][mask][k]) if diff.size else math.nan})
    return rows


def crosscheck_flight(scenario: Scenario, mode: str = "model", options: MujocoOptions | None = None) -> FlightCrossCheck:
    """A flight in MuJoCo and in the engine (both digital at ``engine.rate``, every sample, the same
    initial state drawn with ``initial.seed``): the free joint in x (a slide joint for x and for y, a
    hinge for theta), impacts against MuJoCo's contact (its ``solref`` damping ratio from the
    restitution, :func:`flight_options`), the supervisor and the phase's controller evaluated on
    MuJoCo's state at every sample (the engine's kernel ``flight_control_sample``, :func:`run_mujoco_flight`)."""
    require_mujoco()
    _check_mode(mode)
    s = digital_scenario(scenario)
    n_samples = int(round(s.duration * s.engine.rate))
    if n_samples + 1 > MAX_OUTPUT_SAMPLES:  # both sides are compared at every sample
        raise ConfigError(f"scenario.duration = {s.duration:g}: a flight's cross-check compares every sample, at "
                          f"most {MAX_OUTPUT_SAMPLES:g} ({n_samples} at engine.rate = {s.engine.rate:g} Hz)")
    opt = flight_options(s, options, mode)
    xml = model_xml(s, mode, opt)
    from .flight import draw_flight_state, fly_runs

    z0, w0 = draw_flight_state(s, np.random.default_rng(s.initial.seed))
    start = time.perf_counter()
    engine = fly_runs([s], z0[None, :], w0[None, :])
    engine_seconds = time.perf_counter() - start
    mj = run_mujoco_flight(s, mode, opt, z0, w0, xml)
    return FlightCrossCheck(s, mode, opt, xml, engine, mj, flight_differences(s, engine, mj), engine_seconds)
