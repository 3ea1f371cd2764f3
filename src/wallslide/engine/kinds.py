"""Which kind of run a hook serves: the plane's flight (:mod:`.hybrid`) or the vehicle in space (:mod:`.spatial`).

The engine's loops (:func:`.digital.sample_loop` with :func:`.digital.hybrid_hold`, :func:`.continuous.integrate`
with :mod:`.radau`) take a ``flight`` argument: ``None`` for a slide (numba prunes ``flight is None`` and a
slide's kernels compile none of the hooks), a :class:`.hybrid.Flight` for a flight in the plane, a
:class:`.spatial.Space` for the caged quadrotor in space. The hooks they call (the rigid body's rates in the
mode in force, the guards, the reset maps, the supervisor, the channels) are chosen here by the type of that
argument, at compile time: :func:`by_flight` makes one function of a planar and a spatial implementation,
and a kernel compiles only the one its record asks for (as plain Python, the same choice by ``isinstance``).
So the plane's kernels stay what they were, and space is one more kind of record the same loops take.

:func:`total` is the other difference the loops see: a command's moment is the plane's torque u2 (a float,
N m) or space's moment vector (a 3-tuple, N m, body frame); ``total`` sums it for the loops' finiteness
checks (a float is returned as it is, so the plane's arithmetic is unchanged).
"""

from __future__ import annotations

import inspect
from typing import Any, Callable

import numpy as np

from .._jit import HAVE_NUMBA

SPATIAL_RECORDS: list[type] = []  #: the record types that select the spatial hooks (:class:`.spatial.Space`)


def _is_spatial_type(numba_type: Any) -> bool:
    from numba.core import types

    return isinstance(numba_type, types.BaseNamedTuple) and numba_type.instance_class in SPATIAL_RECORDS


def by_flight(planar: Callable[..., Any], spatial: Callable[..., Any], position: int) -> Callable[..., Any]:
    """One hook of the loops: ``spatial(...)`` when the argument at ``position`` (the ``flight`` argument) is a
    spatial record, else ``planar(...)``; chosen at compile time in a kernel, where the hook is inlined into its
    caller (a direct call of the chosen function, as if the loop named it). The hook takes ``planar``'s
    arguments by name, written out: numba inlines no call with ``*args``."""
    names = list(inspect.signature(planar).parameters)
    args = ", ".join(names)
    namespace: dict[str, Any] = {"planar": planar, "spatial": spatial, "SPATIAL_RECORDS": SPATIAL_RECORDS}
    exec(f"def hook({args}):\n"  # noqa: S102 - the hook's own source, from planar's parameter names
         f"    return (spatial if type({names[position]}) in SPATIAL_RECORDS else planar)({args})\n", namespace)
    hook = namespace["hook"]
    hook.__name__ = getattr(planar, "__name__", "hook")
    hook.__doc__ = f"{getattr(planar, '__doc__', '')}\n\nIn space: :func:`{spatial.__module__}.{spatial.__name__}`."
    if HAVE_NUMBA:
        from numba.extending import overload

        exec(f"def choose({args}):\n"  # noqa: S102
             f"    chosen = spatial if is_spatial({names[position]}) else planar\n"
             f"    def impl({args}):\n"
             f"        return chosen({args})\n"
             f"    return impl\n", {**namespace, "is_spatial": _is_spatial_type}, namespace)
        overload(hook, inline="always")(namespace["choose"])
    return hook


def planar_torque(u2: Any) -> Any:
    """The plane's torque u2 (N m) as it is; NaN for space's moment vector.

    numba prunes ``if flight is None:`` only when ``flight`` is None: for a run in space the loops' slide branches
    are type-checked too (never run), and the plane's eq. (1) in them then meets a moment vector."""
    return u2 if not isinstance(u2, tuple) else float("nan")


def _total_python(x: Any) -> Any:
    if isinstance(x, tuple):
        s = 0.0
        for v in x:
            s += v
        return s
    return x


def total(x: Any) -> Any:
    """``x`` itself for a float (the plane's torque), the sum of its entries for a tuple (space's moment)."""
    return _total_python(x)


if HAVE_NUMBA:
    from numba.extending import overload as _overload

    @_overload(planar_torque)
    def _planar_torque(u2):  # type: ignore[no-untyped-def]
        from numba.core import types

        if isinstance(u2, types.BaseTuple):
            return lambda u2: np.nan
        return lambda u2: u2

    @_overload(total)
    def _total(x):  # type: ignore[no-untyped-def]
        from numba.core import types

        if isinstance(x, types.BaseTuple):
            def impl(x):  # type: ignore[no-untyped-def]
                s = 0.0
                for k in range(len(x)):
                    s += x[k]
                return s

            return impl
        return lambda x: x
