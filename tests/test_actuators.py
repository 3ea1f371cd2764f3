"""Actuators (docs/actuators.md): the allocation (A1)-(A3), the saturation policy, the motor lag (A4),
the ideal vehicle's identity with the paper's engine, the scenario files' checks."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import wallslide as ws
from wallslide import config
from wallslide.actuators import (
    REALISTIC,
    Ideal,
    LaggedRotors,
    Rotors,
    allocate,
    desaturate,
    wrench,
)

from .helpers import shared_files

F_MIN, F_MAX, L = 0.0, 9.81, 0.17
DATA = Path(__file__).parent / "data"


# --- allocation and saturation (pure functions) --------------------------------------------------------
def test_allocation_is_the_exact_inverse_of_the_wrench_when_unsaturated() -> None:
    """Inside the limits, eq. (A3) then (A1)-(A2) gives the command back to rounding (2 ulp), the
    desaturation changes nothing, and the static rotors pass the command through bit for bit."""
    rng = np.random.default_rng(3)
    rotors = Rotors(F_MIN, F_MAX, L)
    checked = 0
    for _ in range(2000):
        u1, u2 = rng.uniform(0.0, 2 * F_MAX), rng.uniform(-1.7, 1.7)
        f1, f2 = allocate(u1, u2, L)
        if not (F_MIN <= f1 <= F_MAX and F_MIN <= f2 <= F_MAX):
            continue
        checked += 1
        a1, a2 = wrench(f1, f2, L)
        assert abs(a1 - u1) <= 4e-16 * max(1.0, abs(u1)) and abs(a2 - u2) <= 4e-16 * 2 * F_MAX * L
        assert desaturate(u1, u2, F_MIN, F_MAX, L) == (f1, f2, 0.0)
        assert rotors.apply(u1, u2) == (u1, u2)  # exactly
    assert checked > 900  # of 2000 draws
    # a worked number: hover thrust 9.81 N with 0.17 N m of torque -> 4.405 N and 5.405 N
    f1, f2 = allocate(9.81, 0.17, L)
    assert math.isclose(f1, 4.405, abs_tol=1e-12) and math.isclose(f2, 5.405, abs_tol=1e-12)


def test_saturation_keeps_the_torque_and_moves_the_thrust_first() -> None:
    """Too much thrust: the torque is kept exactly, the thrust gives way (one rotor at f_max)."""
    u1, u2 = 25.0, 0.5
    f1, f2, sat = desaturate(u1, u2, F_MIN, F_MAX, L)
    assert sat == 1.0
    assert f2 == F_MAX and F_MIN <= f1 < F_MAX
    assert math.isclose(L * (f2 - f1), u2, rel_tol=1e-13)
    assert math.isclose(f1 + f2, 2 * F_MAX - u2 / L, rel_tol=1e-13)  # 16.679 N of 25 N
    # too little thrust: raised until the lower rotor sits at f_min, torque kept (airmode)
    f1, f2, sat = desaturate(0.5, -0.5, F_MIN, F_MAX, L)
    assert sat == 1.0 and f2 == F_MIN
    assert math.isclose(L * (f2 - f1), -0.5, rel_tol=1e-13)
    assert math.isclose(f1 + f2, 0.5 / L, rel_tol=1e-13)  # 2.94 N, more than the 0.5 N asked
    # a torque beyond the span: cut to l (f_max - f_min), rotors at both limits
    f1, f2, sat = desaturate(10.0, 3.0, F_MIN, F_MAX, L)
    assert (f1, f2, sat) == (F_MIN, F_MAX, 1.0)
    f1, f2, sat = desaturate(10.0, -3.0, 1.0, F_MAX, L)
    assert (f1, f2, sat) == (F_MAX, 1.0, 1.0)


def test_saturation_clips_within_limits_and_keeps_u2_whenever_possible() -> None:
    """Over a sweep of commands: every force within [f_min, f_max]; the torque exact whenever
    |u2| / l <= f_max - f_min; the thrust too whenever it fits beside that torque."""
    f_min, f_max = 0.5, 9.81
    rng = np.random.default_rng(7)
    kept_torque = kept_both = 0
    for _ in range(5000):
        u1, u2 = rng.uniform(-10.0, 40.0), rng.uniform(-3.0, 3.0)
        f1, f2, sat = desaturate(u1, u2, f_min, f_max, L)
        assert f_min <= f1 <= f_max and f_min <= f2 <= f_max
        d = abs(u2) / L
        if d <= f_max - f_min:
            kept_torque += 1
            assert math.isclose(L * (f2 - f1), u2, rel_tol=1e-12, abs_tol=1e-12)
            if 2 * f_min + d <= u1 <= 2 * f_max - d:
                kept_both += 1
                assert math.isclose(f1 + f2, u1, rel_tol=1e-12, abs_tol=1e-12)
        else:
            assert sat == 1.0 and {f1, f2} == {f_min, f_max}
    assert kept_torque > 2000 and kept_both > 400  # of 5000 draws (2622 and 487 with this seed)


# --- the scenario file --------------------------------------------------------------------------------
def _piecewise(actuator: str) -> str:
    text = config.builtin_text("piecewise")
    return text.replace("[friction]", actuator + "\n\n[friction]", 1)


def test_actuator_section_builds_the_actuators_and_places_the_rotor_states_in_the_layout() -> None:
    s = ws.loads_scenario(_piecewise('[actuator]\npreset = "realistic"'))
    assert s.plant.actuator == REALISTIC == LaggedRotors(0.0, 9.81, 0.17, 0.02)
    assert s.layout.names == ("y", "vy", "theta", "omega", "f1", "f2", "mu1_hat", "mu2_hat")
    assert s.layout.actuator_states == slice(4, 6) and s.layout.estimates == slice(6, 8)
    s0 = ws.loads_scenario(_piecewise('[actuator]\ntype = "rotors"\nf_max = 12.0'))
    assert s0.plant.actuator == Rotors(0.0, 12.0, 0.17) and s0.layout.size == 6
    s1 = ws.loads_scenario(_piecewise('[actuator]\npreset = "realistic"\ntau_m = 0.0'))
    assert type(s1.plant.actuator) is Rotors
    assert ws.load_scenario("piecewise").plant.actuator == Ideal()
    for s2 in (s, s0, s1):  # the written configuration reads back to the same scenario
        assert ws.loads_scenario(ws.dump_scenario(s2)) == s2
    # the initial rotor forces are the set-points of the first command: no start-up transient
    z0 = s.draw_initial_state()
    cmd = s.controller.command(0.0, z0[:4], z0[6:], s.reference0())
    np.testing.assert_allclose(z0[4:6], allocate(float(cmd.u1), float(cmd.u2), 0.17), rtol=1e-15)


BAD = [
    ('[actuator]\ntype = "rotors"\nf_min = 5.0\nf_max = 2.0', "actuator.f_min = 5.0: must not exceed f_max = 2 N"),
    ('[actuator]\ntype = "rotors"\ntau_m = -0.01', "actuator.tau_m = -0.01: must be >= 0 s"),
    ('[actuator]\npreset = "realistic"\ntau = 0.02', "unknown key 'actuator.tau' (did you mean 'actuator.tau_m'?)"),
    ('[actuator]\npreset = "fast"', 'actuator.preset = "fast": must be one of ideal, realistic'),
    ('[actuator]\ntype = "jet"', 'actuator.type = "jet": unknown actuator \'jet\''),
    ('[actuator]\ntype = "rotors"\nf_max = "big"', 'actuator.f_max = "big": must be a number'),
    ('[actuator]\ntype = "rotors"\nl = 0.0', "actuator.l = 0.0: must lie in [1e-06, 1000] m"),
]


@pytest.mark.parametrize("section,message", BAD, ids=[b[1][:30] for b in BAD])
def test_bad_actuator_input_is_one_config_error_naming_key_and_value(section: str, message: str) -> None:
    with pytest.raises(ws.ConfigError) as err:
        ws.loads_scenario(_piecewise(section))
    assert message in str(err.value) and "\n" not in str(err.value)


def test_bad_actuator_input_exits_2_from_the_command_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(_piecewise('[actuator]\ntype = "rotors"\nf_min = 5.0\nf_max = 2.0'))
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    r = subprocess.run([sys.executable, "-m", "wallslide", "run", str(bad), "--out", str(tmp_path / "out")],
                       capture_output=True, text=True, env=env, timeout=300, check=False)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == ["wallslide: error: actuator.f_min = 5.0: must not exceed f_max = 2 N"]
    assert not (tmp_path / "out").exists()


# --- the engine -----------------------------------------------------------------------------------------
def test_ideal_actuator_reproduces_the_paper_scenario_exactly() -> None:
    """The default (ideal) vehicle and an explicit ``[actuator] type = "ideal"`` give the stored states of
    the paper's piecewise run to 1e-12 m (as test_regression); rotors whose limits are never reached take
    the actuator's non-trivial code path and give the same numbers bit for bit."""
    stored = np.load(DATA / "states_before_open_core.npz")["piecewise/adaptive-certified/continuous/states"]
    default = ws.simulate(ws.load_scenario("piecewise"))
    explicit = ws.simulate(ws.loads_scenario(_piecewise('[actuator]\ntype = "ideal"')))
    np.testing.assert_array_equal(default.states, explicit.states)
    np.testing.assert_allclose(default.states[::25], stored[:, :6], rtol=0, atol=1e-12)
    wide = ws.simulate(ws.loads_scenario(_piecewise('[actuator]\ntype = "rotors"\nf_min = -1e5\nf_max = 1e5')))
    np.testing.assert_array_equal(wide.states, default.states)
    assert ws.run_metrics(default).time_rotor_saturated == 0.0
    assert ws.run_metrics(wide).time_rotor_saturated == 0.0
    # the reported rotor forces of the ideal vehicle are eq. (A3) of its commands
    np.testing.assert_allclose(default.f1 + default.f2, default.u1, rtol=1e-14)
    np.testing.assert_allclose(0.17 * (default.f2 - default.f1), default.u2, atol=1e-14)


STEP_LAW = '''
from dataclasses import dataclass

import wallslide as ws


@dataclass(frozen=True)
class StepGains:
    u1: float = 12.0  # N


@ws.jitable
def step_law(t, state, estimates, ref, model, gains):
    return ws.Command(gains.u1, 0.0, 1.0, ())


@dataclass(frozen=True)
class StepThrust(ws.Controller):
    name = "constant thrust"
    Gains = StepGains
    law = staticmethod(step_law)
'''


@pytest.mark.parametrize("mode", ["continuous", "digital"])
def test_motor_lag_step_response_is_first_order(tmp_path: Path, mode: str) -> None:
    """A step of the commanded thrust from 4 N (both rotors at 2 N) to 12 N: the applied thrust
    f1 + f2 follows 12 - 8 exp(-t / tau_m) within 2e-6 N (continuous: the integrator's tolerance;
    digital: RK4 on 0.5-ms sub-steps of the held command), and each rotor 6 - 4 exp(-t / tau_m)."""
    step = shared_files({"step.py": STEP_LAW}) / "step.py"  # one file for both modes: compiled once
    text = config.builtin_text("sine").replace('type = "adaptive"', f'type = "{step}:StepThrust"')
    text = text.replace("[friction]", '[actuator]\ntype = "rotors"\ntau_m = 0.02\n\n[friction]', 1)
    text = text.replace('preset = "certified"', "u1 = 12.0").replace("duration = 20.0", "duration = 0.1")
    text = text.replace("output_interval = 0.01", "output_interval = 0.001").replace("mu1_hat = 0.0", "")
    text = text.replace("mu2_hat = 0.0", "").replace("estimator_form = \"derived\"", "")
    text = text.replace('mode = "continuous"', f'mode = "{mode}"')
    src = tmp_path / "step.toml"
    src.write_text(text)
    s = ws.load_scenario(src)
    assert s.layout.names == ("y", "vy", "theta", "omega", "f1", "f2")
    z0 = np.array([1.0, 0.0, 0.3, 0.0, 2.0, 2.0])
    r = ws.simulate(s, z0)
    assert r.status.ok
    expected = 12.0 - 8.0 * np.exp(-r.t / 0.02)
    assert np.max(np.abs(r.f1 + r.f2 - expected)) < 2e-6
    assert np.max(np.abs(r.f1 - (6.0 - 4.0 * np.exp(-r.t / 0.02)))) < 1e-6
    assert np.max(np.abs(r.f2 - r.f1)) < 1e-9
    assert abs(float((r.f1 + r.f2)[20]) - (12.0 - 8.0 * math.exp(-1.0))) < 2e-6  # t = tau_m: 63.2 % of the step


def test_rotor_limits_scenario_saturates_and_writes_the_rotor_forces(tmp_path: Path) -> None:
    """The built-in rotor-limits scenario: forces within their limits at every sample, the command cut
    to them for a measured time, and trajectory.csv with f1, f2 right after u1, u2."""
    s = ws.load_scenario("rotor-limits")
    r = ws.simulate(s)
    assert r.status.ok
    assert np.all((r.f1 >= 0.0) & (r.f1 <= 9.81) & (r.f2 >= 0.0) & (r.f2 <= 9.81))
    m = ws.run_metrics(r)
    assert m.time_rotor_saturated is not None and 1.0 < m.time_rotor_saturated < 10.0
    from wallslide.outputs import write_run

    write_run(tmp_path / "out", r, figures=True)
    header = (tmp_path / "out" / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[header.index("u1"):header.index("u1") + 4] == ["u1", "u2", "f1", "f2"]
    assert header.count("f1") == 1 and "rotor_saturated" in header
    assert (tmp_path / "out" / "rotor_forces.png").stat().st_size > 10_000


def test_the_documented_plugin_actuator_runs_from_a_scenario_file(tmp_path: Path) -> None:
    """docs/actuators.md's CappedThrust, as a user's file: compiled into the engine, the thrust capped
    at 12 N (the ideal run asks for up to 16.2 N on piecewise), time saturated measured."""
    doc = (Path(__file__).resolve().parents[1] / "docs" / "actuators.md").read_text()
    block = doc.split("```python\n", 1)[1].split("```", 1)[0]
    (tmp_path / "capped.py").write_text(block)
    src = tmp_path / "s.toml"
    src.write_text(_piecewise('[actuator]\ntype = "capped.py:CappedThrust"\nu1_max = 12.0'))
    s = ws.load_scenario(src)
    assert s.plant.actuator.u1_max == 12.0 and s.layout.size == 6
    r = ws.simulate(s)
    applied = r.f1 + r.f2
    assert np.nanmax(r.u1) > 12.5 and np.nanmax(applied) <= 12.0 + 1e-12
    np.testing.assert_allclose(applied, np.minimum(r.u1, 12.0), rtol=1e-14)
    assert ws.run_metrics(r).time_rotor_saturated > 0.1
    again = ws.loads_scenario(ws.dump_scenario(s))  # the written configuration names the file absolutely
    assert again == s


def test_digital_mode_refuses_a_plant_substep_longer_than_the_motor_lag() -> None:
    text = _piecewise('[actuator]\npreset = "realistic"').replace('mode = "continuous"', 'mode = "digital"')
    text = text.replace("rate = 1000.0 ", "plant_substep = 0.05\nrate = 1000.0 ")
    with pytest.raises(ws.ConfigError, match=r"engine.plant_substep = 0.05: must not exceed actuator.tau_m = 0.02 s"):
        ws.loads_scenario(text)


def test_the_ideal_actuator_generates_no_actuator_code() -> None:
    """The generator's source for the paper's vehicle: ``actuate`` returns the command and the flow is
    empty, so the kernels are eq. (1)'s (docs/actuators.md, "Cost for the paper's vehicle")."""
    from wallslide.engine.kernels import Parts

    ideal = Parts.of(ws.load_scenario("piecewise")).actuator_code()
    assert "def actuate(z, u1, u2, params):\n    return u1, u2, ()" in ideal
    assert "def actuator_flow(rates, dz):\n    return None" in ideal
    lagged = Parts.of(ws.load_scenario("rotor-limits")).actuator_code()
    assert "actuator_apply(u1, u2, (z[4], z[5], ), params.actuator)" in lagged
    assert "dz[4] = rates[0]\n    dz[5] = rates[1]" in lagged


def test_docstring_examples_of_the_actuators() -> None:
    import doctest

    from wallslide.actuators import rotors

    result = doctest.testmod(rotors)
    assert result.attempted >= 3 and result.failed == 0
