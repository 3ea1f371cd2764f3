"""The tools on runs in space (issue 20). wallslide view (item 1): the page's data against the run it plays back,
the decimation rule and the page's size, the page itself in headless Chromium (drawn, no error, the slider moves the
vehicle), bad input. wallslide animate of a run in space (item 2) and wallslide compare of runs in space (item 5)."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from wallslide import config
from wallslide.spatial.rotation import quaternion_to_matrix
from wallslide.viewer import MAX_FRAMES, view_data, view_html, write_view

from .helpers import run_cli

CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome") if shutil.which(n)), None)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A slide (sine, 4.5 s: three quarters of its period, so it ends away from where it began), a flight
    (approach, 12 s: hover, approach, impacts) and a run in space (oblique-bump)."""
    root = tmp_path_factory.mktemp("view")
    sine = root / "sine.toml"
    sine.write_text(config.builtin_text("sine").replace("duration = 20.0", "duration = 4.5", 1))
    approach = root / "approach.toml"
    approach.write_text(config.builtin_text("approach").replace("duration = 25.0", "duration = 12.0", 1))
    out = {}
    for name, spec in (("slide", sine), ("flight", approach), ("space", "oblique-bump")):
        code, _, err = run_cli("run", spec, "--out", root / name, "--no-figures")
        assert code == 0, err
        out[name] = root / name
    return out


def _csv(path: Path) -> dict[str, np.ndarray]:
    rows = np.genfromtxt(path, delimiter=",", names=True, dtype=None, encoding=None)
    return {n: rows[n] for n in rows.dtype.names}


def test_a_run_in_space_is_drawn_where_it_flew_with_its_forces_on_their_laws(runs: dict[str, Path]) -> None:
    """The page's centre and attitude are trajectory.csv's (unit quaternions); in contact the normal arrow is the
    normal force along the surface's normal from the contact point p - r n, and the friction arrow lies in the
    surface, as long as the friction force, against the contact point's slip; the impacts are summary.json's."""
    d = view_data(runs["space"])
    c = _csv(runs["space"] / "trajectory.csv")
    assert d.kind == "space" and d.stride == 1 and d.t.size == c["t"].size
    np.testing.assert_array_equal(d.p, np.stack([c["x"], c["y"], c["z"]], axis=1))
    np.testing.assert_allclose(np.linalg.norm(d.q, axis=1), 1.0, atol=1e-15)
    r, n = d.r, np.array([1.0, 0.0, 0.0])
    contact = np.flatnonzero(c["surface_0"] == 0)
    assert contact.size > 100
    for i in contact[::50]:
        origin, normal, friction = d.arrows[i, 0, :3], d.arrows[i, 0, 3:], d.arrows[i, 1, 3:]
        np.testing.assert_allclose(origin, d.p[i] - r * n, atol=1e-15)
        np.testing.assert_allclose(normal, c["normal_force_0"][i] * n, rtol=1e-15)
        assert abs(friction @ n) < 1e-12
        R = quaternion_to_matrix(np.array([c["qw"][i], c["qx"][i], c["qy"][i], c["qz"][i]]))
        slip = np.array([c["vx"][i], c["vy"][i], c["vz"][i]]) + np.cross(R @ [c["wx"][i], c["wy"][i], c["wz"][i]],
                                                                          -r * n)
        slip -= (slip @ n) * n
        if np.linalg.norm(slip) > 1e-9:
            np.testing.assert_allclose(friction, -abs(c["friction_force_0"][i]) * slip / np.linalg.norm(slip),
                                       rtol=1e-9, atol=1e-12)
    free = np.flatnonzero(c["surface_0"] < 0)
    assert not np.any(d.arrows[free])
    summary = json.loads((runs["space"] / "summary.json").read_text())
    impacts = [tr["t"] for tr in summary["transitions"] if tr["kind"].startswith("impact")]
    assert [i["t"] for i in d.impacts] == impacts and len(impacts) == 5


def test_the_planes_runs_are_drawn_in_the_vertical_plane_with_the_thrust_toward_the_wall(
        runs: dict[str, Path]) -> None:
    """A slide: the centre at (r, 0, y), the thrust axis R e3 = (-sin theta, 0, cos theta) (toward the wall at x = 0,
    as u1's direction in eq. (1)), the normal force along +x and the friction force along z from (0, 0, y). A
    flight: the centre at (x, 0, y), the wall at x_wall."""
    d = view_data(runs["slide"])
    c = _csv(runs["slide"] / "trajectory.csv")
    np.testing.assert_array_equal(d.p[:, 2], c["y"])
    assert np.all(d.p[:, 0] == d.r) and np.all(d.p[:, 1] == 0.0)
    w, x, y, z = d.q.T
    thrust = np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=1)
    np.testing.assert_allclose(thrust, np.stack([-np.sin(c["theta"]), 0 * c["theta"], np.cos(c["theta"])], axis=1),
                               atol=1e-15)
    np.testing.assert_array_equal(d.arrows[:, 0, 3], c["normal_force"])
    np.testing.assert_array_equal(d.arrows[:, 1, 5], c["friction_force"])
    np.testing.assert_array_equal(d.arrows[:, 0, 2], c["y"])
    f = view_data(runs["flight"])
    cf = _csv(runs["flight"] / "trajectory.csv")
    np.testing.assert_array_equal(f.p[:, 0], cf["x"])
    assert f.kind == "flight" and len(f.impacts) >= 1 and f.surfaces[0]["offset"] == 0.0


def test_a_60_s_run_stays_small(tmp_path: Path) -> None:
    """A 60-s slide at a 5-ms output interval (12001 rows) keeps 3000 frames (k = 5: rows 0, 5, ..., 12000) and its
    page is under 5 MB; a run in space's frame costs at most 0.7 KB, so 3000 of them stay under 5 MB too."""
    text = config.builtin_text("sine").replace("duration = 20.0", "duration = 60.0", 1)
    text = text.replace("output_interval = 0.01", "output_interval = 0.005", 1)
    assert "output_interval = 0.005" in text
    scenario = tmp_path / "long.toml"
    scenario.write_text(text)
    code, _, err = run_cli("run", scenario, "--out", tmp_path / "long", "--no-figures")
    assert code == 0, err
    d = view_data(tmp_path / "long")
    assert d.stride == math.ceil(12001 / MAX_FRAMES) == 5 and d.t.size == 2401 and d.t[-1] == 60.0
    np.testing.assert_allclose(d.t, np.arange(0, 12001, 5) * 0.005, rtol=0, atol=1e-12)  # the CSV's t, to 12 digits
    page = write_view(tmp_path / "long")
    assert page.stat().st_size < 5e6


def test_the_decimation_keeps_every_kth_row_and_the_last(runs: dict[str, Path]) -> None:
    """oblique-bump's 2401 rows with --max-frames 1000: k = ceil(2401 / 1000) = 3, rows 0, 3, ..., 2400 (801
    frames, the last row among them); with 700: k = 4 (601 frames); with 2: k = 1201 (rows 0, 1201, 2400)."""
    for max_frames, k, frames in ((1000, 3, 801), (700, 4, 601), (2, 1201, 3)):
        d = view_data(runs["space"], max_frames)
        assert (d.stride, d.t.size) == (k, frames)
        full = _csv(runs["space"] / "trajectory.csv")
        keep = np.unique(np.r_[np.arange(0, full["t"].size, k), full["t"].size - 1])
        np.testing.assert_array_equal(d.t, full["t"][keep])
        assert len(d.impacts) == 5  # kept whatever the rule drops
    per_frame = len(view_html(view_data(runs["space"]))) / view_data(runs["space"]).t.size
    assert per_frame * MAX_FRAMES < 5e6 and per_frame < 700


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium (the page's test runs in headless Chromium)")
@pytest.mark.parametrize("kind", ["slide", "flight", "space"])
def test_the_page_draws_without_errors_and_the_slider_moves_the_vehicle(runs: dict[str, Path], kind: str,
                                                                        tmp_path: Path) -> None:
    page = write_view(runs[kind], tmp_path / f"{kind}.html")
    done = subprocess.run([CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                           "--use-angle=swiftshader", "--window-size=1200,800", "--virtual-time-budget=5000",
                           "--enable-logging=stderr", "--v=0", f"--user-data-dir={tmp_path / 'profile'}",
                           "--dump-dom", f"{page.as_uri()}#probe"], capture_output=True, text=True, timeout=120)
    probe_text = done.stdout.split('<pre id="probe">', 1)[1].split("</pre>", 1)[0]
    probe = json.loads(probe_text)
    assert probe["errors"] == [] and "Uncaught" not in done.stderr
    assert probe["drawn"] > 0.05 * probe["pixels"]  # the surfaces, the path and the cage: not blank
    assert probe["frame"] == probe["frames"] - 1 and probe["changed"] > 100
    moved = math.dist(probe["vehicle_first"], probe["vehicle_last"])
    assert moved > 5.0  # pixels: the vehicle is elsewhere on screen at the last frame


def test_bad_input_is_one_line_and_nothing_is_written(runs: dict[str, Path], tmp_path: Path) -> None:
    page = tmp_path / "page.html"
    code, out, _ = run_cli("view", runs["slide"], "--out", page)
    assert code == 0 and out.startswith(f"wrote {page}") and page.stat().st_size > 1000
    before = page.read_bytes()
    code, _, err = run_cli("view", runs["slide"], "--out", page)
    assert code == 2 and err == f"wallslide: error: {page}: exists (give --force to replace it)\n"
    assert page.read_bytes() == before
    code, _, err = run_cli("view", tmp_path, "--out", tmp_path / "x.html")
    assert code == 2 and "not a wallslide run output" in err and not (tmp_path / "x.html").exists()
    assert err.count("\n") == 1  # one line, as compare and animate say it (rundir.read_run_dir)
    code, _, err = run_cli("view", runs["slide"], "--max-frames", "1", "--out", tmp_path / "y.html")
    assert code == 2 and "--max-frames = '1': must be an integer of at least 2" in err
    code, _, err = run_cli("view", runs["slide"], "--out", tmp_path / "no" / "z.html")
    assert code == 2 and "no such directory" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["page.html"]


def test_a_replayed_montecarlo_run_is_a_run_directory(tmp_path: Path) -> None:
    short = tmp_path / "short.toml"
    short.write_text(config.builtin_text("sine").replace("duration = 20.0", "duration = 2.0", 1))
    code, _, err = run_cli("montecarlo", short, "--runs", "4", "--replay", "2", "--out", tmp_path / "r")
    assert code == 0, err
    d = view_data(tmp_path / "r")
    assert d.kind == "slide" and d.t[-1] == 2.0


# --- wallslide animate of a run in space (issue 20, item 2) ---------------------------------------------------------
def test_the_animation_of_a_run_in_space_draws_the_viewers_geometry(runs: dict[str, Path]) -> None:
    """Each frame shows the output row at or before its time: the cage's rings are centred on that row's p (radius
    r), the normal arrow starts at the contact point p - r n and is the normal force at the scene's scale."""
    from wallslide.animate3d import build_space_scene

    data = view_data(runs["space"], max_frames=10**6)
    scene = build_space_scene(data, fps=5)
    assert scene.n_frames == math.floor(data.t[-1] * 5 + 1e-9) + 1
    for k in (0, scene.n_frames // 2, scene.n_frames - 1):
        scene.update(k)
        i = int(scene.frames["row"][k])
        tk = scene.frames["t"][k]
        assert data.t[i] <= tk + 1e-12 and (i + 1 == data.t.size or data.t[i + 1] > tk)
        for ring in scene.parts["cage"]:
            pts = np.stack(ring.get_data_3d(), axis=1)[:-1]
            np.testing.assert_allclose(pts.mean(axis=0), data.p[i], atol=1e-12)
            np.testing.assert_allclose(np.linalg.norm(pts - data.p[i], axis=1), data.r, rtol=1e-12)
        xs, ys, zs = scene.parts["normal"].get_data_3d()
        if np.any(data.arrows[i, 0, 3:]):
            start, end = np.array([xs[0], ys[0], zs[0]]), np.array([xs[1], ys[1], zs[1]])
            np.testing.assert_allclose(start, data.arrows[i, 0, :3], atol=1e-12)
            np.testing.assert_allclose(end - start, scene.force_scale * data.arrows[i, 0, 3:], atol=1e-12)


def test_animate_writes_a_run_in_space(runs: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "bump.gif"
    code, text, err = run_cli("animate", runs["space"], "--out", out, "--fps", "4")
    assert code == 0, err
    frames = math.floor(12.0 * 4 + 1e-9) + 1
    assert f"wrote {out} ({frames} frames, 640 x 360 px" in text
    from PIL import Image

    with Image.open(out) as im:
        assert im.n_frames == frames and im.size == (640, 360)


# --- wallslide compare of runs in space (issue 20, item 5) ---------------------------------------------------------
def test_compare_of_runs_in_space_labels_them_by_what_differs_and_tabulates_their_metrics(
        runs: dict[str, Path], tmp_path: Path) -> None:
    """oblique-bump at restitution 0.5 and 0.2: labelled by that key, the metrics side by side as each
    summary.json holds them, the 3D paths and the timelines drawn; the path error is |p - (r, y_d, z_d)| on the
    wall x = 0 of normal +x; a run in the plane among them is refused in one line, nothing written."""
    from wallslide.compare_space import path_error
    from wallslide.rundir import read_run_dir

    text = (Path(config.__file__).parent / "scenarios" / "oblique-bump.toml").read_text()
    assert text.count("restitution = 0.5") == 1
    softer = tmp_path / "softer.toml"
    softer.write_text(text.replace("restitution = 0.5", "restitution = 0.2"))
    code, _, err = run_cli("run", softer, "--out", tmp_path / "softer", "--no-figures")
    assert code == 0, err
    code, out, err = run_cli("compare", runs["space"], tmp_path / "softer", "--out", tmp_path / "cmp")
    assert code == 0, err
    files = sorted(p.name for p in (tmp_path / "cmp").iterdir())
    assert files == ["comparison.json", "metrics.csv", "metrics.md", "path.png", "timelines.png"]
    doc = json.loads((tmp_path / "cmp" / "comparison.json").read_text())
    assert [r["label"] for r in doc["runs"]] == ["space.surface[0].restitution = 0.5",
                                                 "space.surface[0].restitution = 0.2"]
    for d, label in ((runs["space"], doc["runs"][0]["label"]), (tmp_path / "softer", doc["runs"][1]["label"])):
        metrics = json.loads((d / "summary.json").read_text())["metrics"]
        assert all(doc["metrics"][k][label] == v for k, v in metrics.items())
    assert doc["metrics"]["impacts"][doc["runs"][1]["label"]] < doc["metrics"]["impacts"][doc["runs"][0]["label"]]
    run = read_run_dir(runs["space"])
    c = _csv(runs["space"] / "trajectory.csv")
    r = run.scenario.plant.vehicle.r
    expected = np.sqrt((c["x"] - r) ** 2 + (c["y"] - c["y_d"]) ** 2 + (c["z"] - c["z_d"]) ** 2)
    np.testing.assert_allclose(path_error(run), expected, rtol=1e-12, atol=1e-15)
    code, _, err = run_cli("compare", runs["space"], runs["slide"], "--out", tmp_path / "mixed")
    assert code == 2 and "compare takes runs of one kind" in err and not (tmp_path / "mixed").exists()
