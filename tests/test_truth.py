"""Nothing silent: the reproductions of the hostile-input review, each as a test."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import wallslide as ws
from wallslide import config
from wallslide.metrics import reference_discontinuities

from .helpers import run_cli


def with_keys(name: str, section: str, lines: str) -> str:
    """A built-in scenario with keys of one section set (replaced if present)."""
    text = config.builtin_text(name)
    for line in lines.splitlines():
        key = line.split("=")[0].strip()
        text = re.sub(rf"(?m)^{re.escape(key)}\s*=.*$", "", text) if f"[{section}]" in text else text
    if re.search(rf"(?m)^\[{section}\]", text):
        return re.sub(rf"(?m)^(\[{section}\].*)$", lambda m: m.group(1) + "\n" + lines, text, count=1)
    return text + f"\n[{section}]\n{lines}\n"


def refused(tmp_path: Path, text: str, message: str, *extra: str) -> None:
    path = tmp_path / "s.toml"
    path.write_text(text)
    code, out, err = run_cli("run", path, "--out", tmp_path / "o", "--no-figures", *extra)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("wallslide: error: "), err
    assert message in lines[0], lines[0]
    assert not (tmp_path / "o").exists()


# --- 3. loose tolerances: refused, and a broken projection bound is a status ---------------------------------
def test_tolerances_outside_the_validated_range_are_refused(tmp_path: Path) -> None:
    refused(tmp_path, with_keys("sine", "engine", "rtol = 1e-2"), "engine.rtol = 0.01: must lie in [1e-13, 0.0001]")
    refused(tmp_path, with_keys("sine", "engine", "atol = 1e308"), "engine.atol = 1e+308: must lie in [1e-15, 0.0001]")


def test_a_broken_projection_bound_is_reported_not_completed() -> None:
    """At the loosest accepted tolerance mu1_hat reaches 0.50007 > B + varsigma = 0.5 in `sine`: the run says so."""
    s = ws.load_scenario("sine")
    r = ws.simulate(replace(s, engine=replace(s.engine, rtol=1e-4, atol=1e-4)))
    assert np.max(np.abs(r.estimates)) > 0.5
    assert r.status.status is ws.Status.ESTIMATE_OUT_OF_BOUND and 0.0 < r.status.time < 20.0
    assert "tighten engine.rtol/atol" in r.status.message
    assert r.status.end_time == 20.0  # the run itself went on
    assert ws.simulate(s).status.ok  # the default tolerances keep it inside (0.49992)


# --- 5. parameters valid to the schema but not to the arithmetic: refused, naming the parameter -----------
@pytest.mark.parametrize("section,line,message", [
    ("projection", "epsilon = 1e-200", "projection.epsilon = 1e-200: must lie in [1e-12, 1e+06]"),
    ("projection", "varsigma = 1e-300", "projection.varsigma = 1e-300: must lie in [1e-09, 1000]"),
    ("projection", "B = 1e-300", "projection.B = 1e-300: must lie in [1e-06, 1000]"),
    ("projection", "n = 2147483648", "projection.n = 2147483648: must be an integer in [1, 64]"),
    ("gains", "ke1 = 1e-300", "gains.ke1 = 1e-300: must lie in [1e-09, 1e+09]"),
    ("vehicle", "m = 1e-308", "vehicle.m = 1e-308: must lie in [1e-06, 1e+06] kg"),
])
def test_parameters_outside_their_working_range_are_named(tmp_path: Path, section: str, line: str,
                                                         message: str) -> None:
    refused(tmp_path, with_keys("sine", section, line), message)
    refused(tmp_path, with_keys("sine", section, line), message, "--mode", "digital")


# --- 8. overflow values -------------------------------------------------------------------------------------
@pytest.mark.parametrize("name,section,line,message", [
    ("sine", "initial", "y_offset = [-1e308, 1e308]", "initial.y_offset = -1e+308: must lie in [-1e+06, 1e+06]"),
    ("sine", "trajectory", "mean = 1e308", "trajectory.mean = 1e+308: must lie in [-1e+06, 1e+06] m"),
    ("sine", "trajectory", "amplitude = 1e308", "trajectory.amplitude = 1e+308: must lie in"),
    ("piecewise", "trajectory", "y0 = 1e308", "trajectory.y0 = 1e+308: must lie in"),
    ("sine", "trajectory", "period = 1e-308", "trajectory.period = 1e-308: must lie in [0.001, 1e+09] s"),
    ("sine", "projection", "n = 9223372036854775807", "projection.n = 9223372036854775807: must be an integer in"),
])
def test_overflowing_values_are_refused(tmp_path: Path, name: str, section: str, line: str, message: str) -> None:
    refused(tmp_path, with_keys(name, section, line), message, "--mode", "digital")


def test_overflowing_vary_is_refused(tmp_path: Path) -> None:
    code, _, err = run_cli("montecarlo", "sine", "--runs", "3", "--vary", "m=uniform(-1e308,1e308)",
                           "--out", tmp_path / "mc")
    assert code == 2 and err.strip() == ("wallslide: error: --vary 'm=uniform(-1e308,1e308)': parameters must lie "
                                         "within +-1e150")
    assert not (tmp_path / "mc").exists()


# --- 12. resource caps match real use and name the key the user set ---------------------------------------
@pytest.mark.parametrize("section,lines,message", [
    ("engine", 'mode = "digital"\nplant_substep = 1e-9', "engine.plant_substep = 1e-09: with scenario.duration = 20 s"),
    ("engine", 'mode = "digital"\nrate = 5e7', "engine.rate = 50000000.0: must lie in [0.001, 1e+06] Hz"),
    ("engine", "output_interval = 2e-6", "engine.output_interval = 2e-06: with scenario.duration = 20 s gives 1e+07"),
    ("scenario", "duration = 1e5", "engine.output_interval = 0.01: with scenario.duration = 100000 s gives 1e+07"),
    ("scenario", "duration = 1e308", "scenario.duration = 1e+308: must be at most 1e+06 s"),
])
def test_runs_too_big_are_refused_up_front(tmp_path: Path, section: str, lines: str, message: str) -> None:
    refused(tmp_path, with_keys("sine", section, lines), message)


# --- 14. the Python API names the argument ----------------------------------------------------------------
def test_public_functions_validate_their_arguments() -> None:
    s = ws.load_scenario("sine")
    ref = ws.Reference(1.0, 0.0, 0.0, 0.3)
    ctrl = ws.AdaptiveController()
    cases = [
        (lambda: ctrl.command(0.0, [np.nan, 0.5, 0.31, 0.0], [0.0, 0.0], ref), ValueError, "state must be finite"),
        (lambda: ctrl.command(0.0, [3.4, 0.5, 0.31, 0.0, 0.0, 0.0], [0.0, 0.0], ref), ValueError, "state must have 4"),
        (lambda: ctrl.command(0.0, [3.4, 0.5, 0.31, 0.0], [0.0, 0.0], (1.0, 0.0)), TypeError, "ref must be"),
        (lambda: ctrl.estimate_derivatives(ctrl.command(0.0, [1, 0, .3, 0], [.6, 0], ref), [.6, 0]), ValueError,
         "s = 0.6: lies outside the bound"),
        (lambda: ws.Projection(epsilon=1e-200), ws.ParameterError, "epsilon = 1e-200: must lie in"),
        (lambda: ws.simulate(s, np.zeros((0, 6))), ValueError, "initial_state must have shape"),
        (lambda: ws.simulate(s, seed=-1), ValueError, "seed = -1: must be an integer in [0, 2**63)"),
        (lambda: ws.loads_scenario(b"[scenario]"), TypeError, "takes the TOML text as a str"),
        (lambda: ws.WallContactPlant().derivative(0.0, [1.0, 0.5, 0.3], 10.0, 0.0), ValueError, "state must have 4"),
        (lambda: s.trajectory.reference(np.nan), ValueError, "t must be finite"),
        (lambda: ws.run_metrics(ws.simulate(s), transient=-1.0), ValueError, "transient = -1.0"),
        (lambda: ws.simulate_runs([s, s], np.zeros((3, 6))), ValueError, "z0 must have shape (2, 6)"),
    ]
    for call, kind, message in cases:
        with pytest.raises(kind) as err:
            call()
        assert message in str(err.value), (message, str(err.value))


def test_a_seed_given_to_simulate_is_recorded_in_the_result() -> None:
    s = ws.load_scenario("sine")
    r = ws.simulate(s, seed=7)
    assert r.scenario.initial.seed == 7
    np.testing.assert_array_equal(r.states[0], s.draw_initial_state(7))


# --- 17. tracking after every discontinuity of the reference ---------------------------------------------
def test_tracking_is_measured_outside_the_transients_of_every_join() -> None:
    s = ws.load_scenario("piecewise")
    assert reference_discontinuities(s) == (10.0, 15.0, 25.0)
    assert reference_discontinuities(ws.load_scenario("sine")) == ()
    r = ws.simulate(s)
    m = ws.run_metrics(r)
    # after the start only: the tilt step at 15 s itself (0.4 - 0.3 = 0.1 rad) counts as "error"
    assert m.max_abs_theta_error_after_start == pytest.approx(0.1, abs=1e-6)
    assert m.max_abs_theta_error_settled < 1e-4
    err = np.abs(r.y - r.y_d)
    keep = (r.t >= 3) & ~((r.t >= 10) & (r.t < 13)) & ~((r.t >= 15) & (r.t < 18)) & ~((r.t >= 25) & (r.t < 28))
    assert m.max_abs_y_error_settled == float(err[keep].max())  # the hover's creep: 2.9 cm at 13 s
    assert m.max_abs_y_error_settled == pytest.approx(0.0291, abs=5e-4)
    assert m.max_abs_y_error_after_start == pytest.approx(0.184, abs=5e-3)


# --- 20. small ones ---------------------------------------------------------------------------------------
def test_the_run_summary_says_never_for_an_estimate_that_never_settles(tmp_path: Path) -> None:
    code, out, _ = run_cli("run", "sine", "--gains", "paper", "--out", tmp_path / "o", "--no-figures")
    assert code == 0
    line = next(x for x in out.splitlines() if x.startswith("mu1_hat within"))
    assert line.split()[-1] == "never"  # the paper's gains: mu1_hat swings between the bounds


def test_no_certificate_warning_for_the_known_friction_controller(tmp_path: Path) -> None:
    code, _, err = run_cli("run", "sine", "--controller", "known", "--gains", "paper", "--out", tmp_path / "k",
                           "--no-figures")
    assert code == 0 and err == ""
    code, _, err = run_cli("run", "sine", "--gains", "paper", "--out", tmp_path / "a", "--no-figures")
    assert code == 0 and err.startswith("wallslide: warning: these gains fail the stability certificate")


def test_mu0_above_b_suggests_raising_the_bound(tmp_path: Path) -> None:
    refused(tmp_path, with_keys("sine", "friction", "mu0 = 0.6"),
            "friction.mu0 = 0.6: exceeds the projection's B = 0.49; property 2 of the projection (and the "
            "stability proof) then fails: raise projection.B above 0.6")


def test_rate_flag(tmp_path: Path) -> None:
    code, _, err = run_cli("run", "sine", "--mode", "digital", "--rate", "500", "--out", tmp_path / "o",
                           "--no-figures")
    assert code == 0, err
    assert config.load(tmp_path / "o" / "config.toml").engine.rate == 500.0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["mode"] == "digital"
    code, _, err = run_cli("run", "sine", "--rate", "500", "--out", tmp_path / "p")
    assert code == 2 and "--rate = 500: applies to digital mode" in err and not (tmp_path / "p").exists()
    code, _, err = run_cli("run", "sine", "--mode", "digital", "--rate", "333", "--out", tmp_path / "q")
    assert code == 2 and "engine.output_interval = 0.01: must be a whole number of sample periods" in err
