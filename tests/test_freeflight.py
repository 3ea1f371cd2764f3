"""Free flight: the model, and the position controller's hover response against its closed form."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from wallslide import config
from wallslide.flight import fly
from wallslide.freeflight import FlightGains, blend, flight_dynamics, min_jerk, position_control

M, J, G = 1.0, 0.02, 9.81
GAINS = FlightGains()


def closed_loop(x_d: float, y_d: float, drag: float = 0.0):  # type: ignore[no-untyped-def]
    g = GAINS

    def rhs(t, w):  # type: ignore[no-untyped-def]
        x, vx, y, vy, th, om = w
        u1, u2, _, _ = position_control(x, vx, y, vy, th, om, x_d, 0.0, 0.0, y_d, 0.0, 0.0, 0.0, 1e9, 0.0, M, J, G,
                                        drag, g.kp_x, g.kd_x, g.kp_y, g.kd_y, g.k_theta, g.k_omega, g.tilt_max)
        return flight_dynamics(vx, vy, th, om, u1, u2, M, J, G, drag)

    return rhs


def test_height_step_is_the_closed_form_second_order_response():
    """theta stays 0 exactly, so y obeys e'' + kd e' + kp e = 0: a double pole at -2 1/s with the default gains,
    e(t) = (e0 + (2 e0 + v0) t) exp(-2 t)."""
    e0, v0 = 0.1, -0.05
    sol = solve_ivp(closed_loop(1.0, 2.0), (0, 5), [1.0, 0.0, 2.0 + e0, v0, 0.0, 0.0], rtol=1e-11, atol=1e-13,
                    dense_output=True)
    t = np.linspace(0, 5, 101)
    e = sol.sol(t)[2] - 2.0
    np.testing.assert_allclose(e, (e0 + (2 * e0 + v0) * t) * np.exp(-2 * t), atol=1e-9)
    np.testing.assert_allclose(sol.sol(t)[4], 0.0, atol=1e-15)


def _linear_hover_matrix(drag: float = 0.0) -> np.ndarray:
    """(x, vx, theta, omega) about hover: x'' = -g theta - (c/m) vx, theta'' = -k_omega omega - k_theta (theta -
    theta_des), theta_des = (kp_x x + (kd_x - c/m) vx) / g (the desired force compensates the drag)."""
    g = GAINS
    c = drag / M
    return np.array([[0, 1, 0, 0],
                     [0, -c, -G, 0],
                     [0, 0, 0, 1],
                     [g.k_theta * g.kp_x / G, g.k_theta * (g.kd_x - c) / G, -g.k_theta, -g.k_omega]])


@pytest.mark.parametrize("drag", [0.0, 0.3])
def test_horizontal_hover_response_matches_the_linearisation(drag):
    """A 1 mm offset: the nonlinear loop stays within 1e-9 m of expm(A t) x0 (the error is second order in
    the offset), and A's characteristic polynomial is s^4 + k_omega s^3 + k_theta s^2 + k_theta kd s + k_theta kp."""
    x0 = np.array([1e-3, 0.0, 0.0, 0.0])
    A = _linear_hover_matrix(drag)
    sol = solve_ivp(closed_loop(0.0, 0.0, drag), (0, 6), [x0[0], 0.0, 0.0, 0.0, 0.0, 0.0], rtol=1e-11, atol=1e-14,
                    dense_output=True)
    for t in np.linspace(0, 6, 31):
        lin = expm(A * t) @ x0
        w = sol.sol(t)
        np.testing.assert_allclose([w[0], w[1], w[4], w[5]], lin, atol=1e-9 * (1 + 300 * (t < 0.5)))
    if drag == 0.0:
        g = GAINS
        np.testing.assert_allclose(np.poly(A), [1, g.k_omega, g.k_theta, g.k_theta * g.kd_x, g.k_theta * g.kp_x],
                                   rtol=1e-9)
        np.testing.assert_allclose(sorted(np.linalg.eigvals(A).real), [-31.703, -3.675, -3.675, -0.946], atol=1e-3)


def _hover_scenario(rate: float | None):  # type: ignore[no-untyped-def]
    """A 5-s hover of ``approach``, sampled at ``rate`` (Hz), or in continuous mode for None."""
    text = config.builtin_text("approach")
    start = text.index("[[flight.phase]]")
    text = text[:start] + '[[flight.phase]]\nkind = "hover"\nx = 1.25\ny = 2.5\nduration = 5.0\n'
    text = text.replace("duration = 25.0 ", "duration = 5.0 ").replace("rate = 1000.0", f"rate = {rate or 1000.0}")
    text = text.replace('mode = "continuous"', 'mode = "digital"' if rate else 'mode = "continuous"')
    text = text.replace("plant_substep = 0.001 ", f"plant_substep = {1.0 / (rate or 1000.0)} ")
    for key in ("x_offset", "theta_offset", "omega_offset"):  # x on target, level, at rest: theta stays 0
        start = text.index(f"{key} = [")
        text = text[:start] + f"{key} = [0.0, 0.0]" + text[text.index("]", start) + 1:]
    return config.loads(text)


def test_the_sampled_kernel_converges_to_the_closed_form_at_first_order():
    """The compiled flight kernel (controller sampled, command held) against the closed form of the height loop:
    the error halves when the rate doubles (first order in the sample period) and is below 3e-4 m at 1 kHz."""
    errs = []
    for rate in (1000.0, 2000.0):
        s = _hover_scenario(rate)
        r = fly(s)
        y0 = r.column("y")[0]
        vy0 = r.column("vy")[0]
        e0 = y0 - 2.5
        t = r.t
        closed = (e0 + (2 * e0 + vy0) * t) * np.exp(-2 * t)
        errs.append(np.max(np.abs(r.column("y") - 2.5 - closed)))
    assert errs[0] < 3e-4
    assert 1.8 < errs[0] / errs[1] < 2.2, errs


def test_min_jerk_blend_is_c2_and_reaches_its_end():
    assert min_jerk(0.0) == (0.0, 0.0, 0.0) and min_jerk(1.0) == (1.0, 0.0, 0.0)
    s, ds, dds = min_jerk(0.5)
    assert math.isclose(s, 0.5) and math.isclose(ds, 1.875) and abs(dds) < 1e-12
    for u in (1e-6, 1 - 1e-6):  # derivatives vanish at both ends
        _, ds, dds = min_jerk(u)
        assert abs(ds) < 1e-9 and abs(dds) < 1e-3
    assert blend(1.0, 3.0, 2.0, 1.0) == (3.0, 0.0, 0.0)


def test_gains_are_checked():
    from wallslide import ParameterError

    with pytest.raises(ParameterError, match="kp_x = -1"):
        FlightGains(kp_x=-1.0)
    with pytest.raises(ParameterError, match="tilt_max"):
        FlightGains(tilt_max=2.0)


def _height_error(r):  # type: ignore[no-untyped-def]
    y0, vy0 = r.column("y")[0], r.column("vy")[0]
    e0 = y0 - 2.5
    closed = (e0 + (2 * e0 + vy0) * r.t) * np.exp(-2 * r.t)
    return np.max(np.abs(r.column("y") - 2.5 - closed))


def test_the_continuous_kernel_matches_the_closed_form():
    """Continuous mode (DOPRI5) holds the closed-form height response to 3e-7 m at the default tolerances (rtol
    6e-7: the outputs' cubic Hermite interpolation between long steps dominates) and to 1e-9 m at rtol 1e-10;
    theta stays 0 exactly."""
    r = fly(_hover_scenario(None))
    assert _height_error(r) < 3e-7
    assert np.all(r.column("theta") == 0.0)
    tight = fly(replace(_hover_scenario(None), engine=replace(_hover_scenario(None).engine, rtol=1e-10, atol=1e-13)))
    assert _height_error(tight) < 1e-9
