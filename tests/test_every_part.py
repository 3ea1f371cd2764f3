"""Every registered part runs from the command line and every written run reproduces itself.

`wallslide run` WRITES a run for every registered friction law, controller and actuator, in both
engine modes where the part allows it (issue 15, item 1): each state of each part is a column of
trajectory.csv with its unit in summary.json, and the wall's friction in the file is the wall's law.
Then `wallslide run OUT/config.toml` gives byte-identical trajectory.csv and summary.json, for these
runs and for every built-in scenario in both modes (item 2). numba compiles each combination of
parts once, so the cases below spread the parts over few combinations (each law, controller and
actuator appears in each mode it allows) and the runs are short.
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

import wallslide as ws
from wallslide import config
from wallslide.actuators import BUILTIN_ACTUATORS
from wallslide.controllers import BUILTIN_CONTROLLERS
from wallslide.friction import BUILTIN_LAWS, Stribeck, resolve_law
from wallslide.result import channels_of

from .helpers import run_cli as cli

#: (wall law, controller, actuator, mode): every built-in law, controller and actuator in each mode
CASES = [
    ("magic_formula", "adaptive", "ideal", "continuous"),
    ("smoothed_coulomb", "known", "rotors", "continuous"),
    ("coulomb_viscous", "adaptive", "lagged_rotors", "continuous"),
    ("stribeck", "known", "ideal", "continuous"),
    ("lugre", "adaptive", "ideal", "continuous"),
    ("magic_formula", "known", "lagged_rotors", "digital"),
    ("smoothed_coulomb", "adaptive", "rotors", "digital"),
    ("coulomb_viscous", "known", "ideal", "digital"),
    ("stribeck", "adaptive", "lagged_rotors", "digital"),
]
DURATION = 0.5  # s: the property is the writing and the reproduction, not the flight


def test_the_cases_cover_every_registered_part_in_every_mode_it_allows() -> None:
    for mode in ("continuous", "digital"):
        cases = [c for c in CASES if c[3] == mode]
        laws = {name for name in BUILTIN_LAWS if mode == "continuous" or not resolve_law(name).cls.stiff}
        assert {c[0] for c in cases} == laws
        assert {c[1] for c in cases} == set(BUILTIN_CONTROLLERS)
        assert {c[2] for c in cases} == set(BUILTIN_ACTUATORS)


def template_edit(law: str, controller: str, actuator: str) -> str:
    """`wallslide show sine` with one line changed per part (the law, the controller type) and an
    [actuator] table: what a user does with the template."""
    text = config.builtin_text("sine")
    text = text.replace('law = "magic_formula"', f'law = "{law}"', 1)
    text = text.replace('type = "adaptive"', f'type = "{controller}"', 1)
    text = re.sub(r"^duration = 20.0", f"duration = {DURATION}", text, count=1, flags=re.M)
    if actuator != "ideal":
        text += f'\n[actuator]\ntype = "{actuator}"\n'
    return text


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path) as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def assert_reproduces(out: Path, tmp: Path) -> None:
    """`wallslide run OUT/config.toml` writes the same trajectory.csv and summary.json, byte for byte,
    and a config.toml equal to OUT's but for the header that names its path."""
    again = tmp / (out.name + "-again")
    code, _, err = cli("run", out / "config.toml", "--out", again, "--no-figures")
    assert code == 0, err
    for name in ("trajectory.csv", "summary.json"):
        assert (again / name).read_bytes() == (out / name).read_bytes(), name

    def body(p: Path) -> list[str]:
        return [line for line in p.read_text().splitlines() if not line.startswith("#")]
    assert body(again / "config.toml") == body(out / "config.toml")


@pytest.mark.parametrize(("law", "controller", "actuator", "mode"), CASES)
def test_every_part_writes_a_run_that_reproduces(tmp_path: Path, law: str, controller: str, actuator: str,
                                                 mode: str) -> None:
    src = tmp_path / "s.toml"
    src.write_text(template_edit(law, controller, actuator))
    out = tmp_path / "out"
    figures = () if law == "lugre" else ("--no-figures",)  # the figures of a run with a friction state too
    code, _, err = cli("run", src, "--mode", mode, "--out", out, *figures)
    assert code == 0, err
    # the one-line edits warn about the keys they leave behind, and say nothing else is wrong
    warned = [line for line in err.splitlines() if line.startswith("wallslide: warning: ")]
    expected = (0 if law == "magic_formula" else 3) + (3 if controller == "known" else 0)
    assert len([w for w in warned if "ignored; remove it" in w]) == expected, warned
    s = config.load(out / "config.toml")
    assert type(s.plant.law).name == law and s.controller.model.law == ws.MagicFormula()
    assert s.engine.mode.value == mode  # the override is recorded
    header, data = read_csv(out / "trajectory.csv")
    assert header == list(channels_of(s.layout, s.sensors.enabled))
    summary = json.loads((out / "summary.json").read_text())
    units = summary["trajectory_csv_units"]
    assert list(units) == header and all(isinstance(u, str) and u for u in units.values())
    for name in type(s.plant.law).states:  # every state of every part: its column and its unit
        assert name in header and units[name] == dict(zip(type(s.plant.law).states, type(s.plant.law).state_units))[name]
    assert list(summary["initial_state"]) == list(s.layout.names)
    np.testing.assert_allclose(data[0, 1:1 + s.layout.size - len(s.layout.actuator)],
                               [summary["initial_state"][n] for n in s.layout.names if n not in s.layout.actuator],
                               rtol=1e-11, atol=1e-15)
    col = {name: data[:, i] for i, name in enumerate(header)}
    assert data.shape[0] >= 2 and np.all(np.isfinite(data[:, 1:5]))
    mu0 = 0.3
    if law == "lugre":  # the bristles stay within the band |z| <= g(v)/sigma0 <= 1/sigma0 from z(0) = 0
        assert units["z"] == "m" and np.max(np.abs(col["z"])) <= 1.0 / s.plant.law.sigma0 * (1 + 1e-9)
        assert np.max(np.abs(col["z"])) > 1e-7  # and they did deflect
        assert (out / "states.png").stat().st_size > 10_000
    else:  # the friction in the file is the wall's law at the file's v_rel (12 significant digits)
        np.testing.assert_allclose(col["mu"], mu0 * s.plant.law(col["v_rel"]), rtol=1e-9, atol=1e-11)
    assert_reproduces(out, tmp_path)


def test_a_stiff_law_in_digital_mode_is_refused_in_one_line(tmp_path: Path) -> None:
    src = tmp_path / "s.toml"
    src.write_text(template_edit("lugre", "adaptive", "ideal"))
    code, _, err = cli("run", src, "--mode", "digital", "--out", tmp_path / "o")
    errors = [line for line in err.splitlines() if line.startswith("wallslide: error: ")]
    assert code == 2 and len(errors) == 1 and "friction.law = 'lugre': is stiff" in errors[0]
    assert not (tmp_path / "o").exists()


def shortened(name: str) -> str:
    """A built-in scenario with a short run (flights long enough to reach the wall)."""
    duration = 4.0 if name in config.FLIGHT_BUILTIN else 1.0
    return re.sub(r"^duration = [0-9.]+", f"duration = {duration}", config.builtin_text(name), count=1, flags=re.M)


@pytest.mark.parametrize("mode", ["continuous", "digital"])
@pytest.mark.parametrize("name", config.ALL_BUILTIN)
def test_every_builtin_scenario_reproduces_from_its_config_toml(tmp_path: Path, name: str, mode: str) -> None:
    src = tmp_path / f"{name}.toml"
    src.write_text(shortened(name))
    out = tmp_path / "out"
    code, _, err = cli("run", src, "--mode", mode, "--seed", 7, "--out", out, "--no-figures")
    assert code == 0, err
    s = config.load(out / "config.toml")
    assert (s.engine.mode.value, s.initial.seed) == (mode, 7)  # what the command line said is recorded
    assert (s.flight is not None) == (name in config.FLIGHT_BUILTIN)
    assert_reproduces(out, tmp_path)


def test_a_stribeck_models_r_is_not_the_cage_radius() -> None:
    """The model's wall has its own table: Stribeck's r (0.667) and the cage radius r (0.25) are apart."""
    text = config.builtin_text("sine").replace('law = "magic_formula"', 'law = "stribeck"', 1)
    text += '\n[controller.model.friction]\nlaw = "stribeck"\nr = 0.5\n'
    s = config.loads(text)
    assert s.controller.model.law == Stribeck(r=0.5) and s.controller.model.vehicle.r == 0.25
    again = config.loads(config.dumps(s))
    assert again == s and again.controller.model.vehicle.r == 0.25
    with pytest.raises(config.ConfigError, match=r"controller.model.mu0 = 0.05: .* write controller.model.friction.mu0"):
        config.loads(config.builtin_text("sine") + "\n[controller.model]\nmu0 = 0.05\n")


def test_the_template_lists_every_law_and_its_keys() -> None:
    text = config.builtin_text("sine")
    for name in BUILTIN_LAWS:
        line = next(line for line in text.splitlines() if line.startswith(f"#   {name}:"))
        for key in resolve_law(name).cls.parameter_names():
            assert re.search(rf"(: | ){key}\b", line), (name, key, line)
