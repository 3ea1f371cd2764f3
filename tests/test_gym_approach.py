"""wallslide.interop.gym: the approach task wallslide/WallApproach-v0 (issue 16 item 3): free flight
against its closed form, the impact law at the located instant, the documented reward, a position
controller that flies in and settles, and check_env."""

from __future__ import annotations

import math

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", minversion="1.0",
                                reason="gymnasium >= 1.0 is not installed: pip install -e '.[gym]'")

import wallslide as ws  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402
from wallslide.flight import draw_flight_state  # noqa: E402
from wallslide.freeflight import position_control  # noqa: E402
from wallslide.interop.gym import (APPROACH_ENV_ID, APPROACH_OBSERVATIONS, ApproachWeights,  # noqa: E402
                                   WallApproachEnv, WallSlideEnv)


def test_check_env_passes_and_the_environment_is_registered() -> None:
    check_env(WallApproachEnv(), skip_render_check=True)
    env = gymnasium.make(APPROACH_ENV_ID)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space.shape == (len(APPROACH_OBSERVATIONS),)


def test_reset_starts_where_the_flight_starts() -> None:
    env = WallApproachEnv("approach")
    s = env.scenario
    for seed in (1, 7):
        obs, _ = env.reset(seed=seed)
        z, w = draw_flight_state(s, np.random.default_rng(seed))
        assert obs.tolist() == [w[0] - s.plant.vehicle.r - s.flight.x_wall, w[1], *z[:4].tolist(), 0.0, 2.5]


def test_free_flight_without_thrust_is_a_parabola() -> None:
    """u1 = 0, u2 = 0: x = x0 + vx0 t, y = y0 + vy0 t - g t^2 / 2, theta = theta0 + omega0 t (RK4 is exact on
    these polynomials), to 1e-12."""
    env = WallApproachEnv("approach")
    start = (1.5, -0.2, 3.0, 0.4, 0.1, 0.3)
    env.reset(options={"initial_state": start})
    g = env.scenario.plant.vehicle.g
    for k in range(1, 301):
        obs, reward, terminated, truncated, info = env.step(np.array([-1.0, 0.0]))
        t = k * env.dt
        assert info["x"] == pytest.approx(1.5 - 0.2 * t, abs=1e-12)
        assert obs[2] == pytest.approx(3.0 + 0.4 * t - 0.5 * g * t * t, abs=1e-12)
        assert obs[3] == pytest.approx(0.4 - g * t, abs=1e-12)
        assert obs[4] == pytest.approx(0.1 + 0.3 * t, abs=1e-12)
        assert not terminated and not truncated


def test_an_impact_is_located_and_follows_the_impact_law_and_the_reward_is_as_documented() -> None:
    """Hovering (u1 = m g, theta = 0) at -0.5 m/s from a gap of 0.1 m: the cage meets the wall at 0.2 s
    (to 1e-9 s), leaves at e 0.5 m/s with the normal impulse m (1 + e) 0.5, and that step's reward has
    -w_impact vx-^2 beside the shaping terms."""
    env = WallApproachEnv("approach")
    s = env.scenario
    m, g, r, e = s.plant.vehicle.m, s.plant.vehicle.g, s.plant.vehicle.r, s.flight.restitution
    x0 = s.flight.x_wall + r + 0.1
    env.reset(options={"initial_state": (x0, -0.5, 2.5, 0.0, 0.0, 0.0)})
    hover = env.action_of(m * g, 0.0)
    hits = []
    for k in range(400):
        obs, reward, terminated, truncated, info = env.step(hover)
        assert obs[0] >= 0.0 and info["x"] >= s.flight.x_wall + r - 1e-15  # never inside the wall
        if info["impacts"]:
            hits += info["impacts"]
            w = env.reward_weights
            gap, vx, y, vy, th, om = obs[0], obs[1], obs[2], obs[3], obs[4], obs[5]
            a = hover
            expected = (-env.dt * (w.gap * gap ** 2 + w.height * (y - 2.5) ** 2 + w.velocity * (vx ** 2 + vy ** 2)
                                   + w.angular_rate * om ** 2 + w.action * float(a @ a))
                        - w.impact * info["impacts"][0]["vx_before"] ** 2)
            assert reward == pytest.approx(expected, rel=1e-12)
    assert len(hits) == 1
    hit = hits[0]
    assert hit["t"] == pytest.approx(0.2, abs=1e-9)
    assert hit["vx_before"] == pytest.approx(-0.5, abs=1e-12)
    assert hit["vx_after"] == pytest.approx(0.5 * e, rel=1e-12)
    assert hit["p_n"] == pytest.approx(m * (1 + e) * 0.5, rel=1e-12) and not hit["plastic"]
    assert info["x"] == pytest.approx(s.flight.x_wall + r + 0.5 * e * (400 * env.dt - 0.2), abs=1e-9)


def _approach_policy(env: WallApproachEnv, speed: float = 0.3):  # type: ignore[no-untyped-def]
    """The free-flight position controller (wallslide.freeflight, the flight's gains) flying toward the
    wall at ``speed``, then, once it has touched, pressing on to flight.press_depth inside it."""
    plan = env.scenario.flight
    gains, veh = plan.gains, env.scenario.plant.vehicle
    state = {"x_start": None, "pressed": False}

    def policy(obs: np.ndarray, info: dict) -> np.ndarray:  # type: ignore[type-arg]
        x = obs[0] + env.x_contact
        if state["x_start"] is None:
            state["x_start"] = x
        state["pressed"] = state["pressed"] or info["n_impacts"] > 0
        if state["pressed"]:
            x_d, vx_d = env.x_contact - plan.press_depth, 0.0
        else:
            x_d, vx_d = state["x_start"] - speed * info["t"], -speed
        u1, u2, _, _ = position_control(x, obs[1], obs[2], obs[3], obs[4], obs[5], x_d, vx_d, 0.0, obs[7], 0.0, 0.0,
                                        0.0, 1.0, 0.0, veh.m, veh.J, veh.g, plan.drag, gains.kp_x, gains.kd_x,
                                        gains.kp_y, gains.kd_y, gains.k_theta, gains.k_omega, gains.tilt_max)
        return env.action_of(u1, u2)
    return policy


def test_a_position_controller_flies_in_and_settles_into_contact() -> None:
    env = WallApproachEnv("approach", settle_time=1.0)
    e = env.scenario.flight.restitution
    policy = _approach_policy(env)
    obs, info = env.reset(seed=1)
    impacts, total = [], 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        total += reward
        impacts += info["impacts"]
        assert obs[0] >= 0.0
        if terminated or truncated:
            break
    assert terminated and info["settled"] and not info["flipped"] and not info["diverged"]
    assert obs[6] == 1.0 and info["contact_since"] is not None
    assert info["t"] == pytest.approx(info["contact_since"] + 1.0, abs=env.dt + 1e-9)
    # it arrives at about the approach speed, rebounds at e (energy lost at every impact), then sticks
    assert abs(impacts[0]["vx_before"]) == pytest.approx(0.3, rel=0.05)
    for d in impacts:
        if d["plastic"]:
            assert d["vx_after"] == 0.0
        else:
            assert d["vx_after"] == pytest.approx(-e * d["vx_before"], rel=1e-12)
    assert impacts[-1]["contact"] and impacts[-1]["plastic"]
    assert len(impacts) == info["n_impacts"] >= 2
    # the return: the settling bonus (10), the second in contact (at most 1 s: 1), less the shaping of a
    # 5.2-s flight from a 1-m gap and the impacts (measured 9.67)
    w = env.reward_weights
    assert w.settled - 1.0 < total < w.settled + w.contact * 1.0


def test_what_is_not_a_free_start_flight_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"scenario 'sine': flight: the approach task starts in free flight"):
        WallApproachEnv("sine")
    with pytest.raises(ValueError, match=r"scenario 'approach': flight: the Gymnasium environment models the wall"):
        WallSlideEnv("approach")
    env = WallApproachEnv("approach")
    with pytest.raises(ValueError, match=r"starts inside the wall"):
        env.reset(options={"initial_state": (0.1, 0.0, 2.5, 0.0, 0.0, 0.0)})
    with pytest.raises(ValueError, match=r"reward_weights.impact"):
        ApproachWeights(impact=-1.0)
    with pytest.raises(RuntimeError, match="call reset"):
        WallApproachEnv("approach").step(np.zeros(2))
    assert math.isfinite(ws.load_scenario("approach").flight.restitution)
