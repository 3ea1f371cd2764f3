"""Edge cases found in review: runs that stop, hostile paths, odd files, integer keys."""

import json
import os
import stat
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import wallslide as ws
from wallslide import claims, config
from wallslide.config import ConfigError
from wallslide.montecarlo import parse_vary
from wallslide.reproduce import _spread

from .test_cli import wallslide


def stopping_scenario() -> ws.Scenario:
    """A sine so fast that the commanded thrust turns negative (a_d < -g): contact is lost mid-run."""
    s = ws.load_scenario("sine")
    return replace(s, duration=3.0, trajectory=ws.SineTrajectory(mean=3.0, amplitude=1.0, period=1.0, theta_d=0.3))


def test_nothing_after_a_stop_is_kept_or_measured() -> None:
    r = ws.simulate(stopping_scenario())
    st = r.status
    assert st.status is ws.Status.CONTACT_LOST and 0.0 < st.end_time < 3.0
    assert not np.any(r.valid & (r.t > st.end_time))
    assert np.isnan(r.y[r.t > st.end_time + 0.01]).all()
    m = ws.run_metrics(r)
    assert m.settle_time("mu1_hat") is None and m.settle_time("mu2_hat") is None  # the run did not reach its end
    c = next(c for c in claims.CLAIMS if c.id == "S1-position")
    assert c.measure(r) == claims.NOT_MEASURABLE


def test_csv_of_a_stopped_run_ends_at_the_stop(tmp_path: Path) -> None:
    path = tmp_path / "fast.toml"
    path.write_text(config.dumps(stopping_scenario()))
    r = wallslide("run", path, "--out", tmp_path / "o", "--no-figures")
    assert r.returncode == 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["status"] == "contact_lost"
    rows = (tmp_path / "o" / "trajectory.csv").read_text().splitlines()[1:]
    assert float(rows[-1].split(",")[0]) <= summary["end_time"]
    assert all(float(row.split(",")[15]) > 0 for row in rows[:-1])  # normal force before the stop


def test_claims_on_a_run_cut_short_are_not_measurable() -> None:
    s = ws.load_scenario("texture")
    r = ws.simulate(replace(s, duration=15.0))  # ends before the friction change at 20 s
    for cid in ("S3-before", "S3-surge", "S3-follow"):
        c = next(c for c in claims.CLAIMS if c.id == cid)
        assert c.measure(r) == claims.NOT_MEASURABLE, cid


def test_worst_over_seeds_follows_each_claims_own_ranking() -> None:
    two = next(c for c in claims.CLAIMS if c.id == "S2-two-cutoffs")
    assert _spread([4.0, 5.0, 2.0, 3.0], two.badness)[1] == 5.0  # furthest from 2, not the smallest
    assert _spread([4.0, None, 2.0], two.badness)[1] is None
    slower = next(c for c in claims.CLAIMS if c.id == "S2-mu1-slower")
    assert _spread([3.0, -1.0, 2.0], slower.badness) == (2.0, -1.0)


def test_switch_times_after_the_end_are_no_transition() -> None:
    s = ws.load_scenario("texture")
    s = replace(s, plant=replace(s.plant, mu0=ws.Mu0Schedule((0.1, 0.3), (45.0,))))
    r = ws.simulate(s)
    assert claims._transitions(r) == [0.0]
    assert claims.converges_within_3s(r).passed


def test_certify_file_problems_are_one_line(tmp_path: Path) -> None:
    binary = tmp_path / "b.toml"
    binary.write_bytes(b"\xff\xfe")
    partial = tmp_path / "p.toml"
    partial.write_text("[gains]\nk2 = 1.0\n[vehicle]\nm = 1.0\n")
    badproj = tmp_path / "q.toml"
    badproj.write_text("[gains]\nk2 = 1.0\n[projection]\nB = -3.0\n")
    for f, msg in ((binary, "cannot read"), (partial, "has [vehicle] but no [scenario]"),
                   (badproj, "projection.B = -3.0: must lie in [1e-06, 1000]")):
        r = wallslide("certify", "--gains", f)
        assert r.returncode == 2, f
        assert len(r.stderr.strip().splitlines()) == 1 and msg in r.stderr and "Traceback" not in r.stderr


def test_hostile_output_paths_are_refused_before_any_work(tmp_path: Path) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    r = wallslide("run", "sine", "--out", afile / "sub", cwd=tmp_path)
    assert r.returncode == 2 and "is not a directory" in r.stderr
    work = tmp_path / "work"
    work.mkdir()
    scen = work / "my.toml"
    scen.write_text(config.builtin_text("sine"))
    (work / "data.txt").write_text("keep")
    r = wallslide("run", "my.toml", "--out", ".", "--force", cwd=work)
    assert r.returncode == 2 and "current directory" in r.stderr
    r = wallslide("run", scen, "--out", work, "--force", cwd=tmp_path)
    assert r.returncode == 2 and "holds the input" in r.stderr
    assert sorted(p.name for p in work.iterdir()) == ["data.txt", "my.toml"]


def test_scenario_names_cannot_escape_the_output_folder(tmp_path: Path) -> None:
    text = config.builtin_text("sine").replace('name = "sine"', 'name = "../../escape"')
    (tmp_path / "e.toml").write_text(text)
    r = wallslide("run", "e.toml", "--no-figures", cwd=tmp_path)
    assert r.returncode == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["escape"]
    assert not (tmp_path.parent / "escape").exists()


def test_output_directories_follow_the_umask(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        r = wallslide("run", "sine", "--no-figures", "--out", tmp_path / "o")
    finally:
        os.umask(old)
    assert r.returncode == 0
    assert stat.S_IMODE((tmp_path / "o").stat().st_mode) == 0o755


def test_toml_strings_round_trip_control_characters() -> None:
    s = replace(ws.load_scenario("sine"), description='a "quoted"\tline with DEL \x7f and \\ backslash')
    assert config.loads(config.dumps(s)) == s


def test_command_line_overrides_are_judged_with_the_file() -> None:
    text = config.builtin_text("sine").replace("mu0 = 0.3 ", "mu0 = 0.6 ")
    with pytest.raises(ConfigError, match="exceeds the projection's B"):
        config.loads(text)
    s = config.loads(text, controller="known")  # the known-friction controller has no projection
    assert s.plant.mu0.values == (0.6,)
    with pytest.raises(ConfigError, match=r"engine.output_interval = 0.0015"):
        config.loads(config.builtin_text("sine").replace("output_interval = 0.01", "output_interval = 0.0015"),
                     mode="digital")


def test_absurd_output_grids_are_refused() -> None:
    with pytest.raises(ConfigError, match="engine.output_interval = 1e-09: with scenario.duration = 20 s gives 2e"):
        config.loads(config.builtin_text("sine").replace("output_interval = 0.01", "output_interval = 1e-9"))


def test_integer_keys_vary_by_choice_only() -> None:
    base = config.scenario_to_dict(ws.load_scenario("sine"))
    v = parse_vary("n=choice(3, 4)", base)
    assert v.integer and {v.draw(np.random.default_rng(k)) for k in range(20)} == {3, 4}
    with pytest.raises(ConfigError, match="takes integers"):
        parse_vary("n=uniform(3, 4)", base)
    with pytest.raises(ConfigError, match="initial.seed is set for each run"):
        parse_vary("seed=choice(1, 2)", base)


def test_a_missing_command_is_one_line() -> None:
    r = wallslide()
    assert r.returncode == 2 and r.stderr.strip().startswith("wallslide: error: a command is needed")
    r = wallslide("run", "sine", "--seed", "x")
    assert r.stderr.strip().splitlines() == ["wallslide: error: argument --seed: --seed = 'x': must be a "
                                             "non-negative integer"]
