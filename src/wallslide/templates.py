"""Templates of plug-ins that run as they are: ``wallslide show --plugin KIND`` prints one.

A template is a complete Python file: copy it, change the law, keep the protocol
(docs/controllers.md). It needs no edit of a scenario beyond naming it: the controller's gains are
its own (their defaults are in its ``Gains``), it has no estimates, so no ``[initial]`` estimates and
no ``estimator_form``.
"""

from __future__ import annotations

CONTROLLER = '''"""A PD controller with friction feed-forward: a wallslide controller plug-in (wallslide show --plugin controller).

The plant it controls, eq. (1) of the paper, in contact with the wall (states y, v_y, theta, omega in
m, m/s, rad, rad/s; thrust u1 in N along the body "up" axis, torque u2 in N m, theta counter-clockwise,
positive tilts the thrust into the wall on the vehicle's left):

    y'     = v_y
    v_y'   = -g + (u1/m) cos(theta) - (u1 mu/m) sin(theta)
    theta' = omega
    omega' = (u2 + u1 mu sin(theta) r) / J

with the wall's normal force N = u1 sin(theta) and the friction coefficient mu = mu0 f(v_rel),
v_rel = v_y - r omega: friction pulls the cage down (-mu N) while it slides up and adds the torque
+r mu N. This law cancels both with the controller's model of them (model.mu0 and model.f, its own
belief, not the truth) and closes a PD loop on the height and on the tilt:

    u1 = m (g - kp (y - y_d) - kv (v_y - v_d) + a_d) / (cos(theta) - mu0 f sin(theta))
    u2 = J (-k_omega omega - k_theta (theta - theta_d)) - u1 mu0 f sin(theta) r

Run it as it is, on the paper's Simulation 1:

    wallslide run sine --controller my_controller.py:PDController

or name it in a scenario file (relative to that file):

    [controller]
    type = "my_controller.py:PDController"

    [gains]              # the fields of PDGains below
    kp = 5.0
"""

from dataclasses import dataclass

import numpy as np

import wallslide as ws


@dataclass(frozen=True)
class PDGains:
    """kp (1/s^2), kv (1/s): height loop; k_theta (1/s^2), k_omega (1/s): tilt loop."""

    kp: float = 5.0
    kv: float = 2.0
    k_theta: float = 30.0
    k_omega: float = 20.0

    def __post_init__(self) -> None:
        for name in ("kp", "kv", "k_theta", "k_omega"):
            if not getattr(self, name) > 0:
                raise ws.ParameterError(name, getattr(self, name), "must be > 0")


@ws.jitable
def pd_law(t, state, estimates, ref, model, gains):
    """The law: numbers in, a Command out (numba compiles it into the engine: docs/controllers.md)."""
    y, vy, theta, omega = state[0], state[1], state[2], state[3]
    mu = model.mu0 * model.f                       # the controller's belief of mu at this state
    divisor = np.cos(theta) - mu * np.sin(theta)   # must stay > 0: the engine stops the run if not
    u1 = model.m * (model.g - gains.kp * (y - ref.y_d) - gains.kv * (vy - ref.v_d) + ref.a_d) / divisor
    u2 = model.J * (-gains.k_omega * omega - gains.k_theta * (theta - ref.theta_d)) - u1 * mu * np.sin(theta) * model.r
    return ws.Command(u1, u2, divisor, ())         # no estimates: no estimate rates


@dataclass(frozen=True)
class PDController(ws.Controller):
    """A PD law on height and tilt with the model's friction fed forward (eqs. (5)-(6) of the paper's form)."""

    name = "PD with friction feed-forward"
    Gains = PDGains
    law = staticmethod(pd_law)
'''

TEMPLATES = {"controller": CONTROLLER}


def plugin_template(kind: str) -> str:
    """The Python text of the template of ``kind`` (one of :data:`TEMPLATES`)."""
    try:
        return TEMPLATES[kind]
    except KeyError:
        raise ValueError(f"no plug-in template '{kind}' (templates: {', '.join(TEMPLATES)})") from None
