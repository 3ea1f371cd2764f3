"""Packing of the closed loop into flat arrays for the compiled kernels: the one place it is done.

State vector (last axis), in the paper's names and units::

    Y (m), VY (m/s), THETA (rad), OMEGA (rad/s), MU1 (mu1_hat), MU2 (mu2_hat)

Parameter vector: the plant's vehicle and wall law (prefix ``P_``), the controller's own model
(prefix ``C_``), the gains, the projection, two flags and the integrator tolerances. Time-varying
data (the desired trajectory's segment table and the mu0 schedules) travel in their own arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..control import ControllerType, EstimatorForm
from ..trajectories import SEGMENT_COLUMNS, T_START

STATE_NAMES = ("y", "vy", "theta", "omega", "mu1_hat", "mu2_hat")
Y, VY, THETA, OMEGA, MU1, MU2 = range(6)
N_STATE = 6

# plant: vehicle and wall law
P_M, P_J, P_R, P_G, P_A, P_C, P_E = range(0, 7)
# controller's own model
C_M, C_J, C_R, C_G, C_A, C_C, C_E = range(7, 14)
# gains
K2, K4, KP, KV, KTH, KOM, KE1, KE2 = range(14, 22)
# projection
PB, PVS, PEPS, PN = range(22, 26)
# flags (1.0 = true)
ADAPTIVE, PRINTED = 26, 27
# continuous-mode tolerances; digital-mode sample rate (Hz) and plant sub-step bound (s)
RTOL, ATOL, RATE, SUBSTEP_MAX = 28, 29, 30, 31
# continuous mode, verification only: a fixed step (s) with error control off (0 = adaptive)
FIXED_STEP = 32
# 1.0 when the controller's friction model (r, A, C, E) is the true one, so f is computed once
SAME_FRICTION = 33
N_PARAM = 34

# event codes: index into the per-run event-time array
EV_DIVERGED, EV_TILT, EV_CONTACT, EV_DIVISOR = range(4)
N_EVENTS = 4
#: events after which the in-contact model no longer applies, so the run stops
TERMINATING = (EV_DIVERGED, EV_CONTACT, EV_DIVISOR)

# counters
CNT_STEPS, CNT_REJECTED, CNT_RHS, CNT_JAC = range(4)
N_COUNTERS = 4


@dataclass(frozen=True)
class PackedRuns:
    """Everything the kernels need for a batch of runs (leading axis = run)."""

    z0: NDArray[np.float64]  # (N, 6)
    params: NDArray[np.float64]  # (N, N_PARAM)
    traj: NDArray[np.float64]  # (N, S, SEGMENT_COLUMNS), unused rows start at +inf
    mu0p_times: NDArray[np.float64]  # (N, K) plant mu0 switch times, +inf padded
    mu0p_values: NDArray[np.float64]  # (N, K + 1)
    mu0c_times: NDArray[np.float64]  # (N, L) controller's mu0 (known-friction controller)
    mu0c_values: NDArray[np.float64]  # (N, L + 1)

    @property
    def n_runs(self) -> int:
        return int(self.z0.shape[0])


def pack_params(scenario: "Scenario") -> NDArray[np.float64]:  # noqa: F821 - forward ref
    """The parameter vector of one scenario."""
    p = np.zeros(N_PARAM)
    veh, law = scenario.plant.vehicle, scenario.plant.law
    p[P_M], p[P_J], p[P_R], p[P_G] = veh.m, veh.J, veh.r, veh.g
    p[P_A], p[P_C], p[P_E] = law.A, law.C, law.E
    ctl = scenario.controller
    cveh, claw = ctl.model.vehicle, ctl.model.law
    p[C_M], p[C_J], p[C_R], p[C_G] = cveh.m, cveh.J, cveh.r, cveh.g
    p[C_A], p[C_C], p[C_E] = claw.A, claw.C, claw.E
    k = ctl.gains
    p[K2], p[K4], p[KP], p[KV], p[KTH], p[KOM], p[KE1], p[KE2] = (
        k.k2, k.k4, k.kp, k.kv, k.k_theta, k.k_omega, k.ke1, k.ke2)
    pr = ctl.projection
    p[PB], p[PVS], p[PEPS], p[PN] = pr.B, pr.varsigma, pr.epsilon, pr.n
    p[ADAPTIVE] = 1.0 if ctl.type is ControllerType.ADAPTIVE else 0.0
    p[PRINTED] = 1.0 if ctl.form is EstimatorForm.PRINTED else 0.0
    eng = scenario.engine
    p[RTOL], p[ATOL] = eng.rtol, eng.atol
    p[RATE] = eng.rate
    p[SUBSTEP_MAX] = eng.plant_substep
    p[FIXED_STEP] = eng.fixed_step if eng.fixed_step is not None else 0.0
    same = (veh.r, law.A, law.C, law.E) == (cveh.r, claw.A, claw.C, claw.E)
    p[SAME_FRICTION] = 1.0 if same else 0.0
    return p


def _pad_rows(tables: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    s_max = max(t.shape[0] for t in tables)
    out = np.zeros((len(tables), s_max, SEGMENT_COLUMNS))
    out[:, :, T_START] = math.inf
    for i, t in enumerate(tables):
        out[i, : t.shape[0]] = t
    return out


def _pad_schedules(schedules: list[tuple[tuple[float, ...], tuple[float, ...]]]) -> tuple[
        NDArray[np.float64], NDArray[np.float64]]:
    k_max = max(1, max(len(times) for times, _ in schedules))
    times = np.full((len(schedules), k_max), math.inf)
    values = np.zeros((len(schedules), k_max + 1))
    for i, (ts, vs) in enumerate(schedules):
        times[i, : len(ts)] = ts
        values[i, : len(vs)] = vs
        values[i, len(vs):] = vs[-1]
    return times, values


def pack_runs(scenarios: "list[Scenario]", z0: NDArray[np.float64]) -> PackedRuns:  # noqa: F821
    """Pack a list of scenarios (one per run, same duration and engine) with their initial states."""
    params = np.stack([pack_params(s) for s in scenarios])
    traj = _pad_rows([s.trajectory.table() for s in scenarios])
    mp_t, mp_v = _pad_schedules([(s.plant.mu0.switch_times, s.plant.mu0.values) for s in scenarios])
    mc_t, mc_v = _pad_schedules([(s.controller.mu0.switch_times, s.controller.mu0.values) for s in scenarios])
    return PackedRuns(np.ascontiguousarray(z0, dtype=float).reshape(len(scenarios), N_STATE), params, traj,
                      mp_t, mp_v, mc_t, mc_v)
