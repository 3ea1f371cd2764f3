"""`wallslide/WallSlide3D-v0` (issue 20 item 4): the environment passes Gymnasium's checker, flown by the engine's
own supervisor and wall law it is the engine's digital run of the scenario (free start, impacts, contact, slide)
to 1e-9, its reward is the documented one, and bad input is one clear error."""

from __future__ import annotations

import importlib.util
from dataclasses import replace

import numpy as np
import pytest

pytestmark = pytest.mark.skipif(importlib.util.find_spec("gymnasium") is None, reason="gymnasium is not installed")

from wallslide import config  # noqa: E402
from wallslide.space import fly_space  # noqa: E402


def bump(duration: float = 4.0):  # type: ignore[no-untyped-def]
    """oblique-bump, digital, shortened: a free start, five impacts, the settle and the first of the slide."""
    return replace(config.load("oblique-bump", mode="digital"), duration=duration)


def test_check_env_passes_and_the_environment_is_registered() -> None:
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    import wallslide.interop.gym  # noqa: F401  (registers the three environments)
    from wallslide.interop.gym3d import SPACE_ENV_ID, WallSlide3DEnv

    assert SPACE_ENV_ID in gymnasium.registry
    env = gymnasium.make(SPACE_ENV_ID, scenario=bump(0.05))
    check_env(env.unwrapped, skip_render_check=True)
    assert isinstance(env.unwrapped, WallSlide3DEnv)
    obs, info = env.reset(seed=3)
    assert obs.shape == (13 + 1 + 3,) and env.unwrapped.observation_names[13] == "contact_0"
    assert info["contacts"] == [] and info["impacts"] == []  # oblique-bump starts in free flight


def test_flown_by_the_engines_controller_it_is_the_engines_digital_run() -> None:
    from wallslide.interop.gym3d import SpaceControllerPolicy, WallSlide3DEnv

    s = bump()
    run = fly_space(s, seed=5)
    env = WallSlide3DEnv(s)
    policy = SpaceControllerPolicy(env)
    obs, _ = env.reset(seed=5)
    stride = int(round(s.engine.output_interval * s.engine.rate))
    worst, impacts, k = 0.0, [], 0
    states = run.rows[:, :13]
    assert np.max(np.abs(obs[:13] - states[0])) <= 1e-12
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        k += 1
        impacts += info["impacts"]
        done = terminated or truncated
        if k % stride == 0:
            worst = max(worst, float(np.max(np.abs(obs[:3] - states[k // stride, :3]))))
            assert np.max(np.abs(obs[3:13] - states[k // stride, 3:13])) <= 1e-7, k
    assert truncated and not terminated and k == round(s.duration * s.engine.rate)
    assert worst <= 1e-9, worst
    engine_impacts = [d for d in run.transitions if d["kind"].startswith("impact")]
    assert len(impacts) == len(engine_impacts) >= 3
    for a, b in zip(impacts, engine_impacts):  # the same impacts, at the same times and speeds
        assert a["t"] == pytest.approx(b["t"], abs=1e-9) and a["vn_before"] == pytest.approx(b["vn_before"], abs=1e-9)
        e = s.space.surfaces[a["surface"]].restitution
        if a["vn_after"] > 0.0 and abs(a["vn_before"]) > s.space.surfaces[0].plastic_speed:
            assert a["vn_after"] == pytest.approx(-e * a["vn_before"], rel=1e-9)  # Newton's law
        assert a["p_t"] <= s.space.surfaces[0].mu0 * a["p_n"] * (1 + 1e-9)  # inside the Coulomb cone
    est = env._z[-2:]
    assert np.max(np.abs(est - run.rows[-1, 17:19])) <= 1e-7  # the estimates adapted as the engine's


def test_the_reward_is_the_documented_one() -> None:
    from wallslide.interop.gym3d import SpaceRewardWeights, WallSlide3DEnv

    w = SpaceRewardWeights(path=2.0, velocity=0.5, angular_rate=0.3, action=0.7, contact=1.5, impact=4.0)
    env = WallSlide3DEnv(bump(0.1), reward_weights=w)
    env.reset(seed=1)
    a = np.array([0.1, -0.2, 0.3, 0.0])
    obs, reward, *_ , info = env.step(a)
    p, v, om = obs[0:3], obs[3:6], obs[10:13]
    p_d = obs[-3:]
    assert info["contacts"] == [] and info["impacts"] == []  # still flying in: no contact term, no impact
    v_d = np.zeros(3)  # before the slide the path's point is its start
    want = -env.dt * (2.0 * (p - p_d) @ (p - p_d) + 0.5 * (v - v_d) @ (v - v_d) + 0.3 * om @ om + 0.7 * a @ a)
    assert reward == pytest.approx(want, rel=1e-12)
    # the action's rotor forces and their wrench, (X1)
    f = info["forces"]
    veh = env.scenario.space.vehicle
    assert f == pytest.approx(veh.f_min + (a + 1) / 2 * (veh.f_max - veh.f_min), rel=1e-15)
    d = veh.l / np.sqrt(2.0)
    assert info["thrust"] == pytest.approx(f.sum(), rel=1e-14)
    assert info["moment"][0] == pytest.approx(d * (f[0] + f[1] - f[2] - f[3]), abs=1e-14)


def test_bad_input_is_one_clear_error() -> None:
    from wallslide.interop.gym3d import WallSlide3DEnv

    with pytest.raises(ValueError, match=r"space: WallSlide3D-v0 flies a run in space, so it needs a \[space\]"):
        WallSlide3DEnv("sine")
    env = WallSlide3DEnv(bump(0.05))
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(4))
    env.reset(seed=1)
    with pytest.raises(ValueError, match=r"every entry must lie in \[-1, 1\]"):
        env.step(np.array([0.0, 0.0, 1.5, 0.0]))
    with pytest.raises(ValueError, match="action must be 4 finite numbers"):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['speed'\]"):
        env.reset(options={"speed": 1.0})
    with pytest.raises(ValueError, match="inside it"):  # a start inside the wall
        env.reset(options={"initial_state": [-0.5, 0.0, 2.0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0]})
