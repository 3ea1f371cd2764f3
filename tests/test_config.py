"""Scenario files: round trip, defaults, and one clear line for every bad input."""

import math
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import wallslide as ws
from wallslide import config
from wallslide.config import ConfigError


def sine_text() -> str:
    return config.builtin_text("sine")


@pytest.mark.parametrize("name", config.BUILTIN)
def test_builtin_round_trip(name: str) -> None:
    s = config.load(name)
    assert config.loads(config.dumps(s)) == s


def test_paper_values_are_kept_exactly() -> None:
    pw = config.load("piecewise").trajectory
    assert [(g.duration, g.v, g.theta_d) for g in pw.segments] == [
        (10.0, 0.8, 0.3), (5.0, 0.0, 0.3), (10.0, -0.6, 0.4), (15.0, 0.5, 0.4)]
    assert pw.reference(12.0).y_d == pytest.approx(8.0)  # hover at 8 m
    assert config.load("piecewise").plant.mu0.values == (0.4,)
    tx = config.load("texture")
    assert tx.plant.mu0.values == (0.1, 0.3) and tx.plant.mu0.switch_times == (20.0,)
    assert tx.trajectory.v == -0.3
    assert config.load("sine").plant.mu0.values == (0.3,)


def test_presets() -> None:
    assert config.load("sine").controller.gains == ws.PRESETS["certified"][0]
    paper = config.with_overrides(config.load("sine"), gains="paper")
    assert paper.controller.gains.k2 == 10.0 and paper.controller.preset == "paper"


@settings(max_examples=40, deadline=None)
@given(m=st.floats(0.1, 10.0), kp=st.floats(0.1, 50.0), mu0=st.floats(0.0, 0.49), seed=st.integers(0, 2**31))
def test_round_trip_of_edited_files(m: float, kp: float, mu0: float, seed: int) -> None:
    text = (sine_text().replace("m = 1.0 ", f"m = {m!r} ").replace("# kp = 5.0", f"kp = {kp!r}")
            .replace("mu0 = 0.3 ", f"mu0 = {mu0!r} ").replace("seed = 1 ", f"seed = {seed} "))
    s = config.loads(text)
    assert (s.plant.vehicle.m, s.controller.gains.kp, s.plant.mu0.values[0], s.initial.seed) == (m, kp, mu0, seed)
    assert s.controller.model.vehicle.m == m  # the controller's model defaults to the truth
    assert config.loads(config.dumps(s)) == s


BAD = [
    (("m = 1.0 ", "m = -1.0 "), "vehicle.m = -1.0: must lie in [1e-06, 1e+06] kg"),
    (("J = 0.02 ", "J = 0.0 "), "vehicle.J = 0.0: must lie in [1e-09, 1e+06] kg m^2"),
    (("r = 0.25 ", "r = -0.25 "), "vehicle.r = -0.25: must lie in [1e-06, 1000] m"),
    (("duration = 20.0 ", "duration = 0.0 "), "scenario.duration = 0.0: must be > 0"),
    (("rate = 1000.0 ", "rate = 0.0 "), "engine.rate = 0.0: must be > 0"),
    (("g = 9.81 ", "g = nan "), "vehicle.g = nan: must be finite"),
    (("amplitude = 1.0 ", "amplitude = inf "), "trajectory.amplitude = inf: must be finite"),
    (("theta_d = 0.3 ", "theta_d = 0.9 "), "trajectory.theta_d = 0.9: must lie in [0, pi/4]"),
    (("theta_d = 0.3 ", "theta_d = -0.1 "), "trajectory.theta_d = -0.1: must lie in [0, pi/4]"),
    (("mu0 = 0.3 ", "mu0 = 0.6 "), "friction.mu0 = 0.6: exceeds the projection's B = 0.49"),
    (("# kp = 5.0", "kp = -5.0"), "gains.kp = -5.0: must lie in [0, 1e+06]"),
    (("# kp = 5.0", "ke1 = 0.0"), "gains.ke1 = 0.0: must lie in [1e-09, 1e+09]"),
    (("m = 1.0 ", 'm = "heavy" '), 'vehicle.m = "heavy": must be a number'),
    (("# kp = 5.0", "kpp = 5.0"), "unknown key 'gains.kpp' (did you mean 'gains.kp'?)"),
    (("[vehicle]", "[vehicle]\nkp = 3.0"), "unknown key 'vehicle.kp' (did you mean 'gains.kp'?)"),
    (("[engine]", "[engin]"), "unknown key 'engin' (did you mean 'engine'?)"),
    (('type = "sine"', 'type = "zigzag"'), 'trajectory.type = "zigzag": must be one of sine, constant_velocity, piecewise'),
    (('preset = "certified"', 'preset = "fast"'), 'gains.preset = "fast": must be one of'),
    (("seed = 1 ", "seed = -3 "), "initial.seed = -3: must be an integer in [0, 2**63)"),
    (("y_offset = [-0.2, 0.2]", "y_offset = [0.2, -0.2]"), "initial.y_offset = [0.2, -0.2]: needs [low, high]"),
    (("mu1_hat = 0.0", "mu1_hat = 0.7"), "initial.mu1_hat = 0.7: lies outside the projection bound"),
    (("output_interval = 0.01", "output_interval = 0.0015\nmode = \"digital\""), None),
]


@pytest.mark.parametrize("edit,message", BAD, ids=[m or "digital-grid" for _, m in BAD])
def test_bad_values_give_one_clear_line(edit: tuple[str, str], message: str | None) -> None:
    old, new = edit
    text = sine_text()
    pattern = re.compile("^" + re.escape(old), re.MULTILINE)
    assert pattern.search(text)
    text = pattern.sub(new.replace("\\", "\\\\"), text, count=1)
    if message is None:  # a duplicated key: malformed TOML
        message = "malformed TOML"
    with pytest.raises(ConfigError) as err:
        config.loads(text)
    line = str(err.value)
    assert "\n" not in line
    assert message in line


def test_projection_divisor_condition() -> None:
    text = sine_text().replace("# [projection]", "[projection]\nB = 2.9\nvarsigma = 0.1\n#")
    text = text.replace("theta_d = 0.3 ", "theta_d = 0.35 ")
    with pytest.raises(ConfigError, match=r"projection.B = 2.9: \(B \+ varsigma\) tan\(theta_max\)"):
        config.loads(text)


def test_malformed_toml_names_the_line() -> None:
    lines = sine_text().splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("m = 1.0"))
    lines[k] = "m = = 1.0"
    with pytest.raises(ConfigError, match=rf"malformed TOML: .*line {k + 1}, column"):
        config.loads("\n".join(lines))


def test_missing_required_key() -> None:
    text = "\n".join(l for l in sine_text().splitlines() if not l.startswith("mu0"))
    with pytest.raises(ConfigError, match="friction.mu0 is missing"):
        config.loads(text)


def test_unknown_scenario_and_missing_file(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigError, match="no such scenario or file: 'sinus'"):
        config.load("sinus")
    with pytest.raises(ConfigError, match="no such scenario or file"):
        config.load(tmp_path / "nope.toml")


def test_nan_in_a_list() -> None:
    text = config.builtin_text("texture").replace("mu0 = [0.1, 0.3]", "mu0 = [0.1, nan]")
    with pytest.raises(ConfigError, match=r"friction.mu0 = \[0.1, nan\]: must be finite"):
        config.loads(text)


def test_piecewise_segment_errors() -> None:
    text = config.builtin_text("piecewise").replace("duration = 5.0", "duration = -5.0")
    with pytest.raises(ConfigError, match=r"trajectory.segment\[1\].duration = -5.0: must lie in \[1e-06, 1e\+09\] s"):
        config.loads(text)
    text = config.builtin_text("piecewise").replace("vy = 0.8\n", "vz = 0.8\n")
    with pytest.raises(ConfigError, match=r"unknown key 'trajectory.segment\[0\].vz'"):
        config.loads(text)
    assert not math.isnan(config.load("piecewise").duration)


@pytest.mark.parametrize("old,new,message", [
    ("C = 1.9 ", "C = 2.5 ", "friction.C = 2.5: must be <= 2"),
    ("E = 0.97 ", "E = 1.2 ", "friction.E = 1.2: must be <= 1"),
    ("theta_d = 0.3 ", "theta_d = 0.0 ", "trajectory.theta_d = 0.0: must be > 0"),
    ("theta_d = 0.3 ", "theta_d = 0.03 ", "initial.theta_offset = [-0.05, 0.05]: theta(0) could be -0.02 rad"),
    ("theta_d = 0.3 ", "theta_d = 0.76 ", "initial.theta_offset = [-0.05, 0.05]: theta(0) could be 0.81 rad"),
    ("duration = 20.0 ", "duration = 20.0005 ", None),
])
def test_physics_guards(old: str, new: str, message: str | None) -> None:
    pattern = re.compile("^" + re.escape(old), re.MULTILINE)
    text = pattern.sub(new, sine_text(), count=1)
    if message is None:
        text = text.replace('mode = "continuous"', 'mode = "digital"')
        message = "scenario.duration = 20.0005: must be a whole number of sample periods"
    with pytest.raises(ConfigError) as err:
        config.loads(text)
    assert message in str(err.value)


def test_controller_schedule_needs_values() -> None:
    text = sine_text() + "\n[controller.model.friction]\nswitch_times = [5.0]\n"
    with pytest.raises(ConfigError, match="controller.model.friction.switch_times = \\[5.0\\]: needs "
                                          "controller.model.friction.mu0"):
        config.loads(text)


def test_adaptive_controller_ignores_its_mu0_belief() -> None:
    text = sine_text() + "\n[controller.model.friction]\nmu0 = 0.6\n"
    assert config.loads(text).controller.model.mu0.values == (0.6,)


@pytest.mark.parametrize("name", ["sine", "approach", "sine-3d"])
@given(seed=st.integers(0, 2**63 - 1))
@settings(max_examples=20, deadline=None)
def test_with_seed_is_replace_of_the_seed_alone(name: str, seed: int) -> None:
    """Scenario.with_seed (a study's per-run copy, not validated again) equals dataclasses.replace of the seed."""
    from dataclasses import fields, replace

    base = config.load(name)
    copy = base.with_seed(seed)
    assert copy == replace(base, initial=replace(base.initial, seed=seed)) and copy.initial.seed == seed
    assert base.initial.seed != seed or copy == base
    assert all(getattr(copy, f.name) is getattr(base, f.name) for f in fields(base) if f.name != "initial")
