"""Property: whatever a scenario file says, `wallslide run` either refuses it (exit 2, one line, nothing
written) or finishes a run with a status, whose invariants hold when it says `completed`. Never a
traceback, never a silent violation."""

from __future__ import annotations

import copy
import csv
import json
import math
import os
import tomllib
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import wallslide as ws
from wallslide import config
from wallslide.actuators import BUILTIN_ACTUATORS
from wallslide.controllers import BUILTIN_CONTROLLERS
from wallslide.friction import BUILTIN_LAWS
from wallslide.cli import main
from wallslide.result import Status

from .test_every_part import CASES, template_edit

HOSTILE_NUMBERS = [0, -1, 1, 0.0, -0.0, -1.0, 1e-300, -1e-300, 1e300, -1e300, 1e308, 2**63, -(2**63), 2**64, 3.5,
                   0.3, 0.49, 0.5, 0.78, 0.8, 1e-9, 1e9, math.inf, -math.inf, math.nan, 1e-4, 7]
HOSTILE_OTHER = ["", "x", "digital", "paper", "smoothed_coulomb", "lugre", "stribeck", "known", "rotors", True, False,
                 [], [1.0], [1.0, 2.0, 3.0], [[0.1]], {"a": 1}, ["a", "b"]]
#: every generated value is flat or one table deep (a fresh copy each draw: a value drawn twice is never
#: the same object, so a mutation cannot nest a table into itself), so generating a file cannot recurse
hostile = st.one_of(st.sampled_from(HOSTILE_NUMBERS), st.sampled_from(HOSTILE_OTHER).map(copy.deepcopy),
                    st.floats(allow_nan=True, allow_infinity=True), st.integers(-(2**70), 2**70))
MAX_DEPTH = 4  #: the deepest key a mutation reaches: controller.model.friction.KEY, flight.phase.N.KEY
DURATION = 0.3  # s: short, the property is about the handling, not the flight

#: the documents the generator mutates: every registered law (LuGre included), controller and actuator
#: in each mode it allows (the parts of test_every_part's cases, so their kernels are shared), and the
#: flights in both modes
BASES = [("slide", *case) for case in CASES] + [("flight", name, mode) for name in config.FLIGHT_BUILTIN
                                                for mode in ("continuous", "digital")]


def base_doc(base: tuple[str, ...] = ("slide", "magic_formula", "adaptive", "ideal", "continuous")) -> dict[str, Any]:
    if base[0] == "slide":
        _, law, controller, actuator, mode = base
        with warnings.catch_warnings():  # the one-line edits' leftover keys, dropped as a run drops them
            warnings.simplefilter("ignore", config.ConfigWarning)
            doc = config.drop_foreign_keys(tomllib.loads(template_edit(law, controller, actuator)))
    else:
        _, name, mode = base
        doc = tomllib.loads(config.builtin_text(name))
    doc["scenario"]["duration"] = DURATION
    doc["engine"]["mode"] = mode
    return copy.deepcopy(doc)


def keys_of(node: Any, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """Every key path of a document, down to MAX_DEPTH (entries of arrays of tables by their index)."""
    out = []
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        path = (*prefix, str(key))
        deeper = isinstance(value, dict) or (isinstance(value, list) and value and isinstance(value[0], dict))
        if deeper and len(path) < MAX_DEPTH:
            out += keys_of(value, path)
        if prefix or not deeper:  # a whole section is not replaced, its keys are
            out.append(path)
    return out


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def _is_tables(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _table_lines(name: str, table: dict[str, Any], array: bool, depth: int) -> list[str]:
    assert depth <= MAX_DEPTH + 1, name  # bounded: the generator never nests deeper
    lines = [f"[[{name}]]" if array else f"[{name}]"]
    lines += [f"{k} = {toml_value(v)}" for k, v in table.items() if not isinstance(v, dict) and not _is_tables(v)]
    for k, v in table.items():
        if isinstance(v, dict):
            lines += _table_lines(f"{name}.{k}", v, False, depth + 1)
        elif _is_tables(v):
            for item in v:
                lines += _table_lines(f"{name}.{k}", item, True, depth + 1)
    return lines


def toml_text(doc: dict[str, Any]) -> str:
    lines = [f"{k} = {toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]  # before any table
    for section, table in doc.items():
        if isinstance(table, dict):
            lines += _table_lines(section, table, False, 1)
    return "\n".join(lines) + "\n"


def mutate(doc: dict[str, Any], path: tuple[str, ...], value: Any, delete: bool) -> None:
    node: Any = doc
    for p in path[:-1]:
        node = node[int(p)] if isinstance(node, list) else node[p]
    key: Any = int(path[-1]) if isinstance(node, list) else path[-1]
    if delete:
        del node[key]
    else:
        node[key] = value


@st.composite
def scenario_files(draw: st.DrawFn) -> str:
    doc = base_doc(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(1, 3))):
        paths = keys_of(doc)
        if draw(st.booleans()) or not paths:  # a key of the schema, or a new one
            path = draw(st.sampled_from(paths)) if paths else ("scenario", "duration")
        else:
            path = (draw(st.sampled_from(list(doc) + ["vehicle", "engine", "bogus"])), draw(st.sampled_from(
                ["m", "rate", "mode", "law", "v_s", "sigma0", "type", "rtol", "max_steps", "mu3_hat", "B", "n",
                 "x", "x0", "blend", "tau_m"])))
            doc.setdefault(path[0], {})
            if not isinstance(doc[path[0]], dict):
                doc[path[0]] = {}
        try:
            mutate(doc, path, draw(hostile), delete=draw(st.integers(0, 9)) == 0)
        except (KeyError, IndexError, TypeError, ValueError):
            pass
    return toml_text(doc)


def run_cli(*args: object) -> tuple[int, list[str]]:
    """``main`` in this process: its exit status and its non-empty stderr lines."""
    import io
    from contextlib import redirect_stderr, redirect_stdout

    err, std = io.StringIO(), io.StringIO()
    with redirect_stderr(err), redirect_stdout(std):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:
            code = int(exc.code or 0)
    return code, [line for line in err.getvalue().splitlines() if line.strip()]


def assert_refused_in_one_line(code: int, lines: list[str], *, out: Path | None = None) -> str:
    errors = [line for line in lines if line.startswith("wallslide: error: ")]
    assert code == 2, (code, lines)
    assert len(errors) == 1 and len([x for x in lines if not x.startswith("wallslide: warning: ")]) == 1, lines
    assert out is None or not out.exists()
    return errors[0]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                 HealthCheck.too_slow])
@given(text=scenario_files())
def test_any_scenario_file_is_refused_in_one_line_or_runs_with_a_status(tmp_path_factory: pytest.TempPathFactory,
                                                                      text: str) -> None:
    work = tmp_path_factory.mktemp("hostile")
    path = work / "s.toml"
    path.write_text(text)
    out = work / "out"
    code, lines = run_cli("run", path, "--out", out, "--no-figures")
    assert code in (0, 2), (code, lines)
    if code == 2:
        assert_refused_in_one_line(code, lines, out=out)
        return
    assert not [line for line in lines if line.startswith("wallslide: error: ")], lines
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] in {s.value for s in Status}
    with open(out / "trajectory.csv") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert len(rows) >= 2 and all(len(row) == len(header) for row in rows)
    s = config.load(out / "config.toml")
    textual = ("mode", "phase") if s.flight is not None else ()  # a flight's columns of names
    data = np.array([[float(x) if name not in textual else np.nan for name, x in zip(header, row)]
                     for row in rows[1:]])
    states = data[:, [header.index(n) for n in ("y", "vy", "theta", "omega")]]
    assert np.all(np.isfinite(states)), "a written run has finite states"
    if summary["status"] == "completed" and s.flight is None:  # then every invariant the engine checks holds
        if s.controller.projection is not None and s.layout.n_estimates:
            est = data[:, [header.index(n) for n in type(s.controller).estimates]]
            assert np.max(np.abs(est)) <= s.controller.projection.bound + 1e-9
        theta = data[:, header.index("theta")]
        assert np.all((theta >= 0.0) & (theta <= math.pi / 4))  # else the status says tilt_out_of_range
        assert np.all(data[:, header.index("normal_force")] > 0.0)
    # and the run's config.toml reproduces it, byte for byte
    again = work / "again"
    code, lines = run_cli("run", out / "config.toml", "--out", again, "--no-figures")
    assert code == 0, lines
    for name in ("trajectory.csv", "summary.json"):
        assert (again / name).read_bytes() == (out / name).read_bytes(), name


def test_the_generator_covers_refusals_and_runs() -> None:
    """The strategy is not vacuous: every base loads unmutated, with the part it stands for; a bad value
    is refused; together the bases hold every registered law, controller and actuator and the flights,
    in both modes."""
    seen = set()
    for base in BASES:
        s = config.loads(toml_text(base_doc(base)))
        assert s.duration == DURATION and s.engine.mode.value == base[-1]
        if base[0] == "slide":
            assert type(s.plant.law).name == base[1]
            seen |= {("law", base[1]), ("controller", base[2]), ("actuator", base[3])}
        else:
            assert s.flight is not None
            seen.add(("flight", base[2]))
    assert {x for k, x in seen if k == "law"} == set(BUILTIN_LAWS)
    assert {x for k, x in seen if k == "controller"} == set(BUILTIN_CONTROLLERS)
    assert {x for k, x in seen if k == "actuator"} == set(BUILTIN_ACTUATORS)
    assert {x for k, x in seen if k == "flight"} == {"continuous", "digital"}
    doc = base_doc()
    mutate(doc, ("vehicle", "m"), -1.0, False)
    with pytest.raises(config.ConfigError, match="vehicle.m = -1.0"):
        config.loads(toml_text(doc))



# === engine, plug-ins and the Python API (issue 15 "Hostile input", issue 16 "Bad input") =====================
# Each case: one line naming the part (file and line) or a ValueError/TypeError naming the argument, and
# non-finite values under a status naming the part that produced them. (wallslide.engine.stop has its own
# file, tests/test_stop.py.)
import re  # noqa: E402
import textwrap  # noqa: E402
from pathlib import Path  # noqa: E402

import wallslide as ws  # noqa: E402

PLUGIN_HEAD = "from dataclasses import dataclass\nimport sys\nimport numpy as np\nimport wallslide as ws\n\n"


def law_plugin(body: str) -> str:
    """A friction-law plug-in ``Law`` (one parameter v_s) whose shape is ``body`` (of v_rel and law)."""
    return (PLUGIN_HEAD + "@ws.jitable\ndef shape(v_rel, law):\n" + textwrap.indent(body, "    ") + "\n\n\n"
            "@dataclass(frozen=True)\nclass Law(ws.FrictionLaw):\n    name = 'plug-in law'\n    v_s: float = 0.02\n"
            "    shape = staticmethod(shape)\n")


def pd_plugin(u1_extra: str = "0.0") -> str:
    """A friction-blind PD controller plug-in ``PD`` whose thrust gets ``u1_extra`` (of t) added."""
    return PLUGIN_HEAD + textwrap.dedent(f'''
        @dataclass(frozen=True)
        class Gains:
            kp: float = 5.0
            kv: float = 2.0
            k_theta: float = 30.0
            k_omega: float = 20.0

        @ws.jitable
        def law(t, state, estimates, ref, model, gains):
            y, vy, theta, omega = state[0], state[1], state[2], state[3]
            divisor = np.cos(theta)
            u1 = model.m * (model.g - gains.kp * (y - ref.y_d) - gains.kv * (vy - ref.v_d) + ref.a_d) / divisor
            u1 = u1 + {u1_extra}
            u2 = model.J * (-gains.k_omega * omega - gains.k_theta * (theta - ref.theta_d))
            return ws.Command(u1, u2, divisor, ())

        @dataclass(frozen=True)
        class PD(ws.Controller):
            name = "plug-in PD"
            Gains = Gains
            law = staticmethod(law)
        ''')


def sine_with(tmp_path: Path, *, law: str | None = None, controller: str | None = None, duration: float = 3.0,
              mode: str = "continuous") -> Path:
    """The built-in sine, shorter, with a wall law and/or a controller from files written beside it."""
    text = config.builtin_text("sine").replace("duration = 20.0", f"duration = {duration}")
    text = text.replace('mode = "continuous"', f'mode = "{mode}"')
    if law is not None:
        (tmp_path / "law.py").write_text(law)
        text = text.replace('law = "magic_formula"', 'law = "law.py:Law"')
        for key in ("A = 10.0", "C = 1.9", "E = 0.97"):
            text = text.replace(key, "# " + key)
    if controller is not None:
        (tmp_path / "pd.py").write_text(controller)
        text = text.replace('type = "adaptive"', 'type = "pd.py:PD"').replace('estimator_form = "derived"', "")
        text = text.replace('preset = "certified"', "").replace("mu1_hat = 0.0", "").replace("mu2_hat = 0.0", "")
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


def run_cli_captured(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str]:
    try:
        code = main([str(a) for a in args])
    except SystemExit as err:
        code = int(err.code or 0)
    return code, capsys.readouterr().err


@pytest.mark.parametrize("body, expected", [
    ("raise RuntimeError('no\\nluck')", r"raised RuntimeError: no \| luck at .*law\.py:\d+ \(in shape\)"),
    ("if v_rel > 0:\n    return np.tanh(v_rel / law.v_s)\nreturn -np.tanh(-v_rel / law.v_s)",
     r"raised ValueError: The truth value of an array .* elementwise on numpy arrays \(np.where"),
    ("return 'slippery'", r"returned str 'slippery'; it must return floats"),
    ("sys.exit(0)", r"raised SystemExit: 0 at .*law\.py:\d+"),
], ids=["raises", "branches-on-array", "returns-a-string", "sys-exit"])
def test_a_friction_law_plugin_that_fails_is_refused_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                                 body: str, expected: str) -> None:
    src = sine_with(tmp_path, law=law_plugin(body))
    code, err = run_cli_captured(capsys, "run", src, "--out", tmp_path / "o", "--no-figures")
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("wallslide: error: friction.law = ")
    assert "law.py:Law" in lines[0] and re.search(expected, lines[0]), lines[0]
    assert not (tmp_path / "o").exists()


def test_a_plugin_module_that_calls_sys_exit_is_a_plugin_failure(tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    src = sine_with(tmp_path, controller=pd_plugin() + "\nsys.exit(0)\n")
    code, err = run_cli_captured(capsys, "run", src, "--out", tmp_path / "o", "--no-figures")
    assert code == 2 and err.count("\n") == 1, err
    assert "pd.py' failed: SystemExit: 0" in err and not (tmp_path / "o").exists()


def test_a_controller_that_raises_inside_the_kernel_is_named_with_its_file_and_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = pd_plugin().replace("    u1 = u1 + 0.0\n", "    u1 = u1 + 0.0\n    if t > 0.5:\n"
                               "        raise ValueError('plugin law raised inside the kernel')\n")
    src = sine_with(tmp_path, controller=text, duration=1.0)
    line = next(k for k, s in enumerate(text.splitlines(), 1) if "raise ValueError" in s)
    code, err = run_cli_captured(capsys, "run", src, "--out", tmp_path / "o", "--no-figures")
    assert code == 2, err
    lines = [ln for ln in err.strip().splitlines() if "notice" not in ln]
    assert len(lines) == 1 and "controller " in lines[0] and "pd.py:PD" in lines[0], err
    assert re.search(rf"ValueError: plugin law raised inside the kernel at .*pd\.py:{line} \(in law\)", lines[0]), err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("mode", ["continuous", "digital"])
def test_a_controller_whose_thrust_turns_nan_ends_under_its_own_status(tmp_path: Path, mode: str) -> None:
    """u1 = NaN from t = 0.5 s on (before this PD controller's tilt excursion at 0.86 s): status
    controller_nonfinite at t = 0.5 s (not step_size_collapsed, nor diverged)."""
    src = sine_with(tmp_path, controller=pd_plugin("0.0 * np.sqrt(0.5 - t)"), mode=mode)
    r = ws.simulate(config.load(src))
    assert r.status.status is Status.CONTROLLER_NONFINITE, r.status
    if mode == "continuous":
        assert r.status.time == pytest.approx(0.5, abs=1e-6)
    else:  # the first sample past t = 0.5 s
        assert r.status.time == pytest.approx(0.501, abs=1e-9)
    assert r.status.end_time == r.status.time and "controller (controller.type)" in r.status.message
    valid = np.isfinite(r.y)
    assert valid[r.t < 0.49].all() and not valid[r.t > 0.51].any()


@pytest.mark.parametrize("mode", ["continuous", "digital"])
def test_a_wall_law_that_is_nan_between_045_and_05_ms_ends_under_its_own_status(tmp_path: Path, mode: str) -> None:
    """f = tanh(v / v_s) but NaN for 0.45 < |v_rel| < 0.5 m/s (the load-time check's speeds miss the band):
    status plant_law_nonfinite (the model inherits the law), not divisor_nonpositive, when v_rel enters the band."""
    body = "return np.tanh(v_rel / law.v_s) + 0.0 * np.sqrt((np.abs(v_rel) - 0.45) * (np.abs(v_rel) - 0.5))"
    s = config.load(sine_with(tmp_path, law=law_plugin(body), mode=mode))
    r = ws.simulate(s)
    assert r.status.status is Status.PLANT_LAW_NONFINITE, r.status
    assert "friction.law" in r.status.message
    valid = np.isfinite(r.y)
    assert 0.0 < r.status.time < 3.0 and r.status.end_time == r.status.time
    assert 0.0 <= r.status.time - r.t[valid][-1] < s.engine.output_interval + 1e-9  # the samples up to the stop kept
    if mode == "continuous":  # stopped where v_rel first enters the band (here from above: it starts at 1.18 m/s)
        v = np.abs(r.v_rel[valid])
        assert not np.any((v > 0.45 + 1e-6) & (v < 0.5 - 1e-6)) and v[-1] == pytest.approx(0.5, abs=0.02)


def test_fly_runs_checks_its_starts_by_argument() -> None:
    from wallslide.flight import draw_flight_state, fly_runs

    s = config.load("approach")
    z0, w0 = draw_flight_state(s, np.random.default_rng(1))
    with pytest.raises(ValueError, match=r"z0 must have shape \(1, 6\).* got \(2, 6\)"):
        fly_runs([s], np.stack([z0, z0]), w0[None, :])
    with pytest.raises(ValueError, match=r"z0 must have shape \(1, 6\).* got \(1, 3\)"):
        fly_runs([s], z0[None, :3], w0[None, :])
    with pytest.raises(ValueError, match=r"w0 must have shape \(1, 2\)"):
        fly_runs([s], z0[None, :], w0[None, :1])
    with pytest.raises(ValueError, match=r"w0\[0, 0\] = x = -5 m starts inside the wall: the gap x - r - x_wall = "
                                         r"-5.25 m must be >= 0"):
        fly_runs([s], z0[None, :], np.array([[-5.0, 0.0]]))
    with pytest.raises(ValueError, match="z0 must be finite"):
        fly_runs([s], np.full((1, 6), np.nan), w0[None, :])
    with pytest.raises(ValueError, match="at least one scenario"):
        fly_runs([], z0[None, :], w0[None, :])


@pytest.mark.parametrize("key", ["m", "J", "r"])
def test_impact_refuses_a_nonpositive_vehicle_parameter_by_name(key: str) -> None:
    args = {"m": 1.0, "J": 0.02, "r": 0.25, "e": 0.5, "mu0": 0.3, key: 0.0}
    with pytest.raises(ValueError, match=rf"^{key} = 0.0"):
        ws.impact(-1.0, 0.0, 0.0, **args)


def test_simulate_takes_a_scenario_name_or_says_what_to_pass() -> None:
    by_name = ws.simulate("sine")
    assert by_name.scenario == config.load("sine") and by_name.status.ok
    np.testing.assert_array_equal(by_name.states, ws.simulate(config.load("sine")).states)
    with pytest.raises(TypeError, match=r"scenario must be a Scenario, a built-in scenario's name .* got int"):
        ws.simulate(3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="has a \\[flight\\] table"):
        ws.simulate("approach")


# NaN in, NaN out for the numerical building blocks (docs/friction.md), finite in, finite out
def _laws() -> list[Any]:
    from wallslide.friction import BUILTIN_LAWS
    from wallslide.plugins import resolve

    return [resolve(name, "friction law", BUILTIN_LAWS, "none").cls() for name in BUILTIN_LAWS]


@settings(max_examples=60, derandomize=True, deadline=None)
@given(v=st.floats(-100.0, 100.0), k=st.integers(0, 4), t=st.floats(-1e3, 1e3),
       x=st.floats(-1e3, 1e3), s=st.floats(-0.5, 0.5), nan_at=st.integers(0, 3))
def test_building_blocks_give_nan_for_nan_and_finite_for_finite(v: float, k: int, t: float, x: float, s: float,
                                                                nan_at: int) -> None:
    from wallslide.projection import smooth_projection

    law = _laws()[k % len(_laws())]
    assert np.isfinite(law(v)) and np.isnan(law(math.nan))
    assert np.isnan(law(np.array([v, math.nan]))[1])
    sched = ws.Mu0Schedule(values=(0.1, 0.3), switch_times=(20.0,))
    assert sched(t) == (0.1 if t < 20.0 else 0.3) and math.isnan(sched(math.nan))
    assert np.isnan(sched(np.array([t, math.nan]))).tolist() == [False, True]
    args = [x, s, 0.49, 0.01, 0.01, 4]
    assert np.isfinite(smooth_projection(*args))
    args[nan_at] = math.nan
    assert math.isnan(smooth_projection(*args))
# === end of the engine, plug-ins and Python API block ===========================================================


# --- issue 15, item 8 and the [flight] line of "Minor" (h4-docs): the bridges' inputs ------------------------------
# Each bridge takes a Scenario, a built-in name or a file, refuses anything else with a TypeError and a
# flight with one ValueError line naming `flight` (it would otherwise be dropped silently).
@pytest.mark.parametrize("bridge", ["control", "gym"])
def test_the_bridges_take_names_and_refuse_flights_in_one_line(bridge: str, tmp_path: Any) -> None:
    if bridge == "control":
        pytest.importorskip("control", minversion="0.10")
        from wallslide.interop.control import closed_loop_system as build
    else:
        pytest.importorskip("gymnasium", minversion="1.0")
        from wallslide.interop.gym import WallSlideEnv as build
    path = tmp_path / "bump.toml"
    path.write_text(config.builtin_text("bump"))
    build("sine")
    for flight in ("approach", path, config.load("bump")):
        with pytest.raises(ValueError, match=r"^scenario '\w+': flight: the .* models the wall slide only") as err:
            build(flight)
        assert "\n" not in str(err.value)
    for junk in (None, 3, b"sine", ["sine"]):
        with pytest.raises(TypeError, match="scenario must be a built-in scenario name, a .toml path or a"):
            build(junk)
# --- end of issue 15, item 8 --------------------------------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(text=scenario_files())
def test_generating_a_file_is_bounded(text: str) -> None:
    """Many files, cheaply (parsed, not run): generating one never recurses without bound, and a
    mutated document stays within MAX_DEPTH tables."""
    assert len(text) < 100_000
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError:  # e.g. a key given twice: the run refuses it in one line
        return
    assert all(len(p) <= MAX_DEPTH + 1 for p in keys_of(doc))


def test_the_ci_profile_is_derandomized() -> None:
    """In CI (the environment variable CI set) the property tests draw the same examples every run."""
    from hypothesis import settings as current

    assert current.get_profile("ci").derandomize and current.get_profile("ci").database is None
    if os.environ.get("CI") and not os.environ.get("HYPOTHESIS_PROFILE"):
        assert current.default.derandomize


# ==== issue 15, items 1, 2, 7 and the configuration's hostile input (h1-config) ===========================
# One case per finding: each fails on the code before the fix.

def _template(tmp: Path, edit: Any, name: str = "s.toml") -> Path:
    text = edit(config.builtin_text("sine")).replace("duration = 20.0", f"duration = {DURATION}", 1)
    path = tmp / name
    path.write_text(text)
    return path


def test_item1_lugre_from_a_one_line_edit_writes_its_state_and_its_unit(tmp_path: Path) -> None:
    src = _template(tmp_path, lambda t: t.replace('law = "magic_formula"', 'law = "lugre"'))
    code, lines = run_cli("run", src, "--out", tmp_path / "o", "--no-figures")
    assert code == 0, lines
    assert sum("is a parameter of the magic_formula law" in line for line in lines) == 3  # A, C, E
    units = json.loads((tmp_path / "o" / "summary.json").read_text())["trajectory_csv_units"]
    assert units["z"] == "m"
    header = (tmp_path / "o" / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:6] == ["t", "y", "vy", "theta", "omega", "z"]


def test_item1_a_change_of_the_wall_alone_keeps_the_controllers_model() -> None:
    for law in BUILTIN_LAWS:  # coulomb_viscous exceeds 1 at high slip: a wall, never the default model
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", config.ConfigWarning)
            s = config.loads(config.builtin_text("sine").replace('law = "magic_formula"', f'law = "{law}"'))
        assert type(s.plant.law).name == law and s.controller.model.law == ws.MagicFormula()


def test_item2_a_stribeck_run_and_a_digital_flight_record_what_they_ran(tmp_path: Path) -> None:
    src = _template(tmp_path, lambda t: t.replace('law = "magic_formula"', 'law = "stribeck"')
                    + '\n[controller.model.friction]\nlaw = "stribeck"\n')
    code, lines = run_cli("run", src, "--out", tmp_path / "o", "--no-figures")
    assert code == 0, lines
    s = config.load(tmp_path / "o" / "config.toml")
    assert s.controller.model.vehicle.r == 0.25 and s.controller.model.law.r == pytest.approx(0.667)
    flight = tmp_path / "f.toml"
    flight.write_text(config.builtin_text("approach").replace("duration = 25.0", f"duration = {DURATION}", 1))
    code, lines = run_cli("run", flight, "--mode", "digital", "--seed", 3, "--out", tmp_path / "fo", "--no-figures")
    assert code == 0, lines
    s = config.load(tmp_path / "fo" / "config.toml")
    assert s.engine.mode.value == "digital" and s.initial.seed == 3 and s.flight is not None


def test_item7_another_controllers_keys_are_named_and_the_template_says_whose_they_are() -> None:
    text = config.builtin_text("sine")
    with pytest.warns(config.ConfigWarning) as record:
        s = config.loads(text.replace('type = "adaptive"', 'type = "known"'))
    messages = [str(w.message) for w in record]
    assert type(s.controller).__name__ == "KnownFrictionController" and type(s.controller).estimates == ()
    assert messages == [
        'controller.estimator_form = "derived" applies to the adaptive controller only (controller.type = '
        '"known"): ignored; remove it',
        'initial.mu1_hat = 0.0 is an estimate of the adaptive controller; controller.type = "known" has none: '
        "ignored; remove it",
        'initial.mu2_hat = 0.0 is an estimate of the adaptive controller; controller.type = "known" has none: '
        "ignored; remove it"]
    for line in text.splitlines():  # the template marks every key of the adaptive controller alone
        if line.startswith(("estimator_form", "mu1_hat", "mu2_hat")):
            assert "adaptive only" in line, line
    with pytest.warns(config.ConfigWarning, match=r'friction.A = 10.0 is a parameter of the magic_formula law, '
                                                  r'not of friction.law = "smoothed_coulomb" \(its parameters: v_s\)'):
        config.loads(text.replace('law = "magic_formula"', 'law = "smoothed_coulomb"'))
    with pytest.raises(config.ConfigError, match="unknown key 'friction.Q'"):  # no part's key: refused
        config.loads(text.replace("A = 10.0", "Q = 10.0"))


LONG = "a" * 300


@pytest.mark.parametrize(("args", "edit", "message"), [
    (("run", LONG + ".toml"), None, "file name too long"),
    (("certify", "--gains", LONG), None, "--gains = 'aaaa"),
    (("run", "{src}"), lambda t: t.replace('type = "adaptive"', 'type = "' + "b" * 5000 + ':C"'),
     "a controller name must be at most 4096 characters"),
    (("run", "{src}"), lambda t: t.replace('type = "adaptive"', 'type = "' + "c" * 300 + ':C"'),
     "at most 255 bytes"),
    (("run", "{flight}"), lambda t: t.replace("x0 = 1.25", "x0 = nan"), "flight.x0 = nan: must be finite"),
    (("run", "{flight}"), lambda t: t.replace("x0 = 1.25", "x0 = inf"), "flight.x0 = inf: must be finite"),
    (("run", "{src}"), lambda t: t.replace("output_interval = 0.01", "output_interval = 0.01\nmax_steps = "
                                           + str(10**30)), "engine.max_steps = 1" + "0" * 30 + ": must be an integer"),
    (("run", "{src}"), lambda t: t.replace("output_interval = 0.01", "output_interval = 0.01\nmax_steps = "
                                           + str(2**63)), f"engine.max_steps = {2**63}: must be an integer in [1, 1e+09]"),
    (("run", "{src}"), lambda t: t.replace("rate = 1000.0", "rate = 1e308"), "engine.rate = 1e+308: must lie in"),
    (("run", "{src}"), lambda t: t.replace("output_interval = 0.01", "output_interval = 0.01\nmin_step = 1e-320"),
     "engine.min_step = 1e-320: must lie in [1e-15"),
    (("run", "{src}"), lambda t: t.replace("output_interval = 0.01", "output_interval = 0.01\nplant_substep = 1e9"),
     "engine.plant_substep = 1000000000.0: must lie in"),
    (("run", "{src}"), lambda t: t.replace("output_interval = 0.01", "output_interval = 0.01\n"
                                           "newton_max_iterations = 51"), "engine.newton_max_iterations = 51"),
    (("run", "{piecewise}"), lambda t: t.replace("y0 = ", "blend = 1e-308\ny0 = ", 1),
     "trajectory.blend = 1e-308: must be 0 (the paper's joins) or at least 1e-06 s"),
    (("run", "{piecewise}"), None, "trajectory.segment[1].vy = 1e+300"),
    (("run", "sine", "--out", ""), None, "--out = '': must name a file or directory"),
    (("run", "{loop}"), None, "a loop of symbolic links"),
    (("run", "{src}"), lambda t: t.replace('law = "magic_formula"', 'law = "multiline.py:X"'),
     "RuntimeError: first | second | third"),
    (("run", "{src}"), lambda t: t + "\n[controller.model]\nmu0 = 0.05\n",
     "controller.model.mu0 = 0.05: the controller's model of the wall is the table [controller.model.friction]"),
])
def test_hostile_configuration_is_one_line(tmp_path: Path, args: tuple[str, ...], edit: Any, message: str) -> None:
    (tmp_path / "multiline.py").write_text('raise RuntimeError("first\\nsecond\\n   third")\n')
    (tmp_path / "loop1").symlink_to(tmp_path / "loop2")
    (tmp_path / "loop2").symlink_to(tmp_path / "loop1")
    files = {"src": "sine", "flight": "approach", "piecewise": "piecewise"}
    paths = {"loop": str(tmp_path / "loop1")}
    for key, name in files.items():
        text = config.builtin_text(name)
        if key == "piecewise" and "{piecewise}" in args and edit is None:  # the second segment's vy
            head, tail = text.split("[[trajectory.segment]]", 2)[:2], text.split("[[trajectory.segment]]", 2)[2]
            tail = tail.replace("vy = ", "vy = 1e300 #", 1)
            text = "[[trajectory.segment]]".join([*head, tail])
        path = tmp_path / f"{key}.toml"
        path.write_text(edit(text) if edit is not None and "{" + key + "}" in args else text)
        paths[key] = str(path)
    argv = [a.format(**paths) if a.startswith("{") else a for a in args]
    cwd = os.getcwd()
    os.chdir(tmp_path)  # `--out ''` would be the current directory: nothing may appear in it
    try:
        before = sorted(os.listdir(tmp_path))
        code, lines = run_cli(*argv)
        assert sorted(os.listdir(tmp_path)) == before
    finally:
        os.chdir(cwd)
    line = assert_refused_in_one_line(code, lines)
    assert message in line, line
    assert len(line) < 600, line  # a long name is cut in the message


def test_complex_numbers_are_refused_by_name() -> None:
    with pytest.raises(TypeError, match="v_rel must be real numbers, got complex"):
        ws.MagicFormula()(np.array([0.1 + 1j]))
    with pytest.raises(TypeError, match="t must be real numbers"):
        ws.Mu0Schedule(values=(0.3,))(1j)
    s = ws.load_scenario("sine")
    with pytest.raises(TypeError, match="initial_state must be real numbers"):
        ws.simulate(s, initial_state=s.draw_initial_state().astype(complex))


def test_stdout_full_after_compare_still_says_the_outputs_are_written() -> None:
    from wallslide import cli

    class Full:
        def write(self, text: str) -> int:
            raise OSError(28, "No space left on device")

        def flush(self) -> None:
            raise OSError(28, "No space left on device")

    guard = cli._GuardedStdout(Full())
    guard.command = "compare"
    guard.write("x")
    import io
    from contextlib import redirect_stderr

    err = io.StringIO()
    with redirect_stderr(err):
        cli._stdout_failed(guard, 0)
    assert err.getvalue().strip().endswith("; the outputs are written"), err.getvalue()
# ==== end of the h1-config block ==========================================================================


def test_crosscheck_of_a_flight_is_one_line_before_any_work(tmp_path: Path) -> None:
    """Issue 15: `crosscheck approach` gave a raw ValueError from the engine; issue 16 made it a real
    cross-check (tests/test_crosscheck_flight.py): its bad input is still one line before any work."""
    code, err = run_cli("crosscheck", "approach", "--solref", "0.001,1", "--out", tmp_path / "x")
    assert code == 2 and len(err) == 1
    assert err[0] == ("wallslide: error: mujoco.solref = [0.001, 1.0]: the time constant must be at least two time "
                      "steps (0.002 s)")
    assert not (tmp_path / "x").exists()