"""`wallslide montecarlo` of a run in space (issue 20 item 5): --vary of [space] keys (a surface's friction and
restitution, the approach's velocity) reaches the physics, --workers and --cluster give the same files byte for
byte, --replay K gives run K's row exactly, a run's numbers do not depend on its batch, the plane's `sine` is
`sine-3d`'s special case in a study too, and the batches check what they are given (the size check: tests/test_montecarlo_flight.py)."""

from __future__ import annotations

import csv
import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from wallslide import config
from wallslide.config import ConfigError
from wallslide.montecarlo import parse_vary, run_montecarlo, run_seed, simulate_chunk, study_metric_names
from wallslide.space import fly_space, fly_spaces
from wallslide.space_metrics import space_metric_names, space_metrics

from .helpers import study_alike_on_one_and_two_workers
from .test_cli import wallslide

BUMP = config.scenario_to_dict(config.load("oblique-bump"))
FILES = ("runs.csv", "summary.json", "envelope.csv", "base_config.toml", "envelope.png", "histograms.png")
VARY = ("--vary", "space.surface[0].restitution=uniform(0.2,0.6)",
        "--vary", "space.approach.velocity[0]=uniform(-1.2,-0.6)",
        "--vary", "space.surface[0].mu0=uniform(0.2,0.4)")
needs_dask = pytest.mark.skipif(importlib.util.find_spec("distributed") is None,
                                reason="dask.distributed is not installed")


def rows_of(folder: Path) -> list[dict[str, str]]:
    with open(folder / "runs.csv", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def cell(value: object) -> str:
    return "" if value is None else (repr(value) if isinstance(value, float) else str(value))


def test_space_keys_resolve_and_a_left_out_surface_friction_defaults_to_the_scenarios() -> None:
    assert parse_vary("space.surface[0].restitution=uniform(0,1)", BUMP).path == ("space", "surface", 0,
                                                                                  "restitution")
    assert parse_vary("space.approach.velocity[1]=uniform(0,1)", BUMP).path == ("space", "approach", "velocity", 1)
    # oblique-bump's wall takes [friction].mu0 (its table has no mu0): the key may still vary, and it is set
    assert "mu0" not in BUMP["space"]["surface"][0]
    v = parse_vary("space.surface[0].mu0=uniform(0.2,0.4)", BUMP)
    from wallslide.montecarlo import build_run

    run, drawn = build_run(BUMP, [v], 3, 0)
    assert run.space.surfaces[0].mu0 == drawn[0] and 0.2 <= drawn[0] <= 0.4
    assert run.plant.mu0.values[0] == BUMP["friction"]["mu0"]  # only the wall's changed
    for text, message in (("space.approach.velocity=uniform(0,1)", "space.approach.velocity is a list"),
                          ("space.surface[0].restitutoin=uniform(0,1)", "did you mean 'space.surface[0].restitution'?"),
                          ("space.path.surface=choice(0)", "space.path.surface is shared by all runs"),
                          ("space.surface[3].mu0=uniform(0,1)",
                           "this scenario has surfaces space.surface[0] to space.surface[0]")):
        with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]").replace("?", r"\?")):
            parse_vary(text, BUMP)


def test_space_study_files_are_the_same_whatever_the_workers_and_the_drawn_keys_reach_the_physics(
        tmp_path: Path) -> None:
    args = ["montecarlo", "oblique-bump", "--runs", "4", "--seed", "3", *VARY]
    a, stdout = study_alike_on_one_and_two_workers(args, tmp_path, FILES)
    assert "first impact speed: median" in stdout
    rows = rows_of(a)
    s = config.load("oblique-bump")
    assert list(rows[0]) == ["run", "seed", "space.surface[0].restitution", "space.approach.velocity[0]",
                             "space.surface[0].mu0", "status", "status_time", *space_metric_names(s)]
    assert [int(row["seed"]) for row in rows] == [run_seed(3, k) for k in range(4)]
    for row in rows:
        assert row["status"] == "completed" and int(row["impacts"]) >= 2
        # the free flight holds the drawn approach velocity: the contact point meets the wall at -velocity[0]
        assert float(row["first_impact_speed"]) == pytest.approx(-float(row["space.approach.velocity[0]"]), rel=1e-9)
    summary = json.loads((a / "summary.json").read_text())
    assert summary["runs"] == 4 and summary["status_counts"] == {"completed": 4}
    assert summary["envelope"]["of"].startswith("b - b_d")
    impacts = [float(row["impacts"]) for row in rows]
    assert summary["metrics"]["impacts"]["median"] == float(np.median(impacts))

    # --replay 2: the run's own files (as `wallslide run` writes a run in space) give back row 2 exactly
    rep = tmp_path / "rep"
    r = wallslide(*args, "--replay", "2", "--out", rep)
    assert r.returncode == 0, r.stderr
    replay = json.loads((rep / "summary.json").read_text())
    row = rows[2]
    assert replay["seed"] == int(row["seed"])
    for name in space_metric_names(s):
        assert cell(replay["metrics"][name]) == row[name], name
    e, mu0 = float(row["space.surface[0].restitution"]), float(row["space.surface[0].mu0"])
    impacts_ = [d for d in replay["transitions"] if d["kind"].startswith("impact")]
    first = impacts_[0]
    assert first["vn_after"] == pytest.approx(-e * first["vn_before"], rel=1e-9)  # the drawn e is the one flown
    for d in impacts_:  # the drawn mu0 is the cone's: every tangential impulse inside it, energy never gained
        assert d["p_t"] <= mu0 * d["p_n"] * (1 + 1e-9) and d["energy_after"] <= d["energy_before"] + 1e-12
    replayed = config.load(rep / "config.toml")
    assert replayed.space.surfaces[0].restitution == e and replayed.space.surfaces[0].mu0 == mu0
    assert replayed.space.approach_velocity[0] == float(row["space.approach.velocity[0]"])


def test_a_run_in_space_gives_the_same_numbers_alone_and_in_any_batch() -> None:
    base = config.load("wall-raster").with_seed(1)
    from dataclasses import replace

    base = replace(base, duration=6.0)
    seen: list[int] = []
    mc = run_montecarlo(base, 5, 7, [], chunk=2, on_batch=lambda b: seen.append(b.start))
    assert seen == [0, 2, 4]
    assert mc.metric_names == study_metric_names(base) == space_metric_names(base)
    alone = space_metrics(fly_space(base, seed=run_seed(7, 3)))
    for name in mc.metric_names:
        want, got = alone[name], mc.metric(name)[3]
        assert (math.isnan(got) if want is None else got == float(want)), name
    # a batch of three flown together: each run's rows are those of the run flown alone, to the bit
    scenarios = [base.with_seed(run_seed(7, k)) for k in range(3)]
    from wallslide.space import draw_space_state

    z0 = np.stack([draw_space_state(s, np.random.default_rng(s.initial.seed)) for s in scenarios])
    together = fly_spaces(scenarios, z0)
    one = fly_space(scenarios[1])
    assert np.array_equal(together.run(1).rows, one.rows, equal_nan=True)
    assert together.run(1).transitions == one.transitions


def test_the_planes_sine_is_sine_3ds_special_case_in_a_study_too() -> None:
    """The envelope of sine-3d's b - b_d is that of the plane's sine's y - y_d, run by run (digital mode: the two
    engines agree to 2e-15 m on one run, docs/space.md)."""
    s3 = config.load("sine-3d", mode="digital")
    s2 = config.load("sine", mode="digital")
    seeds = [run_seed(11, k) for k in range(3)]
    e3 = simulate_chunk([s3.with_seed(k) for k in seeds]).y_error
    e2 = simulate_chunk([s2.with_seed(k) for k in seeds]).y_error
    assert e3.shape == e2.shape and np.all(np.isfinite(e3))
    assert np.max(np.abs(e3.astype(float) - e2.astype(float))) <= 1e-7  # float32 traces of values up to 0.3 m
    assert np.max(np.abs(e2)) > 1e-3  # not a trace of zeros


def test_a_batch_of_runs_in_space_that_cannot_go_together_is_refused_by_name() -> None:
    a, b = config.load("sine-3d"), config.load("corner")
    z = np.zeros((2, 15))
    with pytest.raises(ValueError, match="same parts, duration, engine settings, number of surfaces"):
        fly_spaces([a, b], z)
    with pytest.raises(ValueError, match=r"z0 must have shape \(1, 15\)"):
        fly_spaces([a], np.zeros((1, 14)))
    with pytest.raises(ValueError, match="has no \\[space\\] table"):
        fly_spaces([config.load("sine")], np.zeros((1, 15)))


@needs_dask
def test_a_space_study_on_a_local_cluster_writes_the_local_files(tmp_path: Path) -> None:
    args = ["montecarlo", "oblique-bump", "--runs", "4", "--seed", "5",
            "--vary", "space.surface[0].restitution=uniform(0.2,0.6)"]
    r = wallslide(*args, "--cluster", "local:2", "--out", tmp_path / "cluster")
    assert r.returncode == 0, r.stderr
    assert "on a local Dask cluster: 2 workers" in r.stdout
    assert wallslide(*args, "--out", tmp_path / "here").returncode == 0
    for name in FILES:
        assert (tmp_path / "cluster" / name).read_bytes() == (tmp_path / "here" / name).read_bytes(), name
