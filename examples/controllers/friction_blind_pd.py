"""A friction-blind PD controller with gravity compensation: a wallslide controller plug-in.

It is eqs. (5)-(6) of the paper with the wall's friction left out (mu0 = 0):

    u1 = m (g - kp p_err - kv v_err + a_d) / cos(theta)        (thrust, N)
    u2 = J (-k_omega omega - k_theta theta_err)                (torque, N m)

with ``p_err = y - y_d``, ``v_err = v_y - v_d``, ``theta_err = theta - theta_d``. The vertical
thrust component cancels gravity and follows the reference; friction at the wall is an
unmodelled disturbance, so it shows what the paper's estimators buy (docs/controllers.md gives the
numbers). Run it with::

    wallslide run examples/pd_sine.toml

or name it in any scenario: ``[controller] type = "path/to/friction_blind_pd.py:FrictionBlindPD"``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import wallslide as ws


@dataclass(frozen=True)
class PDGains:
    """kp (1/s^2), kv (1/s): height loop; k_theta (1/s^2), k_omega (1/s): attitude loop (Table 1's values)."""

    kp: float = 5.0
    kv: float = 2.0
    k_theta: float = 30.0
    k_omega: float = 20.0

    def __post_init__(self) -> None:
        for name in ("kp", "kv", "k_theta", "k_omega"):
            if not getattr(self, name) > 0:
                raise ws.ParameterError(name, getattr(self, name), "must be > 0")


@ws.jitable
def pd_law(t, state, estimates, ref, model, gains):  # type: ignore[no-untyped-def]
    """The protocol's law: scalars (or numpy arrays) in, a Command out; no estimates."""
    y, vy, theta, omega = state[0], state[1], state[2], state[3]
    divisor = np.cos(theta)
    u1 = model.m * (model.g - gains.kp * (y - ref.y_d) - gains.kv * (vy - ref.v_d) + ref.a_d) / divisor
    u2 = model.J * (-gains.k_omega * omega - gains.k_theta * (theta - ref.theta_d))
    return ws.Command(u1, u2, divisor, ())


@dataclass(frozen=True)
class FrictionBlindPD(ws.Controller):
    """Eqs. (5)-(6) without the friction terms (the wall's friction is ignored)."""

    name = "friction-blind PD"
    Gains = PDGains
    law = staticmethod(pd_law)
