"""wallslide: a caged quadrotor sliding along a wall, after Bai et al., "Wall-contact sliding control
strategy for a 2D caged quadrotor".

The building blocks, each citing the paper's equations:

- :class:`Vehicle`, :class:`WallContactPlant` - the sliding dynamics, eq. (1);
- :class:`MagicFormula`, :class:`Mu0Schedule` - the friction model, eq. (2);
- :class:`KnownFrictionController` - eqs. (5)-(6); :class:`AdaptiveController` - eqs. (8)-(9) with
  the estimators (14)-(15) and the smooth projection (10)-(11), :class:`Projection`;
- :class:`Gains` and :data:`PRESETS` (``paper`` = Table 1, ``certified`` = Table 1 with k2 = 1);
- trajectories :class:`SineTrajectory`, :class:`PiecewiseTrajectory`, :class:`ConstantVelocityTrajectory`;
- :class:`Scenario` (what a TOML file describes), :func:`load_scenario`, and :func:`simulate`.

Example
-------
>>> import wallslide as ws
>>> scenario = ws.load_scenario("sine")
>>> result = ws.simulate(scenario)            # initial state drawn with the scenario's seed
>>> result.status.message
'completed'
>>> float(abs(result.y - result.y_d)[result.t >= 3].max()) < 0.1
True
"""

from __future__ import annotations

__version__ = "0.1.0"

from .config import ConfigError, dumps as dump_scenario, load as load_scenario, loads as loads_scenario
from .control import (AdaptiveController, Command, ControllerModel, ControllerType, EstimatorForm,
                      KnownFrictionController)
from .dynamics import Vehicle, WallContactPlant, friction_force, normal_force, relative_velocity, sliding_dynamics
from .engine import simulate, simulate_runs
from .friction import MagicFormula, Mu0Schedule, magic_formula
from .gains import PRESETS, Gains, certificate_failures
from .metrics import RunMetrics, run_metrics
from .projection import Projection, projected_euler_step, smooth_projection
from .result import RunStatus, SimulationResult, Status
from .scenario import ControllerSpec, EngineSettings, InitialConditions, Mode, Scenario
from .trajectories import ConstantVelocityTrajectory, PiecewiseTrajectory, Reference, Segment, SineTrajectory

__all__ = [
    "AdaptiveController", "Command", "ConfigError", "ConstantVelocityTrajectory", "ControllerModel",
    "ControllerSpec", "ControllerType", "EngineSettings", "EstimatorForm", "Gains", "InitialConditions",
    "KnownFrictionController", "MagicFormula", "Mode", "Mu0Schedule", "PRESETS", "PiecewiseTrajectory",
    "Projection", "Reference", "RunMetrics", "RunStatus", "Scenario", "Segment", "SimulationResult",
    "SineTrajectory", "Status", "Vehicle", "WallContactPlant", "__version__", "certificate_failures",
    "dump_scenario", "friction_force", "load_scenario", "loads_scenario", "magic_formula", "normal_force",
    "projected_euler_step", "relative_velocity", "run_metrics", "simulate", "simulate_runs",
    "sliding_dynamics", "smooth_projection",
]
