"""`wallslide compare` and `wallslide animate` of flights (issue 16 item 3): a flight's directory read
back as it was flown, the derived channels against their laws, the x-y path with the impacts marked,
and each frame showing the flight at its time."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import wallslide as ws
from wallslide import animate, compare, config, fly
from wallslide.cli import main
from wallslide.layout import MODE_CONTACT, MODE_NAMES, PHASE_NAMES
from wallslide.rundir import as_run, read_run_dir


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """`wallslide run` of bump (e = 0.5) and of bump with e = 0.2, and a 3-s sine on the wall."""
    base = tmp_path_factory.mktemp("flights")
    text = config.builtin_text("bump")
    assert "restitution = 0.5 " in text
    (base / "soft.toml").write_text(text.replace("restitution = 0.5 ", "restitution = 0.2 ", 1))
    (base / "sine.toml").write_text(config.builtin_text("sine").replace("duration = 20.0", "duration = 3.0", 1))
    out = {}
    for name, src in (("bump", "bump"), ("soft", str(base / "soft.toml")), ("sine", str(base / "sine.toml"))):
        out[name] = base / name
        assert main(["run", src, "--out", str(out[name]), "--no-figures"]) == 0
    return out


def test_a_flights_directory_reads_back_as_flown(flights: dict[str, Path]) -> None:
    run = read_run_dir(flights["bump"])
    flown = as_run(fly(config.load("bump")))  # the same scenario and seed, from the result
    assert run.is_flight and flown.is_flight
    for name in ("t", "x", "vx", "y", "vy", "theta", "omega", "u1", "normal_force", "gap", "x_d", "theta_ref"):
        np.testing.assert_allclose(run.channel(name), flown.channel(name), rtol=1e-11, atol=1e-12, err_msg=name)
    np.testing.assert_array_equal(run.channel("mode"), flown.channel("mode"))  # names back to the same codes
    np.testing.assert_array_equal(run.channel("phase"), flown.channel("phase"))
    lines = (flights["bump"] / "trajectory.csv").read_text().splitlines()
    header = lines[0].split(",")
    k = len(lines) // 2
    cells = lines[k].split(",")
    assert MODE_NAMES[int(run.channel("mode")[k - 1])] == cells[header.index("mode")]
    assert PHASE_NAMES[int(run.channel("phase")[k - 1])] == cells[header.index("phase")]
    summary = json.loads((flights["bump"] / "summary.json").read_text())
    assert run.impacts == [d for d in summary["transitions"] if d["kind"].startswith("impact")]
    assert [d["kind"] for d in run.impacts] == ["impact_rebound"] * 3 + ["impact_contact"]
    # the derived channels: theta_d is the supervisor's reference, mu0 the wall's, and the friction force
    # is 0 in free flight and opposes the slip in contact within the Coulomb bound mu0 max|f| N (eq. (2))
    np.testing.assert_array_equal(run.channel("theta_d"), run.channel("theta_ref"))
    assert np.all(run.channel("mu0") == run.scenario.plant.mu0.values[0])
    contact = run.channel("mode") == MODE_CONTACT
    fr, n, v = run.channel("friction_force"), run.channel("normal_force"), run.channel("v_rel")
    assert np.all(fr[~contact] == 0.0) and contact.sum() > 100
    np.testing.assert_allclose(v, run.channel("vy") - run.scenario.plant.vehicle.r * run.channel("omega"), rtol=0,
                               atol=1e-15)
    assert np.all(fr[contact] * v[contact] <= 0.0)
    peak = float(np.max(np.abs(run.scenario.plant.law(np.linspace(-5, 5, 20001)))))
    assert np.all(np.abs(fr[contact]) <= run.scenario.plant.mu0.values[0] * peak * n[contact] * (1 + 1e-12))
    sliding = contact & (np.abs(v) > 0.05)  # sliding down at 0.1 m/s: the magic formula near its peak
    assert sliding.sum() > 100
    np.testing.assert_allclose(np.abs(fr[sliding]), 0.3 * np.abs(run.scenario.plant.law(v[sliding])) * n[sliding],
                               rtol=1e-12)


def test_compare_of_flights_tabulates_their_metrics_and_draws_their_paths_with_the_impacts(
        flights: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "cmp"
    assert main(["compare", str(flights["bump"]), str(flights["soft"]), "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} >= {"states.png", "errors.png", "estimates.png", "path.png", "metrics.csv",
                                               "comparison.json"}
    doc = json.loads((out / "comparison.json").read_text())
    assert doc["differences"] == ["flight.restitution"]
    assert [r["label"] for r in doc["runs"]] == ["flight.restitution = 0.5", "flight.restitution = 0.2"]
    for name, folder in (("flight.restitution = 0.5", flights["bump"]), ("flight.restitution = 0.2", flights["soft"])):
        metrics = json.loads((folder / "summary.json").read_text())["metrics"]
        assert {k: doc["metrics"][k][name] for k in metrics} == metrics
    # the same first impact (1.035 m/s in); its impulse m (1 + e) |v| is 1.5 and 1.2 times m |v|, and the
    # softer wall's rebounds die out sooner, so its cage settles into contact earlier
    m = config.load("bump").plant.vehicle.m
    for e in (0.5, 0.2):
        name = f"flight.restitution = {e}"
        assert doc["metrics"]["max_impact_impulse"][name] == pytest.approx(
            m * (1 + e) * doc["metrics"]["first_impact_speed"][name], rel=1e-9)
    assert doc["metrics"]["contact_time"]["flight.restitution = 0.2"] < doc["metrics"]["contact_time"][
        "flight.restitution = 0.5"] - 0.5
    cmp = compare.compare_runs([flights["bump"], flights["soft"]])
    ax = cmp.figures["path"].axes[0]
    for i, folder in enumerate((flights["bump"], flights["soft"])):
        run = read_run_dir(folder)
        e = run.scenario.flight.restitution
        first = run.impacts[0]
        assert first["vx_after"] == pytest.approx(-e * first["vx_before"], rel=1e-12)
        marked = [line for line in ax.get_lines() if line.get_marker() == "x"
                  and line.get_color() == compare.PALETTE[i]]
        assert len(marked) == 1
        xs, ys = marked[0].get_data()
        assert list(ys) == [d["y"] for d in run.impacts]
        assert np.all(np.asarray(xs) == run.scenario.flight.x_wall + run.scenario.plant.vehicle.r)
        drawn = [line for line in ax.get_lines() if line.get_color() == compare.PALETTE[i] and line.get_marker() != "x"]
        np.testing.assert_array_equal(drawn[0].get_xdata(), run.channel("x"))  # the whole path


def test_a_flight_compares_with_a_run_on_the_wall(flights: dict[str, Path]) -> None:
    cmp = compare.compare_runs([flights["bump"], flights["sine"]])
    assert set(cmp.figures) == {"states", "errors", "estimates", "path"}
    assert cmp.table.value("impacts", cmp.labels[0]) == 4 and cmp.table.value("impacts", cmp.labels[1]) is None
    assert cmp.table.value("max_abs_y_error_settled", cmp.labels[1]) is not None
    path_lines = [line for line in cmp.figures["path"].axes[0].get_lines() if line.get_color() == compare.PALETTE[1]]
    assert path_lines == []  # the run on the wall has no x-y path


def test_each_frame_of_a_flight_shows_it_at_its_time(flights: dict[str, Path]) -> None:
    run = read_run_dir(flights["bump"])
    scene = animate.build_scene(run, fps=10)
    assert scene.n_frames == 12 * 10 + 1
    x_wall, r = run.scenario.flight.x_wall, run.scenario.plant.vehicle.r
    hits = run.impacts
    for k in (0, 20, 33, 40, 60, 100, scene.n_frames - 1):
        tk = k / 10
        at = {name: float(np.interp(tk, run.t, run.channel(name))) for name in ("x", "y", "y_d", "x_d", "gap")}
        scene.update(k)
        # the cage at x - x_wall from the wall's face (its gap plus r), at y - y_d from the camera
        assert scene.parts["cage"].center == pytest.approx((at["x"] - x_wall, at["y"] - at["y_d"]), abs=1e-12)
        assert at["x"] - x_wall == pytest.approx(at["gap"] + r, abs=1e-10)
        assert scene.parts["desired"].center == pytest.approx((at["x_d"] - x_wall, 0.0), abs=1e-12)
        xs, ys = scene.parts["impacts"].get_data()
        seen = [d for d in hits if d["t"] <= tk]
        assert len(xs) == len(seen) and np.all(np.asarray(xs) == 0.0)
        np.testing.assert_allclose(ys, [d["y"] - at["y_d"] for d in seen], atol=1e-12)
        j = int(np.searchsorted(run.t, tk + 1e-9)) - 1
        mode, phase = MODE_NAMES[int(run.channel("mode")[j])], PHASE_NAMES[int(run.channel("phase")[j])]
        assert scene.parts["readout"].get_text().startswith(f"{mode}, {phase}\ngap {at['gap']:.3f} m")
    assert len(hits) == 4 and hits[-1]["t"] < 10.0  # every impact has been marked by the last frame checked


def test_animate_writes_a_gif_of_a_flight(flights: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "bump.gif"
    assert main(["animate", str(flights["bump"]), "--fps", "2", "--out", str(out)]) == 0
    with Image.open(out) as im:
        assert im.n_frames == 12 * 2 + 1 and im.size == (640, 360)


def test_a_batch_result_is_refused_by_name() -> None:
    s = replace(ws.load_scenario("bump"), duration=0.5)
    from wallslide.flight import draw_flight_state, fly_runs

    z, w = draw_flight_state(s, np.random.default_rng(1))
    batch = fly_runs([s, s], np.stack([z, z]), np.stack([w, w]))
    with pytest.raises(ValueError, match="a batch of 2 flights"):
        as_run(batch)
