"""The command line end to end, in subprocesses, as a user runs it."""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from wallslide import config

REQUIRED_COLUMNS = ["t", "y", "vy", "theta", "omega", "mu1_hat", "mu2_hat", "y_d", "vy_d", "ay_d", "theta_d", "mu0",
                    "u1", "u2", "f1", "f2", "v_rel", "normal_force"]  # f1, f2: the rotor forces applied


def wallslide(*args: str | Path, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    return subprocess.run([sys.executable, "-m", "wallslide", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=600)


def test_console_script_is_installed() -> None:
    beside = Path(sys.executable).parent / "wallslide"
    exe = str(beside) if beside.exists() else shutil.which("wallslide")
    assert exe is not None
    out = subprocess.run([exe, "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.startswith("wallslide ")


@pytest.mark.parametrize("mode", ["continuous", "digital"])
def test_run_writes_every_output_and_reproduces_from_its_config(tmp_path: Path, mode: str) -> None:
    out = tmp_path / "run"
    r = wallslide("run", "sine", "--mode", mode, "--out", out)
    assert r.returncode == 0, r.stderr
    assert "status" in r.stdout and "completed" in r.stdout
    for name in ("trajectory.csv", "config.toml", "summary.json", "states.png", "estimates.png"):
        assert (out / name).stat().st_size > 0, name
    with open(out / "trajectory.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][: len(REQUIRED_COLUMNS)] == REQUIRED_COLUMNS
    assert len(rows) == 1 + 2001  # 20 s every 10 ms, both ends
    assert float(rows[-1][0]) == pytest.approx(20.0)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["mode"] == mode
    assert summary["metrics"]["max_abs_y_error_settled"] <= 0.1
    # the written configuration reproduces the run byte for byte
    again = tmp_path / "again"
    r2 = wallslide("run", out / "config.toml", "--out", again)
    assert r2.returncode == 0, r2.stderr
    assert (again / "trajectory.csv").read_bytes() == (out / "trajectory.csv").read_bytes()
    assert config.load(out / "config.toml") == config.load(again / "config.toml")


def test_paper_gains_warn_and_still_run(tmp_path: Path) -> None:
    r = wallslide("run", "sine", "--gains", "paper", "--out", tmp_path / "p", "--no-figures")
    assert r.returncode == 0
    warnings = [line for line in r.stderr.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "k2 < kv: k2 = 10 is not below kv = 2" in warnings[0]


def test_scenarios_and_show() -> None:
    r = wallslide("scenarios")
    assert r.returncode == 0
    assert [line.split()[0] for line in r.stdout.splitlines()] == ["sine", "piecewise", "texture", "tilt-guard",
                                                                    "rotor-limits", "approach", "bump", "sine-3d",
                                                                    "wall-raster", "oblique-bump", "ceiling", "corner"]
    assert all("(flight)" in line for line in r.stdout.splitlines()[5:7])
    assert all("(space)" in line for line in r.stdout.splitlines()[7:])
    r = wallslide("show", "texture")
    assert r.returncode == 0 and r.stdout == config.builtin_text("texture")


def _bad(tmp_path: Path, text_edit: tuple[str, str] | None = None, *args: str) -> subprocess.CompletedProcess[str]:
    target = tmp_path / "out"
    if text_edit is not None:
        src = tmp_path / "s.toml"
        text = config.builtin_text("sine")
        old, new = text_edit
        lines = [new if line.startswith(old) else line for line in text.splitlines()]
        src.write_text("\n".join(lines))
        r = wallslide("run", src, "--out", target, *args)
    else:
        r = wallslide(*args)
    return r


BAD_CASES = [
    (None, ("run", "nosuchscenario"), "no such scenario or file: 'nosuchscenario'"),
    (None, ("run", "missing.toml"), "no such scenario or file: 'missing.toml'"),
    (("m = 1.0", "m = = 1"), (), "malformed TOML"),
    (("m = 1.0", "mm = 1.0"), (), "unknown key 'vehicle.mm' (did you mean 'vehicle.m'?)"),
    (("m = 1.0", 'm = "one"'), (), 'vehicle.m = "one": must be a number'),
    (("m = 1.0", "m = 0.0"), (), "vehicle.m = 0.0: must lie in [1e-06, 1e+06] kg"),
    (("J = 0.02", "J = -0.02"), (), "vehicle.J = -0.02: must lie in [1e-09, 1e+06] kg m^2"),
    (("r = 0.25", "r = 0.0"), (), "vehicle.r = 0.0: must lie in [1e-06, 1000] m"),
    (("duration = 20.0", "duration = -1.0"), (), "scenario.duration = -1.0: must be > 0"),
    (("rate = 1000.0", "rate = -5.0"), (), "engine.rate = -5.0: must be > 0"),
    (("A = 10.0", "A = nan"), (), "friction.A = nan: must be finite"),
    (("theta_d = 0.3", "theta_d = 1.0"), (), "trajectory.theta_d = 1.0: must lie in [0, pi/4]"),
    (("mu0 = 0.3", "mu0 = 0.55"), (), "friction.mu0 = 0.55: exceeds the projection's B = 0.49"),
    (("# [projection]", "[projection]\nB = 4.0"), (), "projection.B = 4.0: (B + varsigma) tan(theta_max)"),
    (("# kp = 5.0", "kv = -2.0"), (), "gains.kv = -2.0: must lie in [0, 1e+06]"),
    (None, ("run", "sine", "--seed", "abc"), "--seed = 'abc': must be a non-negative integer"),
    (None, ("run", "sine", "--seed", "-4"), "--seed = '-4': must be a non-negative integer"),
    (None, ("run", "sine", "--gains", "fast"), "gains.preset = \"fast\": must be one of"),
]


@pytest.mark.parametrize("edit,args,message", BAD_CASES, ids=[c[2][:40] for c in BAD_CASES])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path: Path, edit, args, message) -> None:  # type: ignore[no-untyped-def]
    r = _bad(tmp_path, edit, *args) if edit is not None else wallslide(*args, cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("wallslide: error: ")
    assert message in lines[0]
    assert "Traceback" not in r.stderr and r.stdout == ""
    written = sorted(p.name for p in tmp_path.iterdir() if p.name != "s.toml")
    assert written == [], "an output directory was created"


def test_existing_output_is_never_overwritten_without_force(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("precious")
    r = wallslide("run", "sine", "--out", out, "--no-figures")
    assert r.returncode == 2
    assert "--out" in r.stderr and "--force" in r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]
    r = wallslide("run", "sine", "--out", out, "--no-figures", "--force")
    assert r.returncode == 0
    assert not (out / "keep.txt").exists() and (out / "trajectory.csv").exists()


def test_default_output_never_overwrites(tmp_path: Path) -> None:
    for _ in range(2):
        assert wallslide("run", "sine", "--no-figures", cwd=tmp_path).returncode == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["sine", "sine-2"]
