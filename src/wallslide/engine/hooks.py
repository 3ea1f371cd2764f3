"""The hooks the engine's loops call for a flight, each one function for both kinds of run (:mod:`.kinds`): the
plane's (:mod:`.hybrid`, :mod:`wallslide.supervisor`) for a :class:`.hybrid.Flight`, space's (:mod:`.spatial`)
for a :class:`.spatial.Space`. A slide (``flight is None``) calls none of them.

Three hooks are new for both kinds: :func:`sample_channels` (digital mode's channels at an output sample),
:func:`settle_state` (after each step: nothing in the plane; in space the quaternion renormalised and the cage
put on its active planes) and :func:`release_if_pulled` (continuous mode, at an interval's start: a command
that pulls the cage off detaches it).
"""

from __future__ import annotations

import numpy as np

from .._jit import jitable
from ..layout import MODE_CONTACT, THETA
from ..supervisor import phase_command as _planar_phase_command
from .hybrid import body_flow as _h_body_flow, contact_switch as _h_contact_switch, detach as _h_detach
from .hybrid import detach_if_pulled as _h_detach_if_pulled, flight_outputs as _h_flight_outputs
from .hybrid import flight_sample_command as _h_flight_sample_command, guard_value as _h_guard_value
from .hybrid import impact as _h_impact, rigid_body_rates as _h_rigid_body_rates, start_flight as _h_start_flight
from .hybrid import supervise_at as _h_supervise_at, write_channels as _h_write_channels
from .kinds import by_flight
from .spatial import body_flow as _s_body_flow, contact_switch as _s_contact_switch, detach as _s_detach
from .spatial import detach_if_pulled as _s_detach_if_pulled, flight_outputs as _s_flight_outputs
from .spatial import flight_sample_command as _s_flight_sample_command, guard_value as _s_guard_value
from .spatial import impact as _s_impact, phase_command as _s_phase_command, release_if_pulled as _s_release_if_pulled
from .spatial import rigid_body_rates as _s_rigid_body_rates, sample_channels as _s_sample_channels
from .spatial import settle_state as _s_settle_state
from .spatial import start_flight as _s_start_flight, supervise_at as _s_supervise_at


@jitable
def _planar_sample_channels(system, params, flight, row, z, cmd, x_d, y_d, theta_ref, u1):  # type: ignore[no-untyped-def]
    _h_write_channels(flight, row, z, cmd.u1, cmd.u2, x_d, y_d, theta_ref, u1)


@jitable
def _planar_phase_command_called(system, params, flight, t, zc, estimates, row, mu0_model):  # type: ignore[no-untyped-def]
    # the plane's phase command is inlined where it is called directly; a hook calls it through this function
    # (numba cannot inline an overload into a hook's ``*args`` call)
    return _planar_phase_command(system, params, flight, t, zc, estimates, row, mu0_model)


@jitable
def _planar_settle_state(system, params, flight, z):  # type: ignore[no-untyped-def]
    return None


@jitable
def _planar_release_if_pulled(system, params, flight, t, z, aux):  # type: ignore[no-untyped-def]
    if int(flight.sv.mode) == MODE_CONTACT and aux[0] * np.sin(z[THETA]) < 0.0:
        _h_detach(system, params, flight, t, z)


body_flow = by_flight(_h_body_flow, _s_body_flow, 7)
guard_value = by_flight(_h_guard_value, _s_guard_value, 2)
impact = by_flight(_h_impact, _s_impact, 3)
detach = by_flight(_h_detach, _s_detach, 2)
detach_if_pulled = by_flight(_h_detach_if_pulled, _s_detach_if_pulled, 2)
start_flight = by_flight(_h_start_flight, _s_start_flight, 2)
supervise_at = by_flight(_h_supervise_at, _s_supervise_at, 3)
flight_sample_command = by_flight(_h_flight_sample_command, _s_flight_sample_command, 3)
phase_command = by_flight(_planar_phase_command_called, _s_phase_command, 2)
flight_outputs = by_flight(_h_flight_outputs, _s_flight_outputs, 2)
rigid_body_rates = by_flight(_h_rigid_body_rates, _s_rigid_body_rates, 6)
contact_switch = by_flight(_h_contact_switch, _s_contact_switch, 0)
sample_channels = by_flight(_planar_sample_channels, _s_sample_channels, 2)
settle_state = by_flight(_planar_settle_state, _s_settle_state, 2)
release_if_pulled = by_flight(_planar_release_if_pulled, _s_release_if_pulled, 2)
