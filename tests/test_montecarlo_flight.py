"""`wallslide montecarlo` of a flight (issue 16 item 3): --vary of [flight] keys reaches the physics,
--workers and --cluster give the same files byte for byte, --replay K gives run K's row exactly, the
batches go through the one study loop (streamed, in run order), and the size checks hold."""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import time
from pathlib import Path

import numpy as np
import pytest

from wallslide import config, fly
from wallslide.config import ConfigError
from wallslide.metrics import flight_metric_names, flight_metrics
from wallslide.montecarlo import estimate_memory, parse_vary, run_montecarlo, run_seed, study_metric_names

from .helpers import study_alike_on_one_and_two_workers
from .test_cli import wallslide

APPROACH = config.scenario_to_dict(config.load("approach"))
FILES = ("runs.csv", "summary.json", "envelope.csv", "base_config.toml", "envelope.png", "histograms.png")
VARY = ("--vary", "flight.restitution=uniform(0.1,0.6)", "--vary", "flight.phase[1].speed=uniform(0.2,0.5)")
needs_dask = pytest.mark.skipif(importlib.util.find_spec("distributed") is None,
                                reason="dask.distributed is not installed")


def rows_of(folder: Path) -> list[dict[str, str]]:
    with open(folder / "runs.csv", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def test_flight_keys_resolve_and_a_phase_is_addressed_by_its_place() -> None:
    assert parse_vary("restitution=uniform(0,1)", APPROACH).key == "flight.restitution"  # bare: [flight] too
    assert parse_vary("flight.phase[1].speed=uniform(0.2,0.5)", APPROACH).path == ("flight", "phase", 1, "speed")
    assert parse_vary("flight.gains.kp_x=normal(3,0.1)", APPROACH).key == "flight.gains.kp_x"
    for text, message in (("flight.phase[1].kind=uniform(0,1)", "flight.phase.kind is not a number"),
                          ("flight.phase[5].speed=uniform(0,1)", "this flight has phases flight.phase[0] to "
                                                                 "flight.phase[4]"),
                          ("flight.restitutoin=uniform(0,1)", "did you mean 'flight.restitution'?"),
                          ("flight.x_offset=uniform(0,1)", "flight.x_offset is a list")):
        with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]").replace("?", r"\?")):
            parse_vary(text, APPROACH)


def test_flight_study_files_are_the_same_whatever_the_workers_and_the_drawn_keys_reach_the_physics(
        tmp_path: Path) -> None:
    args = ["montecarlo", "approach", "--runs", "6", "--seed", "3", *VARY]
    a, stdout = study_alike_on_one_and_two_workers(args, tmp_path, FILES)
    rows = rows_of(a)
    s = config.load("approach")
    assert list(rows[0]) == ["run", "seed", "flight.restitution", "flight.phase[1].speed", "status", "status_time",
                             *flight_metric_names(s)]
    assert [row["run"] for row in rows] == [str(k) for k in range(6)]
    assert [int(row["seed"]) for row in rows] == [run_seed(3, k) for k in range(6)]
    m = s.plant.vehicle.m
    for row in rows:
        e, speed = float(row["flight.restitution"]), float(row["flight.phase[1].speed"])
        assert 0.1 <= e <= 0.6 and 0.2 <= speed <= 0.5 and row["status"] == "completed"
        # the cage meets the wall at the drawn approach speed (its reference ramps to it), within 6 % (the
        # position loop overshoots the ramp, more the faster: 0.5 % at 0.25 m/s, 3 % at 0.47 m/s)
        assert float(row["first_impact_speed"]) == pytest.approx(speed, rel=0.06)
        # the first impact is the fastest; its normal impulse is m (1 + e) |v_x-| (Newton's law, e drawn)
        assert row["max_impact_speed"] == row["first_impact_speed"]
        assert float(row["max_impact_impulse"]) == pytest.approx(m * (1 + e) * float(row["first_impact_speed"]),
                                                                 rel=1e-9)
        # in contact from the plastic impact to the detachment, on the 0.01-s output grid
        span = float(row["detach_time"]) - float(row["contact_time"])
        assert abs(float(row["time_in_contact"]) - span) <= 0.02
        assert float(row["min_gap"]) >= -1e-9 and int(row["impacts"]) == int(row["rebounds"]) + 1
    summary = json.loads((a / "summary.json").read_text())
    assert summary["runs"] == 6 and summary["reached_end"] == 6 and summary["status_counts"] == {"completed": 6}
    impacts = [float(row["impacts"]) for row in rows]
    assert summary["metrics"]["impacts"]["median"] == float(np.median(impacts))
    assert summary["metrics"]["impacts"]["max"] == max(impacts)
    assert [v["key"] for v in summary["vary"]] == ["flight.restitution", "flight.phase[1].speed"]

    # --replay 4: the run's own files (as `wallslide run` writes a flight) give back row 4 exactly
    rep = tmp_path / "rep"
    r = wallslide(*args, "--replay", "4", "--out", rep)
    assert r.returncode == 0, r.stderr
    replay = json.loads((rep / "summary.json").read_text())
    row = rows[4]
    assert replay["seed"] == int(row["seed"])
    for name in flight_metric_names(s):
        value = replay["metrics"][name]
        cell = "" if value is None else (repr(value) if isinstance(value, float) else str(value))
        assert cell == row[name], name
    e = float(row["flight.restitution"])
    first = next(d for d in replay["transitions"] if d["kind"] == "impact_rebound")
    assert first["vx_after"] == pytest.approx(-e * first["vx_before"], rel=1e-12)  # the drawn e is the one flown
    replayed = config.load(rep / "config.toml")
    assert replayed.flight.restitution == e and replayed.flight.phases[1].speed == float(row["flight.phase[1].speed"])
    # the peak normal force of the row is the largest N on the replay's trajectory in contact
    with open(rep / "trajectory.csv", encoding="utf-8") as fh:
        traj = list(csv.DictReader(fh))
    peak = max(float(t["normal_force"]) for t in traj if t["mode"] == "contact")
    assert float(row["peak_normal_force"]) == pytest.approx(peak, rel=1e-11)


def test_flight_batches_go_through_the_study_loop_in_run_order_and_any_batch_size() -> None:
    """run_montecarlo of a flight, in batches of 2: each batch reaches on_batch in run order, and every
    run's metrics are those of the run flown alone from its seed (the batch does not change a flight)."""
    base = config.load("bump")
    seen: list[tuple[int, list[int]]] = []
    mc = run_montecarlo(base, 5, 7, [], chunk=2, on_batch=lambda b: seen.append((b.start, b.seeds)))
    assert [start for start, _ in seen] == [0, 2, 4]
    assert [s for _, seeds in seen for s in seeds] == [run_seed(7, k) for k in range(5)]
    assert mc.metric_names == study_metric_names(base) == flight_metric_names(base)
    alone = flight_metrics(fly(base, seed=run_seed(7, 3)), 0)
    for name in mc.metric_names:
        want = alone[name]
        got = mc.metric(name)[3]
        assert (math.isnan(got) if want is None else got == float(want)), name
    assert mc.status_counts == {"completed": 5}
    # the envelope of y - y_d counts every flight at every output time
    assert mc.sketch.count.tolist() == [5] * base.output_times().size


@pytest.mark.parametrize("name", ["approach", "sine-3d"])  # a flight, and a run in space
def test_a_flight_study_too_big_is_refused_in_a_moment(name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    from wallslide.cli import main

    monkeypatch.chdir(tmp_path)
    config.load(name)  # the time is the command's, not the first import's of the package
    start = time.perf_counter()
    with pytest.raises(SystemExit) as err:
        main(["montecarlo", name, "--runs", "1000000000"])
    elapsed = time.perf_counter() - start
    assert err.value.code == 2 and elapsed < 1.0, elapsed
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("wallslide: error: --runs = 1000000000: would need about")
    assert list(tmp_path.iterdir()) == []
    # what a flight study (or one of runs in space) keeps per run: its metrics (8 bytes each), as for a slide
    s = config.load(name)
    assert estimate_memory(s, 4000) - estimate_memory(s, 3000) == 1000 * len(study_metric_names(s)) * 8


def test_the_rotor_lag_of_a_flight_can_vary() -> None:
    """``actuator.tau_m`` of a flight with lagged rotors (the realistic vehicle) is a key like any other."""
    text = config.builtin_text("approach").replace("[flight]\n", '[actuator]\npreset = "realistic"\n\n[flight]\n', 1)
    try:
        s = config.loads(text)
    except ConfigError as err:
        if "actuator.type" in str(err):  # until the hybrid engine flies rotors (issue 16 item 2)
            pytest.skip(f"flights refuse rotors in this engine: {err}")
        raise
    doc = config.scenario_to_dict(s)
    v = parse_vary("actuator.tau_m=uniform(0.01,0.03)", doc)
    assert v.key == "actuator.tau_m"
    mc = run_montecarlo(s, 2, 1, [v])
    assert mc.status_counts == {"completed": 2}


@needs_dask
def test_a_flight_study_on_a_local_cluster_writes_the_local_files(tmp_path: Path) -> None:
    args = ["montecarlo", "approach", "--runs", "8", "--seed", "5", "--vary", "flight.restitution=uniform(0.1,0.6)"]
    r = wallslide(*args, "--cluster", "local:2", "--out", tmp_path / "cluster")
    assert r.returncode == 0, r.stderr
    assert "on a local Dask cluster: 2 workers" in r.stdout
    assert wallslide(*args, "--out", tmp_path / "here").returncode == 0
    for name in FILES:
        assert (tmp_path / "cluster" / name).read_bytes() == (tmp_path / "here" / name).read_bytes(), name
