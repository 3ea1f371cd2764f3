"""The one hybrid engine (wallslide.engine.hybrid): every part in every mode of a flight, checked against its law.

The study a contact-drone engineer asks first: the realistic vehicle (rotor limits, 20-ms motor lag) with the
datasheet sensors and the tilt guard flies into a Stribeck wall in digital mode, and the same vehicle into a LuGre
wall in continuous mode. Both must complete with their impacts, and every physical check holds: no penetration,
restitution, the Coulomb cone, kinetic energy never gained at an impact, LuGre's bristles within 1/sigma0.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace

import numpy as np
import pytest

from wallslide import config
from wallslide.flight import draw_flight_state, fly, fly_runs
from wallslide.impact import kinetic_energy
from wallslide.layout import MODE_CONTACT


def realistic(mode: str, law: str, sensors: bool) -> str:
    """``approach`` with the realistic vehicle, the tilt guard, a wall of ``law`` and (digital) the sensors."""
    text = config.builtin_text("approach")
    text = re.sub(r"\[friction\][^\[]*", f'[friction]\nlaw = "{law}"\nmu0 = 0.3\n\n', text, count=1)
    text = text.replace("[controller]", "[controller]\ntilt_limits = [0.05, 0.7]", 1)
    text = text.replace('mode = "continuous"', f'mode = "{mode}"', 1)
    return text + '\n[actuator]\npreset = "realistic"\n' + ("\n[sensors]\n" if sensors else "")


@pytest.fixture(scope="module")
def stribeck_digital():  # type: ignore[no-untyped-def]
    scenario = config.loads(realistic("digital", "stribeck", sensors=True))
    assert scenario.sensors.enabled and scenario.controller.tilt_guard is not None
    assert type(scenario.plant.actuator).__name__ == "LaggedRotors" and scenario.plant.actuator.tau_m == 0.02
    return fly(scenario)


@pytest.fixture(scope="module")
def lugre_continuous():  # type: ignore[no-untyped-def]
    return fly(config.loads(realistic("continuous", "lugre", sensors=False)))


BOTH = ["stribeck_digital", "lugre_continuous"]


@pytest.mark.parametrize("which", BOTH)
def test_the_realistic_vehicle_flies_the_whole_manoeuvre(which, request):
    """Approach, rebounds, plastic contact, settle, slide, leave and detachment, in that order; completed."""
    res = request.getfixturevalue(which)
    assert res.stop_reason == ["completed"]
    kinds = [d["kind"] if d["kind"] != "phase" else d["phase_kind"] for d in res.transitions[0]]
    assert kinds[0] == "approach" and "impact_rebound" in kinds
    assert kinds.index("impact_contact") < kinds.index("settle") < kinds.index("slide") < kinds.index("leave")
    assert kinds[-1] == "detach"
    assert np.all(np.isfinite(res.rows[0]))


@pytest.mark.parametrize("which", BOTH)
def test_no_penetration_and_on_the_wall_exactly_in_contact(which, request):
    res = request.getfixturevalue(which)
    gap = res.gap()
    contact = res.column("mode") == MODE_CONTACT
    assert gap.min() >= -1e-9
    assert contact.sum() > 100 and np.all(np.abs(gap[contact]) <= 1e-12)
    assert np.all(res.column("vx")[contact] == 0.0)
    assert np.all(res.column("normal_force")[contact] >= -1e-9)


@pytest.mark.parametrize("which", BOTH)
def test_every_impact_obeys_restitution_the_cone_and_never_gains_energy(which, request):
    res = request.getfixturevalue(which)
    s = res.scenarios[0]
    veh, e, vp, mu0 = s.plant.vehicle, s.flight.restitution, s.flight.plastic_speed, s.plant.mu0.values[0]
    impacts = [d for d in res.transitions[0] if d["kind"].startswith("impact")]
    assert len(impacts) >= 2
    for d in impacts:
        speed = -d["vx_before"]
        assert speed >= 0.0
        assert d["vx_after"] == pytest.approx(0.0 if speed < vp else e * speed, rel=1e-14, abs=0.0)
        assert d["p_n"] == pytest.approx((1.0 + (0.0 if speed < vp else e)) * veh.m * speed, rel=1e-14)
        assert abs(d["p_t"]) <= mu0 * d["p_n"] * (1 + 1e-12) + 1e-15
        before = kinetic_energy(d["vx_before"], d["vy_before"], d["omega_before"], veh.m, veh.J)
        after = kinetic_energy(d["vx_after"], d["vy_after"], d["omega_after"], veh.m, veh.J)
        assert after <= before * (1 + 1e-12)
        if d["stick"]:
            assert abs(d["vy_after"] - veh.r * d["omega_after"]) < 1e-12


def test_lugre_bristles_stay_within_their_bound_in_a_flight(lugre_continuous):
    """|z| <= 1/sigma0 (the steady bristle deflection at sliding, m), also across impacts and free flight."""
    law = lugre_continuous.scenarios[0].plant.law
    z = lugre_continuous.column("z")
    assert np.nanmax(np.abs(z)) <= 1.0 / law.sigma0 * (1 + 1e-9)
    assert np.nanmax(np.abs(z)) > 0.1 / law.sigma0  # the wall's states did move in contact


def test_the_tilt_guard_holds_the_tilt_on_the_wall(stribeck_digital):
    """In the slide phase the tilt stays inside the guard's interval [0.05, 0.7] rad (with the sensors' noise)."""
    res = stribeck_digital
    slide = (res.column("phase") == 3) & (res.column("mode") == MODE_CONTACT)
    theta = res.column("theta")[slide]
    assert slide.sum() > 1000
    assert theta.min() >= 0.05 - 0.01 and theta.max() <= 0.7


def test_sensors_reach_a_flight_reproducibly():
    """Sensor noise is drawn from the run's seed: the same seed flies the same numbers, another seed or no sensors
    others (the same parts as the Stribeck flight above, so no new kernels)."""
    scenario = config.loads(realistic("digital", "stribeck", sensors=True).replace("duration = 25.0", "duration = 9.0",
                                                                                    1))
    a, b, other = fly(scenario), fly(scenario), fly(scenario, seed=2)
    np.testing.assert_array_equal(a.rows, b.rows)
    assert not np.array_equal(a.rows, other.rows)
    quiet = fly(replace(scenario, sensors=replace(scenario.sensors, enabled=False)))
    assert 0 < np.nanmax(np.abs(a.column("theta") - quiet.column("theta"))) < 0.05


def test_fly_runs_names_bad_starts():
    """A start of the wrong shape, a non-finite one or one inside the wall: ValueErrors naming the argument."""
    s = config.load("approach")
    z0, w0 = draw_flight_state(s, np.random.default_rng(1))
    with pytest.raises(ValueError, match=r"z0 must have shape \(1, 6\)"):
        fly_runs([s], z0[None, :3], w0[None, :])
    with pytest.raises(ValueError, match=r"w0 must have shape \(1, 2\)"):
        fly_runs([s], z0[None, :], w0[None, :1])
    with pytest.raises(ValueError, match="z0 must be finite"):
        fly_runs([s], np.full((1, z0.size), math.nan), w0[None, :])
    with pytest.raises(ValueError, match="starts inside the wall"):
        fly_runs([s], z0[None, :], np.array([[0.1, 0.0]]))


PD_FLIGHT = '''
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import wallslide
from wallslide.controllers.free_flight import FlightCommand, FreeFlightController


@dataclass(frozen=True)
class PDGains:
    kp: float = 2.0
    kd: float = 3.0
    k_theta: float = 300.0
    k_omega: float = 40.0


@wallslide.jitable
def pd_law(t, state, ref, model, gains):
    x, vx, y, vy, theta, omega = state
    fx = model.m * (ref.ax_d + gains.kp * (ref.x_d - x) + gains.kd * (ref.vx_d - vx))
    fy = model.m * (ref.ay_d + gains.kp * (ref.y_d - y) + gains.kd * (ref.vy_d - vy) + model.g)
    theta_ref = math.atan2(-fx, fy)
    u1 = -fx * math.sin(theta) + fy * math.cos(theta)
    u2 = model.J * (-gains.k_theta * (theta - theta_ref) - gains.k_omega * omega)
    return FlightCommand(u1, u2, theta_ref)


@dataclass(frozen=True)
class PDFlight(FreeFlightController):
    name: ClassVar[str] = "pd"
    Gains: ClassVar[type] = PDGains
    law: ClassVar[Any] = staticmethod(pd_law)
    gains: Any = field(default_factory=PDGains)
'''


def _with_flight_controller(spec: str, gains: str) -> str:
    text = config.builtin_text("approach").replace('mode = "continuous"', 'mode = "digital"', 1)
    text = text.replace("duration = 25.0", "duration = 9.0", 1)
    text = re.sub(r'controller = "position" .*\n', f'controller = "{spec}"\n', text, count=1)
    return re.sub(r"\[flight\.gains\][^\[]*", f'[flight.gains]\n{gains}\n\n', text, count=1)


def test_a_plugin_flies_the_free_flight_phases(tmp_path):
    """A free-flight controller from a file, through the same protocol and kernels as the built-in one: it flies
    the approach to the wall (an impact, then contact) with its own gains, and other numbers than the built-in's."""
    (tmp_path / "pd.py").write_text(PD_FLIGHT)
    path = tmp_path / "pd_approach.toml"
    path.write_text(_with_flight_controller("pd.py:PDFlight", "kp = 2.0\nkd = 3.0"))
    scenario = config.load(path)
    assert type(scenario.flight.controller).__name__ == "PDFlight" and scenario.flight.gains.kd == 3.0
    res = fly(scenario)
    builtin = fly(config.loads(_with_flight_controller("position", "")))
    assert res.stop_reason == ["completed"]
    kinds = [d["kind"] for d in res.transitions[0]]
    assert "impact_contact" in kinds and res.gap().min() >= -1e-9
    first = next(d["t"] for d in res.transitions[0] if d["kind"].startswith("impact"))
    first_builtin = next(d["t"] for d in builtin.transitions[0] if d["kind"].startswith("impact"))
    assert abs(first - first_builtin) > 1e-3  # its own law flew it


def test_a_free_flight_gain_of_another_controller_is_refused():
    with pytest.raises(config.ConfigError, match=r"flight\.gains\.kp = 2(\.0)?: is not a gain of PositionController"):
        config.loads(_with_flight_controller("position", "kp = 2.0"))
    with pytest.raises(config.ConfigError, match=r"flight\.controller = .nosuch.: unknown flight controller"):
        config.loads(_with_flight_controller("nosuch", ""))


def test_a_flight_driven_sample_by_sample_from_outside_is_the_engines_run():
    """The per-sample kernels other tools drive a flight with (the Gym environment, the MuJoCo cross-check):
    flight_control_sample then flight_hold_sample, sample after sample, give the engine's digital flight exactly."""
    from wallslide.engine.inputs import solver_settings
    from wallslide.engine.kernels import Parts, kernels_for
    from wallslide.flight import engine_state, pack_flights

    s = config.loads(_with_flight_controller("position", ""))
    res = fly(s)
    z0, w0 = draw_flight_state(s, np.random.default_rng(s.initial.seed))
    state = engine_state(s.layout, z0[None, :], w0[None, :])
    ks = kernels_for(Parts.of(s))
    batch, plan, phases, gains, sv, log, info = pack_flights([s], state, ks.compiled)
    settings = solver_settings(s)
    z, out = state[0].copy(), np.zeros(6)
    k_plant = s.layout.n_plant_states
    for k in range(settings.n_samples + 1):
        before = z.copy()  # the state the sample reads, as the engine writes it
        ks.flight_control_sample(batch, 0, plan, phases, gains, sv, log, info, z, k, settings, out)
        if k % settings.stride == 0:
            row = res.rows[0, k // settings.stride]
            flown = np.concatenate([before[k_plant:k_plant + 2], before[:k_plant], before[k_plant + 2:]])
            np.testing.assert_array_equal(flown, row[:flown.size], err_msg=f"sample {k}")
            assert out[0] == row[res.columns.index("u1")] and out[4] == row[res.columns.index("y_d")]
        if k < settings.n_samples:
            ks.flight_hold_sample(batch, 0, plan, phases, gains, sv, log, info, z, out[0], out[1], k, settings)
    assert int(info[0, 0]) == len(res.transitions[0]) and log[0, 1, 1] == 1.0  # the same log: an impact second


def test_a_delayed_contact_switch_delays_the_supervisor_not_the_plant():
    """The supervisor reads contact through a switch ``contact_delay`` samples late: with 0.7 s of delay (longer
    than the 0.5-s hand-over) the settle phase begins 0.7 s after the plastic impact instead of 0.5 s; the
    impacts themselves (the plant's) are where they were."""
    scenario = config.loads(realistic("digital", "stribeck", sensors=True).replace("duration = 25.0", "duration = 9.0",
                                                                                    1))

    def timing(delay: int) -> tuple[float, float]:
        res = fly(replace(scenario, sensors=replace(scenario.sensors, contact_delay=delay)))
        log = res.transitions[0]
        contact = next(d["t"] for d in log if d["kind"] == "impact_contact")
        settle = next(d["t"] for d in log if d["kind"] == "phase" and d["phase_kind"] == "settle")
        return contact, settle

    rate = scenario.engine.rate
    contact, settle = timing(0)
    late_contact, late_settle = timing(700)
    assert late_contact == contact
    assert settle - contact == pytest.approx(0.5, abs=1.5 / rate)
    assert late_settle - late_contact == pytest.approx(0.7, abs=1.5 / rate)


def test_contact_delay_is_a_sensors_key():
    text = realistic("digital", "stribeck", sensors=True).replace("[sensors]\n", "[sensors]\ncontact_delay = 20\n")
    assert config.loads(text).sensors.contact_delay == 20
    with pytest.raises(config.ConfigError, match=r"sensors\.contact_delay = -1: must be a whole number of samples"):
        config.loads(text.replace("contact_delay = 20", "contact_delay = -1"))


@pytest.mark.parametrize("name", ["approach", "sine-3d"])
@pytest.mark.parametrize("mode", ["digital", "continuous"])
def test_the_built_in_flights_compile_in_both_modes(name, mode):
    """A flight in the plane and a run in space compile in both modes: a kernel that numba rejects runs as plain
    Python (a PythonFallbackWarning, kept by the process), slower and not the compiled numbers; for the engine's
    own parts that is a bug of the engine (a hook numba cannot type), so it is an error here."""
    import warnings

    from wallslide.engine.kernels import PythonFallbackWarning
    from wallslide.space import fly_space

    text = config.builtin_text(name)
    s = config.loads(text.replace('mode = "continuous"', f'mode = "{mode}"').replace(
        'mode = "digital"', f'mode = "{mode}"'))
    assert s.engine.mode.value == mode
    with warnings.catch_warnings():
        warnings.simplefilter("error", PythonFallbackWarning)
        r = fly_space(s) if s.space is not None else fly(s)
    assert (r.stop_reason if s.space is not None else r.stop_reason[0]) == "completed"
