"""Invariants checked after every run, on its output samples: a violated one is an event, never a
silent ``completed``.

- Property 1 of the projection (Definition 1): the estimates of a projected controller that start
  inside ``B + varsigma`` stay inside it. The continuous law guarantees it; a loose integration
  or a too-slow sample rate can break it numerically.

Finite states are checked by the kernels themselves at every step (``diverged``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..layout import BOUND_TOLERANCE, EV_ESTIMATE_BOUND


def check_projection_bound(scenarios: Sequence[Any], t_out: NDArray[np.float64], z_out: NDArray[np.float64],
                           events: NDArray[np.float64]) -> None:
    """Record, per run (leading axis of ``z_out``, (N, T, n)), the first output time at which an estimate
    of a projected controller lies beyond ``B + varsigma`` by more than BOUND_TOLERANCE."""
    ctl = scenarios[0].controller
    if not type(ctl).projected or not type(ctl).estimates:
        return
    est = z_out[:, :, scenarios[0].layout.estimates]
    bounds = np.array([s.controller.projection.bound for s in scenarios])
    with np.errstate(invalid="ignore"):
        outside = np.any(np.abs(est) > bounds[:, None, None] + BOUND_TOLERANCE, axis=2)  # NaN (stopped) is False
    for i in np.flatnonzero(outside.any(axis=1)):
        events[i, EV_ESTIMATE_BOUND] = t_out[int(np.argmax(outside[i]))]
