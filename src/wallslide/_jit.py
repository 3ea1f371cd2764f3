"""Optional compilation of the simulation kernels with numba.

The equations of the paper are written once, as plain functions of scalars or numpy arrays (see
:mod:`wallslide.friction`, :mod:`wallslide.dynamics`, :mod:`wallslide.controllers`, ...), marked
:func:`jitable`. Called from Python they are ordinary numpy functions (arrays welcome); called from a
kernel compiled with :func:`compile_kernel` they are compiled into it. With numba missing, or with
``NUMBA_DISABLE_JIT=1``, the kernels themselves run as plain Python: the same numbers, only slower.
"""

from __future__ import annotations

import functools
import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

#: why numba could not be imported (None when it was, or when it is disabled by NUMBA_DISABLE_JIT)
NUMBA_IMPORT_ERROR: str | None = None
try:  # pragma: no cover - exercised by whichever environment runs the tests
    import numba as _numba

    HAVE_NUMBA = os.environ.get("NUMBA_DISABLE_JIT", "0") in ("", "0")
except Exception as _err:  # pragma: no cover - not installed, or broken (e.g. built for another numpy)
    _numba = None
    HAVE_NUMBA = False
    NUMBA_IMPORT_ERROR = f"{type(_err).__name__}: {_err}".splitlines()[0][:200]


_DIGEST: list[str] = []


PACKAGE_DIR = Path(__file__).resolve().parent


def _package_module_file(name: str, root: Path = PACKAGE_DIR) -> Path | None:
    """The source file of module ``name`` of the package in ``root`` (``wallslide.x.y``), or None."""
    path = root.joinpath(*name.split(".")[1:])
    for candidate in (path / "__init__.py", path.with_suffix(".py")):
        if candidate.is_file():
            return candidate
    return None


def _package_imports(name: str, source: str, is_package: bool = False, root: Path = PACKAGE_DIR) -> set[str]:
    """The modules of this package that ``source`` (module ``name``) imports, absolute or relative (parsed once
    per process for each text: the kernel cache's key reads every module a kernel reaches, at every lookup)."""
    return set(_package_imports_of(name, source, is_package, root))


@functools.lru_cache(maxsize=1024)
def _package_imports_of(name: str, source: str, is_package: bool, root: Path) -> frozenset[str]:
    import ast

    here = name if is_package else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "wallslide")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".")[: len(here.split(".")) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module.split(".")[0] != "wallslide":
                continue
            submodules = {f"{module}.{a.name}" for a in node.names if _package_module_file(f"{module}.{a.name}", root)}
            found.update(submodules)
            if len(submodules) < len(node.names):  # names defined (or re-exported) by the module itself
                found.add(module)
    return frozenset(found)


def reached_sources(source: str, modules: tuple[str, ...] = (), root: Path = PACKAGE_DIR) -> dict[str, Path]:
    """The package's modules (name -> file) that ``source`` (a generated kernel module) and
    ``modules`` reach by import, transitively, read from the sources in ``root``.

    A package's ``__init__.py`` counts when something imports a name it defines or re-exports, not
    merely because a submodule of it is imported.
    """
    todo = sorted(_package_imports("__kernels__", source, root=root) | set(modules))
    files: dict[str, Path] = {}
    while todo:
        name = todo.pop()
        if name in files or (file := _package_module_file(name, root)) is None:
            continue
        files[name] = file
        todo.extend(_package_imports(name, file.read_text(encoding="utf-8"), file.name == "__init__.py", root))
    return files


def reached_sources_digest(source: str, modules: tuple[str, ...] = (), root: Path = PACKAGE_DIR) -> str:
    """A digest of :func:`reached_sources`: it keys the kernel cache, so that an edit of a module no
    kernel imports (the command line, the reports, the plots, a docstring of the configuration)
    recompiles nothing, while an edit of anything a kernel compiles gives new kernels."""
    files = reached_sources(source, modules, root)
    digest = hashlib.sha256()
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + files[name].read_bytes() + b"\0")
    return digest.hexdigest()


def package_digest() -> str:
    """A digest of every source file of the package (it keys the kernel cache: any edit gives new kernels)."""
    if not _DIGEST:
        sources = sorted(Path(__file__).resolve().parent.rglob("*.py"))
        _DIGEST.append(hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest())
    return _DIGEST[0]


def jitable(func: F) -> F:
    """Mark a function as callable from compiled kernels (numba's ``register_jitable``).

    From Python the function is unchanged; inside a kernel numba compiles it for the argument types
    it meets there. Control laws and friction shapes of plug-ins are marked with it too.
    """
    if _numba is None or getattr(func, "__wallslide_jitable__", False):
        return func
    from numba.extending import register_jitable

    out = register_jitable(func)
    try:
        out.__wallslide_jitable__ = True  # type: ignore[attr-defined]
    except AttributeError:  # pragma: no cover - a builtin
        pass
    return out  # type: ignore[no-any-return]


def jitable_inline(func: F) -> F:
    """:func:`jitable`, inlined into its callers by numba itself (for small helpers of the hot loops
    whose call overhead LLVM would otherwise keep: many array arguments)."""
    if _numba is None:
        return func
    from numba.extending import register_jitable

    return register_jitable(inline="always")(func)  # type: ignore[no-any-return]


def as_jitable(func: Any) -> Any:
    """``func`` in a form a kernel can call: a numba dispatcher as it is, anything else through
    :func:`jitable` (whether it compiles is found out when the kernel does)."""
    if _numba is not None:
        from numba.core.registry import CPUDispatcher

        if isinstance(func, CPUDispatcher):
            return func
    return jitable(func)


def compile_kernel(func: F | None = None, *, parallel: bool = False, cache: bool = True) -> Any:
    """Compile ``func`` with ``numba.njit`` when numba is available, else return it unchanged.

    Usable as ``compile_kernel(f)`` or as a decorator ``@compile_kernel(parallel=True)``.
    Compilation is lazy (at first call) and, with ``cache``, cached on disk beside the function's
    file, so the cost is paid once per install.
    """

    def wrap(f: F) -> Any:
        if _numba is None:
            return f
        return _numba.njit(cache=cache, nogil=True, parallel=parallel, error_model="numpy")(f)

    if func is None:
        return wrap
    return wrap(func)


if _numba is not None:
    prange = _numba.prange
    literal_unroll = _numba.literal_unroll
else:  # pragma: no cover
    prange = range

    def literal_unroll(container: Any) -> Any:
        return container


def _usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


_THREADS = [_usable_cores()]


def set_threads(workers: int) -> None:
    """Run batches on ``workers`` threads (default: the usable cores). Plain-Python kernels hold the GIL,
    so without numba this only changes how runs are chunked, not their results."""
    _THREADS[0] = max(1, int(workers))


def threads() -> int:
    """The number of threads batches run on (see :func:`set_threads`); 1 for plain-Python kernels."""
    return _THREADS[0] if HAVE_NUMBA else 1


def backend_name() -> str:
    """Human-readable name of the kernel backend in use, recorded in every output."""
    if HAVE_NUMBA and _numba is not None:
        return f"numba {_numba.__version__}"
    return "python (numba not available or disabled)"


def read_flag(flag):  # type: ignore[no-untyped-def]
    """``flag[0]``, read afresh from memory at every call, also from compiled code (an atomic load that
    the compiler may not hoist out of a loop): how a kernel sees a stop request that another thread
    writes while it runs (:mod:`wallslide.engine.stop`)."""
    return flag[0]


def borrowed(buffer, start, shape):  # type: ignore[no-untyped-def]
    """``buffer[start : start + size]`` as an array of ``shape``, a view the compiled code does not
    reference-count.

    numba counts the references of every array passed to a function it does not inline (an atomic
    increment at entry, a decrement at exit): in the integrator's inner loop, where the right-hand
    side, Newton and the LU solves take a dozen work arrays per call, that was a third of a run's
    time. A view made here has no owner of its own (numba's ``carray``), so nothing is counted, and
    nothing keeps ``buffer`` alive for it: numba frees an array after the last statement that names
    it, so the buffer itself must be named at or after the views' last use. The engine passes it
    down as an argument of the function that uses the views (see
    :func:`wallslide.engine.continuous.integrate_run`, :func:`wallslide.engine.digital.sample_run`),
    and reads results back from the buffer, not from a view. From Python it is an ordinary numpy
    view (which does keep its buffer alive).
    """
    size = 1
    for s in (shape if isinstance(shape, tuple) else (shape,)):
        size *= int(s)
    return buffer[start:start + size].reshape(shape)


def borrowed_view(array):  # type: ignore[no-untyped-def]
    """``array`` itself (C-contiguous) as a view the compiled code does not reference-count (see
    :func:`borrowed`), for the arrays a run's inner functions take at every step whose owner outlives the
    run (an argument of the kernel, or a local array the kernel names after the run). From Python it is
    ``array``."""
    return array


if _numba is not None and HAVE_NUMBA:
    from numba.core import types as _types
    from numba.extending import intrinsic as _intrinsic, overload as _overload

    @_intrinsic
    def _element_pointer(typingctx: Any, array: Any, start: Any) -> Any:
        """The address of ``array.flat[start]`` as a typed pointer (no bounds check: the caller's job)."""

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            ary = context.make_array(signature.args[0])(context, builder, args[0])
            return builder.gep(ary.data, [args[1]])

        return _types.CPointer(array.dtype)(array, start), codegen

    @_intrinsic
    def _load_first(typingctx: Any, array: Any) -> Any:
        """``array.flat[0]`` by a monotonic atomic load (never cached in a register)."""

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            ary = context.make_array(signature.args[0])(context, builder, args[0])
            return builder.load_atomic(ary.data, "monotonic", context.get_abi_alignment(ary.data.type.pointee))

        return array.dtype(array), codegen

    @_overload(read_flag)
    def _read_flag_compiled(flag):  # type: ignore[no-untyped-def]
        def impl(flag):  # type: ignore[no-untyped-def]
            return _load_first(flag)

        return impl

    @_overload(borrowed)
    def _borrowed_compiled(buffer, start, shape):  # type: ignore[no-untyped-def]
        def impl(buffer, start, shape):  # type: ignore[no-untyped-def]
            return _numba.carray(_element_pointer(buffer, start), shape)

        return impl

    @_overload(borrowed_view)
    def _borrowed_view_compiled(array):  # type: ignore[no-untyped-def]
        def impl(array):  # type: ignore[no-untyped-def]
            return _numba.carray(_element_pointer(array, 0), array.shape)

        return impl
