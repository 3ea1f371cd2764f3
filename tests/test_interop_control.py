"""wallslide.interop.control: python-control systems of the plant, the controllers and the closed loop."""

from __future__ import annotations

import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

control = pytest.importorskip("control", minversion="0.10",
                              reason="python-control >= 0.10 is not installed: pip install -e '.[control]'")

import wallslide as ws  # noqa: E402
from wallslide.engine.closed_loop import interval_at, tables_of  # noqa: E402
from wallslide.engine.inputs import pack  # noqa: E402
from wallslide.engine.kernels import N_CHANNELS, Parts, python_kernels  # noqa: E402
from wallslide.interop.control import (closed_loop_system, controller_system, plant_system,  # noqa: E402
                                       reference_system)

ROOT = Path(__file__).resolve().parents[1]


def _scenarios() -> dict[str, ws.Scenario]:
    sine = ws.load_scenario("sine")
    coulomb = ws.SmoothedCoulomb()
    model = replace(sine.controller.model, law=coulomb, vehicle=ws.Vehicle(m=1.1, J=0.022))
    texture = ws.load_scenario("texture", gains="paper")
    return {
        "adaptive": sine,
        "known": ws.load_scenario("sine", controller="known"),
        "plug-in PD": ws.load_scenario(ROOT / "examples" / "pd_sine.toml"),
        "smoothed-Coulomb wall, mismatched model": replace(
            sine, plant=replace(sine.plant, law=coulomb), controller=replace(sine.controller, model=model)),
        "printed eq. (15), paper gains, texture (mu0 switches)": replace(
            texture, controller=replace(texture.controller, estimator_form=ws.EstimatorForm.PRINTED)),
    }


def test_systems_have_named_signals_in_the_engines_order() -> None:
    s = ws.load_scenario("sine")
    plant, ctrl, ref, loop = plant_system(s), controller_system(s), reference_system(s), closed_loop_system(s)
    assert plant.state_labels == ["y", "vy", "theta", "omega"] and plant.input_labels == ["u1", "u2"]
    assert plant.output_labels == ["y", "vy", "theta", "omega"]
    assert ctrl.state_labels == ["mu1_hat", "mu2_hat"] and ctrl.output_labels == ["u1", "u2"]
    assert ctrl.input_labels == ["y", "vy", "theta", "omega", "y_d", "v_d", "a_d", "theta_d"]
    assert ref.nstates == 0 and ref.ninputs == 0 and ref.output_labels == ["y_d", "v_d", "a_d", "theta_d"]
    assert loop.state_labels == list(s.layout.names) and loop.ninputs == 0
    assert loop.output_labels == ["y", "vy", "theta", "omega", "u1", "u2"]
    known = ws.load_scenario("sine", controller="known")
    assert controller_system(known).nstates == 0 and closed_loop_system(known).state_labels == list(known.layout.names)


@pytest.mark.parametrize("name", list(_scenarios()))
def test_closed_loop_right_hand_side_and_inputs_are_the_engines(name: str) -> None:
    """At 20 states near the trajectory, at random times: the interconnection's derivative equals the
    engine's loop_rates.rhs, and its u1, u2 outputs the engine's derived channels, to 1e-12."""
    s = _scenarios()[name]
    loop = closed_loop_system(s)
    ks = python_kernels(Parts.of(s))
    rng = np.random.default_rng(3)
    times = rng.uniform(0.0, s.duration, 20)
    z = np.stack([s.initial.draw(s.trajectory.reference(t), rng, s.controller) for t in times])
    z[:, s.layout.estimates] = rng.uniform(-0.45, 0.45, (20, s.layout.n_estimates))
    batch = pack([s] * 20, z, compiled=False)
    channels = np.full((20, 1, N_CHANNELS), np.nan)
    for i, (t, zi) in enumerate(zip(times, z)):
        iv = interval_at(tables_of(batch, i), t)
        expected = ks.rhs(batch, i, t, zi, iv.row, iv.mu0_plant, iv.mu0_model)
        np.testing.assert_allclose(loop.dynamics(t, zi, []), expected, rtol=1e-12, atol=1e-12)
        ks.channels(pack([s], zi[None], compiled=False), 0, 1, np.array([t]), zi[None, None], np.empty((1, 0, 4)),
                    channels[i:i + 1])
        np.testing.assert_allclose(loop.output(t, zi, [])[4:], channels[i, 0, :2], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(loop.output(t, zi, [])[:4], zi[:4], rtol=0, atol=0)


def test_input_output_response_matches_the_engine_on_sine() -> None:
    """The whole 20-s sine run (adaptive, certified gains, seed 1), Radau at rtol 1e-8: within 1e-4 m
    of the engine in y and 1e-4 in the estimates (measured: 1.3e-7 m, 4.3e-7)."""
    s = ws.load_scenario("sine")
    engine = ws.simulate(s)
    assert engine.status.ok
    response = control.input_output_response(closed_loop_system(s), engine.t, 0, engine.states[0],
                                             solve_ivp_method="Radau", solve_ivp_kwargs={"rtol": 1e-8, "atol": 1e-10})
    assert response.time.shape == engine.t.shape
    assert np.max(np.abs(response.outputs[0] - engine.y)) < 1e-4
    assert np.max(np.abs(response.states[4:].T - engine.estimates)) < 1e-4
    assert np.max(np.abs(response.outputs[4] - engine.u1)) < 1e-3  # N


def test_known_friction_loop_is_the_closed_form_linear_error_dynamics() -> None:
    """Eqs. (5)-(6) with the true model make p_err'' + kv p_err' + kp p_err = 0 (kp = 5, kv = 2:
    p_err = e^-t (p0 cos 2t + (v0 + p0)/2 sin 2t)); LSODA through python-control gives it to 1e-6 m."""
    s = ws.load_scenario("sine", controller="known")
    z0 = s.draw_initial_state()
    t = np.linspace(0.0, 3.0, 301)
    response = control.input_output_response(closed_loop_system(s), t, 0, z0, solve_ivp_method="LSODA",
                                             solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12})
    ref = s.trajectory.reference(t)
    p0, v0 = z0[0] - float(ref.y_d[0]), z0[1] - float(ref.v_d[0])
    p_err = np.exp(-t) * (p0 * np.cos(2 * t) + (v0 + p0) / 2 * np.sin(2 * t))
    np.testing.assert_allclose(response.outputs[0] - ref.y_d, p_err, rtol=0, atol=1e-6)


def _steady(s: ws.Scenario, t: float) -> np.ndarray:
    ref = s.trajectory.reference(t)
    mu0 = float(s.plant.mu0(t))
    return np.array([float(ref.y_d), float(ref.v_d), float(ref.theta_d), 0.0, mu0, mu0])


def test_linearised_steady_slide_has_the_attitude_cubic_and_at_rest_the_known_friction_modes() -> None:
    """texture at t = 10 s (v_d = -0.3 m/s, mu0 = 0.1): three eigenvalues are the roots of
    s^3 + k_omega s^2 + (k_theta + G) s + k4 G, G = (u1 f sin(theta) r)^2 / (ke2 J^2) (1e-5 relative);
    sine at rest (t = 1.5 s): s^2 + 2 s + 5, s^2 + 20 s + 30 and two zeros (1e-5)."""
    s = ws.load_scenario("texture")
    x = _steady(s, 10.0)
    eig = np.linalg.eigvals(control.linearize(closed_loop_system(s), x, [], t=10.0).A)
    veh, g = s.plant.vehicle, s.controller.gains
    cmd = s.controller.command(10.0, x[:4], x[4:], s.trajectory.reference(10.0))
    big_g = (float(cmd.u1) * float(s.plant.law(-0.3)) * np.sin(0.3) * veh.r) ** 2 / (g.ke2 * veh.J**2)
    for root in np.roots([1.0, g.k_omega, g.k_theta + big_g, g.k4 * big_g]):
        assert np.min(np.abs(eig - root)) < 1e-5 * abs(root), (root, eig)
    fast = eig[np.argmax(eig.imag)]
    assert abs(fast.real + 8.5) < 0.01 and abs(fast.imag - 114.34) < 0.01  # the docs' table

    sine = ws.load_scenario("sine")
    eig = np.linalg.eigvals(control.linearize(closed_loop_system(sine), _steady(sine, 1.5), [], t=1.5).A)
    expected = np.array([-1 - 2j, -1 + 2j, -10 - np.sqrt(70), -10 + np.sqrt(70), 0, 0])
    for root in expected:
        assert np.min(np.abs(eig - root)) < 1e-5, (root, eig)


def test_a_scenario_a_builtin_name_or_a_file_is_accepted_and_a_flight_refused(tmp_path: Path) -> None:
    """docs/interop.md: a built-in name or a TOML file works as the Scenario it names (the same
    right-hand side to 0); anything else is a TypeError; a [flight] is refused, naming the key."""
    s = ws.load_scenario("sine")
    path = tmp_path / "mine.toml"
    path.write_text(ws.dump_scenario(s))
    z = s.draw_initial_state()
    expected = closed_loop_system(s).dynamics(0.3, z, [])
    for given in ("sine", path, str(path)):
        np.testing.assert_array_equal(closed_loop_system(given).dynamics(0.3, z, []), expected)
        assert plant_system(given).nstates == 4 and controller_system(given).nstates == 2
        assert reference_system(given).output_labels == ["y_d", "v_d", "a_d", "theta_d"]
    for build in (plant_system, controller_system, reference_system, closed_loop_system):
        with pytest.raises(TypeError, match="scenario must be a built-in scenario name, a .toml path or a"):
            build(3.0)
        with pytest.raises(ValueError, match="no such scenario or file: 'sin'"):
            build("sin")
        for flight in ("approach", ws.load_scenario("bump")):
            with pytest.raises(ValueError, match=r"flight: the python-control bridge models the wall slide only") as err:
                build(flight)
            assert "\n" not in str(err.value)


def test_lsoda_trial_states_beyond_the_projection_bound_do_not_abort_the_response() -> None:
    """On the first second of sine, LSODA (rtol 1e-8) tries two states with mu_hat = 0.505 > B +
    varsigma = 0.5 (measured); their rates are eqs. (10)-(11) evaluated there, as the engine does,
    so the response completes, within 1e-7 m of the engine (measured 4.1e-9 m), and the accepted
    estimates stay inside the bound."""
    s = ws.load_scenario("sine")
    ctrl = controller_system(s)
    # the right-hand side outside the bound: eqs. (10)-(11) written out (B = 0.49, varsigma = 0.01,
    # epsilon = 0.01, n = 4), at s = 0.505 with the law's rate x pushing outwards
    x_plant, ref = np.array([3.4, 0.6, 0.31, 0.0]), s.trajectory.reference(0.2)
    u = np.concatenate([x_plant, [float(v) for v in ref]])
    est = np.array([0.505, 0.505])
    rates = s.controller.command(0.2, x_plant, est, ref).estimate_rates
    B, vs, eps, n = 0.49, 0.01, 0.01, 4
    for i, x in enumerate(rates):
        sv = est[i]
        eta1 = (sv**2 - B**2) ** (n + 1)
        eta2 = sv * x + np.sqrt((sv * x) ** 2 + eps**2)
        proj = x - eta1 * eta2 * sv / (2 * (vs**2 + 2 * vs * B) ** (n + 1) * B**2)
        np.testing.assert_allclose(ctrl.dynamics(0.2, est, u)[i], proj, rtol=1e-12, atol=1e-15)
        if sv * x > 0:
            assert sv * proj < 0  # bent back towards the bound
    with pytest.raises(ValueError, match="lies outside the bound"):  # the public API still refuses it
        s.controller.estimate_derivatives(s.controller.command(0.2, x_plant, est, ref), est)

    seen: list[float] = []
    base = ws.Controller.estimate_derivatives

    def spy(self, command, estimates, *, trial=False):  # type: ignore[no-untyped-def]
        seen.append(float(np.max(np.abs(estimates))))
        return base(self, command, estimates, trial=trial)

    engine = ws.simulate(s)
    t = engine.t[engine.t <= 1.0]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ws.Controller, "estimate_derivatives", spy)
        response = control.input_output_response(closed_loop_system(s), t, 0, engine.states[0],
                                                 solve_ivp_method="LSODA", solve_ivp_kwargs={"rtol": 1e-8, "atol": 1e-10})
    assert max(seen) > s.controller.projection.bound  # the case this test is about did occur
    assert np.max(np.abs(response.outputs[0] - engine.y[: t.size])) < 1e-7
    assert np.max(np.abs(response.states[4:])) < s.controller.projection.bound


def test_the_python_control_blocks_of_docs_interop_run() -> None:
    text = (ROOT / "docs" / "interop.md").read_text()
    blocks = [b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S) if "interop.control" in b]
    assert blocks
    for block in blocks:
        exec(compile(block, "docs/interop.md", "exec"), {})


def test_the_linearisation_example_prints_the_steady_slide_modes() -> None:
    """examples/linearize_closed_loop.py: the sine slide at full speed up rings at -8.50 +- 118.97j."""
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "linearize_closed_loop.py")], capture_output=True,
                       text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    first = next(line for line in r.stdout.splitlines() if "t =  0.00 s" in line)
    assert "-8.50-118.97j, -8.50+118.97j" in first
    assert "along the engine run" in r.stdout and "sine      certified" in r.stdout
