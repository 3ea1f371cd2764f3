"""Stored regressions: the paper's numbers must not move when the code around them does.

``data/claims.json`` is the ``claims.json`` of ``wallslide reproduce`` (20 seeds) and
``data/states_before_open_core.npz`` the states of 18 runs (3 scenarios x adaptive with both presets
and known friction x both modes, every 25th sample), both made at commit 489248e, before the
open-core refactor; the claims file changed once since, deliberately (see ``data/README.md``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import wallslide as ws
from wallslide.reproduce import reproduce

DATA = Path(__file__).parent / "data"
RUNS = [(name, label, mode) for name in ("sine", "piecewise", "texture")
        for label in ("adaptive-certified", "adaptive-paper", "known-certified") for mode in ("continuous", "digital")]


def _close(a: Any, b: Any, rel: float) -> bool:
    if a is None or b is None:
        return a is b
    if isinstance(a, float) or isinstance(b, float):
        return math.isclose(float(a), float(b), rel_tol=rel, abs_tol=0.0) or float(a) == float(b)
    return bool(a == b)


@pytest.fixture(scope="module")
def claims_now() -> list[dict[str, Any]]:
    return reproduce(n_seeds=20).claims


def test_reproduce_gives_the_stored_verdicts_and_values(claims_now: list[dict[str, Any]]) -> None:
    """Same claims, same PASS/FAIL, measured values and spreads over seeds within 1e-9 relative."""
    stored = json.loads((DATA / "claims.json").read_text())
    key = lambda c: (c["id"], c["preset"], c["estimator_form"])  # noqa: E731
    assert sorted(map(key, claims_now)) == sorted(map(key, stored))
    now = {key(c): c for c in claims_now}
    for old in stored:
        new = now[key(old)]
        assert new["passed"] == old["passed"], key(old)
        assert _close(new["measured"], old["measured"], 1e-9), (key(old), new["measured"], old["measured"])
        assert new["criterion"] == old["criterion"], key(old)
        for field in ("median", "worst", "passed", "n"):
            assert _close(new["seeds"][field], old["seeds"][field], 1e-9), (key(old), field)


@pytest.mark.parametrize("name,label,mode", RUNS, ids=["/".join(r) for r in RUNS])
def test_states_match_the_stored_runs(name: str, label: str, mode: str) -> None:
    """The adaptive runs are the same numbers as before (1e-12 m); the known-friction controller has no
    estimate states any more, which changes the integrator's error norm: within its tolerance there."""
    stored = np.load(DATA / "states_before_open_core.npz")
    controller, gains = label.split("-")
    s = ws.load_scenario(name, controller=controller, gains=gains, mode=mode)
    r = ws.simulate(s)
    key = f"{name}/{label}/{mode}"
    old = stored[key + "/states"]
    new = r.states[::25]
    assert new.shape[0] == old.shape[0]
    n = new.shape[1]
    assert n == (6 if controller == "adaptive" else 4)
    atol = 1e-12 if controller == "adaptive" or mode == "digital" else 1e-6
    np.testing.assert_allclose(new, old[:, :n], rtol=0, atol=atol)
    np.testing.assert_allclose(r.u1[::25], stored[key + "/u1"], rtol=1e-12 if atol == 1e-12 else 1e-5, atol=atol)
