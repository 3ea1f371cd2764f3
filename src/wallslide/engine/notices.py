"""What the engine says about its kernels: why numba rejected a plug-in, and that kernels are compiling.

Two jobs, both about the compile of :mod:`.kernels`:

- :func:`rejection` reads numba's error (tens of kilobytes of nested typing failures, innermost
  first) and finds the plug-in's file, line and numba's reason, so that the
  :class:`~.kernels.PythonFallbackWarning` can name them in its first line. The full text is
  appended when ``WALLSLIDE_NUMBA_VERBOSE=1``. :func:`remember` and :func:`remembered` keep the
  decision in the kernel directory, keyed by the generated module's name (a digest of the parts'
  names, their source files and the engine's sources), so that another process does not pay the
  failed compile again; an edit of the plug-in's file gives a new name and a new attempt.
- :func:`watch` announces a compile, once per combination of parts and process, before numba
  starts it: numba's ``numba:compile`` event fires only on a real compile, never when a kernel is
  loaded from numba's cache. The announcement goes to the logger ``wallslide.engine.kernels`` (level
  INFO: the library prints nothing; the command line shows it on a terminal, see
  :func:`wallslide.cli.main`) and says how long the compile took the last time on this machine,
  as measured by the same event and kept in ``compile-seconds.json`` in the kernel directory.
"""

from __future__ import annotations

import json
import logging
import os
import re
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

LOG = logging.getLogger("wallslide.engine.kernels")

#: ``WALLSLIDE_NUMBA_VERBOSE=1``: a fallback notice carries numba's full text after its first line
VERBOSE_ENV = "WALLSLIDE_NUMBA_VERBOSE"

#: seconds the first compile of each kernel took, measured by :func:`watch` itself (``WALLSLIDE_COMPILE_NOTICE=1
#: wallslide run examples/pd_sine.toml --mode continuous``, then ``--mode digital``, then ``wallslide run approach``,
#: each in a fresh combination of parts, on the project's 2-core machine shared by five sessions, numba 0.68.1): what
#: the notice says before a compile was measured in the kernel directory in use. A kernel not measured here (the
#: Gymnasium and cross-check kernels) is announced with the longest of these.
MEASURED_SECONDS = {"run_continuous": 87.0, "run_digital": 35.0, "channels": 5.0, "run_flight_continuous": 38.0}

# --- why numba rejected a plug-in ------------------------------------------------------------------------
#: a location in numba's text: ``File "x.py", line 13:`` (relative to the working directory), or
#: ``at /abs/x.py (13)`` / ``Raised from /abs/x.py (13)`` / ``defined at /abs/x.py (13)``
_FILE_LINE = re.compile(r'File "(?P<file>[^"]+)", line (?P<line>\d+):')
_AT_LINE = re.compile(r"(?:at|from) (?P<file>\S+\.py) \((?P<line>\d+)\)")
#: numba's scaffolding around the reason: the nested "no implementation of ..." frames
_BOILERPLATE = re.compile(r"^(Failed in \w+ mode pipeline|No implementation of function|>>>|There (are|is) \d+ "
                          r"candidate|- Of which|Overload (in|of) function|Intrinsic in function|With argument|"
                          r"Rejected as the implementation|TypingError: Failed in|During:|raised from|File |"
                          r"<source elided>|\^$|Known signatures|\* |Invalid use of)")


@dataclass(frozen=True)
class Rejection:
    """Where and why numba rejected a part: ``file`` and ``line`` of the plug-in's offending statement
    (None when numba's text names none outside the package), the plug-in it belongs to (``part``, e.g.
    ``controller /x/pd.py:PD``), numba's reason on one line, and numba's full text."""

    file: str | None
    line: int | None
    part: str | None
    reason: str
    source: str  #: the offending line of the file, stripped ("" if unknown)
    full: str

    def first_line(self, describe: str) -> str:
        where = f"{self.file}:{self.line}: " if self.file else ""
        what = f"the {self.part}" if self.part else describe
        code = f" (`{self.source}`)" if self.source else ""
        return (f"{where}numba cannot compile {what}: {self.reason}{code}; it runs as plain Python (much slower; "
                f"{VERBOSE_ENV}=1 shows numba's full text; docs/controllers.md says what compiles)")

    def notice(self, describe: str, remembered: bool = False) -> str:
        first = self.first_line(describe)
        if remembered:
            first += " [remembered from an earlier process: edit the file to compile it again]"
        return first + ("\n" + self.full.rstrip() if verbose() else "")


def verbose() -> bool:
    return os.environ.get(VERBOSE_ENV, "0").strip() not in ("", "0")


def rejection(err: BaseException, parts: dict[str, str], cwd: str | None = None) -> Rejection:
    """Read numba's error ``err``: ``parts`` maps each plug-in's source file (absolute) to what it is
    (``controller /x/pd.py:PD``). The location is the innermost one in a plug-in's file (else in any
    file outside the package and numba); the reason is the last line of numba's own words before it."""
    text = str(err)
    lines = text.splitlines()
    base = Path(cwd or os.getcwd())
    found: tuple[int, str, int] | None = None  # (index of the line, file, line number)
    fallback: tuple[int, str, int] | None = None
    for i, raw in enumerate(lines):
        for pattern in (_FILE_LINE, _AT_LINE):
            m = pattern.search(raw)
            if m is None:
                continue
            path = _absolute(m.group("file"), base)
            if path in parts:
                found = (i, path, int(m.group("line")))
                break
            if fallback is None and not _internal(path):
                fallback = (i, path, int(m.group("line")))
        if found is not None:
            break
    hit = found or fallback
    reason = _reason(lines, hit[0] + 1 if hit else len(lines), type(err).__name__)  # the location's line may be it
    if hit is None:
        return Rejection(None, None, None, reason, "", text)
    _, path, line = hit
    return Rejection(path, line, parts.get(path), reason, _source_line(path, line), text)


def _absolute(name: str, base: Path) -> str:
    p = Path(name)
    try:
        return str((p if p.is_absolute() else base / p).resolve())
    except OSError:
        return str(p)


def _internal(path: str) -> bool:
    """A file of the package, of numba, or a generated kernel module."""
    here = str(Path(__file__).resolve().parents[1])
    return path.startswith(here) or f"{os.sep}numba{os.sep}" in path or "wallslide_kernels_" in path or \
        path.startswith("<")


def _reason(lines: list[str], stop: int, fallback: str) -> str:
    """numba's reason: the last line before ``stop`` that is not its scaffolding (e.g. ``Cannot unify ...
    defined at x.py (12)``, or the line above ``File "x.py", line 12:``)."""
    for raw in reversed(lines[:stop]):
        line = raw.strip()
        if not line or _BOILERPLATE.match(line):
            continue
        return line
    first = next((x.strip() for x in lines if x.strip()), "")
    return first or fallback


def _source_line(path: str, line: int) -> str:
    try:
        text = Path(path).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError):
        return ""
    return text[line - 1].strip()[:120] if 0 < line <= len(text) else ""


# --- the decision, across processes ----------------------------------------------------------------------
def _record_path(directory: Path, name: str) -> Path:
    return directory / f"{name}.rejected.json"


def remember(directory: Path, name: str, rej: Rejection) -> None:
    """Keep ``rej`` for the generated module ``name`` (written atomically; an unwritable directory
    only costs the next process the failed compile)."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{name}.", suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump({"file": rej.file, "line": rej.line, "part": rej.part, "reason": rej.reason,
                       "source": rej.source, "full": rej.full}, fh)
        os.replace(tmp, _record_path(directory, name))
    except OSError:
        pass


def remembered(directory: Path, name: str) -> Rejection | None:
    """The rejection kept for module ``name``, or None (none kept, or unreadable: compile again)."""
    try:
        d = json.loads(_record_path(directory, name).read_text(encoding="utf-8"))
        return Rejection(d["file"], d["line"], d["part"], str(d["reason"]), str(d["source"]), str(d["full"]))
    except (OSError, ValueError, KeyError, TypeError):
        return None


# --- "compiling kernels for ..." -------------------------------------------------------------------------
_LOCK = threading.Lock()
_WATCHED: dict[int, tuple[Any, Any, Path]] = {}  # id(dispatcher) -> (dispatcher, parts, kernel dir)
_ANNOUNCED: set[Any] = set()
_LISTENING: list[Any] = []


def seconds_file(directory: Path) -> Path:
    return directory / "compile-seconds.json"


def expected_seconds(directory: Path, kernel: str) -> float:
    """How long compiling ``kernel`` took the last time in this kernel directory, else
    :data:`MEASURED_SECONDS`."""
    try:
        value = float(json.loads(seconds_file(directory).read_text(encoding="utf-8"))[kernel])
        if value > 0:
            return value
    except (OSError, ValueError, KeyError, TypeError):
        pass
    return MEASURED_SECONDS.get(kernel, max(MEASURED_SECONDS.values()))


def _measured(directory: Path, kernel: str, seconds: float) -> None:
    try:
        path = seconds_file(directory)
        try:
            table = json.loads(path.read_text(encoding="utf-8"))
            if not isinstance(table, dict):
                table = {}
        except (OSError, ValueError):
            table = {}
        table[kernel] = round(seconds, 1)
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=".compile-seconds.", suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(table, fh, indent=1, sort_keys=True)
        os.replace(tmp, path)
    except OSError:
        pass


def announcement(describe: str, seconds: float) -> str:
    return f"compiling kernels for {describe} (first time, about {seconds:.0f} s)"


def watch(kernels: Any, directory: Path) -> None:
    """Announce the first compile of any kernel of ``kernels`` (a :class:`~.kernels.Kernels`) and
    measure it. Needs numba (the caller checks)."""
    from numba.core.registry import CPUDispatcher

    with _LOCK:
        if not _LISTENING:
            from numba.core import event

            listener = _new_listener()
            event.register("numba:compile", listener)
            _LISTENING.append(listener)
        for value in vars(kernels).values():
            if isinstance(value, CPUDispatcher):
                _WATCHED[id(value)] = (value, kernels.parts, directory)


def _new_listener() -> Any:
    """A listener of numba's ``numba:compile`` events for the watched kernels (the outermost compile of
    each: nested dispatchers are not watched)."""
    from numba.core import event

    class Listener(event.Listener):  # type: ignore[misc]
        def __init__(self) -> None:
            self.started: dict[int, float] = {}

        def on_start(self, ev: Any) -> None:
            try:  # never disturb numba's compile
                self._start(ev)
            except Exception:  # noqa: BLE001
                pass

        def on_end(self, ev: Any) -> None:
            try:
                self._end(ev)
            except Exception:  # noqa: BLE001
                pass

        def _start(self, ev: Any) -> None:
            watched = _WATCHED.get(id(ev.data.get("dispatcher")))
            if watched is None:
                return
            dispatcher, parts, directory = watched
            self.started[id(dispatcher)] = time.perf_counter()
            with _LOCK:
                if parts in _ANNOUNCED:
                    return
                _ANNOUNCED.add(parts)
            LOG.info(announcement(parts.describe(), expected_seconds(directory, dispatcher.py_func.__name__)))

        def _end(self, ev: Any) -> None:
            watched = _WATCHED.get(id(ev.data.get("dispatcher")))
            if watched is None:
                return
            dispatcher, _, directory = watched
            start = self.started.pop(id(dispatcher), None)
            # numba 0.68's Event.is_failed is inverted; the exception details are what it reads
            if start is not None and getattr(ev, "_exc_details", None) is None:
                _measured(directory, dispatcher.py_func.__name__, time.perf_counter() - start)

    return Listener()
