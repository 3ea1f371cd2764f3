"""The paper's adaptive controller with sigma-modification instead of the projection: a plug-in.

Eqs. (8)-(9) and the estimator laws (14)-(15) (derivation-consistent form), with the smooth
projection (10)-(11) replaced by the leakage term of Ioannou's sigma-modification (Ioannou and
Kokotovic, "Instability analysis and improvement of robustness of adaptive control", Automatica 20
(1984); Ioannou and Sun, *Robust Adaptive Control*, 1996, Sect. 8.4.1)::

    mu1_hat' = x1 - sigma1 (mu1_hat - mu_prior)
    mu2_hat' = x2 - sigma2 (mu2_hat - mu_prior)

The leakage keeps the estimates bounded without a projection, whatever the excitation, at the cost
of a bias: in steady sliding the estimates settle where ``x_i = sigma_i (mu_i_hat - mu_prior)``
rather than at mu0 (docs/controllers.md measures it). The divisor of eq. (8),
``cos(theta) - mu1_hat f sin(theta)``, is not protected by any bound here: the engine's divisor
check is what guards it. Run it with::

    wallslide run examples/sigma_sine.toml
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import wallslide as ws
from wallslide.controllers.adaptive import mu1_law, mu2_law
from wallslide.controllers.known_friction import thrust, torque
from wallslide.layout import OMEGA, THETA, VY, Y


@dataclass(frozen=True)
class SigmaGains(ws.Gains):
    """The paper's gains (:class:`wallslide.Gains`) and the leakage: sigma1, sigma2 (1/s) and the
    value the estimates leak towards, mu_prior."""

    sigma1: float = 0.1
    sigma2: float = 0.1
    mu_prior: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("sigma1", "sigma2"):
            if not getattr(self, name) >= 0:
                raise ws.ParameterError(name, getattr(self, name), "must be >= 0")


@ws.jitable
def sigma_law(t, state, estimates, ref, model, gains):  # type: ignore[no-untyped-def]
    """(8)-(9) with the estimates, and the leaky laws (14)-(15) as the estimate rates."""
    theta = state[THETA]
    omega = state[OMEGA]
    p_err = state[Y] - ref.y_d
    v_err = state[VY] - ref.v_d
    theta_err = theta - ref.theta_d
    f = model.f
    u1, divisor = thrust(p_err, v_err, ref.a_d, theta, estimates[0], f, model.m, model.g, gains.kp, gains.kv)
    u2 = torque(u1, theta, theta_err, omega, estimates[1], f, model.J, model.r, gains.k_theta, gains.k_omega)
    x1 = mu1_law(p_err, v_err, ref.a_d, theta, f, divisor, model.g, gains.k2, gains.kp, gains.kv, gains.ke1)
    x2 = mu2_law(u1, theta, theta_err, omega, f, model.J, model.r, gains.k4, gains.ke2)
    x1 = x1 - gains.sigma1 * (estimates[0] - gains.mu_prior)
    x2 = x2 - gains.sigma2 * (estimates[1] - gains.mu_prior)
    return ws.Command(u1, u2, divisor, (x1, x2))


def _with_leakage(g: ws.Gains) -> SigmaGains:
    return SigmaGains(**{f.name: getattr(g, f.name) for f in fields(ws.Gains)})


@dataclass(frozen=True)
class SigmaModificationController(ws.Controller):
    """The adaptive controller of Proposition 2 with sigma-modification (leakage) estimators."""

    name = "sigma-modification"
    Gains = SigmaGains
    estimates = ("mu1_hat", "mu2_hat")
    presets = {name: (_with_leakage(g), None) for name, (g, _) in ws.PRESETS.items()}
    default_preset = "certified"
    law = staticmethod(sigma_law)
