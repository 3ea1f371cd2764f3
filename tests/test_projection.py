"""Definition 1: the smooth projection (10)-(11) and the sampled update built on it."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wallslide import Projection, projected_euler_step, smooth_projection
from wallslide.projection import smooth_projection_slope

P = Projection()  # Table 1: B = 0.49, varsigma = 0.01, epsilon = 0.01, n = 4
laws = st.floats(-1e4, 1e4, allow_nan=False)
estimates = st.floats(-P.bound, P.bound)


def proj(x: float, s: float) -> float:
    return float(smooth_projection(x, s, P.B, P.varsigma, P.epsilon, P.n))


@given(x=laws, s=st.floats(-P.B, P.B))
def test_identity_inside_inner_bound(x: float, s: float) -> None:
    assert proj(x, s) == x


@given(x=laws, sign=st.sampled_from([-1.0, 1.0]))
def test_property1_points_inward_on_the_bound(x: float, sign: float) -> None:
    """On |s| = B + varsigma the projected law points strictly inward: s Proj(x, s) < 0."""
    s = sign * P.bound
    assert s * proj(x, s) < 0.0


@given(x=laws, s=estimates, s_true=st.floats(-P.B, P.B))
def test_property2(x: float, s: float, s_true: float) -> None:
    """(s_true - s) Proj(x, s) >= (s_true - s) x whenever |s_true| <= B (docs/paper-errata.md#e4)."""
    lhs = (s_true - s) * proj(x, s)
    rhs = (s_true - s) * x
    assert lhs >= rhs - 1e-12 * max(1.0, abs(rhs))


@given(x=laws, s=st.floats(-0.6, 0.6))
def test_slope_matches_finite_difference(x: float, s: float) -> None:
    h = 1e-7
    fd = (proj(x, s + h) - proj(x, s - h)) / (2 * h)
    an = float(smooth_projection_slope(x, s, P.B, P.varsigma, P.epsilon, P.n))
    assert an <= 0.0
    assert an == pytest.approx(fd, rel=1e-4, abs=1e-3 * max(1.0, abs(x)))


def test_smooth_at_inner_bound() -> None:
    """C^n: the correction vanishes with its first n derivatives at |s| = B."""
    x = 7.0
    for k, h in enumerate([1e-3, 5e-4, 2.5e-4]):
        corr = x - proj(x, P.B + h)
        assert 0 < corr
    # the correction is O(h^(n+1)): halving h divides it by about 2^(n+1) = 32
    r = (x - proj(x, P.B + 1e-3)) / (x - proj(x, P.B + 5e-4))
    assert r == pytest.approx(2 ** (P.n + 1), rel=0.01)


def test_eta2_has_no_cancellation() -> None:
    """For s x << 0 eta2 = eps^2 / (sqrt(.) - s x) > 0; the naive sum would round to 0 and lose the bound."""
    s = P.bound
    assert proj(-1e12, s) < 0.0


@settings(max_examples=300)
@given(s_prev=estimates, x=st.floats(-1e6, 1e6, allow_nan=False), dt=st.floats(1e-5, 0.1))
def test_sampled_update_stays_inside_and_solves(s_prev: float, x: float, dt: float) -> None:
    s = projected_euler_step(s_prev, x, dt, P.B, P.varsigma, P.epsilon, P.n)
    assert abs(s) < P.bound
    residual = s - s_prev - dt * proj(x, s)
    scale = max(1.0, abs(dt * x))
    assert abs(residual) <= 1e-12 * scale


def test_explicit_euler_leaves_the_bound_where_the_implicit_update_does_not() -> None:
    """A law pushing outward at 300 1/s, sampled at 1 kHz (typical for eq. (15) in a transition)."""
    dt, x = 1e-3, 300.0
    s_exp = s_imp = 0.49
    for _ in range(200):
        s_exp = s_exp + dt * proj(x, s_exp)
        s_imp = projected_euler_step(s_imp, x, dt, P.B, P.varsigma, P.epsilon, P.n)
        if not np.isfinite(s_exp) or abs(s_exp) > 10:
            break
    assert not (abs(s_exp) <= P.bound)
    assert abs(s_imp) <= P.bound
