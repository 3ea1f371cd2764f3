"""How fast must the digital controller run (wallslide.sampling): the sampled-data linearisation
against closed forms and the continuous loop, its answer against simulated runs, the warning."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from wallslide import config
from wallslide.cli import main
from wallslide.engine import simulate
from wallslide.sampling import (Linearisation, linearise, oscillation, run_warnings, sampled_certificate,
                                simulated_onset, spectral_radius, _at_rate)


def test_zero_order_hold_of_a_double_integrator_is_its_closed_form() -> None:
    """One plant channel, a double integrator with a PD law u = -kp e - kd e': the sampled map is
    [[1, T], [0, 1]] + [[T^2/2], [T]] [-kp, -kd] exactly (ZOH), and its spectral radius that of the
    closed form."""
    kp, kd, T = 40.0, 6.0, 0.01
    A = np.zeros((1, 4, 4)); A[0, 0, 1] = 1.0; A[0, 2, 3] = 1.0
    B = np.zeros((1, 4, 2)); B[0, 1, 0] = 1.0; B[0, 3, 1] = 1.0
    K = np.zeros((1, 2, 4)); K[0, 0, :2] = (-kp, -kd); K[0, 1, 2:] = (-kp, -kd)
    lin = Linearisation(np.zeros(1), np.zeros((1, 4)), np.zeros(1), A, B, K, np.zeros((1, 0, 4)))
    M = lin.sampled(1.0 / T)[0]
    closed = np.array([[1.0, T], [0.0, 1.0]]) + np.array([[T * T / 2], [T]]) @ np.array([[-kp, -kd]])
    np.testing.assert_allclose(M[:2, :2], closed, rtol=0, atol=1e-14)
    np.testing.assert_allclose(M[2:, 2:], closed, rtol=0, atol=1e-14)
    assert spectral_radius(M[None])[0] == pytest.approx(max(abs(np.linalg.eigvals(closed))), rel=1e-12)


def test_at_high_rates_the_sampled_loop_is_the_continuous_one() -> None:
    """At 1 MHz the one-sample map of the adaptive loop on `sine` is exp(A_c T) to first order: its
    spectral radius is exp(-sigma_c T) within 1e-3 of the continuous decay per second, and the map
    converges to exp(A_c T) at second order in T."""
    s = config.load("sine", mode="digital")
    lin = linearise(s, np.array([2.0, 5.0, 8.0]))
    T = 1e-6
    rho = spectral_radius(lin.sampled(1.0 / T))
    sigma = -np.max(np.linalg.eigvals(lin.continuous()).real, axis=1)
    np.testing.assert_allclose(-np.log(rho) / T, sigma, rtol=1e-3)
    # the map differs from exp(A_c T) at second order only (ZOH plant, explicit step of the estimates)
    err = [np.abs(lin.sampled(1.0 / h)[0] - scipy.linalg.expm(lin.continuous()[0] * h)).max() for h in (1e-5, 1e-6)]
    assert 70.0 < err[0] / err[1] < 130.0, err


@pytest.mark.parametrize("name", ["sine", "piecewise", "texture"])
def test_the_stability_rate_agrees_with_the_simulated_onset(name: str) -> None:
    """The rate where the linearised sampled loop's spectral radius reaches 1 (worst operating point)
    and the lowest rate whose simulated run does not oscillate agree within 20 % (measured: sine
    1267 vs 1040 Hz, piecewise 2076 vs 2090, texture 774 vs 730)."""
    s = config.load(name)
    cert = sampled_certificate(s)
    onset = simulated_onset(s, low=200.0, high=8000.0)
    assert cert.neutral_rate is not None and onset.rate is not None
    assert abs(onset.rate - cert.neutral_rate) / cert.neutral_rate <= 0.20, (cert.neutral_rate, onset.rate)
    assert cert.min_rate is not None and cert.min_rate >= cert.neutral_rate


def test_delay_raises_the_rate_needed() -> None:
    s = config.load("piecewise")
    plain, late = sampled_certificate(s), sampled_certificate(s, delay=(1, 1, 1, 1))
    assert late.min_rate is not None and plain.min_rate is not None and late.min_rate > plain.min_rate


def test_an_oscillating_run_is_warned_about_and_a_fast_one_is_not() -> None:
    s = replace(config.load("sine"), duration=10.0)
    slow, fast = simulate(_at_rate(s, 500.0)), simulate(_at_rate(s, 4000.0))
    assert oscillation(slow).oscillating and not oscillation(fast).oscillating
    (warning,) = run_warnings(slow)
    assert "oscillates persistently at engine.rate = 500 Hz" in warning and "Hz for this scenario" in warning
    assert run_warnings(fast) == [] and run_warnings(simulate(s)) == []  # continuous mode: none


def test_the_warning_reaches_summary_and_console(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "sine", "--mode", "digital", "--rate", "500", "--no-figures", "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert "oscillates persistently" in err
    assert any("oscillates persistently" in w for w in summary["warnings"])
    assert summary["oscillation"]["oscillating"] is True


def test_certify_scenario_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["certify", "--scenario", "texture", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)["sampled_data"]
    assert out["engine_rate"] == 1000.0 and out["engine_rate_sufficient"] is True
    assert 700.0 < out["min_rate"] < 900.0 and out["neutral_rate"] <= out["min_rate"]


def test_what_the_analysis_and_the_crosscheck_do_not_model_is_refused() -> None:
    """Motor lag is outside the sampled-data linearisation, and MuJoCo applies the commanded inputs:
    rotor-limits (tau_m = 20 ms) is refused by both, naming the key."""
    from wallslide.config import ConfigError
    from wallslide.crosscheck import model_xml

    s = config.load("rotor-limits")
    with pytest.raises(ConfigError, match=r"actuator\.tau_m = 0\.02"):
        sampled_certificate(s)
    with pytest.raises(ConfigError, match=r'actuator\.type = "rotors"'):
        model_xml(s)
