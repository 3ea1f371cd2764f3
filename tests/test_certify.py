"""`wallslide certify`: the certificate of Proposition 1, its rate, and the Lyapunov functions along runs."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

import wallslide as ws
from wallslide.certify import certify, joint_rate, lyapunov_matrices, lyapunov_v1
from wallslide.config import with_overrides

from .helpers import scenario, shortened
from .test_cli import wallslide

CERTIFIED = ws.PRESETS["certified"][0]


def eig2(a: float, b: float, d: float) -> tuple[float, float]:
    """Eigenvalues of [[a, b], [b, d]] by hand."""
    mean, rad = (a + d) / 2, math.sqrt(((a - d) / 2) ** 2 + b * b)
    return mean - rad, mean + rad


def test_certified_preset_by_hand() -> None:
    """Table 1 with k2 = 1: the optimum cancels the position cross term (k1 = kp + k2 (kv - k2) = 6);
    then lambda_min(M2) = min(k2 kp, kv - k2) = 1 and the rate is 1 / lambda_max of the attitude M1."""
    c = certify(CERTIFIED)
    assert c.certified and c.failures == []
    assert c.k1 == pytest.approx(6.0, rel=1e-6)
    k3 = c.k3
    lam_min_m2_att = eig2(3 * 30.0, (30 - k3 + 3 * 20 - 9) / 2, 20 - 3.0)[0]
    lam_max_m1_att = eig2((k3 + 9) / 2, 1.5, 0.5)[1]
    lam_max_m1_pos = eig2((6 + 1) / 2, 0.5, 0.5)[1]
    assert lam_min_m2_att >= 1.0 - 1e-6  # the attitude block does not limit the numerator
    assert c.rate == pytest.approx(1.0 / max(lam_max_m1_att, lam_max_m1_pos), rel=1e-9)
    assert c.rate == pytest.approx(0.131895, abs=2e-6)
    assert c.error_rate == pytest.approx(c.rate / 2)
    # no (k1, k3) on a fine grid does better
    k1s, k3s = np.logspace(-2, 2, 161), np.logspace(-1, 3, 161)
    best = max(joint_rate(CERTIFIED, a, b) for a in k1s for b in k3s)
    assert best <= c.rate + 1e-9
    # the per-block rate is sharper, and each block's own optimum beats its grid
    assert c.sharper_rate > c.rate
    m1, m2 = lyapunov_matrices(CERTIFIED, c.k1, c.k3)
    assert np.all(np.linalg.eigvalsh(m1) > 0) and np.all(np.linalg.eigvalsh(m2) > 0)
    assert np.linalg.eigvalsh(m2).min() / np.linalg.eigvalsh(m1).max() == pytest.approx(c.rate, rel=1e-12)


def test_paper_gains_fail_naming_k2_and_kv() -> None:
    c = certify(ws.PRESETS["paper"][0])
    assert not c.certified
    assert c.failures == ["k2 < kv: k2 = 10 is not below kv = 2"]


@pytest.mark.parametrize("k2,k4,ok", [(1.9, 3.0, True), (2.0, 3.0, False), (1.0, 20.0, False), (0.0, 3.0, False)])
def test_conditions_are_exactly_those_of_notes_item5(k2: float, k4: float, ok: bool) -> None:
    g = replace(CERTIFIED, k2=k2, k4=k4)
    c = certify(g)
    assert c.certified is ok
    if ok:
        assert c.rate > 0


def test_v1_decays_at_least_at_the_certified_rate_along_a_known_friction_run() -> None:
    c = certify(CERTIFIED)
    s = shortened(with_overrides(scenario("sine", rtol=1e-10, atol=1e-12), controller="known"), 10.0)
    r = ws.simulate(s)
    err = np.column_stack([r.y - r.y_d, r.vy - r.vy_d, r.theta - r.theta_d, r.omega])
    v1 = lyapunov_v1(err, c.M1)
    bound = v1[0] * np.exp(-c.rate * r.t)
    assert np.all(v1 <= bound * (1 + 1e-8) + 1e-14)
    # and the bound is not vacuous: V1 really decays
    assert v1[-1] < 1e-2 * v1[0]


def test_v2_never_increases_along_an_adaptive_run_inside_the_bound() -> None:
    """Eq. (7) with the certificate's k1, k3: dV2/dt = dV1/dt <= 0 while no estimate is beyond B."""
    c = certify(CERTIFIED)
    s = shortened(scenario("sine", rtol=1e-10, atol=1e-12), 8.0)
    r = ws.simulate(s)
    g = s.controller.gains
    err = np.column_stack([r.y - r.y_d, r.vy - r.vy_d, r.theta - r.theta_d, r.omega])
    mu0 = r.mu0
    v2 = lyapunov_v1(err, c.M1) + 0.5 * g.ke1 * (mu0 - r.mu1_hat) ** 2 + 0.5 * g.ke2 * (mu0 - r.mu2_hat) ** 2
    B = s.controller.projection.B
    inside = (np.abs(r.mu1_hat) <= B) & (np.abs(r.mu2_hat) <= B)
    pairs = inside[:-1] & inside[1:]
    increase = np.diff(v2)[pairs]
    assert pairs.sum() > 100
    assert np.all(increase <= 1e-9 * v2[0])
    # property 2 keeps it non-increasing at the bound too (mu0 <= B), which the run also shows
    assert np.all(np.diff(v2) <= 1e-9 * v2[0])


def test_cli_certify(tmp_path) -> None:  # type: ignore[no-untyped-def]
    r = wallslide("certify", "--gains", "paper")
    assert r.returncode == 1
    assert "k2 = 10 is not below kv = 2" in r.stdout
    r = wallslide("certify", "--gains", "certified", "--json")
    assert r.returncode == 0
    out = json.loads(r.stdout)
    assert out["certified"] is True and set(out) >= {"rate", "k1", "k3", "M1", "M2"}
    assert out["rate"] == pytest.approx(certify(CERTIFIED).rate)
    f = tmp_path / "g.toml"
    f.write_text("[gains]\nk2 = 1.5\n")
    r = wallslide("certify", "--gains", f)
    assert r.returncode == 0 and "CERTIFIED" in r.stdout
    f.write_text("[gains]\nk2 = -1.5\n")
    r = wallslide("certify", "--gains", f)
    assert r.returncode == 2 and r.stderr.strip() == "wallslide: error: gains.k2 = -1.5: must lie in [0, 1e+06]"
