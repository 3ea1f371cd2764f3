"""The MuJoCo cross-check of a flight (issue 16 item 3): the free flight on the same RK4 as the
engine's, the impacts against MuJoCo's soft contact (its damping from the restitution), the
supervisor and the phase's controller driven by MuJoCo's state, differences per phase."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from wallslide import config
from wallslide.cli import main
from wallslide.crosscheck import (ALL_PHASES, FLIGHT_CONTACT_GAP, crosscheck, model_xml, options_for,
                                  restitution_dampratio)

mujoco = pytest.importorskip("mujoco", reason="mujoco is not installed: pip install -e '.[mujoco]'")


@pytest.mark.parametrize("e", [0.05, 0.2, 0.5, 0.8, 0.95])
def test_the_damping_ratio_of_a_restitution_rebounds_a_linear_spring_damper_at_e(e: float) -> None:
    """x'' + 2 zeta w x' + w^2 x = 0 from x = 0, x' = -v: it leaves (x = 0 again) after half a damped
    period pi / (w sqrt(1 - zeta^2)) at v exp(-zeta pi / sqrt(1 - zeta^2)) = e v (closed form), and
    numerically by RK4 on the same oscillator to 1e-6."""
    zeta = restitution_dampratio(e)
    assert 0 < zeta < 1
    assert math.exp(-zeta * math.pi / math.sqrt(1 - zeta * zeta)) == pytest.approx(e, rel=1e-12)
    w, h = 100.0, 1e-5
    x, v = 0.0, -1.0

    def f(x: float, v: float) -> tuple[float, float]:
        return v, -2 * zeta * w * v - w * w * x
    t = 0.0
    while True:
        k1 = f(x, v)
        k2 = f(x + h / 2 * k1[0], v + h / 2 * k1[1])
        k3 = f(x + h / 2 * k2[0], v + h / 2 * k2[1])
        k4 = f(x + h * k3[0], v + h * k3[1])
        xn = x + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        vn = v + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        t += h
        if xn >= 0.0 and t > h:
            break
        x, v = xn, vn
    assert vn == pytest.approx(e, abs=2e-3)  # within the step's resolution of the crossing
    assert restitution_dampratio(0.0) == 1.0 and restitution_dampratio(1.0) == 1e-3


@pytest.fixture(scope="module")
def bump(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("cc") / "bump"
    assert main(["crosscheck", "bump", "--out", str(out)]) == 0
    return out


def test_a_flights_crosscheck_writes_its_files_with_differences_per_phase(bump: Path) -> None:
    assert sorted(p.name for p in bump.iterdir()) == ["config.toml", "crosscheck.png", "differences.csv", "model.xml",
                                                    "summary.json", "trajectories.csv"]
    summary = json.loads((bump / "summary.json").read_text())
    rows = summary["differences"]
    names = ["x", "vx", "y", "vy", "theta", "omega", "mu1_hat", "mu2_hat"]
    phases = list(dict.fromkeys(r["phase"] for r in rows))
    assert phases == [ALL_PHASES, "hover", "approach", "settle", "slide"]  # the phases bump flies, in order
    assert [r["quantity"] for r in rows] == names * len(phases)
    table = {(r["phase"], r["quantity"]): r["max_abs_difference"] for r in rows}
    # before the first impact both sides integrate the same free flight by RK4 at 1 ms, with the same
    # commands: the same numbers to rounding
    for name in names:
        assert table[("hover", name)] < 1e-12, name
    # the whole run's row is the largest of its phases'
    for name in names:
        assert table[(ALL_PHASES, name)] == max(table[(p, name)] for p in phases[1:])
    # on the wall, sliding down at 0.1 m/s (after the supervisors' switches, 79 ms apart): within 2 cm
    assert table[("slide", "y")] < 0.02 and table[("slide", "x")] < 1e-4
    with open(bump / "differences.csv") as fh:
        csv_rows = list(csv.DictReader(fh))
    assert [(r["phase"], r["quantity"], float(r["max_abs_difference"])) for r in csv_rows] == [
        (r["phase"], r["quantity"], r["max_abs_difference"]) for r in rows]


def test_the_impacts_meet_at_the_same_time_and_speed_and_mujoco_rebounds_near_e(bump: Path) -> None:
    summary = json.loads((bump / "summary.json").read_text())
    e = config.load("bump").flight.restitution
    engine, mj = summary["impacts"]["engine"], summary["impacts"]["mujoco"]
    assert len(engine) == 4 and len(mj) >= 2
    # the first arrival: the same flight until then, seen on the 1-ms samples (the engine locates it inside)
    assert abs(mj[0]["t"] - engine[0]["t"]) <= 1e-3 + 1e-12
    assert abs(mj[0]["vx_before"]) == pytest.approx(abs(engine[0]["vx_before"]), rel=1e-3)
    assert engine[0]["vx_after"] == pytest.approx(-e * engine[0]["vx_before"], rel=1e-12)  # Newton's law
    # MuJoCo's soft contact with the damping ratio of e rebounds near e (its impedance stiffens it: 0.557)
    assert e <= -mj[0]["vx_after"] / mj[0]["vx_before"] <= e + 0.1
    assert 0.0 < summary["mujoco_max_penetration_m"] < 5e-3
    # both supervisors fly the same phases; MuJoCo's settles later by as much as its contact chatters longer
    kinds = [[d["phase_kind"] for d in summary["phase_switches"][side]] for side in ("engine", "mujoco")]
    assert kinds[0] == kinds[1] == ["approach", "settle", "slide"]
    lag = summary["phase_switches"]["mujoco"][1]["t"] - summary["phase_switches"]["engine"][1]["t"]
    assert 0.0 <= lag < 0.2
    assert summary["mujoco"]["solref"] == [0.02, restitution_dampratio(e)]
    assert summary["mujoco"]["contact_gap_m"] == FLIGHT_CONTACT_GAP


def test_the_flights_model_puts_the_wall_at_x_wall_and_the_cage_on_three_joints() -> None:
    s = config.load("approach")
    text = config.builtin_text("approach").replace("x_wall = 0.0 ", "x_wall = 0.5 ", 1).replace(
        "x0 = 1.25 ", "x0 = 1.75 ", 1).replace("x = 1.25 ", "x = 1.75 ", 1)
    moved = config.loads(text)
    assert moved.flight.x_wall == 0.5
    for scen, wall in ((s, 0.0), (moved, 0.5)):
        m = mujoco.MjModel.from_xml_string(model_xml(scen, "model", options_for()))
        assert [m.joint(i).name for i in range(m.njnt)] == ["x", "y", "theta"]
        assert [int(m.jnt_type[i]) for i in range(3)] == [int(mujoco.mjtJoint.mjJNT_SLIDE)] * 2 + [
            int(mujoco.mjtJoint.mjJNT_HINGE)]
        assert m.geom("wall").pos[0] == wall and m.body("cage").pos[0] == wall + scen.plant.vehicle.r
    # and a flight whose wall is elsewhere flies the same relative to it: the same gaps, to rounding
    a, b = crosscheck(s), crosscheck(moved)
    np.testing.assert_allclose(a.mujoco.gap, b.mujoco.gap, atol=1e-9)
    np.testing.assert_allclose(a.mujoco.x + 0.5, b.mujoco.x, atol=1e-9)
