"""The open core: controllers and friction laws from users' files, run by the engine with its checks."""

from __future__ import annotations

import csv
import json
import math
import textwrap
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import wallslide as ws
from wallslide import config
from wallslide.cli import main
from wallslide.engine.kernels import Parts, kernels_for

from .helpers import shared_files
from .test_cli import wallslide

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PD = EXAMPLES / "pd_sine.toml"
SIGMA = EXAMPLES / "sigma_sine.toml"


def cli(*args: object, capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        code = main([str(a) for a in args])
    except SystemExit as err:
        code = int(err.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def short(path: Path, duration: float = 4.0) -> Path:
    """The example scenario, shorter, written next to a copy of the controllers (outside the package),
    in a folder shared by the tests that ask for the same (:func:`.helpers.shared_files`: the plug-in's
    kernels compiled once, not once per test and mode)."""
    files = {f"controllers/{f.name}": f.read_text() for f in sorted((EXAMPLES / "controllers").glob("*.py"))}
    files[path.name] = path.read_text().replace("duration = 20.0", f"duration = {duration}")
    return shared_files(files) / path.name


# --- the two worked examples -------------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["continuous", "digital"])
def test_sigma_modification_runs_from_a_file_outside_the_package(tmp_path: Path, mode: str,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    src = short(SIGMA)
    code, out, err = cli("run", src, "--mode", mode, "--out", tmp_path / "o", "--no-figures", capsys=capsys)
    assert code == 0, err
    assert "notice" not in err  # compiled: no plain-Python fallback
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert summary["controller"].endswith("controllers/sigma_modification.py:SigmaModificationController")
    with open(tmp_path / "o" / "trajectory.csv") as fh:
        header = next(csv.reader(fh))
    assert header[:7] == ["t", "y", "vy", "theta", "omega", "mu1_hat", "mu2_hat"]
    # the written configuration finds the plug-in again from anywhere, and reproduces the run
    again = tmp_path / "again"
    code, _, err = cli("run", tmp_path / "o" / "config.toml", "--out", again, "--no-figures", capsys=capsys)
    assert code == 0, err
    assert (again / "trajectory.csv").read_bytes() == (tmp_path / "o" / "trajectory.csv").read_bytes()


@pytest.mark.parametrize("mode", ["continuous", "digital"])
def test_pd_controller_in_montecarlo(tmp_path: Path, mode: str, capsys: pytest.CaptureFixture[str]) -> None:
    src = short(PD, duration=2.0)
    code, out, err = cli("montecarlo", src, "--runs", "4", "--mode", mode, "--vary", "gains.kp=uniform(4,6)",
                         "--out", tmp_path / "mc", capsys=capsys)
    assert code == 0, err
    with open(tmp_path / "mc" / "runs.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 and {"gains.kp", "max_abs_y_error_settled", "status"} <= set(rows[0])
    assert not any(k.endswith("_settle_time") for k in rows[0])  # it has no estimates


def test_the_engine_checks_apply_to_a_users_controller() -> None:
    """Friction-blind, the attitude loop is pushed off by the friction torque r mu N (0.2 N m against
    J k_theta = 0.6 N m/rad): theta leaves [0, pi/4] within a second and the run is flagged."""
    r = ws.simulate(ws.load_scenario(PD))
    st = r.status
    assert st.status is ws.Status.TILT_OUT_OF_RANGE
    assert 0.5 < st.time < 1.5
    assert st.end_time < 20.0  # and the loop diverges later: flagged, not plotted as if fine
    assert st.events["diverged"] is not None


def test_what_the_estimators_buy() -> None:
    """The same sine, seed 1: the paper's adaptive law tracks within a centimetre; friction-blind PD loses
    the tilt. The sigma-modification estimates settle next to mu0 with a small leakage bias."""
    adaptive = ws.simulate(ws.load_scenario("sine"))
    sigma = ws.simulate(ws.load_scenario(SIGMA))
    m_a, m_s = ws.run_metrics(adaptive), ws.run_metrics(sigma)
    assert m_a.max_abs_y_error_settled < 0.01 and m_s.max_abs_y_error_settled < 0.01
    bias = m_s.final_error("mu1_hat")
    assert bias is not None and 1e-4 < abs(bias) < 0.02  # leakage: not exactly mu0, but close
    assert abs(m_a.final_error("mu1_hat")) < 1e-3


def test_a_users_law_runs_at_the_built_in_speed_per_evaluation() -> None:
    """The compiled engine calls a plug-in law exactly like a built-in one: the generated kernel module
    names the plug-in's file and is cached by numba beside it."""
    s = ws.load_scenario(SIGMA)
    ks = kernels_for(Parts.of(s))
    assert ks.compiled == ws._jit.HAVE_NUMBA
    if ks.compiled:
        source = Path(ks.run_continuous.py_func.__code__.co_filename).read_text()
        assert "sigma_modification.py:SigmaModificationController" in source


# --- plain Python ---------------------------------------------------------------------------------------
PLAIN = '''
import statistics
from dataclasses import dataclass
import numpy as np
import wallslide as ws


def law(t, state, estimates, ref, model, gains):
    kp = statistics.fmean([gains.kp, gains.kp])  # the statistics module: numba cannot compile this law
    table = {"kp": kp, "kv": gains.kv}
    y, vy, theta, omega = state[0], state[1], state[2], state[3]
    divisor = np.cos(theta) - model.mu0 * model.f * np.sin(theta)
    u1 = model.m * (model.g - table["kp"] * (y - ref.y_d) - table["kv"] * (vy - ref.v_d) + ref.a_d) / divisor
    u2 = model.J * (-20.0 * omega - 30.0 * (theta - ref.theta_d)) - u1 * model.mu0 * model.f * np.sin(theta) * model.r
    return ws.Command(u1, u2, divisor, ())


@dataclass(frozen=True)
class Gains:
    kp: float = 5.0
    kv: float = 2.0


@dataclass(frozen=True)
class PlainKnown(ws.Controller):
    name = "plain-Python known friction"
    Gains = Gains
    law = staticmethod(law)
'''


def test_a_law_numba_cannot_compile_runs_as_plain_python_with_one_notice(tmp_path: Path,
                                                                        capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "plain.py").write_text(PLAIN)
    s = config.load("sine", controller=str(tmp_path / "plain.py") + ":PlainKnown")
    s = replace(s, duration=0.5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = ws.simulate(s)
    notices = [w for w in caught if issubclass(w.category, ws.PythonFallbackWarning)]
    assert len(notices) == 1 and "plain Python" in str(notices[0].message)
    assert r.status.ok
    # the same law as the built-in known-friction controller (eqs. (5)-(6)): the same trajectory
    known = ws.simulate(replace(s, controller=ws.KnownFrictionController(model=s.controller.model)))
    np.testing.assert_allclose(r.states, known.states, rtol=0, atol=1e-9)
    # and from the command line (a new process): one notice line, the run written
    path = tmp_path / "plain.toml"
    path.write_text(config.dumps(s))
    proc = wallslide("run", path, "--out", tmp_path / "o", "--no-figures")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("wallslide: notice: ") and "plain Python" in lines[0]
    assert (tmp_path / "o" / "trajectory.csv").exists()


# --- bad plug-ins: one line, exit 2, nothing written ----------------------------------------------------
BAD_LAWS = {
    "syntax.py": ("def law(:\n", "importing"),
    "raises.py": ("raise RuntimeError('no config here')\n", "importing"),
    "notcontroller.py": ("class Thing:\n    pass\n", "is not a controller"),
    "nolaw.py": ("import wallslide as ws\nclass Thing(ws.Controller):\n    pass\n", "does not define law"),
    "shape.py": (textwrap.dedent('''
        import wallslide as ws
        from dataclasses import dataclass
        def law(t, state, estimates, ref, model, gains):
            return ws.Command(1.0, 0.0, 1.0, (0.0, 0.0))
        @dataclass(frozen=True)
        class Thing(ws.Controller):
            law = staticmethod(law)
        '''), "estimate_rates has 2 entries; the controller has 0 estimates"),
    "tuple.py": (textwrap.dedent('''
        import wallslide as ws
        from dataclasses import dataclass
        def law(t, state, estimates, ref, model, gains):
            return (1.0, 0.0)
        @dataclass(frozen=True)
        class Thing(ws.Controller):
            law = staticmethod(law)
        '''), "law must return Command"),
    "fails.py": (textwrap.dedent('''
        import wallslide as ws
        from dataclasses import dataclass
        def law(t, state, estimates, ref, model, gains):
            return 1.0 / 0
        @dataclass(frozen=True)
        class Thing(ws.Controller):
            law = staticmethod(law)
        '''), "its law failed at the desired initial state: ZeroDivisionError"),
}


@pytest.mark.parametrize("name", sorted(BAD_LAWS))
def test_a_bad_controller_module_is_one_line(tmp_path: Path, name: str, capsys: pytest.CaptureFixture[str]) -> None:
    text, message = BAD_LAWS[name]
    (tmp_path / name).write_text(text)
    code, out, err = cli("run", "sine", "--controller", f"{tmp_path / name}:Thing", "--out", tmp_path / "o",
                         capsys=capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("wallslide: error: ") and message in lines[0], err
    assert not (tmp_path / "o").exists()


def test_a_missing_plugin_names_where_it_looked(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = cli("run", "sine", "--controller", "nosuchmodule:Law", "--out", tmp_path / "o", capsys=capsys)
    assert code == 2 and "no module 'nosuchmodule'" in err
    code, _, err = cli("run", "sine", "--controller", "adaptiv", capsys=capsys)
    assert code == 2 and "unknown controller 'adaptiv'" in err and "adaptive" in err


def test_a_controller_registered_as_an_entry_point_is_found(monkeypatch: pytest.MonkeyPatch) -> None:
    from importlib.metadata import EntryPoint

    import wallslide.plugins as plugins

    ep = EntryPoint("blind", "wallslide.controllers.known_friction:KnownFrictionController", "wallslide.controllers")
    monkeypatch.setattr(plugins, "entry_points", lambda group: [ep] if group == "wallslide.controllers" else [])
    assert config.load("sine", controller="blind").controller.__class__ is ws.KnownFrictionController


# --- friction laws ----------------------------------------------------------------------------------------
def test_smoothed_coulomb_is_the_closed_form() -> None:
    """f = tanh(v / v_s), checked against independent computations: the ratio of exponentials, its inverse
    (v_s atanh f = v), the slope 1/v_s at rest, f(v_s) = (e^2 - 1)/(e^2 + 1), and Coulomb's sign(v) far out.
    Fails for a wrong v_s (a factor, its inverse), a sign error or another smoothing."""
    v_s = 0.02
    law = ws.SmoothedCoulomb(v_s=v_s)
    v = np.linspace(-0.05, 0.05, 201)
    x = v / v_s
    np.testing.assert_allclose(law(v), (np.exp(x) - np.exp(-x)) / (np.exp(x) + np.exp(-x)), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(v_s * np.arctanh(law(v)), v, rtol=1e-9, atol=1e-15)
    h = 1e-7
    assert (law(h) - law(-h)) / (2 * h) == pytest.approx(1.0 / v_s, rel=1e-6)
    assert law(v_s) == pytest.approx((math.e ** 2 - 1.0) / (math.e ** 2 + 1.0), rel=1e-14)
    far = np.array([-5.0, -1.0, 1.0, 5.0])
    np.testing.assert_allclose(law(far), np.sign(far), atol=2 * math.exp(-2 * 1.0 / v_s))


def test_a_scenario_names_its_wall_law_and_its_model_law_apart() -> None:
    text = config.builtin_text("sine").replace('law = "magic_formula"', 'law = "smoothed_coulomb"\nv_s = 0.05')
    text = text.replace("A = 10.0", "# A").replace("C = 1.9", "# C").replace("E = 0.97", "# E")
    s = config.loads(text)
    assert s.plant.law == ws.SmoothedCoulomb(v_s=0.05)
    assert s.controller.model.law == ws.MagicFormula()  # a model that names no law: eq. (2), the paper's
    r = ws.simulate(s)
    assert r.status.ok and ws.run_metrics(r).max_abs_y_error_settled < 0.02
    mu = r.mu[r.t > 3]
    np.testing.assert_allclose(mu, 0.3 * np.tanh(r.v_rel[r.t > 3] / 0.05), rtol=1e-12, atol=1e-15)
    # the model names the wall's law: its parameters missing from the table are the wall's
    s2 = config.loads(text + '\n[controller.model.friction]\nlaw = "smoothed_coulomb"\n')
    assert s2.plant.law == ws.SmoothedCoulomb(v_s=0.05) and s2.controller.model.law == ws.SmoothedCoulomb(v_s=0.05)
    s3 = config.loads(text + '\n[controller.model.friction]\nlaw = "smoothed_coulomb"\nv_s = 0.02\n')
    assert s3.controller.model.law == ws.SmoothedCoulomb(v_s=0.02)


USER_LAW = '''
from dataclasses import dataclass
import numpy as np
import wallslide as ws


@ws.jitable
def shape(v_rel, law):
    return v_rel / np.sqrt(v_rel * v_rel + law.v_c * law.v_c)


@dataclass(frozen=True)
class Algebraic(ws.FrictionLaw):
    name = "algebraic"
    v_c: float = 0.05
    shape = staticmethod(shape)


@ws.jitable
def backwards(v_rel, law):
    return -np.tanh(v_rel / law.v_c)


@dataclass(frozen=True)
class Backwards(ws.FrictionLaw):
    name = "backwards"
    v_c: float = 0.05
    shape = staticmethod(backwards)
'''


def test_a_users_friction_law_from_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "mylaw.py").write_text(USER_LAW)
    text = config.builtin_text("sine").replace('law = "magic_formula"', 'law = "mylaw:Algebraic"\nv_c = 0.1')
    text = text.replace("A = 10.0", "# A").replace("C = 1.9", "# C").replace("E = 0.97", "# E")
    text = text.replace("duration = 20.0", "duration = 3.0")
    path = tmp_path / "s.toml"
    path.write_text(text)
    s = config.load(path)
    assert type(s.plant.law).__name__ == "Algebraic" and s.plant.law.v_c == 0.1
    r = ws.simulate(s)
    assert r.status.ok
    np.testing.assert_allclose(r.mu, 0.3 * r.v_rel / np.sqrt(r.v_rel ** 2 + 0.01), rtol=1e-12)
    # a law that pushes the way the contact slides is refused, naming a speed where it does
    path.write_text(text.replace("mylaw:Algebraic", "mylaw:Backwards").replace("v_c = 0.1", "v_c = 0.05"))
    code, _, err = cli("run", path, "--out", tmp_path / "o", capsys=capsys)
    assert code == 2 and "friction.law" in err and "does not oppose sliding" in err
    assert not (tmp_path / "o").exists()


# --- solver failures get their own statuses ---------------------------------------------------------------
def test_solver_limits_are_settings_and_their_failures_are_named() -> None:
    base = replace(ws.load_scenario("piecewise"), duration=2.0)
    r = ws.simulate(replace(base, engine=replace(base.engine, max_steps=50)))
    assert r.status.status is ws.Status.MAX_STEPS_REACHED and "engine.max_steps" in r.status.message
    assert r.solver_stats()["accepted_steps"] == 50  # then the 51st is refused
    r = ws.simulate(replace(base, engine=replace(base.engine, min_step=5e-3, initial_step=1e-2)))
    assert r.status.status is ws.Status.STEP_SIZE_COLLAPSED and "engine.min_step" in r.status.message
    r = ws.simulate(replace(base, engine=replace(base.engine, fixed_step=0.5)))
    assert r.status.status is ws.Status.NEWTON_FAILED and "fixed_step" in r.status.message
    assert r.status.events["diverged"] is None  # not the physics: the solver


def test_a_diverging_loop_is_diverged_not_a_solver_failure() -> None:
    r = ws.simulate(ws.load_scenario(PD))
    assert r.status.events["diverged"] is not None
    assert all(r.status.events[k] is None for k in ("max_steps_reached", "step_size_collapsed", "newton_failed"))
