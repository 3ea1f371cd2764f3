"""Optional compilation of the simulation kernels with numba.

The equations of the paper are written once, as plain functions of scalars or numpy arrays (see
:mod:`wallslide.friction`, :mod:`wallslide.dynamics`, :mod:`wallslide.control`, ...), marked
:func:`jitable`. Called from Python they are ordinary numpy functions (arrays welcome); called from a
kernel compiled with :func:`compile_kernel` they are compiled into it. With numba missing, or with
``NUMBA_DISABLE_JIT=1``, the kernels themselves run as plain Python: the same numbers, only slower.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

try:  # pragma: no cover - exercised by whichever environment runs the tests
    import numba as _numba

    HAVE_NUMBA = os.environ.get("NUMBA_DISABLE_JIT", "0") in ("", "0")
except ImportError:  # pragma: no cover
    _numba = None
    HAVE_NUMBA = False


STAMP_NAME = "wallslide-kernels.stamp"


def invalidate_stale_caches(package_dir: Path) -> bool:
    """Delete numba's on-disk kernel caches when any source file of the package changed.

    numba checks only the file that defines a cached function, so an edit to an equation module
    (say ``friction.py``) would otherwise keep running the old compiled code inside the kernels of
    ``engine/``. A digest of every ``*.py`` of the package, kept beside the caches, catches that.
    Returns True when caches were removed.
    """
    sources = sorted(package_dir.rglob("*.py"))
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()
    cache_dirs = sorted({p.parent / "__pycache__" for p in sources})
    stamp = package_dir / "__pycache__" / STAMP_NAME
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    removed = False
    for d in cache_dirs:
        for f in list(d.glob("*.nbi")) + list(d.glob("*.nbc")):
            try:
                f.unlink()
                removed = True
            except OSError:
                pass
    try:
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a read-only install: numba then caches elsewhere, and installs change every file
        pass
    return removed


if _numba is not None and HAVE_NUMBA:
    invalidate_stale_caches(Path(__file__).resolve().parent)


def jitable(func: F) -> F:
    """Mark an equation function as callable from compiled kernels (numba's ``register_jitable``).

    From Python the function is unchanged; inside a kernel numba compiles it for scalar arguments.
    """
    if _numba is None:
        return func
    from numba.extending import register_jitable

    return register_jitable(func)  # type: ignore[no-any-return]


def compile_kernel(func: F | None = None, *, parallel: bool = False) -> Any:
    """Compile ``func`` with ``numba.njit`` when numba is available, else return it unchanged.

    Usable as ``compile_kernel(f)`` or as a decorator ``@compile_kernel(parallel=True)``.
    Compilation is lazy (at first call) and cached on disk, so the cost is paid once per install.
    """

    def wrap(f: F) -> Any:
        if _numba is None:
            return f
        return _numba.njit(cache=True, nogil=True, parallel=parallel, error_model="numpy")(f)

    if func is None:
        return wrap
    return wrap(func)


if _numba is not None:
    prange = _numba.prange
else:  # pragma: no cover
    prange = range


def set_threads(workers: int) -> None:
    """Use ``workers`` threads in the parallel batch kernels (no effect without numba)."""
    if _numba is not None and HAVE_NUMBA:
        _numba.set_num_threads(max(1, min(workers, _numba.config.NUMBA_NUM_THREADS)))


def backend_name() -> str:
    """Human-readable name of the kernel backend in use, recorded in every output."""
    if HAVE_NUMBA and _numba is not None:
        return f"numba {_numba.__version__}"
    return "python (numba not available or disabled)"
