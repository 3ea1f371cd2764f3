"""Sections 3-4: the control laws and the estimators, checked against the Lyapunov derivation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import wallslide as ws
from wallslide.control import (adaptive_control, known_friction_control, model_friction_shape, mu2_law,
                               mu2_law_printed)
from wallslide.trajectories import Reference

G = ws.PRESETS["certified"][0]
VEH = ws.Vehicle()
LAW = ws.MagicFormula()


def v1_dot_closed_form(p, v, th, om, k1, k3, g=G):  # type: ignore[no-untyped-def]
    """dV1/dt after Proposition 1 (the paper's expression)."""
    return (-g.k2 * g.kp * p * p - (g.kp - k1 + g.k2 * g.kv - g.k2 ** 2) * p * v - (g.kv - g.k2) * v * v
            - g.k4 * g.k_theta * th * th - (g.k_omega - g.k4) * om * om
            - (g.k_theta - k3 + g.k4 * g.k_omega - g.k4 ** 2) * th * om)


def v2_dot(p_err, v_err, a_d, theta, theta_d, omega, mu1, mu2, mu0, k1, k3, printed=False):  # type: ignore[no-untyped-def]
    """dV2/dt of eq. (7) along the closed loop: plant eq. (1) driven by (8)-(9) and the UNprojected (14)-(15)."""
    g = G
    theta_err = theta - theta_d
    v_y = v_err + 0.4  # any v_d: the derivative only depends on the errors and v_rel
    f = model_friction_shape(v_y, omega, VEH.r, LAW.A, LAW.C, LAW.E)
    u1, u2, div, x1, x2 = adaptive_control(p_err, v_err, a_d, theta, theta_err, omega, f, mu1, mu2,
                                           VEH.m, VEH.J, VEH.r, VEH.g, g.k2, g.k4, g.kp, g.kv,
                                           g.k_theta, g.k_omega, g.ke1, g.ke2, printed)
    mu = mu0 * ws.magic_formula(ws.relative_velocity(v_y, omega, VEH.r), LAW.A, LAW.C, LAW.E)
    _, dvy, _, dom = ws.sliding_dynamics(v_y, theta, omega, u1, u2, mu, VEH.m, VEH.J, VEH.r, VEH.g)
    dv_err = dvy - a_d
    mt1, mt2 = mu0 - mu1, mu0 - mu2
    return (k1 * p_err * v_err + (v_err + g.k2 * p_err) * (dv_err + g.k2 * v_err) + k3 * theta_err * omega
            + (omega + g.k4 * theta_err) * (dom + g.k4 * omega) - g.ke1 * mt1 * x1 - g.ke2 * mt2 * x2)


state = st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-2, 2), st.floats(0.05, 0.7), st.floats(0.0, 0.6),
                  st.floats(-1, 1), st.floats(-0.45, 0.45), st.floats(-0.45, 0.45), st.floats(0.0, 0.45))


@settings(max_examples=200)
@given(state)
def test_derivation_consistent_estimators_cancel_the_friction_terms(x) -> None:  # type: ignore[no-untyped-def]
    """With (14) and the derivation-consistent (15), dV2/dt equals the known-friction dV1/dt exactly."""
    p, v, a_d, th, thd, om, mu1, mu2, mu0 = x
    k1, k3 = 2.0, 5.0
    lhs = v2_dot(p, v, a_d, th, thd, om, mu1, mu2, mu0, k1, k3)
    rhs = v1_dot_closed_form(p, v, th - thd, om, k1, k3)
    assert lhs == pytest.approx(rhs, rel=1e-9, abs=1e-9)


def test_printed_eq15_does_not_cancel() -> None:
    """The printed (15) (theta instead of theta_err, no 1/J) leaves a residue: docs/paper-errata.md#e1."""
    args = (0.1, -0.2, 0.0, 0.35, 0.3, 0.4, 0.2, 0.1, 0.3, 2.0, 5.0)
    good = v2_dot(*args)
    bad = v2_dot(*args, printed=True)
    assert good == pytest.approx(v1_dot_closed_form(0.1, -0.2, 0.05, 0.4, 2.0, 5.0), rel=1e-9)
    assert abs(bad - good) > 1.0


def test_printed_and_derived_forms_differ_by_theta_d_and_J() -> None:
    u1, th, thd, om, f = 10.0, 0.3, 0.3, 0.0, 0.9
    # at theta = theta_d and omega = 0 the derived law vanishes, the printed one does not
    assert mu2_law(u1, th, th - thd, om, f, VEH.J, VEH.r, G.k4, G.ke2) == 0.0
    printed = mu2_law_printed(u1, th, om, f, VEH.r, G.k4, G.ke2)
    assert printed == pytest.approx(G.k4 * th * u1 * f * math.sin(th) * VEH.r / G.ke2)


def test_adaptive_with_exact_estimates_equals_known_friction() -> None:
    f = model_friction_shape(0.6, 0.1, VEH.r, LAW.A, LAW.C, LAW.E)
    args = (0.05, -0.1, 0.2, 0.32, 0.02, 0.1, f)
    known = known_friction_control(*args, 0.3, VEH.m, VEH.J, VEH.r, VEH.g, G.kp, G.kv, G.k_theta, G.k_omega)
    adapt = adaptive_control(*args, 0.3, 0.3, VEH.m, VEH.J, VEH.r, VEH.g, G.k2, G.k4,
                             G.kp, G.kv, G.k_theta, G.k_omega, G.ke1, G.ke2, False)
    assert adapt[:3] == pytest.approx(known, rel=1e-15)


def test_controller_classes_hover() -> None:
    ref = Reference(1.0, 0.0, 0.0, 0.3)
    out = ws.AdaptiveController().evaluate([1.0, 0.0, 0.3, 0.0], [0.3, 0.3], ref)
    assert float(out.u1) == pytest.approx(VEH.m * VEH.g / math.cos(0.3), rel=1e-14)
    assert float(out.u2) == 0.0 and float(out.mu1_hat_rate) == 0.0 and float(out.mu2_hat_rate) == 0.0
    cmd = ws.KnownFrictionController().command(0.0, np.array([[1.0, 0.0, 0.3, 0.0]] * 3), ref)
    assert cmd.u1.shape == (3,)


def test_controller_uses_its_own_model() -> None:
    ref = Reference(1.0, 0.0, 0.0, 0.3)
    heavy = ws.ControllerModel(vehicle=ws.Vehicle(m=1.2))
    u1 = ws.AdaptiveController(model=heavy).evaluate([1.0, 0.0, 0.3, 0.0], [0.3, 0.3], ref).u1
    assert float(u1) == pytest.approx(1.2 * 9.81 / math.cos(0.3), rel=1e-14)


def test_gain_certificate() -> None:
    assert ws.certificate_failures(ws.PRESETS["certified"][0]) == []
    fails = ws.certificate_failures(ws.PRESETS["paper"][0])
    assert fails == ["k2 < kv: k2 = 10 is not below kv = 2"]
    with pytest.raises(ws._validate.ParameterError, match="kp = -1.0"):
        ws.Gains(kp=-1.0)
