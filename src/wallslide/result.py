"""The result of a simulation: time-major arrays with named accessors, the configuration, a status.

States are stored as sampled by the engine; every derived channel (references, inputs, friction,
normal force) is recomputed from them with the same public equation functions the controller and
plant use, so what is written out is consistent with the model by construction.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .control import AdaptiveController, ControllerType
from .dynamics import friction_force
from .engine.layout import EV_CONTACT, EV_DIVERGED, EV_DIVISOR, EV_TILT, N_EVENTS, STATE_NAMES, TERMINATING
from .scenario import Scenario


class Status(str, Enum):
    """How a run went. Anything but ``completed`` means an assumption of the paper broke."""

    COMPLETED = "completed"
    DIVERGED = "diverged"  #: a state became non-finite or huge, or the integrator's step collapsed
    TILT_OUT_OF_RANGE = "tilt_out_of_range"  #: theta left [0, pi/4] (Assumption 1); the run goes on
    CONTACT_LOST = "contact_lost"  #: N = u1 sin(theta) <= 0: the in-contact model no longer applies
    DIVISOR_NONPOSITIVE = "divisor_nonpositive"  #: cos(theta) - mu f sin(theta) <= 0 in eq. (5)/(8)


#: Status of each event code of the kernels (index = code).
EVENT_STATUS = {EV_DIVERGED: Status.DIVERGED, EV_TILT: Status.TILT_OUT_OF_RANGE,
                EV_CONTACT: Status.CONTACT_LOST, EV_DIVISOR: Status.DIVISOR_NONPOSITIVE}
assert len(EVENT_STATUS) == N_EVENTS

_MESSAGES = {
    Status.COMPLETED: "completed",
    Status.DIVERGED: "diverged",
    Status.TILT_OUT_OF_RANGE: "tilt left [0, pi/4] (Assumption 1 broken)",
    Status.CONTACT_LOST: "contact lost (N = u1 sin(theta) <= 0)",
    Status.DIVISOR_NONPOSITIVE: "divisor of eq. (8) reached 0",
}


@dataclass(frozen=True)
class RunStatus:
    """Status of one run: the first broken assumption (if any), when, and when the run stopped."""

    status: Status
    time: float | None
    end_time: float
    events: dict[str, float | None]

    @property
    def ok(self) -> bool:
        return self.status is Status.COMPLETED

    @property
    def message(self) -> str:
        if self.time is None:
            return _MESSAGES[self.status]
        return f"{_MESSAGES[self.status]} at t = {self.time:.3f} s (run ended at t = {self.end_time:.3f} s)"

    @classmethod
    def from_events(cls, event_times: NDArray[np.float64], duration: float) -> "RunStatus":
        events = {EVENT_STATUS[k].value: (None if np.isnan(v) else float(v)) for k, v in enumerate(event_times)}
        seen = [(float(v), k) for k, v in enumerate(event_times) if not np.isnan(v)]
        stops = [float(event_times[k]) for k in TERMINATING if not np.isnan(event_times[k])]
        end = min(stops) if stops else duration
        if not seen:
            return cls(Status.COMPLETED, None, end, events)
        t_first, k_first = min(seen)
        return cls(EVENT_STATUS[k_first], t_first, end, events)


#: Columns of trajectory.csv, in order.
CHANNELS = ("t", "y", "vy", "theta", "omega", "mu1_hat", "mu2_hat", "y_d", "vy_d", "ay_d", "theta_d",
            "mu0", "u1", "u2", "v_rel", "normal_force", "friction_force", "mu")

UNITS = {"t": "s", "y": "m", "vy": "m/s", "theta": "rad", "omega": "rad/s", "mu1_hat": "1", "mu2_hat": "1",
         "y_d": "m", "vy_d": "m/s", "ay_d": "m/s^2", "theta_d": "rad", "mu0": "1", "u1": "N", "u2": "N m",
         "v_rel": "m/s", "normal_force": "N", "friction_force": "N", "mu": "1"}


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Output of :func:`wallslide.simulate`.

    ``t`` has shape (T,); ``states`` (T, 6) for one run or (T, N, 6) for a batch (time first, then
    run). Accessors such as ``result.y`` or ``result.u1`` have shape (T,) or (T, N). Samples after a
    run stopped (contact lost, divergence) are NaN.
    """

    t: NDArray[np.float64]
    states: NDArray[np.float64]
    scenarios: tuple[Scenario, ...]
    event_times: NDArray[np.float64]  # (N, N_EVENTS), NaN where the event never happened
    counters: NDArray[np.int64]  # (N, 4): accepted steps, rejected steps, rhs evaluations, jacobians
    batch: bool = False
    compute_seconds: float = 0.0
    _cache: dict[str, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    # --- configuration and status -------------------------------------------------------------
    @property
    def scenario(self) -> Scenario:
        """The scenario (for a batch: that of run 0)."""
        return self.scenarios[0]

    @property
    def n_runs(self) -> int:
        return len(self.scenarios)

    @cached_property
    def run_status(self) -> list[RunStatus]:
        return [RunStatus.from_events(self.event_times[i], s.duration) for i, s in enumerate(self.scenarios)]

    @property
    def status(self) -> RunStatus:
        """Status of the single run (for a batch, see ``run_status``)."""
        if self.batch:
            raise AttributeError("a batch has one status per run: use result.run_status")
        return self.run_status[0]

    def run(self, i: int) -> "SimulationResult":
        """Run ``i`` of a batch as a single-run result."""
        if not self.batch:
            if i != 0:
                raise IndexError(i)
            return self
        return SimulationResult(self.t, self.states[:, i, :], (self.scenarios[i],), self.event_times[i:i + 1],
                                self.counters[i:i + 1], False, self.compute_seconds)

    # --- states --------------------------------------------------------------------------------
    @property
    def y(self) -> NDArray[np.float64]:
        return self.states[..., 0]

    @property
    def vy(self) -> NDArray[np.float64]:
        return self.states[..., 1]

    @property
    def theta(self) -> NDArray[np.float64]:
        return self.states[..., 2]

    @property
    def omega(self) -> NDArray[np.float64]:
        return self.states[..., 3]

    @property
    def mu1_hat(self) -> NDArray[np.float64]:
        return self.channel("mu1_hat")

    @property
    def mu2_hat(self) -> NDArray[np.float64]:
        return self.channel("mu2_hat")

    # --- derived channels ----------------------------------------------------------------------
    def _group(self, group: str) -> dict[str, NDArray[np.float64]]:
        cache = self._cache
        if group not in cache:
            derive = {"reference": _reference_channels, "estimates": _estimate_channels,
                      "control": _control_channels}[group]
            if not self.batch:
                cache[group] = derive(self.t, self.states, self.scenarios[0])
            else:
                per_run = [derive(self.t, self.states[:, i, :], s) for i, s in enumerate(self.scenarios)]
                cache[group] = {k: np.stack([c[k] for c in per_run], axis=1) for k in per_run[0]}
        return cache[group]  # type: ignore[no-any-return]

    def channel(self, name: str) -> NDArray[np.float64]:
        """Any column of ``CHANNELS`` by name, e.g. ``result.channel("normal_force")``."""
        if name == "t":
            return self.t
        if name in STATE_NAMES[:4]:
            return self.states[..., STATE_NAMES.index(name)]
        if name in ("mu1_hat", "mu2_hat"):
            return self._group("estimates")[name]
        if name in REFERENCE_CHANNELS:
            return self._group("reference")[name]
        if name in CONTROL_CHANNELS:
            return self._group("control")[name]
        raise KeyError(name)

    def __getattr__(self, name: str) -> NDArray[np.float64]:
        if name in CHANNELS:
            return self.channel(name)
        raise AttributeError(name)

    @property
    def valid(self) -> NDArray[np.bool_]:
        """Mask of the samples up to the time the run stopped (shape of ``t`` or (T, N))."""
        finite = np.all(np.isfinite(self.states[..., :4]), axis=-1)
        ends = np.array([st.end_time for st in self.run_status])
        before = self.t[:, None] <= ends[None, :] + 1e-12
        return finite & (before if self.batch else before[:, 0])


REFERENCE_CHANNELS = ("y_d", "vy_d", "ay_d", "theta_d", "mu0")
CONTROL_CHANNELS = ("u1", "u2", "v_rel", "normal_force", "friction_force", "mu")


def _estimate_channels(t: NDArray[np.float64], states: NDArray[np.float64], scenario: Scenario) -> dict[
        str, NDArray[np.float64]]:
    """The estimates; NaN for the known-friction controller, which has none."""
    if scenario.controller.type is ControllerType.KNOWN:
        nan = np.full_like(t, np.nan)
        return {"mu1_hat": nan, "mu2_hat": nan}
    return {"mu1_hat": states[:, 4], "mu2_hat": states[:, 5]}


def _reference_channels(t: NDArray[np.float64], states: NDArray[np.float64], scenario: Scenario) -> dict[
        str, NDArray[np.float64]]:
    ref = scenario.trajectory.reference(t)
    mu0 = np.broadcast_to(scenario.plant.mu0(t), t.shape).astype(float)
    return {"y_d": np.asarray(ref.y_d), "vy_d": np.asarray(ref.v_d), "ay_d": np.asarray(ref.a_d),
            "theta_d": np.asarray(ref.theta_d), "mu0": mu0}


def _control_channels(t: NDArray[np.float64], states: NDArray[np.float64], scenario: Scenario) -> dict[
        str, NDArray[np.float64]]:
    ref = scenario.trajectory.reference(t)
    controller = scenario.controller.build()
    x = states[:, :4]
    with np.errstate(all="ignore"):
        if isinstance(controller, AdaptiveController):
            cmd = controller.evaluate(x, states[:, 4:], ref)
        else:
            cmd = controller.command(t, x, ref)
        plant = scenario.plant.derivative(t, x, cmd.u1, cmd.u2)
        ff = friction_force(plant.mu, cmd.u1, x[:, 2])
    return {"u1": np.asarray(cmd.u1), "u2": np.asarray(cmd.u2),
            "v_rel": np.asarray(plant.v_rel), "normal_force": np.asarray(plant.normal_force), "friction_force": ff,
            "mu": np.asarray(plant.mu)}

