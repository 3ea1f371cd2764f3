"""Sensors of digital mode (wallslide.sensors): the kernel reads what the model says, seeded and
reproducible, independent of the batch; bad input is named."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from wallslide import config
from wallslide.cli import main
from wallslide.engine import simulate, simulate_runs
from wallslide.sensors import GYRO_NOISE_DENSITY, Sensors, datasheet_noise_std, measure


def _exit_code(args: list[str]) -> int:
    try:
        return main(args)
    except SystemExit as exit_:
        return int(exit_.code or 0)


def _sine(duration: float = 2.0, **sensors: object) -> object:
    s = config.load("sine", mode="digital")
    return replace(s, duration=duration, sensors=Sensors(enabled=True, **sensors) if sensors else Sensors())


def test_what_the_controller_reads_is_the_model_of_the_docstring() -> None:
    """Delay of one output row (10 samples at 1 kHz), noise, quantisation: at every output row the
    kernel's measured channels equal sensors.measure() of the true states, to the last bit."""
    sens = dict(noise_std=(1e-4, 1e-3, 1e-3, 1e-2), bias_rw=(0.0, 0.0, 0.0, 1e-3), delay=(10, 0, 10, 0),
                quantisation=(None, 1e-3, None, 1e-3))
    s = _sine(**sens)
    r = simulate(s)
    stride = int(round(s.engine.output_interval * s.engine.rate))
    n_samples = int(round(s.duration * s.engine.rate))
    noise = s.sensors.draw(s.initial.seed, n_samples, s.engine.rate)[::stride]
    true = np.stack([r.y, r.vy, r.theta, r.omega], axis=1)
    delay_rows = tuple(d // stride for d in s.sensors.delay)
    step = [0.0 if q is None else q for q in s.sensors.quantisation]
    expected = measure(true, noise[:true.shape[0]], delay_rows, step)
    got = np.stack([r.channel(c) for c in ("y_meas", "vy_meas", "theta_meas", "omega_meas")], axis=1)
    np.testing.assert_array_equal(got, expected)
    assert np.all(np.abs(got[:, 1] / 1e-3 - np.round(got[:, 1] / 1e-3)) < 1e-6)  # quantised to 1e-3 m/s


def test_zero_noise_sensors_are_the_true_states() -> None:
    """Sensors on with no noise, no delay, no quantisation: the same run as sensors off, bit for bit."""
    off = simulate(_sine())
    on = simulate(_sine(noise_std=(0.0,) * 4, bias_rw=(0.0,) * 4))
    np.testing.assert_array_equal(on.states, off.states)
    np.testing.assert_array_equal(on.channel("y_meas"), off.y)
    np.testing.assert_array_equal(on.channel("u1"), off.channel("u1"))


def test_same_seed_same_noise_and_a_run_does_not_depend_on_its_batch() -> None:
    s = _sine(noise_std=datasheet_noise_std(1000.0), seed=7)
    a, b = simulate(s), simulate(s)
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.channel("omega_meas"), b.channel("omega_meas"))
    other = simulate(replace(s, sensors=replace(s.sensors, seed=8)))
    assert not np.array_equal(other.channel("omega_meas"), a.channel("omega_meas"))
    # derived from initial.seed when sensors.seed is not given: runs of a batch differ, each as alone
    base = _sine(noise_std=datasheet_noise_std(1000.0))
    runs = [replace(base, initial=replace(base.initial, seed=k)) for k in (1, 2, 3)]
    z0 = np.stack([base.draw_initial_state()] * 3)
    batch = simulate_runs(runs, z0)
    for k, run in enumerate(runs):
        alone = simulate_runs([run], z0[k:k + 1])
        np.testing.assert_array_equal(batch.run(k).states, alone.run(0).states)
    assert not np.array_equal(batch.run(0).channel("omega_meas"), batch.run(1).channel("omega_meas"))


def test_noise_and_bias_have_the_stated_statistics() -> None:
    """White noise of the given std per sample; the bias random walk's variance grows as bias_rw^2 t
    (200 seeds, tolerances of about 5 standard errors)."""
    rate, n = 1000.0, 4000
    sn = Sensors(enabled=True, noise_std=(0.5, 0.0, 0.0, 0.0), bias_rw=(0.0, 0.0, 0.0, 0.2))
    draws = np.stack([sn.draw(seed, n, rate) for seed in range(200)])
    white = draws[:, :, 0]
    assert abs(white.std() / 0.5 - 1.0) < 5.0 / math.sqrt(2 * white.size)
    np.testing.assert_array_equal(draws[:, 0, 3], 0.0)  # b[0] = 0
    end = draws[:, -1, 3]  # b at t = n / rate = 4 s: variance 0.2^2 * 4
    assert abs(end.var() / (0.04 * 4.0) - 1.0) < 5.0 * math.sqrt(2.0 / 200)


def test_datasheet_defaults() -> None:
    """The BMI088's 0.014 deg/s/sqrt(Hz) gives 7.73e-3 rad/s per sample at 1 kHz; mocap 7e-5 m."""
    y, vy, theta, omega = datasheet_noise_std(1000.0)
    assert omega == pytest.approx(math.radians(0.014) * math.sqrt(1000.0), rel=1e-12)
    assert omega == pytest.approx(7.73e-3, abs=5e-6)
    assert GYRO_NOISE_DENSITY == pytest.approx(2.443e-4, rel=1e-3)
    assert (y, vy, theta) == pytest.approx((7e-5, 0.0238, 4.95e-4), rel=2e-3)


@pytest.mark.parametrize("toml, key", [
    ('[sensors]\ny_noise_std = -1.0\n', "y_noise_std"),
    ('[sensors]\nomega_delay = 1.5\n', "omega_delay"),
    ('[sensors]\ntheta_quantisation = 0.0\n', "theta_quantisation"),
    ('[sensors]\nwobble = 1\n', "wobble"),
])
def test_bad_sensor_input_is_named(toml: str, key: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = config.read_source("sine")[0]
    f = tmp_path / "s.toml"
    f.write_text(src.replace('mode = "continuous"', 'mode = "digital"') + "\n" + toml)
    code = _exit_code(["run", str(f), "--mode", "digital", "--out", str(tmp_path / "o"), "--no-figures"])
    err = capsys.readouterr().err
    assert code == 2 and key in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


def test_sensors_in_continuous_mode_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = _exit_code(["run", "sine", "--sensors", "--mode", "continuous", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "sensors" in err and "digital" in err, err


def test_cli_byte_identical_outputs_and_both_states_in_the_csv(tmp_path: Path) -> None:
    for k in (1, 2):
        assert main(["run", "sine", "--mode", "digital", "--sensors", "--seed", "4", "--no-figures",
                     "--out", str(tmp_path / f"r{k}")]) == 0
    a, b = (tmp_path / "r1" / "trajectory.csv").read_bytes(), (tmp_path / "r2" / "trajectory.csv").read_bytes()
    assert a == b
    header = a.splitlines()[0].decode().split(",")
    assert {"y", "omega", "y_meas", "omega_meas"} <= set(header)
    cfg = (tmp_path / "r1" / "config.toml").read_text()
    assert "[sensors]" in cfg and "omega_noise_std" in cfg


def test_robustness_sensor_rows() -> None:
    """Level 0 (digital at 4 kHz, no noise) reproduces the continuous eq. (2) row within 0.2 mm; ten
    times the datasheet noise breaks the sine (tilt leaves its range near 5.4 s)."""
    from wallslide.robustness import markdown, robustness, sensor_row

    rob = robustness(n_seeds=1, laws=("magic_formula",), sensor_levels=(0.0, 10.0))
    cell = {(c.law, c.scenario): c for c in rob.cells}
    for name in ("sine", "piecewise", "texture"):
        exact, sampled = cell[("magic_formula", name)], cell[(sensor_row(0.0), name)]
        assert sampled.y_error_median == pytest.approx(exact.y_error_median, abs=2e-4)
    assert cell[(sensor_row(10.0), "sine")].status_counts == {"tilt_out_of_range": 1}
    assert "| sensors 10x datasheet @ 4000 Hz | sine | 0/1 | tilt_out_of_range 1 |" in markdown(rob)


def test_compare_reads_a_run_with_sensors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A sensed run's trajectory.csv has the measured columns too: compare reads it beside a plain one."""
    for name, extra in (("a", ["--sensors"]), ("b", [])):
        assert main(["run", "sine", "--mode", "digital", "--no-figures", "--out", str(tmp_path / name), *extra]) == 0
    capsys.readouterr()
    assert main(["compare", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "c")]) == 0
    out = capsys.readouterr().out
    assert "sensors.enabled = true" in out.splitlines()[0] and (tmp_path / "c").is_dir()
