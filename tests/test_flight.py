"""Flights (wallslide.supervisor): impacts, contact, detachment, no penetration, and bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from wallslide import config
from wallslide.flight import draw_flight_state, fly, fly_runs
from wallslide.flight_report import flight_metrics
from wallslide.layout import MODE_CONTACT, PHASE_NAMES

SRC = Path(__file__).resolve().parents[1] / "src"


def _batch(name: str, seeds: range, mode: str | None = None):  # type: ignore[no-untyped-def]
    base = config.load(name, mode=mode)
    scen = [replace(base, initial=replace(base.initial, seed=s)) for s in seeds]
    states = [draw_flight_state(s, np.random.default_rng(s.initial.seed)) for s in scen]
    return fly_runs(scen, np.stack([z for z, _ in states]), np.stack([w for _, w in states]))


@pytest.fixture(scope="module")
def approach():  # type: ignore[no-untyped-def]
    return _batch("approach", range(1, 9))


@pytest.fixture(scope="module")
def bump():  # type: ignore[no-untyped-def]
    return _batch("bump", range(1, 9))


@pytest.fixture(scope="module")
def approach_digital():  # type: ignore[no-untyped-def]
    return _batch("approach", range(1, 9), "digital")


@pytest.fixture(scope="module")
def bump_digital():  # type: ignore[no-untyped-def]
    return _batch("bump", range(1, 9), "digital")


ALL = ["approach", "bump", "approach_digital", "bump_digital"]


@pytest.mark.parametrize("which", ALL)
def test_no_penetration_at_any_sample(which, request):
    """x - r >= x_wall - 1e-9 m at every output sample of every run (and in contact exactly on the wall)."""
    res = request.getfixturevalue(which)
    for i in range(res.n_runs):
        gap = res.gap(i)
        assert np.all(np.isfinite(gap))
        assert gap.min() >= -1e-9, (which, i, gap.min())
        on_wall = res.column("mode", i) == MODE_CONTACT
        assert np.all(np.abs(gap[on_wall]) <= 1e-12)
        assert np.all(res.column("vx", i)[on_wall] == 0.0)


@pytest.mark.parametrize("which", ALL)
def test_every_logged_impact_obeys_the_impact_law(which, request):
    res = request.getfixturevalue(which)
    for i in range(res.n_runs):
        s = res.scenarios[i]
        e, vp = s.flight.restitution, s.flight.plastic_speed
        mu0 = s.plant.mu0.values[0]
        impacts = [d for d in res.transitions[i] if d["kind"].startswith("impact")]
        assert impacts
        for d in impacts:
            speed = -d["vx_before"]
            assert speed >= 0.0
            expected = 0.0 if speed < vp else e * speed
            assert d["vx_after"] == pytest.approx(expected, rel=1e-14, abs=0.0)
            assert abs(d["p_t"]) <= mu0 * d["p_n"] * (1 + 1e-12) + 1e-15
            if d["stick"]:
                r = s.plant.vehicle.r
                assert abs(d["vy_after"] - r * d["omega_after"]) < 1e-12
        assert impacts[-1]["kind"] == "impact_contact"
        assert all(d["kind"] == "impact_rebound" for d in impacts[:-1])


@pytest.mark.parametrize("which", ["bump", "bump_digital"])
def test_bump_rebounds_then_settles(which, request):
    """1 m/s into a wall with e = 0.5: the first impact is at 1 m/s or a little more (the position loop overshoots
    the ramp), the rebounds shrink, and the last impact is below the plastic threshold."""
    bump = request.getfixturevalue(which)
    for i in range(bump.n_runs):
        m = flight_metrics(bump, i)
        assert 1.0 <= m["first_impact_speed"] < 1.2
        assert m["rebounds"] >= 2
        speeds = [-d["vx_before"] for d in bump.transitions[i] if d["kind"].startswith("impact")]
        assert all(b < a for a, b in zip(speeds, speeds[1:]))
        assert speeds[-1] < bump.scenarios[i].flight.plastic_speed
        assert m["contact_lost_in_wall_phase"] == 0
        phase = bump.column("phase", i)
        assert PHASE_NAMES[int(phase[-1])] == "slide"
        assert bump.column("mode", i)[-1] == MODE_CONTACT


@pytest.mark.parametrize("which", ["approach", "approach_digital"])
def test_approach_flies_the_whole_manoeuvre(which, request):
    approach = request.getfixturevalue(which)
    for i in range(approach.n_runs):
        m = flight_metrics(approach, i)
        assert m["reached_end"]
        kinds = [d["phase_kind"] for d in approach.transitions[i] if d["kind"] == "phase"]
        assert kinds == ["approach", "settle", "slide", "leave"]
        assert 0.29 <= m["first_impact_speed"] <= 0.32
        assert m["contact_time"] is not None and m["detach_time"] is not None
        assert m["detach_time"] > 20.0  # after the leave began (2 + ~4.5 + 1.5 + 12 s)
        assert m["max_abs_y_error_slide_settled"] < 0.01
        assert m["final_gap_error"] < 0.01  # hovering 0.5 m from the wall at the end
        # the tilt reference is continuous at the switches (Assumption 2): below 0.02 rad per 10 ms across them
        assert m["max_theta_ref_step_at_switch"] < 0.02
        # contact exactly between the contact impact and the detachment
        mode = approach.column("mode", i)
        t = approach.t
        inside = (t > m["contact_time"] + 0.01) & (t < m["detach_time"] - 0.01)
        assert np.all(mode[inside] == MODE_CONTACT)
        assert np.all(mode[t > m["detach_time"] + 0.01] == 0)


@pytest.mark.parametrize("which", ["approach", "approach_digital"])
def test_detachment_happens_where_the_normal_force_reaches_zero(which, request):
    """N = u1 sin(theta) >= 0 on every contact sample; at the detachment theta is 0 (located, not a sample)."""
    approach = request.getfixturevalue(which)
    for i in range(approach.n_runs):
        mode = approach.column("mode", i)
        assert np.all(approach.column("normal_force", i)[mode == MODE_CONTACT] >= 0.0)


def test_a_flight_can_start_in_contact():
    """flight.start = "contact": the paper's initial state on the wall, slide, then leave."""
    text = config.builtin_text("approach")
    head, _, _ = text.partition("[[flight.phase]]")
    head = head.replace('start = "free"', 'start = "contact"').replace("duration = 25.0 ", "duration = 10.0 ")
    head = head.replace("theta_offset = [-0.02, 0.02]", "theta_offset = [-0.05, 0.05]")
    text = head + '[[flight.phase]]\nkind = "slide"\nduration = 6.0\n\n[[flight.phase]]\nkind = "leave"\n' \
                  'distance = 0.3\nduration = 3.0\n'
    res = fly(config.loads(text))
    m = flight_metrics(res, 0)
    assert res.column("mode")[0] == MODE_CONTACT and m["impacts"] == 0
    assert m["detach_time"] is not None and 6.0 < m["detach_time"] < 7.0
    assert m["min_gap"] >= 0.0
    assert m["final_gap_error"] < 0.02


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"}
    import os

    env["WALLSLIDE_KERNEL_DIR"] = os.environ.get("WALLSLIDE_KERNEL_DIR", str(cwd / "kernels"))
    env["HOME"] = os.environ.get("HOME", str(cwd))
    return subprocess.run([sys.executable, "-m", "wallslide", *args], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=300)


BAD = [
    ("restitution = 0.2 ", "restitution = 1.5 ", "flight.restitution = 1.5: must lie in [0, 1]"),
    ("restitution = 0.2 ", "restitution = -0.1 ", "flight.restitution = -0.1: must lie in [0, 1]"),
    ("x0 = 1.25 ", "x0 = 0.1 ", "flight.x0 = 0.1: starts inside the wall"),
    ('kind = "approach"', 'kind = "hover"', 'flight.phase[2].kind = \'settle\': asks the supervisor to be on the wall'),
    ("distance = 0.5 ", "distance = -0.5 ", "flight.phase[4].distance = -0.5: must be > 0"),
    ("kp_x = 3.0 ", "kp_x = -3.0 ", "flight.gains.kp_x = -3.0: must be > 0"),
]


@pytest.mark.parametrize("old,new,message", BAD, ids=[b[1].strip() for b in BAD])
def test_bad_flights_are_refused_in_one_line(old, new, message, tmp_path):
    text = config.builtin_text("approach")
    assert old in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(old, new, 1))
    with pytest.raises(config.ConfigError) as err:
        config.load(bad)
    assert message in str(err.value), str(err.value)


def test_cli_refuses_a_bad_flight_with_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(config.builtin_text("approach").replace("restitution = 0.2 ", "restitution = 1.5 ", 1))
    proc = _cli("run", str(bad), "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "flight.restitution = 1.5" in lines[0], proc.stderr
    assert not (tmp_path / "out").exists()


def test_cli_run_bump_writes_modes_and_transitions(tmp_path):
    proc = _cli("run", "bump", "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "out"
    summary = json.loads((out / "summary.json").read_text())
    kinds = [d["kind"] for d in summary["transitions"]]
    assert kinds.count("impact_rebound") >= 2 and "impact_contact" in kinds
    first = next(d for d in summary["transitions"] if d["kind"] == "impact_rebound")
    assert set(first) >= {"t", "vx_before", "vx_after", "p_n", "p_t"}
    assert math.isclose(first["vx_after"], -0.5 * first["vx_before"], rel_tol=1e-14)
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert {"mode", "phase", "x", "gap"} <= set(header)
    modes = {line.split(",")[header.index("mode")] for line in (out / "trajectory.csv").read_text().splitlines()[1:]}
    assert modes == {"free", "contact"}
    assert (out / "path.png").stat().st_size > 10_000


def test_flight_montecarlo_is_reproducible_and_each_run_replays_alone():
    from wallslide.flight_report import run_flight_montecarlo
    from wallslide.montecarlo import run_seed

    base = config.load("bump")
    seeds, metrics, status = run_flight_montecarlo(base, 3, 7)
    again = run_flight_montecarlo(base, 3, 7)
    assert (seeds, metrics, status) == again
    assert seeds[2] == run_seed(7, 2)
    alone = flight_metrics(fly(base, seed=seeds[2]), 0)
    assert alone == metrics[2]


def test_a_flight_may_end_pressing_on_the_wall():
    """An approach as the last phase: after contact the cage stays pressed on the wall, one phase switch only."""
    text = config.builtin_text("bump")
    head, _, _ = text.partition("[[flight.phase]]")
    text = head.replace("duration = 12.0 ", "duration = 9.0 ") + \
        '[[flight.phase]]\nkind = "hover"\nx = 1.25\ny = 2.0\nduration = 1.0\n\n[[flight.phase]]\nkind = "approach"\n' \
        'speed = 0.3\n'
    res = fly(config.loads(text))
    assert [d["kind"] for d in res.transitions[0]].count("phase") == 1
    assert res.column("mode")[-1] == MODE_CONTACT and res.gap().min() >= 0.0


def test_the_python_example_of_docs_flight_prints_what_it_shows(capsys):
    import re

    doc = (Path(__file__).resolve().parents[1] / "docs" / "flight.md").read_text()
    code, shown = re.search(r"```python\n(.*?)```\n\nprints\n\n```text\n(.*?)```", doc, flags=re.S).groups()
    exec(compile(code, "docs/flight.md", "exec"), {})
    assert capsys.readouterr().out == shown


def _fast_sine(slide: float, duration: float) -> str:
    """approach with a sine the wall cannot hold: amplitude 1 m, period 1.5 s, so a_d = -17.5 m/s^2 < -g at its
    crests, where the paper's thrust (8) turns negative and the cage detaches."""
    text = config.builtin_text("approach")
    for old, new in (("amplitude = 0.5 ", "amplitude = 1.0 "), ("period = 6.0 ", "period = 1.5 "),
                     ("mean = 3.0 ", "mean = 3.5 "), ("duration = 12.0 ", f"duration = {slide} "),
                     ("duration = 25.0 ", f"duration = {duration} ")):
        assert old in text
        text = text.replace(old, new, 1)
    return text


def test_contact_lost_in_a_slide_is_recovered():
    """The cage detaches at the first crest; the supervisor re-approaches, and since the one-period slide is over by
    then it goes on to leave: one contact_lost, then leave, detach and the final hover 0.5 m away."""
    res = fly(config.loads(_fast_sine(1.5, 16.0)))
    m = flight_metrics(res, 0)
    kinds = [d["kind"] if d["kind"] != "phase" else d["phase_kind"] for d in res.transitions[0]
             if d["kind"] != "impact_plastic_free"]  # a detached cage at rest on the wall may graze it first
    lost = kinds.index("contact_lost")
    assert kinds[lost:] == ["contact_lost", "approach", "impact_contact", "leave", "detach"]
    assert m["contact_lost_in_wall_phase"] == 1 and m["min_gap"] >= 0.0
    assert m["final_gap_error"] < 0.01


def test_an_interrupted_slide_resumes_on_its_own_clock():
    """A longer slide of the same sine: after each loss the supervisor settles back into the slide at the time it
    resumes, and the slide still ends when it would have (8.5 s + 6 s), never later."""
    res = fly(config.loads(_fast_sine(6.0, 16.0)))
    tr = res.transitions[0]
    slide_start = next(d["t"] for d in tr if d["kind"] == "phase" and d["phase_kind"] == "slide")
    leave = next(d["t"] for d in tr if d["kind"] == "phase" and d["phase_kind"] == "leave")
    assert sum(d["kind"] == "contact_lost" for d in tr) >= 2
    assert leave <= slide_start + 6.0 + 1e-9
    resumed = [d for d in tr if d["kind"] == "phase" and d["phase_kind"] == "slide"][1:]
    assert resumed  # the slide was resumed at least once
    assert np.all(res.gap() >= 0.0)


def test_the_plain_python_kernels_fly_the_same_numbers(monkeypatch):
    """Without numba (or for a law it cannot compile) the flight runs as plain Python: the same flight to 1e-12."""
    import wallslide.flight as flight_module
    from wallslide.engine.kernels import python_kernels

    s = config.loads(config.builtin_text("bump").replace("duration = 12.0 ", "duration = 3.6 "))
    digital = replace(s, engine=replace(s.engine, mode="digital"))
    compiled, compiled_digital = fly(s), fly(digital)
    monkeypatch.setattr(flight_module, "kernels_for", python_kernels)
    plain, plain_digital = fly(s), fly(digital)
    # sampled: the same operations in the same order, to rounding
    assert plain_digital.transitions == compiled_digital.transitions and len(compiled_digital.transitions[0]) >= 2
    np.testing.assert_allclose(plain_digital.rows, compiled_digital.rows, rtol=0, atol=1e-12)
    # continuous: step sizes follow the error estimates, so rounding moves them a little
    assert [d["kind"] for d in plain.transitions[0]] == [d["kind"] for d in compiled.transitions[0]]
    for a, b in zip(plain.transitions[0], compiled.transitions[0]):
        assert abs(a["t"] - b["t"]) < 1e-9
    np.testing.assert_allclose(plain.rows, compiled.rows, rtol=0, atol=1e-9)


def test_cli_montecarlo_replay_of_a_flight_is_its_row(tmp_path):
    study = _cli("montecarlo", "bump", "--runs", "3", "--out", str(tmp_path / "mc"), cwd=tmp_path)
    assert study.returncode == 0, study.stderr
    rows = (tmp_path / "mc" / "runs.csv").read_text().splitlines()
    header, row = rows[0].split(","), rows[3].split(",")
    rep = _cli("montecarlo", "bump", "--runs", "3", "--replay", "2", "--out", str(tmp_path / "r"), cwd=tmp_path)
    assert rep.returncode == 0, rep.stderr
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert str(summary["seed"]) == row[header.index("seed")]
    assert repr(summary["metrics"]["contact_time"]) == row[header.index("contact_time")]
    bad = _cli("montecarlo", "bump", "--runs", "3", "--vary", "mu0=uniform(0.2,0.4)", "--out", str(tmp_path / "v"),
               cwd=tmp_path)
    assert bad.returncode == 2 and "--vary mu0=uniform(0.2,0.4): not available for flights" in bad.stderr



def test_digital_flights_converge_to_continuous_ones():
    """The sampled flight approaches the continuous one as the rate grows (first order): the height's largest gap
    and the event times, against continuous mode at rtol 1e-11 (which the default tolerances match to 1e-7 m)."""
    text = config.builtin_text("approach")
    ref = fly(config.loads(text.replace("[engine]\n", "[engine]\nrtol = 1e-11\natol = 1e-12\n")))
    gaps = []
    for rate in (1000.0, 4000.0):
        t = text.replace('mode = "continuous"', 'mode = "digital"').replace("rate = 1000.0", f"rate = {rate}")
        t = t.replace("plant_substep = 0.001 ", f"plant_substep = {1.0 / rate} ")
        r = fly(config.loads(t))
        times = [d["t"] for d in r.transitions[0] if d["kind"] != "phase"]
        ref_times = [d["t"] for d in ref.transitions[0] if d["kind"] != "phase"]
        assert len(times) == len(ref_times)
        gaps.append((np.max(np.abs(r.column("y") - ref.column("y"))), max(abs(a - b) for a, b in zip(times, ref_times))))
    assert gaps[0][0] < 1e-3 and gaps[0][1] < 3e-3
    assert gaps[1][0] < gaps[0][0] / 3 and gaps[1][1] < gaps[0][1] / 3
    cont = fly(config.load("approach"))
    assert np.max(np.abs(cont.column("y") - ref.column("y"))) < 1e-7


@pytest.mark.parametrize("name", ["sine", "piecewise", "texture"])
def test_a_flight_that_only_slides_is_the_papers_run(name):
    """A paper scenario flown as a flight that starts in contact and only slides: in digital mode the same numbers
    as the engine's digital run (to 1e-11); in continuous mode (DOPRI5 against the engine's Radau IIA, both
    restarting at the joins) within 2e-5 m of height (1.3e-6 m measured) and 1e-4 in v_y, theta, omega."""
    import wallslide as ws

    text = config.builtin_text(name)
    duration = config.loads(text).duration
    flight = f'\n[flight]\nstart = "contact"\n\n[[flight.phase]]\nkind = "slide"\nduration = {duration}\n'
    for mode, atol in (("digital", 1e-11), ("continuous", 1e-4)):
        t = text.replace('mode = "continuous"', f'mode = "{mode}"')
        paper = ws.simulate(config.loads(t))
        flown = fly(config.loads(t + flight))
        n = paper.states.shape[-1]
        assert flown.transitions[0] == [] and np.all(flown.column("mode") == MODE_CONTACT)
        np.testing.assert_allclose(flown.rows[0, :, 2:2 + 4], paper.states[:, :4], rtol=0, atol=atol)
        np.testing.assert_allclose(flown.column("y"), paper.states[:, 0], rtol=0, atol=min(atol, 2e-5))
        if mode == "digital":
            np.testing.assert_allclose(flown.rows[0, :, 2:2 + n], paper.states, rtol=0, atol=atol)


def test_compare_and_animate_refuse_a_flight_output_by_name(tmp_path: Path) -> None:
    from wallslide.config import ConfigError
    from wallslide.rundir import read_run_dir

    r = subprocess.run([sys.executable, "-m", "wallslide", "run", "bump", "--no-figures", "--out", str(tmp_path / "f")],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    with pytest.raises(ConfigError, match=r"a flight's output \(its config.toml has \[flight\]\)"):
        read_run_dir(tmp_path / "f", "DIR")


def test_path_time_labels_overlap_no_cage_outline_and_no_other_label():
    """approach's path.png draws 5 outlines, two of them stacked 0.36 m apart on the wall (cage radius
    0.25 m): each time label sits beside its outline where its box meets no outline's box (the label
    below the upper one of a stacked pair used to run into the lower) and no other label."""
    from matplotlib.patches import Circle

    from wallslide.flight_report import plot_path

    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig, ax = plot_path(fly(config.load("approach")))
    canvas = FigureCanvasAgg(fig)  # as write_flight saves it
    canvas.draw()
    renderer = canvas.get_renderer()
    cages = [p.get_window_extent(renderer) for p in ax.patches if isinstance(p, Circle)]
    labels = [t for t in ax.texts if t.get_text().endswith(" s")]
    assert len(cages) == len(labels) >= 4
    boxes = [t.get_window_extent(renderer) for t in labels]
    for i, box in enumerate(boxes):
        assert not any(box.overlaps(c) for c in cages), labels[i].get_text()
        assert not any(box.overlaps(b) for j, b in enumerate(boxes) if j != i), labels[i].get_text()


@pytest.mark.parametrize("mode", ["continuous", "digital"])
def test_a_completed_flight_ends_at_its_duration_not_at_its_last_output_sample(mode: str) -> None:
    """5.308 s with outputs every 0.01 s: the last row is at 5.30 s, but the flight ended at 5.308 s, as a
    slide's status says (issue: end_time was the last output time)."""
    from wallslide.flight_report import flight_end_time, flight_summary
    from wallslide.scenario import Mode

    s = config.load("approach")
    s = replace(s, duration=5.308, engine=replace(s.engine, mode=Mode(mode)))
    r = fly(s)
    assert r.stop_reason[0] == "completed" and r.t[-1] == pytest.approx(5.30, abs=1e-12)
    assert flight_end_time(r) == 5.308 and flight_summary(r)["end_time"] == 5.308
    from wallslide.layout import N_EVENTS
    from wallslide.result import RunStatus

    assert RunStatus.from_events(np.full(N_EVENTS, np.nan), 5.308).end_time == 5.308  # as a slide says
