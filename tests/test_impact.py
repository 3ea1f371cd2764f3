"""The impact map: restitution, the Coulomb cone, sticking and energy (wallslide.impact)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wallslide._validate import ParameterError
from wallslide.impact import PLASTIC_SPEED, impact, kinetic_energy

M, J, R = 1.0, 0.02, 0.25

speeds = st.floats(min_value=1e-4, max_value=20.0)
vels = st.floats(min_value=-20.0, max_value=20.0)
omegas = st.floats(min_value=-50.0, max_value=50.0)
restitutions = st.floats(min_value=0.0, max_value=1.0)
frictions = st.floats(min_value=0.0, max_value=2.0)
masses = st.floats(min_value=0.1, max_value=10.0)
inertias = st.floats(min_value=1e-3, max_value=1.0)
radii = st.floats(min_value=0.05, max_value=1.0)


@settings(max_examples=400, deadline=None)
@given(speeds, vels, omegas, restitutions, frictions, masses, inertias, radii)
def test_impact_laws_hold_for_any_state(speed, vy, omega, e, mu0, m, J_, r):
    out = impact(-speed, vy, omega, m=m, J=J_, r=r, e=e, mu0=mu0)
    e_eff = 0.0 if speed < PLASTIC_SPEED else e
    assert out.plastic == (speed < PLASTIC_SPEED)
    # Newton's restitution, exactly
    assert out.vx == -e_eff * -speed
    assert out.p_n == (1.0 + e_eff) * m * speed
    # inside the Coulomb cone
    assert abs(out.p_t) <= mu0 * out.p_n * (1 + 1e-12) + 1e-300
    # sticking stops the contact point
    if out.stick:
        assert abs(out.vy - r * out.omega) <= 1e-9 * (1.0 + abs(vy) + r * abs(omega))
    else:  # sliding: at the cone's edge, opposing the slip, which keeps its sign
        assert math.isclose(abs(out.p_t), mu0 * out.p_n, rel_tol=1e-12)
        v_rel0 = vy - r * omega
        assert np.sign(out.vy - r * out.omega) in (np.sign(v_rel0), 0.0)
    # energy never increases
    before = kinetic_energy(-speed, vy, omega, m, J_)
    after = kinetic_energy(out.vx, out.vy, out.omega, m, J_)
    assert after <= before * (1 + 1e-12) + 1e-12


def test_a_known_impact():
    """1 m/s into the wall with e = 0.5, slipping down at 0.5 m/s, mu0 = 0.3: P_t* = 0.5 / 4.125 = 0.121 N s lies
    inside mu0 P_n = 0.45 N s, so it sticks; numbers by hand."""
    out = impact(-1.0, -0.5, 0.0, m=M, J=J, r=R, e=0.5, mu0=0.3)
    k = 1 / M + R**2 / J  # 4.125
    assert out.vx == 0.5 and out.p_n == 1.5
    assert out.stick and math.isclose(out.p_t, 0.5 / k, rel_tol=1e-14)
    assert math.isclose(out.vy, -0.5 + 0.5 / k, rel_tol=1e-14)
    assert math.isclose(out.omega, -R * (0.5 / k) / J, rel_tol=1e-14)
    # a faster slip slides: P_t* = 3 / 4.125 = 0.727 > 0.45
    out = impact(-1.0, -3.0, 0.0, m=M, J=J, r=R, e=0.5, mu0=0.3)
    assert not out.stick and math.isclose(out.p_t, 0.45, rel_tol=1e-14)
    assert math.isclose(out.omega, -R * 0.45 / J, rel_tol=1e-14)


def test_slow_impacts_are_plastic():
    out = impact(-0.5 * PLASTIC_SPEED, 0.0, 0.0, m=M, J=J, r=R, e=0.9, mu0=0.3)
    assert out.plastic and out.vx == 0.0
    out = impact(-2.0 * PLASTIC_SPEED, 0.0, 0.0, m=M, J=J, r=R, e=0.9, mu0=0.3)
    assert not out.plastic and math.isclose(out.vx, 0.9 * 2 * PLASTIC_SPEED)


@pytest.mark.parametrize("e", [-0.1, 1.5, math.nan])
def test_restitution_outside_0_1_is_refused(e):
    with pytest.raises(ParameterError, match="e = "):
        impact(-1.0, 0.0, 0.0, m=M, J=J, r=R, e=e, mu0=0.3)


def test_moving_away_is_no_impact():
    with pytest.raises(ParameterError, match="vx = 0.1"):
        impact(0.1, 0.0, 0.0, m=M, J=J, r=R, e=0.5, mu0=0.3)
