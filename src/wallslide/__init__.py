"""wallslide: a caged quadrotor sliding along a wall, after Bai et al., "Wall-contact sliding control
strategy for a 2D caged quadrotor".

The building blocks, each citing the paper's equations:

- :class:`Vehicle`, :class:`WallContactPlant` - the sliding dynamics, eq. (1);
- actuators (plug-ins of :class:`Actuator`, docs/actuators.md): :class:`Ideal` (the paper's vehicle,
  the default), :class:`Rotors` (two rotors with force limits) and :class:`LaggedRotors` (with
  first-order motor lag);
- friction laws (plug-ins of :class:`FrictionLaw`): :class:`MagicFormula`, eq. (2), and
  :class:`SmoothedCoulomb`; :class:`Mu0Schedule`;
- controllers (plug-ins of :class:`Controller`, returning a :class:`Command`):
  :class:`KnownFrictionController` - eqs. (5)-(6); :class:`AdaptiveController` - eqs. (8)-(9)
  with the estimators (14)-(15) and the smooth projection (10)-(11), :class:`Projection`;
- :class:`Gains` and :data:`PRESETS` (``paper`` = Table 1, ``certified`` = Table 1 with k2 = 1);
- trajectories :class:`SineTrajectory`, :class:`PiecewiseTrajectory`, :class:`ConstantVelocityTrajectory`;
- :class:`Scenario` (what a TOML file describes), :func:`load_scenario`, and :func:`simulate`;
- flights to, along and away from the wall (docs/flight.md): :func:`fly` a scenario with a
  :class:`FlightPlan` of :class:`Phase` s, the free-flight :class:`FlightGains`, the :func:`impact` law.

Examples
--------
>>> import wallslide as ws
>>> scenario = ws.load_scenario("sine")
>>> result = ws.simulate(scenario)            # initial state drawn with the scenario's seed
>>> result.status.message
'completed'
>>> float(abs(result.y - result.y_d)[result.t >= 3].max()) < 0.1
True
"""

from __future__ import annotations

from ._version import __version__

from ._jit import jitable
from .actuators import Actuator, Ideal, LaggedRotors, Rotors
from .config import dumps as dump_scenario, load as load_scenario, loads as loads_scenario
from .controllers import (AdaptiveController, Command, Controller, ControllerModel, EstimatorForm,
                          KnownFrictionController, ModelView)
from .dynamics import Vehicle, WallContactPlant, friction_force, normal_force, relative_velocity, sliding_dynamics
from .engine import PythonFallbackWarning, simulate, simulate_runs
from .errors import (ConfigError, InputError, OutputError, ParameterError, PluginError, SolverError,
                     WallslideError)
from .flight import FlightResult, fly, fly_runs
from .flightplan import FlightPlan, Phase
from .freeflight import FlightGains
from .impact import ImpactOutcome, impact
from .friction import FrictionLaw, MagicFormula, Mu0Schedule, SmoothedCoulomb, magic_formula
from .gains import PRESETS, Gains, certificate_failures
from .layout import StateLayout
from .metrics import RunMetrics, run_metrics
from .projection import Projection, projected_euler_step, smooth_projection
from .result import RunStatus, SimulationResult, Status
from .scenario import EngineSettings, InitialConditions, Mode, Scenario
from .sensors import Sensors
from .trajectories import ConstantVelocityTrajectory, PiecewiseTrajectory, Reference, Segment, SineTrajectory

__all__ = [
    "Actuator", "AdaptiveController", "Command", "ConfigError", "ConstantVelocityTrajectory", "Controller",
    "ControllerModel", "EngineSettings", "EstimatorForm", "FlightGains", "FlightPlan", "FlightResult", "FrictionLaw",
    "Gains", "Ideal", "ImpactOutcome", "InitialConditions", "KnownFrictionController", "LaggedRotors", "Phase",
    "fly", "fly_runs", "impact", "InputError", "OutputError", "SolverError", "WallslideError",
    "MagicFormula", "Mode", "ModelView", "Mu0Schedule", "PRESETS", "ParameterError", "PiecewiseTrajectory",
    "PluginError", "Projection", "PythonFallbackWarning", "Reference", "Rotors", "RunMetrics", "RunStatus", "Scenario",
    "Segment", "Sensors", "SimulationResult", "SineTrajectory", "SmoothedCoulomb", "StateLayout", "Status", "Vehicle",
    "WallContactPlant", "__version__", "certificate_failures", "dump_scenario", "friction_force", "jitable",
    "load_scenario", "loads_scenario", "magic_formula", "normal_force", "projected_euler_step",
    "relative_velocity", "run_metrics", "simulate", "simulate_runs", "sliding_dynamics", "smooth_projection",
]
