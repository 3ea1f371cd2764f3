"""`wallslide reproduce` (a fast version: fewer seeds), and the claim measurements it relies on."""

import json
from pathlib import Path

import numpy as np
import pytest

import wallslide as ws
from wallslide import claims
from wallslide.config import with_overrides

from .test_cli import wallslide

REQUIRED = {"id", "claim", "paper_value", "measured", "passed", "preset", "scenario"}


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("rep") / "reproduce"
    r = wallslide("reproduce", "--seeds", "2", "--out", out)
    assert r.returncode == 0, r.stderr
    assert "report:" in r.stdout
    return out


def test_writes_report_figures_and_claims(reproduction: Path) -> None:
    for name in ("claims.json", "report.md", "report.html", "summary.json", "sine_mu1_presets.png",
                 "sine_certified_states.png", "texture_paper_estimates.png", "configs/sine_paper_derived.toml"):
        assert (reproduction / name).stat().st_size > 0, name
    html = (reproduction / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 14  # a single file with every figure embedded
    assert "k2 = 10 is not below kv = 2" in html
    md = (reproduction / "report.md").read_text()
    assert "Why the paper's gains fail" in md and "| S1-mu1 |" in md


def test_claims_json(reproduction: Path) -> None:
    records = json.loads((reproduction / "claims.json").read_text())
    assert all(REQUIRED <= set(c) for c in records)
    assert {c["scenario"] for c in records} == {"sine", "piecewise", "texture"}
    assert {c["preset"] for c in records} == {"certified", "paper"}
    by = {(c["id"], c["preset"], c["estimator_form"]): c for c in records}
    # with the certified preset the sine estimate claims pass ...
    assert by[("S1-mu1", "certified", "derived")]["passed"]
    assert by[("S1-mu2", "certified", "derived")]["passed"]
    assert by[("S1-position", "certified", "derived")]["passed"]
    # ... with the paper's gains the position-channel estimate claim fails
    assert not by[("S1-mu1", "paper", "derived")]["passed"]
    assert by[("S1-mu1", "paper", "derived")]["measured"] is None  # never settles
    # the printed (15) breaks the attitude-channel estimate
    assert not by[("S1-mu2", "certified", "printed")]["passed"]
    for c in records:
        assert c["seeds"]["n"] == 2 and 0 <= c["seeds"]["passed"] <= 2
    # the certificates are in the summary, with the rate certify reports
    summary = json.loads((reproduction / "summary.json").read_text())
    assert summary["certificates"]["paper"]["certified"] is False
    assert summary["certificates"]["certified"]["rate"] == pytest.approx(0.131895, abs=2e-6)


def test_existing_output_is_refused(reproduction: Path) -> None:
    r = wallslide("reproduce", "--seeds", "1", "--out", reproduction)
    assert r.returncode == 2 and "--force" in r.stderr


def test_settle_measurements_on_a_known_signal() -> None:
    t = np.linspace(0.0, 10.0, 1001)
    err = np.where(t < 4.0, 1.0, 0.01)
    assert ws.metrics.settle_time(t, err, 0.05) == pytest.approx(4.0)
    assert ws.metrics.settle_time(t, np.ones_like(t), 0.05) is None
    assert ws.metrics.settle_time(t, np.zeros_like(t), 0.05) == 0.0


def _hand_built(s: ws.Scenario, mu1: np.ndarray, mu2: np.ndarray) -> ws.SimulationResult:
    """A result with states given by hand (the plant's held at the reference), for the measurements."""
    t = s.output_times()
    ref = s.trajectory.reference(t)
    states = np.column_stack([ref.y_d, ref.v_d, ref.theta_d, np.zeros_like(t), mu1, mu2])
    return ws.SimulationResult(t, states, (s,), s.layout, np.full((1, len(ws.result.EVENT_STATUS)), np.nan),
                               np.zeros(1, ws.layout.STATS_DTYPE))


def test_bound_episodes_on_a_hand_built_signal() -> None:
    """Three separate visits near B + varsigma = 0.5 (two by mu1_hat, one by mu2_hat overlapping neither),
    one more that stays 0.006 short of it (outside BOUND_MARGIN = 0.005): three episodes."""
    s = ws.load_scenario("piecewise")
    t = s.output_times()
    mu1 = np.where((t >= 2) & (t < 3), 0.499, 0.2) + np.where((t >= 20) & (t < 21), -0.7, 0.0)  # -0.5 too
    mu2 = np.where((t >= 30) & (t < 30.5), 0.4955, 0.3) + np.where((t >= 35) & (t < 36), 0.194, 0.0)  # 0.494
    r = _hand_built(s, mu1, mu2)
    assert claims.bound_episodes(r) == 3
    assert claims.reaches_bound_twice(r) == claims.Measurement(3.0, False)
    # touching at the very first sample counts as an episode
    r0 = _hand_built(s, np.where(t < 1, 0.5, 0.0), np.zeros_like(t))
    assert claims.bound_episodes(r0) == 1


def test_hover_window() -> None:
    r = ws.simulate(with_overrides(ws.load_scenario("piecewise"), gains="certified"))
    assert claims.hover_window(r) == (10.0, 15.0)
