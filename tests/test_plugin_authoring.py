"""Plug-in authoring (issue 18 item 4): the subset of docs/controllers.md, numba's rejections named by file
and line and kept across processes, the compile notice, `wallslide show --plugin`, `wallslide check`."""

from __future__ import annotations

import json
import logging
import os
import re
import subprocess
import sys
import textwrap
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import wallslide as ws
from wallslide import config
from wallslide.cli import main
from wallslide.engine import notices
from wallslide.engine.kernels import Parts, compile_error, kernel_dir

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "docs" / "controllers.md"
SECTION = "## Writing a plug-in numba compiles"

numba = pytest.importorskip("numba")


def section_blocks() -> list[tuple[str, str]]:
    """(kind, body) of the python blocks of the guide's section: kind "wrong" or "right" (their first comment)."""
    text = GUIDE.read_text(encoding="utf-8")
    start = text.index(SECTION)
    end = text.index("\n## ", start + len(SECTION))
    out = []
    for m in re.finditer(r"^```python\n(.*?)^```", text[start:end], flags=re.M | re.S):
        body = m.group(1)
        kind = body.split(":", 1)[0].lstrip("# ").strip()
        out.append((kind, body))
    return out


#: per wrong block (in the guide's order, after the method one): a fragment of the statement numba points
#: at, and a fragment of its reason as the guide quotes it
WRONG = [("u1 = clip(", "Untyped global name 'clip'"),
         ("LIMITS.u1_max", "Untyped global name 'LIMITS'"),
         ("statistics.fmean", "Unknown attribute 'fmean'"),
         ("for k in range(2):", "Cannot unify Tuple() and UniTuple(float64 x 1)"),
         ('raise ValueError(f"', "format spec in f-strings not supported yet"),
         ("except ZeroDivisionError:", "Exception matching is limited to <class 'Exception'>")]

#: what the guide's examples read from gains (its text says so)
GAINS = "kp = 5.0\nkv = 2.0\nk_theta = 30.0\nk_omega = 20.0\nu1_max = 30.0\n"
WRAPPER = '''

from dataclasses import dataclass as _dataclass


@_dataclass(frozen=True)
class _Gains:
    kp: float = 5.0
    kv: float = 2.0
    k_theta: float = 30.0
    k_omega: float = 20.0
    u1_max: float = 30.0


@_dataclass(frozen=True)
class Plugin(ws.Controller):
    Gains = _Gains
    estimates = ("a_hat", "b_hat")
    law = staticmethod(law)
'''


def _import(path: Path):  # type: ignore[no-untyped-def]
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"authoring_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def compile_law(path: Path):  # type: ignore[no-untyped-def]
    """The law of ``path`` compiled by numba with the argument types the engine gives it (a record of gains,
    named tuples of floats, a tuple of two estimates), and called: its Command."""
    from wallslide._jit import as_jitable
    from wallslide.controllers.base import ModelView
    from wallslide.engine.inputs import records

    cls = _import(path).Plugin
    law = as_jitable(cls.law)
    gains = records([cls().parameters()], True)

    @numba.njit
    def probe(g, est):  # type: ignore[no-untyped-def]
        return law(0.0, (1.0, 0.0, 0.3, 0.0), est, ws.Reference(1.0, 0.0, 0.0, 0.3),
                   ModelView(1.0, 0.02, 0.25, 9.81, 0.3, 0.5), g[0])

    return probe(gains, (0.1, 0.2))


def test_the_guide_has_a_wrong_and_a_right_version_of_each_rule() -> None:
    kinds = [k for k, _ in section_blocks()]
    assert kinds == ["wrong", "right"] * 7, kinds


@pytest.mark.parametrize("index", range(len(WRONG)))
def test_numba_rejects_each_wrong_version_and_the_notice_names_its_file_and_line(tmp_path: Path,
                                                                                index: int) -> None:
    blocks = section_blocks()[2:]  # after the method rule (not numba's: below)
    body = blocks[2 * index][1]
    statement, reason = WRONG[index]
    path = tmp_path / f"wrong_{index}.py"
    path.write_text(body + WRAPPER, encoding="utf-8")
    line = 1 + next(i for i, text in enumerate(body.splitlines()) if statement in text)
    with pytest.raises(compile_error()) as caught:
        compile_law(path)
    rej = notices.rejection(caught.value, {str(path.resolve()): f"controller {path}:Plugin"})
    first = rej.first_line("the parts").splitlines()[0]
    assert first.startswith(f"{path.resolve()}:{line}: numba cannot compile the controller {path}:Plugin: "), first
    assert reason in rej.reason, rej.reason
    assert statement.strip() in rej.source
    # the right version of the same rule compiles, and gives the Command plain Python gives
    right = tmp_path / f"right_{index}.py"
    right.write_text(blocks[2 * index + 1][1] + WRAPPER, encoding="utf-8")
    cmd = compile_law(right)
    from wallslide.controllers.base import ModelView

    cls = _import(right).Plugin
    plain = cls.law(0.0, (1.0, 0.0, 0.3, 0.0), (0.1, 0.2), ws.Reference(1.0, 0.0, 0.0, 0.3),
                    ModelView(1.0, 0.02, 0.25, 9.81, 0.3, 0.5), cls().parameter_record())
    assert np.isfinite(cmd.u1) and cmd.u1 > 0
    np.testing.assert_allclose([cmd.u1, cmd.u2, cmd.divisor, *cmd.estimate_rates],
                               [plain.u1, plain.u2, plain.divisor, *plain.estimate_rates], rtol=1e-15, atol=0)


def test_a_law_that_is_a_method_fails_the_check_before_any_run(tmp_path: Path) -> None:
    wrong, right = section_blocks()[0][1], section_blocks()[1][1]
    (tmp_path / "method.py").write_text(wrong, encoding="utf-8")
    with pytest.raises(ws.PluginError, match="missing 1 required positional argument: 'gains'"):
        config.load("sine", controller=f"{tmp_path / 'method.py'}:Wrong")
    (tmp_path / "static.py").write_text(right, encoding="utf-8")
    s = config.load("sine", controller=f"{tmp_path / 'static.py'}:Right")
    assert s.controller.command(0.0, [3.0, 0.0, 0.3, 0.0], (), ws.Reference(3.0, 0.0, 0.0, 0.3)).u1 == 9.81


# --- the engine's notice, kept across processes ---------------------------------------------------------
def _run_cli(*args: object, env: dict[str, str] | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    full = dict(os.environ, PYTHONWARNINGS="ignore", **(env or {}))
    return subprocess.run([sys.executable, "-m", "wallslide", *map(str, args)], capture_output=True, text=True,
                          env=full, cwd=cwd, timeout=900)


def test_a_rejected_plugin_names_file_line_and_reason_and_the_next_process_does_not_compile_it(
        tmp_path: Path) -> None:
    body = section_blocks()[2][1]  # the helper not marked jitable
    path = tmp_path / "clipped.py"
    path.write_text(body + WRAPPER.replace('estimates = ("a_hat", "b_hat")', "estimates = ()"), encoding="utf-8")
    line = 1 + next(i for i, text in enumerate(body.splitlines()) if "u1 = clip(" in text)
    s = replace(config.load("sine", controller=f"{path}:Plugin"), duration=0.3)
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = ws.simulate(s)
    first_seconds = time.perf_counter() - start
    found = [str(w.message) for w in caught if issubclass(w.category, ws.PythonFallbackWarning)]
    assert len(found) == 1
    first = found[0].splitlines()[0]
    assert first.startswith(f"{path.resolve()}:{line}: numba cannot compile the controller {path.resolve()}:Plugin: "
                            "Untyped global name 'clip'"), first
    assert "u1 = clip(" in first and "runs as plain Python" in first and len(found[0].splitlines()) == 1
    assert r.t[-1] == pytest.approx(0.3, abs=1e-12)
    kept = list(kernel_dir().glob("*.rejected.json"))
    assert any(json.loads(k.read_text())["file"] == str(path.resolve()) for k in kept)
    # a new process: the same notice, remembered, no compile (much faster than the failed compile)
    scenario = tmp_path / "clipped.toml"
    scenario.write_text(config.dumps(s))
    start = time.perf_counter()
    proc = _run_cli("run", scenario, "--out", tmp_path / "o", "--no-figures", env={"WALLSLIDE_COMPILE_NOTICE": "1"})
    second_seconds = time.perf_counter() - start
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"wallslide: notice: {path.resolve()}:{line}: "), lines
    assert "remembered from an earlier process" in lines[0] and "compiling kernels" not in proc.stderr
    assert second_seconds < first_seconds, (first_seconds, second_seconds)
    # numba's full text behind the flag: the first line as before, then numba's nested report
    proc = _run_cli("run", scenario, "--out", tmp_path / "v", "--no-figures", env={"WALLSLIDE_NUMBA_VERBOSE": "1"})
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 0 and lines[0].startswith(f"wallslide: notice: {path.resolve()}:{line}: ")
    assert len(lines) > 20 and any("No implementation of function" in x for x in lines[1:])
    # `wallslide check` answers from the same record: rejected, exit 1, the file and line on its numba line
    proc = _run_cli("check", f"{path}:Plugin")
    assert proc.returncode == 1, proc.stderr
    numba_line = next(x for x in proc.stdout.splitlines() if x.startswith("numba "))
    assert f"REJECTED: {path.resolve()}:{line}: " in numba_line and "Untyped global name 'clip'" in numba_line
    # (the guide's example has no tilt loop, u2 = 0: the smoke run leaves Assumption 1's range too)
    assert proc.stdout.splitlines()[-1] == "result       FAILED (numba rejects it; the run stopped: tilt_out_of_range)"


def test_an_edit_of_the_plugin_gives_a_new_attempt(tmp_path: Path) -> None:
    """The record is keyed by the plug-in file's digest: the fixed file is compiled, not remembered."""
    from wallslide.engine.kernels import _kept_name

    path = tmp_path / "p.py"
    path.write_text(section_blocks()[2][1] + WRAPPER.replace('estimates = ("a_hat", "b_hat")', "estimates = ()"))
    before = _kept_name(Parts.of(config.load("sine", controller=f"{path}:Plugin")))
    path2 = tmp_path / "q.py"
    path2.write_text(section_blocks()[3][1] + WRAPPER.replace('estimates = ("a_hat", "b_hat")', "estimates = ()"))
    path.write_text(path2.read_text())
    code = subprocess.run([sys.executable, "-c", "import sys; from wallslide import config; "
                           "from wallslide.engine.kernels import Parts, _kept_name; "
                           f"print(_kept_name(Parts.of(config.load('sine', controller={str(path) + ':Plugin'!r}))))"],
                          capture_output=True, text=True, env=dict(os.environ), timeout=300)
    assert code.returncode == 0, code.stderr
    after = code.stdout.strip()
    assert before and after and before != after


def test_rejection_reads_numbas_bytecode_error_and_falls_back_to_the_first_line() -> None:
    err = RuntimeError("format spec in f-strings not supported yet. Raised from /x/y/pd.py (12)")
    rej = notices.rejection(err, {"/x/y/pd.py": "controller /x/y/pd.py:PD"})
    assert (rej.file, rej.line, rej.part) == ("/x/y/pd.py", 12, "controller /x/y/pd.py:PD")
    assert rej.reason.startswith("format spec in f-strings not supported yet")
    rej = notices.rejection(RuntimeError("something else\nentirely"), {})
    assert (rej.file, rej.line, rej.reason) == (None, None, "entirely")
    assert rej.first_line("controller a, wall b").startswith("numba cannot compile controller a, wall b: entirely;")


# --- "compiling kernels for ..." ---------------------------------------------------------------------------
KERNEL = '''
from wallslide._jit import compile_kernel


@compile_kernel(cache=True)
def run_continuous(n):
    s = 0.0
    for k in range(n):
        s += k
    return s
'''

WATCH = '''
import importlib.util, logging, sys
from pathlib import Path
from types import SimpleNamespace
from wallslide.engine import notices
logging.basicConfig(level=logging.INFO, format="%(name)s|%(message)s", stream=sys.stdout)
path = Path(sys.argv[1])
spec = importlib.util.spec_from_file_location("wallslide_kernels_test_watch", path)
mod = importlib.util.module_from_spec(spec); sys.modules[spec.name] = mod; spec.loader.exec_module(mod)
parts = type("Parts", (), {"describe": staticmethod(lambda: "controller test, wall test")})()
notices.watch(SimpleNamespace(run_continuous=mod.run_continuous, parts=parts), path.parent)
print(mod.run_continuous(10))
print(mod.run_continuous(20))
'''


def test_a_compile_is_announced_once_before_it_and_a_cache_load_is_not(tmp_path: Path) -> None:
    (tmp_path / "k.py").write_text(KERNEL)
    (tmp_path / "watch.py").write_text(WATCH)
    first = subprocess.run([sys.executable, str(tmp_path / "watch.py"), str(tmp_path / "k.py")], capture_output=True,
                           text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    expected = notices.MEASURED_SECONDS["run_continuous"]
    assert first.stdout.splitlines() == [
        f"wallslide.engine.kernels|compiling kernels for controller test, wall test (first time, about {expected:.0f} s)",
        "45.0", "190.0"]
    measured = json.loads((tmp_path / "compile-seconds.json").read_text())["run_continuous"]
    assert 0 < measured < 120
    second = subprocess.run([sys.executable, str(tmp_path / "watch.py"), str(tmp_path / "k.py")], capture_output=True,
                            text=True, timeout=300)
    assert second.returncode == 0 and second.stdout.splitlines() == ["45.0", "190.0"], second.stdout  # from the cache
    assert notices.expected_seconds(tmp_path, "run_continuous") == measured


def test_the_command_line_shows_the_compile_notice_on_a_terminal_only(monkeypatch: pytest.MonkeyPatch,
                                                                      capsys: pytest.CaptureFixture[str]) -> None:
    from wallslide import cli

    logger = logging.getLogger("wallslide.engine.kernels")
    for setting, tty, shown in (("", False, False), ("", True, True), ("1", False, True), ("0", True, False)):
        monkeypatch.setenv("WALLSLIDE_COMPILE_NOTICE", setting)
        monkeypatch.setattr(cli, "_isatty", lambda stream, tty=tty: tty)
        with cli._compile_notices():
            logger.info(notices.announcement("controller x", 12.3))
        err = capsys.readouterr().err
        assert err == ("wallslide: compiling kernels for controller x (first time, about 12 s)\n" if shown else ""), \
            (setting, tty, err)


# --- the template, through `wallslide check` and `wallslide run` ------------------------------------------
def test_the_controller_template_checks_and_runs_as_it_is(tmp_path: Path) -> None:
    show = _run_cli("show", "--plugin", "controller")
    assert show.returncode == 0 and show.stderr == ""
    text = show.stdout
    assert "estimator_form" not in text and "mu1_hat" not in text and "class PDGains" in text
    (tmp_path / "my_controller.py").write_text(text)
    env = {"WALLSLIDE_COMPILE_NOTICE": "1"}
    check = _run_cli("check", "my_controller.py:PDController", env=env, cwd=tmp_path)
    assert check.returncode == 0, check.stdout + check.stderr
    out = check.stdout.splitlines()
    assert out[0] == f"plug-in      {tmp_path.resolve() / 'my_controller.py'}:PDController"
    assert "estimates    none" in out and "gains        kp = 5, kv = 2, k_theta = 30, k_omega = 20" in out
    assert any(x.startswith("numba        compiles") for x in out) and out[-1] == "result       OK"
    smoke = next(x for x in out if x.startswith("smoke run"))
    assert float(smoke.split()[-2]) < 0.1  # |y - y_d| after 1 s of Simulation 1, m
    announced = [x for x in check.stderr.splitlines() if "compiling kernels for" in x]
    assert len(announced) == 1 and "my_controller.py:PDController" in announced[0], check.stderr
    assert re.search(r"\(first time, about \d+ s\)$", announced[0])
    run = _run_cli("run", "sine", "--controller", "my_controller.py:PDController", "--out", "o", "--no-figures",
                   cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["status"] == "completed"
    # eqs. (5)-(6)'s form with the true model (mu0 = 0.3 believed and true): within 1 cm after the 3 s transient
    assert summary["metrics"]["max_abs_y_error_settled"] < 0.01
    again = _run_cli("run", "sine", "--controller", "my_controller.py:PDController", "--out", "o2", "--no-figures",
                     env=env, cwd=tmp_path)
    assert again.returncode == 0 and "compiling kernels" not in again.stderr, again.stderr  # numba's cache


def test_show_and_check_refuse_bad_input_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cases = [(("show",), "show needs a scenario NAME"),
             (("show", "sine", "--plugin", "controller"), "not both"),
             (("check", "nosuch.py:X"), "no such file"),
             (("check", f"{ROOT / 'examples/controllers/friction_blind_pd.py'}:Nope"), "has no 'Nope'"),
             (("check", "json:JSONDecoder"), "is not a controller, friction law or actuator"),
             (("check", "foo"), "not a plug-in spec")]
    for args, message in cases:
        with pytest.raises(SystemExit) as stop:
            main(list(args))
        err = capsys.readouterr().err
        assert stop.value.code == 2 and err.count("\n") == 1 and message in err, (args, err)


def test_check_identifies_each_kind_and_builds_its_smoke_scenario() -> None:
    from wallslide.plugin_check import _scenario_text, identify

    from wallslide.friction import LuGre

    for spec, kind, cls in (("known", "controller", ws.KnownFrictionController), ("lugre", "friction law", LuGre),
                            ("rotors", "actuator", ws.Rotors)):
        k, found, canonical, _ = identify(spec)
        assert (k.name, found, canonical) == (kind, cls, spec)
        s = config.loads(_scenario_text(k, canonical))
        assert s.duration == 1.0 and Parts.of(s).specs()[{"controller": 0, "friction law": 1, "actuator": 3}[kind]] \
            == spec
        assert Parts.of(s).specs()[2] == "magic_formula"  # the controller's model: eq. (2)


def test_check_without_numba_says_nothing_was_compiled(tmp_path: Path) -> None:
    (tmp_path / "my_controller.py").write_text(_run_cli("show", "--plugin", "controller").stdout)
    proc = _run_cli("check", "my_controller.py:PDController", env={"NUMBA_DISABLE_JIT": "1"}, cwd=tmp_path)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    out = proc.stdout.splitlines()
    assert any(x.startswith("numba        not in use (python") for x in out), out
    smoke = next(x for x in out if x.startswith("smoke run"))
    assert smoke.startswith("smoke run    completed 1 s") and float(smoke.split()[-2]) < 0.1
    assert out[-1] == "result       FAILED (not compiled)"


SURPRISES = {  # what the guide says compiles although one might expect otherwise
    "getattr": 'k = getattr(gains, "kp")',
    "index": 'k = gains["kp"]',
    "dict": 'k = {"kp": gains.kp, "kv": gains.kv}["kp"]',
    "array": "k = gains.kp + 0.0 * np.array(state)[0]",
}


@pytest.mark.parametrize("name", sorted(SURPRISES))
def test_what_the_guide_says_compiles_does(tmp_path: Path, name: str) -> None:
    path = tmp_path / f"{name}.py"
    path.write_text(textwrap.dedent(f'''
        import numpy as np
        import wallslide as ws


        @ws.jitable
        def law(t, state, estimates, ref, model, gains):
            {SURPRISES[name]}
            if state[2] > 1.0:
                raise ValueError("tilt above 1 rad")
            return ws.Command(u1=model.m * model.g, u2=k, divisor=1.0, estimate_rates=())
        ''') + WRAPPER)
    cmd = compile_law(path)
    assert (cmd.u1, cmd.u2) == (9.81, 5.0)  # m g, and kp read from the record (5.0)
    assert "dict literal with constant string keys" in GUIDE.read_text() and 'getattr(gains, "kp")' in GUIDE.read_text()


def test_check_reports_a_plugin_that_breaks_its_protocol_with_exit_1(tmp_path: Path,
                                                                     capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "shape.py").write_text(textwrap.dedent('''
        from dataclasses import dataclass
        import wallslide as ws
        def law(t, state, estimates, ref, model, gains):
            return ws.Command(1.0, 0.0, 1.0, (0.0, 0.0))
        @dataclass(frozen=True)
        class Thing(ws.Controller):
            law = staticmethod(law)
        '''))
    code = main(["check", f"{tmp_path / 'shape.py'}:Thing"])
    out = capsys.readouterr().out.splitlines()
    assert code == 1 and out[0] == f"plug-in      {tmp_path.resolve() / 'shape.py'}:Thing"
    assert out[-1].startswith("protocol     FAILED: ") and "estimate_rates has 2 entries; the controller has 0" in out[-1]
