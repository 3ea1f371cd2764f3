"""The closed loop's right-hand side in continuous mode, for slides, flights in the plane and runs in space alike.

:func:`closed_loop_derivative` is what :mod:`.radau` integrates: the command of the controller in force (a
slide's law through :func:`.closed_loop.control`; a flight's phase command, the plane's or space's by the kind of
its record, :mod:`.hooks`), the actuator between it and the plant, and the rigid body's rates in the mode in
force (:func:`.hooks.rigid_body_rates`). A slide (``flight is None``) is compiled without any of the flight's code.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jitable
from ..layout import PART_NONE
from .closed_loop import Interval, control, nonfinite_part, plant_derivative
from .hooks import phase_command, rigid_body_rates


@jitable
def closed_loop_derivative(system, t, z, params, iv, dz, aux, flight):  # type: ignore[no-untyped-def]
    """Right-hand side of the continuous closed loop; ``aux`` receives ``(u1, divisor, part)``, u1 the
    applied thrust (the commanded one for the ideal actuator), part the PART_* code of the part that
    made the derivative non-finite (:func:`nonfinite_part`; 0 while it is finite: one sum checked).

    A flight (``flight`` not None, :mod:`.hybrid`) takes the command of the phase in force and the rigid
    body's rates of the mode in force; a slide (None) is compiled without either."""
    estimates = system.estimates_of(z)
    if flight is None:
        cmd, f_model = control(system, t, z, estimates, params, iv)
    else:
        cmd, f_model, _, _, _ = phase_command(system, params, flight, t, z, estimates, iv.row, iv.mu0_model)
    u1, u2, actuator_rates = system.actuate(z, cmd.u1, cmd.u2, params)
    if flight is None:
        f_plant, friction_rates = system.loop_friction(z, f_model, params)
        plant_derivative(z, u1, u2, iv.mu0_plant, f_plant, params.vehicle, dz)
        system.friction_flow(friction_rates, dz)
    else:  # the wall's own law, in the mode in force: in an approach pressed on the wall no model of it is evaluated
        f_plant = rigid_body_rates(system, z, u1, u2, iv.mu0_plant, params, flight, dz)
    system.actuator_flow(actuator_rates, dz)
    system.estimate_flow(cmd.estimate_rates, estimates, params.projection, dz)
    aux[0] = u1
    aux[1] = cmd.divisor
    sum_all = u1 + cmd.divisor
    for k in range(system.n_states()):
        sum_all += dz[k]
    aux[2] = PART_NONE if abs(sum_all) < math.inf else nonfinite_part(system, z, f_model, cmd, u1, u2, f_plant, dz,
                                                                      params)


@jitable
def rhs(system, params, tables, t, z, row, mu0_plant, mu0_model):  # type: ignore[no-untyped-def]
    """The closed loop's derivative at (t, z) with the pieces of one interval (for scipy)."""
    dz = np.empty(z.shape[0])
    aux = np.empty(3)
    closed_loop_derivative(system, t, z, params, Interval(row, mu0_plant, mu0_model), dz, aux, None)
    return dz


