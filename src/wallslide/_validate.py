"""Checks shared by the parameter dataclasses: each failure names the key and the offending value."""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from .errors import ParameterError  # noqa: F401 - its home before wallslide.errors


def _is_number(value: Any) -> bool:
    """A real number (Python or numpy), not a bool."""
    kind = type(value)
    if kind is float or kind is int:  # the common case, without the slower ABC check
        return True
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def require_finite(key: str, value: Any) -> None:
    if not _is_number(value):
        raise ParameterError(key, value, "must be a number")
    if not math.isfinite(value):
        raise ParameterError(key, value, "must be finite")


def require_positive(key: str, value: Any) -> None:
    require_finite(key, value)
    if value <= 0:
        raise ParameterError(key, value, "must be > 0")


def require_nonnegative(key: str, value: Any) -> None:
    require_finite(key, value)
    if value < 0:
        raise ParameterError(key, value, "must be >= 0")


def require_range(key: str, value: Any, low: float, high: float, unit: str = "") -> None:
    """A finite number in [low, high]: the range in which the model's arithmetic is valid (outside it,
    overflow, underflow or a division by a vanishing quantity turn the equations into NaN)."""
    require_finite(key, value)
    if not low <= value <= high:
        u = f" {unit}" if unit else ""
        raise ParameterError(key, value, f"must lie in [{low:g}, {high:g}]{u}")


def real_array(name: str, value: Any) -> Any:
    """``np.asarray(value, dtype=float)``, refusing complex numbers by name (numpy would drop their
    imaginary parts with a ComplexWarning) and what is not numbers at all (TypeError)."""
    arr = np.asarray(value)
    if np.iscomplexobj(arr):
        raise TypeError(f"{name} must be real numbers, got complex ({arr.dtype})")
    try:
        return np.asarray(arr, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be an array of numbers, got {type(value).__name__}") from None


def one_line(message: Any, limit: int | None = None) -> str:
    """A message on one line (a plug-in's exception text may hold line breaks): its lines, stripped,
    joined by " | "; cut to ``limit`` characters with "..." if given. The one rule for every message
    the package shows on one line (the command line's errors and warnings, plug-in failures)."""
    text = " | ".join(part.strip() for part in str(message).strip().splitlines() if part.strip())
    return text if limit is None or len(text) <= limit else text[: limit - 3] + "..."


def shown_name(name: Any, limit: int = 200) -> str:
    """A file, module or plug-in name for a one-line message: cut in the middle beyond ``limit`` characters."""
    text = str(name)
    return text if len(text) <= limit else f"{text[:40]}...{text[-20:]} ({len(text)} characters)"


#: |value| at most this for lengths, heights, velocities and times that enter the equations (m, m/s, s)
MAGNITUDE = 1e6
