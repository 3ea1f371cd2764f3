"""The caged quadrotor in space (issue 19): the plane as its special case, the wall law compiled as written, the
impacts against their law, and bad input refused in one line."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import wallslide
from wallslide.config import ConfigError, load, loads
from wallslide.engine.spatial import SPACE_CHANNELS, SPACE_STATES
from wallslide.space import SpaceError, check_space_start, draw_space_state, fly_space
from wallslide.spatial import Plane, WallControl, WallReference
from wallslide.spatial.rotation import axis_angle_quaternion, quaternion_to_matrix
from wallslide.spatial.wall_kernel import slip_of, slip_scale_of, wall_command
from wallslide.spatial.body import RigidBody
from wallslide.gains import Gains

from .helpers import run_cli

SCENARIOS = Path(wallslide.__file__).parent / "scenarios"


def _plane_run(mode: str):  # type: ignore[no-untyped-def]
    r3 = fly_space(load("sine-3d", mode=mode))
    r2 = wallslide.simulate(load("sine", mode=mode))
    return r3, r2


@pytest.mark.parametrize("mode", ["digital", "continuous"])
def test_sine_3d_is_the_planes_sine(mode: str) -> None:
    """sine-3d flies the plane's sine in space: z(t) = y(t) within 1e-6 m over the whole run, the pitch is the
    plane's theta, and the motion stays in the vertical plane y = 0 on the wall x = r."""
    r3, r2 = _plane_run(mode)
    assert r3.stop_reason == "completed"
    y2 = r2.states[0, :, 0] if r2.states.ndim == 3 else r2.states[:, 0]
    th2 = r2.states[0, :, 2] if r2.states.ndim == 3 else r2.states[:, 2]
    assert r3.t.shape == r2.t.shape
    z = r3.column("z")
    assert np.all(np.isfinite(z))
    assert np.max(np.abs(z - y2)) < 1e-6
    q = np.stack([r3.column(c) for c in ("qw", "qx", "qy", "qz")], axis=1)
    pitch = -2.0 * np.arctan2(q[:, 2], q[:, 0])  # a rotation by -theta about +y
    assert np.max(np.abs(pitch - th2)) < 1e-6
    assert np.max(np.abs(r3.column("x") - 0.25)) < 1e-12
    assert np.max(np.abs(r3.column("y"))) == 0.0
    assert np.max(np.abs(np.linalg.norm(q, axis=1) - 1.0)) < 1e-12  # renormalised after every step
    assert r3.transitions == []  # no impact, no release


def test_the_compiled_wall_law_is_wall_law() -> None:
    """wall_command (the kernels' (W1)-(W8)) against the numpy wall_law at random states, both press modes."""
    body = RigidBody(m=1.1, J=(0.021, 0.02, 0.039), drag=0.05)
    gains = Gains(k2=1.0, k4=3.0, kp=5.0, kv=2.0, k_theta=400.0, k_omega=40.0, ke1=1.5, ke2=1.0)
    rng = np.random.default_rng(3)
    for press, plane in (("tilt", Plane((1.0, 0.2, 0.1), 0.3)), ("force", Plane((0.0, 0.0, -1.0), -3.0))):
        ctrl = WallControl(body=body, plane=plane, gains=gains, press=press)
        n = plane.n
        for _ in range(50):
            q = axis_angle_quaternion(rng.normal(size=3), rng.uniform(0.0, 0.5))
            p = (plane.offset + ctrl.r) * n + rng.normal(size=3) * 0.3
            p -= (n @ p - plane.offset - ctrl.r) * n
            v = rng.normal(size=3) * 0.5
            v -= (n @ v) * n
            om = rng.normal(size=3)
            mu = rng.uniform(-0.4, 0.4, 2)
            p_d = p + rng.normal(size=3) * 0.2
            p_d -= (n @ p_d - plane.offset - ctrl.r) * n
            v_d = rng.normal(size=3) * 0.3
            v_d -= (n @ v_d) * n
            a_d = rng.normal(size=3) * 0.3
            a_d -= (n @ a_d) * n
            press_value = 0.3 if press == "tilt" else 4.0
            ref = WallReference(p_d, v_d, a_d, np.array([1.0, 0.0, 0.0]), press_value)
            cmd = ctrl.command(p, v, q, om, mu, ref)
            R = quaternion_to_matrix(q)
            w, s = slip_of(v, R, om, ctrl.r, n)
            phi = slip_scale_of(float(ctrl.law(max(s, 1e-9))), s)
            u1, moment, x1, x2, divisor, status = wall_command(
                p, v, tuple(R.ravel()), om, mu[0], mu[1], p_d, v_d, a_d, np.array([1.0, 0.0, 0.0]), press_value,
                press == "force", n,
                ctrl.r, body.m, np.asarray(body.J), body.g, body.drag, phi, w, False, gains.k2, gains.k4, gains.kp,
                gains.kv, gains.k_theta, gains.k_omega, gains.ke1, gains.ke2)
            assert status == int(cmd.status)
            if status == 0:
                scale = 1.0 + abs(cmd.thrust) + float(np.abs(cmd.moment).max())
                assert abs(u1 - cmd.thrust) <= 1e-12 * scale
                np.testing.assert_allclose(moment, cmd.moment, atol=1e-12 * scale)
                assert abs(x1 - cmd.estimate_rates[0]) <= 1e-12 * (1.0 + abs(x1))
                assert abs(x2 - cmd.estimate_rates[1]) <= 1e-12 * (1.0 + abs(x2))
                assert abs(divisor - cmd.divisor) <= 1e-14


def test_the_start_is_the_planes_draw() -> None:
    """The same seed draws the same initial state: (y, v_y, theta, omega) become (z, v_z, the pitch, -Omega_y)."""
    s3, s2 = load("sine-3d"), load("sine")
    for seed in (1, 2, 7):
        z3 = draw_space_state(s3, np.random.default_rng(seed))
        z2 = s2.initial_state_from(np.random.default_rng(seed))
        assert z3[2] == z2[0] and z3[5] == z2[1] and z3[11] == -z2[3]
        assert abs(-2.0 * math.atan2(z3[8], z3[6]) - z2[2]) < 1e-15
        assert z3[0] == 0.25 and z3[1] == 0.0 and z3[3] == 0.0 and z3[4] == 0.0
        assert list(z3[-2:]) == list(z2[-2:])


def _doc(**space: str) -> str:
    text = (SCENARIOS / "sine-3d.toml").read_text()
    for old, new in space.items():
        assert old in text
        text = text.replace(old, new)
    return text


@pytest.mark.parametrize("old,new,message", [
    ("normal = [1.0, 0.0, 0.0]", "normal = [0.0, 0.0, 0.0]", "space.surface[0].normal = [0.0, 0.0, 0.0]: must not be zero"),
    ("restitution = 0.3            # (no impact in a slide)", "law = \"sticky\"",
     "space.surface[0].law = 'sticky': unknown friction law"),
    ("a0 = 0.0                     # m", "a0 = 0.0\nsurface_x = 1", "space.path.surface_x = 1: unknown key"),
    ("J = [0.02, 0.02, 0.04]", "J = [0.02, 0.03, 0.04]", "space.vehicle.J = [0.02, 0.03, 0.04]: the pitch moment"),
])
def test_bad_space_input_is_one_line_naming_the_key(old: str, new: str, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        loads(_doc(**{old: new}), source="bad.toml")
    assert str(err.value).startswith(message)
    assert "\n" not in str(err.value)


def test_a_path_that_leaves_the_surface_is_refused() -> None:
    text = (SCENARIOS / "corner.toml").read_text().replace("a0 = 0.15 ", "a0 = -0.5 ")
    with pytest.raises(ConfigError, match=r"^space.path = 'trajectory': leaves the free side of surface 1 at t = 0 s"):
        loads(text, source="corner.toml")


def test_a_start_inside_a_surface_and_a_nonfinite_quaternion_are_refused() -> None:
    s = load("sine-3d")
    z = draw_space_state(s, np.random.default_rng(1))
    inside = z.copy()
    inside[0] = 0.2
    with pytest.raises(SpaceError, match=r"^space.surface\[0\] = normal \[1.0, 0.0, 0.0\], offset 0: the start .* is "
                                         r"inside it \(gap -0.05 m\)"):
        check_space_start(s, inside)
    bad = z.copy()
    bad[7] = math.nan
    with pytest.raises(SpaceError, match=r"^initial state: qx = .*: must be finite"):
        fly_space(s, z0=bad)


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "wallslide", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=1800)


def test_cli_bad_input_exits_2_and_writes_nothing(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(_doc(**{"normal = [1.0, 0.0, 0.0]": "normal = [0.0, 0.0, 0.0]"}))
    out = _cli("run", str(bad), "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0
    assert "space.surface[0].normal = [0.0, 0.0, 0.0]" in out.stderr
    assert not (tmp_path / "out").exists()
    for tool in (("crosscheck", "sine-3d"),):  # montecarlo takes it (tests/test_montecarlo_space.py)
        res = _cli(*tool, cwd=tmp_path)
        assert res.returncode == 2, res.stderr
        assert res.stderr.strip().count("\n") == 0 and "run in space" in res.stderr


def test_the_gym_environment_refuses_a_run_in_space() -> None:
    pytest.importorskip("gymnasium")
    from wallslide.interop.gym import WallSlideEnv

    with pytest.raises(ValueError, match="^scenario 'sine-3d': space: the Gymnasium environment models the plane only"):
        WallSlideEnv("sine-3d")


def test_oblique_bump_impacts_follow_their_law() -> None:
    """Every impact of oblique-bump: the normal velocity of the contact point reversed by e (or stopped below the
    plastic speed), the tangential impulse inside the Coulomb cone (on its edge when sliding), energy not gained."""
    s = load("oblique-bump")
    res = fly_space(s)
    assert res.stop_reason == "completed"
    wall = s.space.surfaces[0]
    impacts = [d for d in res.transitions if d["kind"].startswith("impact")]
    assert len(impacts) >= 2 and impacts[0]["kind"] == "impact_rebound"
    assert abs(impacts[0]["vn_before"] + 1.0) < 0.05  # it arrives at about 1 m/s
    for d in impacts:
        vn0, vn1 = d["vn_before"], d["vn_after"]
        e = 0.0 if abs(vn0) < wall.plastic_speed else wall.restitution
        assert abs(vn1 + e * vn0) <= 1e-12 * max(1.0, abs(vn0))
        assert abs(d["p_n"] - (1.0 + e) * s.plant.vehicle.m * abs(vn0)) <= 1e-12
        assert d["p_t"] <= wall.mu0 * d["p_n"] * (1.0 + 1e-12)
        if not d["stick"]:
            assert abs(d["p_t"] - wall.mu0 * d["p_n"]) <= 1e-12 * max(1.0, d["p_n"])
        assert d["energy_after"] <= d["energy_before"] + 1e-12
    assert any(d["kind"] == "phase" and d["phase_kind"] == "slide" for d in res.transitions)
    gap = res.column("x") - s.plant.vehicle.r
    assert np.nanmin(gap) >= -1e-9  # never inside the wall
    assert set(SPACE_STATES) <= set(res.columns) and set(SPACE_CHANNELS) <= set(res.columns)


def test_wallslide_run_writes_a_run_in_space(tmp_path: Path) -> None:
    """`wallslide run sine-3d` writes trajectory.csv with the documented columns, summary.json (no transitions in a
    slide), config.toml that reproduces the run byte for byte, and the figures."""
    import json

    out = tmp_path / "out"
    res = _cli("run", "sine-3d", "--mode", "digital", "--out", str(out), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    for c in ("t", "x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "wx", "wy", "wz", "y_d", "z_d", "mode",
              "surface_0", "normal_force_0", "friction_force_0", "rotor_f1", "rotor_f4"):
        assert c in header
    summary = json.loads((out / "summary.json").read_text())
    assert summary["kind"] == "space" and summary["status"] == "completed" and summary["transitions"] == []
    assert summary["metrics"]["time_in_contact"] == pytest.approx(20.0, abs=0.011)
    assert (out / "figures.png").stat().st_size > 10_000
    again = tmp_path / "again"
    res = _cli("run", str(out / "config.toml"), "--out", str(again), "--no-figures", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    for name in ("trajectory.csv", "summary.json"):
        assert (again / name).read_bytes() == (out / name).read_bytes(), name
    res = _cli("crosscheck", str(out / "config.toml"), cwd=tmp_path)  # animate, view, compare and montecarlo
    assert res.returncode == 2 and "is a run in space" in res.stderr  # take it (tests/test_view.py, ...)


# --- the wall law's certificate for a run in space (issue 19, item 4) ----------------------------------------------
def test_the_envelope_of_a_run_in_space_is_its_paths_bounds() -> None:
    """sine-3d's path is the sine of amplitude 1 m and period 6 s: |v_d| <= 2 pi / 6 m/s and |a_d| <= (2 pi / 6)^2
    m/s^2, reached on the sampling grid; its press reference is theta_d = 0.3 rad; |e_R| <= 0.1 rad."""
    from wallslide.space_certificate import wall_envelope

    e = wall_envelope(load("sine-3d"))
    w = 2.0 * math.pi / 6.0
    assert e.v_max == pytest.approx(w, rel=1e-12) and e.a_max == pytest.approx(w * w, rel=1e-12)
    assert (e.press_max, e.psi, e.f_max) == (0.3, 0.1, 1.0)
    ceiling = wall_envelope(load("ceiling"))
    assert ceiling.press_max == load("ceiling").space.press_force and ceiling.a_max == 0.0


def test_certify_a_run_in_space_checks_its_wall_laws_gain_conditions() -> None:
    """wallslide certify --scenario of a run in space gives the (G1)-(G3) numbers of wall_certificate on the run's
    envelope: wall-raster is certified; sine-3d stays in the plane, where (G3) is not needed (its cascade would
    fail with the plane's certified gains); with the paper's gains (k2 = 10 > kv) both fail by name, exit 1, and a
    run of it warns and records the warning in summary.json."""
    from wallslide.space_certificate import space_certificate, stays_in_the_plane, wall_control, wall_envelope
    from wallslide.spatial import wall_certificate

    raster = load("wall-raster")
    cert = space_certificate(raster)
    assert cert.certified and not cert.in_plane and not stays_in_the_plane(raster)
    numbers = wall_certificate(wall_control(raster), wall_envelope(raster))
    assert cert.numbers.lambda_min == numbers.lambda_min > 0.0
    code, out, _ = run_cli("certify", "--scenario", "wall-raster")
    assert code == 0 and f"lambda_min(W) = {numbers.lambda_min:.4g}" in out and "certified: (G1)-(G3)" in out

    plane = space_certificate(load("sine-3d"))
    assert plane.in_plane and plane.certified and plane.numbers.lambda_min < 0.0
    code, out, _ = run_cli("certify", "--scenario", "sine-3d")
    assert code == 0 and "(G3) is not needed" in out

    paper = space_certificate(load("wall-raster", gains="paper"))
    assert not paper.certified and any(f.startswith("k2 < kv") for f in paper.failures)
    assert any(f.startswith("cascade") for f in paper.failures)
    code, out, _ = run_cli("certify", "--scenario", "wall-raster", "--gains", "paper")
    assert code == 1 and "FAILS k2 < kv" in out and "FAILS cascade" in out


def test_a_run_in_space_with_uncertified_gains_warns_and_records_it(tmp_path: Path) -> None:
    text = (SCENARIOS / "ceiling.toml").read_text()
    assert 'preset = "certified"' in text
    bad = tmp_path / "ceiling-paper.toml"
    bad.write_text(text.replace('preset = "certified"', 'preset = "paper"', 1))
    code, out, err = run_cli("certify", "--scenario", bad)
    assert code == 1 and "FAILS k2 < kv" in out
    code, _, err = run_cli("run", bad, "--out", tmp_path / "o", "--no-figures")
    assert code == 0 and err.startswith("wallslide: warning: these gains fail the 3D wall law's certificate")
    import json

    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert len(summary["warnings"]) == 1 and "k2 < kv" in summary["warnings"][0]
