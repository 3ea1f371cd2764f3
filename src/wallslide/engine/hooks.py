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
from . import hybrid as _h
from . import spatial as _s
from .kinds import by_flight


@jitable
def _planar_sample_channels(system, params, flight, row, z, cmd, x_d, y_d, theta_ref, u1):  # type: ignore[no-untyped-def]
    _h.write_channels(flight, row, z, cmd.u1, cmd.u2, x_d, y_d, theta_ref, u1)


@jitable
def _planar_settle_state(system, params, flight, z):  # type: ignore[no-untyped-def]
    return None


@jitable
def _planar_release_if_pulled(system, params, flight, t, z, aux):  # type: ignore[no-untyped-def]
    if int(flight.sv.mode) == MODE_CONTACT and aux[0] * np.sin(z[THETA]) < 0.0:
        _h.detach(system, params, flight, t, z)


body_flow = by_flight(_h.body_flow, _s.body_flow, 7)
guard_value = by_flight(_h.guard_value, _s.guard_value, 2)
impact = by_flight(_h.impact, _s.impact, 3)
detach = by_flight(_h.detach, _s.detach, 2)
detach_if_pulled = by_flight(_h.detach_if_pulled, _s.detach_if_pulled, 2)
start_flight = by_flight(_h.start_flight, _s.start_flight, 2)
supervise_at = by_flight(_h.supervise_at, _s.supervise_at, 3)
flight_sample_command = by_flight(_h.flight_sample_command, _s.flight_sample_command, 3)
phase_command = by_flight(_planar_phase_command, _s.phase_command, 2)
flight_outputs = by_flight(_h.flight_outputs, _s.flight_outputs, 2)
polynomial_guard = by_flight(_h.polynomial_guard, _s.polynomial_guard, 2)
sample_channels = by_flight(_planar_sample_channels, _s.sample_channels, 2)
settle_state = by_flight(_planar_settle_state, _s.settle_state, 2)
release_if_pulled = by_flight(_planar_release_if_pulled, _s.release_if_pulled, 2)
