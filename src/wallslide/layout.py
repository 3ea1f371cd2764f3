"""Where everything sits in the engine's arrays: the one place that says so.

Every other module reads states, estimates, events and solver statistics through the names here;
no bare index (``4:``, ``6``) appears anywhere else. This module imports nothing of the package, so
the engine, the result and the outputs can all depend on it without a cycle.

State vector of a run (last axis), in the paper's names and units::

    y (m), vy (m/s), theta (rad), omega (rad/s)      the plant, eq. (1)        PLANT_STATES
    <friction-law states>                            e.g. z (LuGre's bristles) FrictionLaw.states
    <actuator states>                                e.g. f1, f2 (N, lagged)   Actuator.states
    <controller states>                              e.g. mu1_hat, mu2_hat     Controller.estimates

The plant's four states come first and always in this order; the true wall's friction law may
carry states of its own (none for the static laws, such as eq. (2)), integrated with the plant;
so may the actuator (the rotor forces of lagged rotors, eq. (A4); none for the paper's ideal
vehicle); a controller may carry any number of states of its own (its estimates; zero for the
known-friction controller), stored last. :class:`StateLayout` describes one scenario's vector.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The plant's states in contact (eq. (1)): height, vertical velocity, tilt, angular velocity.
PLANT_STATES = ("y", "vy", "theta", "omega")
PLANT_UNITS = ("m", "m/s", "rad", "rad/s")
Y, VY, THETA, OMEGA = range(4)
N_PLANT = len(PLANT_STATES)


@dataclass(frozen=True)
class StateLayout:
    """The state vector of one scenario: the plant's states, the wall's friction states, the controller's.

    Attributes
    ----------
    controller : tuple of str
        Names of the controller's own states (its estimates), stored last.
    friction : tuple of str
        Names of the true friction law's states (none for a static law), stored after the plant's.
    actuator : tuple of str
        Names of the actuator's states (none for a static actuator), stored after the friction law's.
    """

    controller: tuple[str, ...] = ()
    friction: tuple[str, ...] = ()
    actuator: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        names = self.names
        if len(set(names)) != len(names):
            raise ValueError(f"state names must be unique, got {names}")

    @property
    def names(self) -> tuple[str, ...]:
        """All state names, in storage order."""
        return PLANT_STATES + tuple(self.friction) + tuple(self.actuator) + tuple(self.controller)

    @property
    def size(self) -> int:
        return N_PLANT + len(self.friction) + len(self.actuator) + len(self.controller)

    @property
    def plant(self) -> slice:
        """The plant's states ``(y, vy, theta, omega)``."""
        return slice(0, N_PLANT)

    @property
    def n_plant_states(self) -> int:
        """The plant's states, the friction law's and the actuator's: what the plant integrates."""
        return N_PLANT + len(self.friction) + len(self.actuator)

    @property
    def friction_states(self) -> slice:
        """The friction law's states (empty slice for a static law)."""
        return slice(N_PLANT, N_PLANT + len(self.friction))

    @property
    def actuator_states(self) -> slice:
        """The actuator's states (empty slice for a static actuator)."""
        start = N_PLANT + len(self.friction)
        return slice(start, start + len(self.actuator))

    @property
    def estimates(self) -> slice:
        """The controller's states (empty slice when it has none)."""
        start = N_PLANT + len(self.friction) + len(self.actuator)
        return slice(start, start + len(self.controller))

    @property
    def n_estimates(self) -> int:
        return len(self.controller)

    def index(self, name: str) -> int:
        """Position of a state by name; ``KeyError`` naming the known states otherwise."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no state '{name}' (states: {', '.join(self.names)})") from None


# --- events: the first time each broken assumption or solver failure is seen ----------------------
# Codes index the per-run event-time array (NaN = never happened).
EV_DIVERGED = 0  #: a state or the thrust became non-finite or larger than DIVERGENCE_LIMIT
EV_TILT = 1  #: theta left [0, pi/4] (Assumption 1); the run goes on
EV_CONTACT = 2  #: N = u1 sin(theta) <= 0: the in-contact model no longer applies
EV_DIVISOR = 3  #: the controller's divisor (cos(theta) - mu f sin(theta) in eq. (5)/(8)) reached 0
EV_MAX_STEPS = 4  #: the integrator took engine.max_steps steps without reaching the end
EV_STEP_COLLAPSED = 5  #: the step size fell below engine.min_step (the problem became too stiff or singular)
EV_NEWTON_FAILED = 6  #: fixed-step verification mode: Newton's iteration did not converge
EV_ESTIMATE_BOUND = 7  #: an estimate of a projected controller left B + varsigma at an output sample (checked after the run)
EV_INTERRUPTED = 8  #: the run was stopped on request (SIGINT/SIGTERM, wallslide.engine.request_stop)
EV_WALL_TIME = 9  #: the engine's call took longer than engine.max_wall_seconds of wall-clock time
#: a part returned a non-finite value from finite inputs: the controller (a command or an estimate rate),
#: the controller's model of the wall's law, the wall's law (its friction or its states' rates), the actuator
EV_NONFINITE_CONTROLLER = 10
EV_NONFINITE_MODEL_LAW = 11
EV_NONFINITE_PLANT_LAW = 12
EV_NONFINITE_ACTUATOR = 13
EVENT_NAMES = ("diverged", "tilt_out_of_range", "contact_lost", "divisor_nonpositive", "max_steps_reached",
               "step_size_collapsed", "newton_failed", "estimate_out_of_bound", "interrupted", "wall_time_exceeded",
               "controller_nonfinite", "model_law_nonfinite", "plant_law_nonfinite", "actuator_nonfinite")
N_EVENTS = len(EVENT_NAMES)
#: events after which the run stops (the in-contact model no longer applies, or the solver gave up)
TERMINATING = (EV_DIVERGED, EV_CONTACT, EV_DIVISOR, EV_MAX_STEPS, EV_STEP_COLLAPSED, EV_NEWTON_FAILED, EV_INTERRUPTED,
               EV_WALL_TIME, EV_NONFINITE_CONTROLLER, EV_NONFINITE_MODEL_LAW, EV_NONFINITE_PLANT_LAW,
               EV_NONFINITE_ACTUATOR)
#: the part that produced a non-finite value (0: none), as the kernels report it; event = EV_NONFINITE_CONTROLLER - 1 + part
PART_NONE, PART_CONTROLLER, PART_MODEL_LAW, PART_PLANT_LAW, PART_ACTUATOR = range(5)

# --- stop requests: the value of the flag the kernels read every few thousand steps (wallslide.engine.stop) -----
STOP_NONE, STOP_INTERRUPTED, STOP_WALL_TIME = 0, 1, 2
#: steps (continuous mode) or samples (digital mode) between two reads of the stop flag (a power of 2)
STOP_CHECK_INTERVAL = 1024
#: events the engine locates inside a step (the assumption holds at the start and fails at the end)
LOCATED = (EV_TILT, EV_CONTACT, EV_DIVISOR)

#: an estimate beyond the projection bound by more than this counts as having left it (numerical failure)
BOUND_TOLERANCE = 1e-9

#: magnitude beyond which a state or the thrust counts as diverged
DIVERGENCE_LIMIT = 1e8
#: a step-size collapse with the controller's divisor below this is the law's singularity at divisor = 0
#: (u1 grows as 1/divisor: 1000 times its nominal value here), reported as divisor_nonpositive
DIVISOR_SINGULAR = 1e-3

# --- solver statistics: one record per run -----------------------------------------------------------
STATS_DTYPE = np.dtype([("accepted_steps", np.int64), ("rejected_steps", np.int64),
                        ("rhs_evaluations", np.int64), ("jacobians", np.int64)], align=True)
STATS_FIELDS = tuple(STATS_DTYPE.names or ())


# --- flight (wallslide.supervisor): free flight, impacts, contact --------------------------------------
#: modes of the contact constraint (the ``mode`` column of a flight's trajectory)
MODE_FREE, MODE_CONTACT = 0, 1
MODE_NAMES = ("free", "contact")
#: phases of the supervisor (the ``phase`` column is the kind of the phase in force)
PHASE_HOVER, PHASE_APPROACH, PHASE_SETTLE, PHASE_SLIDE, PHASE_LEAVE = range(5)
PHASE_NAMES = ("hover", "approach", "settle", "slide", "leave")
WALL_PHASES = (PHASE_SETTLE, PHASE_SLIDE)  #: phases flown by the paper's (wall) controller
#: columns of a phase table row: kind, duration (s), x target (m), y target (m), speed (m/s), distance (m)
PH_KIND, PH_DURATION, PH_X, PH_Y, PH_SPEED, PH_DISTANCE = range(6)
PHASE_COLUMNS = 6
#: a flight's output row: x, vx, then the engine's state vector (StateLayout), then these
FLIGHT_LEADING = ("x", "vx")
FLIGHT_TRAILING = ("mode", "phase", "u1", "u2", "x_d", "y_d", "theta_ref", "normal_force")
N_FLIGHT_EXTRA = len(FLIGHT_LEADING) + len(FLIGHT_TRAILING)
#: transitions (summary.json ``transitions``): one row each
TR_IMPACT_REBOUND = 1  #: an impact with rebound (v_x+ = -e v_x-)
TR_IMPACT_CONTACT = 2  #: a plastic impact after which the cage stays on the wall (N > 0): contact mode
TR_IMPACT_PLASTIC_FREE = 3  #: a plastic impact with N <= 0: v_x = 0 at the wall, still free
TR_DETACH = 4  #: contact lost: the commanded N = u1 sin(theta) turned negative
TR_PHASE = 5  #: the supervisor switched phase
TR_CONTACT_LOST = 6  #: contact lost during a wall phase: the supervisor re-approaches
TRANSITION_NAMES = {TR_IMPACT_REBOUND: "impact_rebound", TR_IMPACT_CONTACT: "impact_contact",
                    TR_IMPACT_PLASTIC_FREE: "impact_plastic_free", TR_DETACH: "detach", TR_PHASE: "phase",
                    TR_CONTACT_LOST: "contact_lost"}
LOG_COLUMNS = ("t", "kind", "phase", "vx_before", "vx_after", "vy_before", "vy_after", "omega_before",
               "omega_after", "p_n", "p_t", "stick", "y")
N_LOG_COLUMNS = len(LOG_COLUMNS)
MAX_TRANSITIONS = 256  #: rows of the log kept per run (the count goes on: summary.json says if it was cut)
#: a flight run's info record: transitions counted
INFO_COUNT = 0
N_INFO = 1
#: a flight's engine state: the scenario's state vector with the cage centre's x and v_x (m, m/s) stored after
#: the actuator's states, so that the plant's states stay contiguous and the estimates last
FREE_STATES = ("x", "vx")
#: the supervisor's state of one flight (one record per run; fields read by name in the kernels):
#: the phase index and kind in force, when it began (s), its reference blends' duration (s), when it ends (s),
#: the slide time a settle blends toward (s), the anchor of its references (x, y in m, theta in rad), whether
#: the approach has pressed on after a first impact, whether it re-approaches after a contact lost in a wall
#: phase, whether it resumes an interrupted slide, when that slide began (s), when the contact mode began (s),
#: and the contact mode (MODE_FREE, MODE_CONTACT)
SUPERVISOR_DTYPE = np.dtype([(name, np.float64) for name in (
    "phase", "kind", "t0", "duration", "t_end", "settle_tau", "xa", "ya", "tha", "pressed", "reapproach",
    "resuming", "slide_t0", "contact_since", "mode")], align=True)
#: the channels a flight writes beside its states at every output sample (its trajectory's trailing columns)
N_FLIGHT_CHANNELS = len(FLIGHT_TRAILING)
