"""`wallslide montecarlo`: distributions, refusal of bad --vary, determinism, replay."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import wallslide as ws
from wallslide import config
from wallslide.config import ConfigError
from wallslide.montecarlo import build_run, parse_vary, run_seed

from .test_cli import wallslide

BASE = config.scenario_to_dict(ws.load_scenario("sine"))


def short_sine(tmp_path: Path, duration: float = 5.0) -> Path:
    text = config.builtin_text("sine").replace("duration = 20.0 ", f"duration = {duration!r} ")
    path = tmp_path / "short.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("text,low,high,mean,var", [
    ("mu0=uniform(0.1,0.45)", 0.1, 0.45, 0.275, 0.35 ** 2 / 12),
    ("m=normal(1.0,0.05)", -np.inf, np.inf, 1.0, 0.05 ** 2),
    ("J=loguniform(0.01,0.04)", 0.01, 0.04, 0.03 / np.log(4.0), None),
])
def test_distribution_moments(text: str, low: float, high: float, mean: float, var: float | None) -> None:
    v = parse_vary(text, BASE)
    rng = np.random.default_rng(5)
    x = np.array([v.draw(rng) for _ in range(40_000)])
    assert np.all((x >= low) & (x <= high))
    assert x.mean() == pytest.approx(mean, abs=4 * x.std() / np.sqrt(x.size))
    if var is not None:
        assert x.var() == pytest.approx(var, rel=0.03)


def test_choice_draws_only_its_values() -> None:
    v = parse_vary("k2=choice(0.5, 1.0, 1.5)", BASE)
    rng = np.random.default_rng(1)
    x = {v.draw(rng) for _ in range(300)}
    assert x == {0.5, 1.0, 1.5}


def test_keys_resolve_to_the_plant_first() -> None:
    assert parse_vary("m=normal(1,0.1)", BASE).key == "vehicle.m"
    assert parse_vary("mu0=uniform(0.1,0.4)", BASE).key == "friction.mu0"
    assert parse_vary("controller.model.m=normal(1,0.1)", BASE).key == "controller.model.m"
    assert parse_vary("kp=uniform(3,6)", BASE).key == "gains.kp"
    assert parse_vary("y_offset[1]=uniform(0.1,0.3)", BASE).key == "initial.y_offset[1]"
    pw = config.scenario_to_dict(ws.load_scenario("piecewise"))
    assert parse_vary("trajectory.segment[2].vy=normal(-0.6,0.05)", pw).key == "trajectory.segment[2].vy"


@pytest.mark.parametrize("text,message", [
    ("mu0", "expected KEY=DIST(args)"),
    ("mu0=gauss(0.1,0.2)", "unknown distribution 'gauss'"),
    ("mu0=uniform(0.4,0.1)", "needs low < high"),
    ("mu0=uniform(0.1)", "takes 2 numbers"),
    ("mu0=uniform(a,b)", "must be numbers"),
    ("m=normal(1.0,-0.1)", "needs std >= 0"),
    ("J=loguniform(0,1)", "needs low > 0"),
    ("mx=normal(1,0.1)", "unknown key 'mx'"),
    ("rate=uniform(100,200)", "engine.rate is shared by all runs"),
    ("scenario.duration=uniform(1,2)", "scenario.duration is shared by all runs"),
    ("y_offset=uniform(0,1)", "is a list; vary one entry"),
    ("controller.type=uniform(0,1)", "is shared by all runs"),
    ("mu0=uniform(nan,1)", "parameters must be finite"),
])
def test_bad_vary_is_refused(text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
        parse_vary(text, BASE)


def test_a_draw_outside_the_physics_is_refused_naming_the_run() -> None:
    v = parse_vary("m=normal(0.0,1.0)", BASE)
    with pytest.raises(ConfigError, match=r"run \d+ drew vehicle.m = -?[0-9.e-]+: vehicle.m = .*must lie in"):
        for k in range(50):
            build_run(BASE, [v], 1, k)


@settings(max_examples=30)
@given(seed=st.integers(0, 2**32), k=st.integers(0, 10**6))
def test_run_seeds_are_valid_and_stable(seed: int, k: int) -> None:
    s = run_seed(seed, k)
    assert 0 <= s < 2**63 and s == run_seed(seed, k)
    assert s != run_seed(seed, k + 1)


def _read_runs(path: Path) -> list[dict[str, str]]:
    with open(path / "runs.csv") as fh:
        return list(csv.DictReader(fh))


def test_montecarlo_outputs_are_deterministic_whatever_the_workers_and_replay_exactly(tmp_path: Path) -> None:
    src = short_sine(tmp_path)
    args = ["montecarlo", src, "--runs", "6", "--seed", "11", "--vary", "mu0=uniform(0.15,0.45)",
            "--vary", "controller.model.m=normal(1.0,0.05)"]
    a, b = tmp_path / "a", tmp_path / "b"
    assert wallslide(*args, "--workers", "1", "--out", a).returncode == 0
    r = wallslide(*args, "--workers", "2", "--out", b)
    assert r.returncode == 0, r.stderr
    for name in ("runs.csv", "summary.json", "envelope.csv", "base_config.toml"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    for name in ("envelope.png", "histograms.png"):
        assert (a / name).stat().st_size > 0
    rows = _read_runs(a)
    assert [row["run"] for row in rows] == [str(k) for k in range(6)]
    assert set(rows[0]) >= {"run", "seed", "friction.mu0", "controller.model.m", "status", "max_abs_y_error_settled",
                            "max_abs_theta_error_settled", "mu1_hat_settle_time", "mu2_hat_settle_time", "max_abs_estimate"}
    assert len({row["friction.mu0"] for row in rows}) == 6
    summary = json.loads((a / "summary.json").read_text())
    assert summary["runs"] == 6 and sum(summary["status_counts"].values()) == 6
    assert summary["metrics"]["max_abs_y_error_settled"]["n"] == 6
    # replay run 4: its outputs, and `wallslide run` of its config, give back row 4 exactly
    rep = tmp_path / "rep"
    r = wallslide(*args, "--replay", "4", "--out", rep)
    assert r.returncode == 0, r.stderr
    replay = json.loads((rep / "summary.json").read_text())
    again = tmp_path / "again"
    assert wallslide("run", rep / "config.toml", "--out", again, "--no-figures").returncode == 0
    rerun = json.loads((again / "summary.json").read_text())
    row = rows[4]
    for name in ("max_abs_y_error_settled", "max_abs_theta_error_settled", "mu1_hat_settle_time", "mu2_hat_settle_time", "max_abs_estimate"):
        recorded = float(row[name]) if row[name] else None
        assert replay["metrics"][name] == recorded, name
        assert rerun["metrics"][name] == recorded, name
    assert replay["seed"] == int(row["seed"])
    assert config.load(rep / "config.toml").plant.mu0.values[0] == float(row["friction.mu0"])


def test_bad_vary_on_the_command_line_writes_nothing(tmp_path: Path) -> None:
    r = wallslide("montecarlo", "sine", "--runs", "3", "--vary", "mu0=uniform(0.5,0.1)", cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        "wallslide: error: --vary 'mu0=uniform(0.5,0.1)': uniform(low, high) needs low < high"]
    assert list(tmp_path.iterdir()) == []
    r = wallslide("montecarlo", "sine", "--runs", "3", "--replay", "3", cwd=tmp_path)
    assert r.returncode == 2 and "--replay = 3" in r.stderr


@settings(max_examples=40, deadline=None)
@given(n_rows=st.integers(1, 40), n_cols=st.integers(1, 8), nan_share=st.floats(0.0, 0.6), seed=st.integers(0, 999))
def test_column_quantiles_equal_numpy_nanquantile(n_rows: int, n_cols: int, nan_share: float, seed: int) -> None:
    import warnings

    from wallslide.montecarlo import column_quantiles

    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n_rows, n_cols))
    x[rng.random(x.shape) < nan_share] = np.nan
    qs = (0.0, 0.05, 0.5, 0.95, 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        expected = np.nanquantile(x, qs, axis=0)
    np.testing.assert_allclose(column_quantiles(x, qs), expected, rtol=0, atol=1e-12)
