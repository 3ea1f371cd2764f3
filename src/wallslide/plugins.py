"""Naming plug-ins (controllers, friction laws) in scenario files.

A plug-in is a class. A scenario names it by one of

- a built-in name (``adaptive``, ``magic_formula``, ...), looked up in the registry of its kind;
- the name of a package entry point in the kind's group (``wallslide.controllers``,
  ``wallslide.friction_laws``), for plug-ins installed as packages;
- ``module:Class``, where ``module`` is importable, or a file ``module.py`` in the scenario file's
  directory or the current directory;
- ``path/to/file.py:Class`` (relative to the scenario file's directory, or absolute).

Resolution returns the class and a *canonical* spec that finds the same class again from anywhere
(an absolute path for files), which is what written configurations record.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import re
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path
from types import ModuleType
from typing import Any

from ._validate import one_line as _one_line, shown_name
from .errors import PluginError




@dataclass(frozen=True)
class Resolved:
    """A resolved plug-in: its class, a spec that finds it from anywhere, and its source file."""

    cls: type
    spec: str
    source: Path | None  #: the file defining the class (None for built-ins); its digest keys the kernel cache

    @property
    def source_digest(self) -> str:
        return file_digest(self.source) if self.source is not None else ""


def file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


#: the longest plug-in spec ("path/to/file.py:Class"): a path of at most 4096 bytes and a class name
MAX_SPEC = 4096
_MODULE_NAME = re.compile(r"^[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*$")


def _import_file(path: Path) -> ModuleType:
    """Import a Python file as a module (its directory goes on ``sys.path``, so it may import its
    siblings); the module is cached under a name derived from its absolute path."""
    path = path.resolve()
    name = f"wallslide_plugin_{hashlib.sha256(str(path).encode()).hexdigest()[:12]}_{path.stem}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise PluginError(f"cannot import '{path}'")
    module = importlib.util.module_from_spec(spec)
    directory = str(path.parent)
    if directory not in sys.path:
        sys.path.insert(0, directory)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except (Exception, SystemExit) as err:  # the user's module failed (or exited): one line, with the original error
        del sys.modules[name]
        raise PluginError(f"importing '{path}' failed: {type(err).__name__}: {one_line(err)}") from None
    return module


def one_line(err: BaseException, limit: int = 300) -> str:
    """An exception's message on one line, at most ``limit`` characters (:func:`wallslide._validate.one_line`)."""
    return _one_line(err, limit)


def plugin_frame(err: BaseException) -> str | None:
    """``file:line (in function)`` of the innermost frame of ``err``'s traceback outside the package (where a
    plug-in raised; numba keeps the frame of a ``raise`` in compiled code), or None if it is the package's."""
    import traceback

    package = str(Path(__file__).resolve().parent)
    frames = traceback.extract_tb(err.__traceback__)
    if not frames:
        return None
    last = frames[-1]
    if str(Path(last.filename).resolve()).startswith(package) or "wallslide_kernels_" in last.filename:
        return None
    return f"{last.filename}:{last.lineno} (in {last.name})"


def _attribute(module: ModuleType, attr: str, where: str) -> Any:
    try:
        return getattr(module, attr)
    except AttributeError:
        public = sorted(n for n, v in vars(module).items() if isinstance(v, type) and not n.startswith("_"))
        raise PluginError(f"'{where}' has no '{attr}' (its classes: {', '.join(public) or 'none'})") from None


_SPECS: dict[type, str] = {}


def spec_of(cls: type, builtins: Mapping[str, str]) -> str:
    """The spec that finds ``cls`` again from anywhere: its registered name, the canonical spec it
    was resolved by, or ``module:Class`` for a class defined in an importable module."""
    target = f"{cls.__module__}:{cls.__qualname__}"
    for name, where in builtins.items():
        if where == target:
            return name
    return _SPECS.get(cls, target)


def resolve(spec: str, kind: str, builtins: Mapping[str, str], group: str, base_dir: Path | None = None) -> Resolved:
    """Find the class named by ``spec`` (see the module docstring). ``kind`` names the plug-in kind
    in error messages ("controller", "friction law")."""
    if not isinstance(spec, str) or not spec.strip():
        raise PluginError(f"a {kind} name must be a non-empty string, got {spec!r}")
    spec = spec.strip()
    if "\x00" in spec or len(spec) > MAX_SPEC or any(len(p.encode()) > 255 for p in re.split(r"[/.:]", spec)):
        raise PluginError(f"a {kind} name must be at most {MAX_SPEC} characters, each part of a file or module "
                          f"name at most 255 bytes, no NUL: got '{shown_name(spec)}'")
    if spec in builtins:
        module_name, attr = builtins[spec].split(":")
        return Resolved(getattr(importlib.import_module(module_name), attr), spec, None)
    if ":" not in spec:
        for ep in entry_points(group=group):
            if ep.name == spec:
                try:
                    cls = ep.load()
                except Exception as err:
                    raise PluginError(f"loading the {kind} entry point '{spec}' failed: {type(err).__name__}: "
                                      f"{err}") from None
                return _record(Resolved(cls, spec, _source_of(cls)))
        known = sorted(builtins) + sorted(ep.name for ep in entry_points(group=group))
        raise PluginError(f"unknown {kind} '{spec}' (built-in: {', '.join(known)}; or 'module:Class', "
                          "'file.py:Class')")
    where, attr = spec.rsplit(":", 1)
    if not attr.isidentifier():
        raise PluginError(f"'{spec}': '{attr}' is not a class name")
    path = Path(where)
    candidates = []
    if where.endswith(".py"):
        candidates = [path] if path.is_absolute() else [(base_dir or Path.cwd()) / path, Path.cwd() / path]
    elif _MODULE_NAME.match(where):
        local = Path(*where.split(".")).with_suffix(".py")
        candidates = [d / local for d in ((base_dir,) if base_dir else ()) + (Path.cwd(),)]
    else:
        raise PluginError(f"'{spec}': expected 'module:Class' or 'file.py:Class'")
    for cand in candidates:
        if _is_file(cand):
            module = _import_file(cand)
            cls = _attribute(module, attr, str(cand))
            return _record(Resolved(cls, f"{cand.resolve()}:{attr}", cand.resolve()))
    if where.endswith(".py"):
        raise PluginError(f"'{spec}': no such file '{candidates[0]}'")
    try:
        module = importlib.import_module(where)
    except ModuleNotFoundError as err:
        if err.name is not None and where.startswith(err.name):
            raise PluginError(f"'{spec}': no module '{where}' (looked for {where.replace('.', '/')}.py beside the "
                              "scenario file, in the current directory, and on the Python path)") from None
        raise PluginError(f"importing '{where}' failed: {type(err).__name__}: {err}") from None
    except Exception as err:
        raise PluginError(f"importing '{shown_name(where)}' failed: {type(err).__name__}: {err}") from None
    cls = _attribute(module, attr, where)
    return _record(Resolved(cls, spec, _source_of(cls)))


def check_units(cls: Any, names: str, units: str, where: str) -> None:
    """One line unless a part's ``units`` (e.g. ``state_units``) is empty (undeclared: "1" each) or a
    string per name of ``names`` (e.g. ``states``)."""
    given, expected = getattr(cls, units, ()), getattr(cls, names, ())
    if given == () or given is None:
        return
    if not (isinstance(given, tuple) and len(given) == len(expected) and all(isinstance(u, str) for u in given)):
        raise PluginError(f"{where}: {units} = {given!r} must be a tuple of one unit string per name of {names} "
                          f"{tuple(expected)!r}")


def _is_file(path: Path) -> bool:
    """``path.is_file()``, False where the file system cannot even look (a name too long, a loop)."""
    try:
        return path.is_file()
    except OSError:
        return False


def _record(res: Resolved) -> Resolved:
    if isinstance(res.cls, type):
        _SPECS[res.cls] = res.spec
    return res


def _source_of(cls: Any) -> Path | None:
    module = sys.modules.get(getattr(cls, "__module__", ""), None)
    file = getattr(module, "__file__", None)
    if file is None or "wallslide" == getattr(cls, "__module__", "").split(".")[0]:
        return None
    return Path(file).resolve()
