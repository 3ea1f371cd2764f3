"""Where scenario text comes from: the built-in scenarios by name, and files read safely.

A scenario or gains file is read only if it is a regular file of at most :data:`MAX_FILE_BYTES`
(not a directory, device, FIFO or socket, which could block or never end); every refusal is one
:class:`~wallslide.errors.ConfigError` naming the file.
"""

from __future__ import annotations

import os
import stat
from importlib import resources
from pathlib import Path

from ._validate import shown_name
from .errors import ConfigError

BUILTIN = ("sine", "piecewise", "texture", "tilt-guard", "rotor-limits")
#: built-in flights (a [flight] table: free flight, impact, contact; wallslide.supervisor)
FLIGHT_BUILTIN = ("approach", "bump")
#: built-in runs in space (a [space] table: the caged quadrotor on walls, ceilings, corners; wallslide.space)
SPACE_BUILTIN = ("sine-3d", "wall-raster", "oblique-bump", "ceiling", "corner")
ALL_BUILTIN = BUILTIN + FLIGHT_BUILTIN + SPACE_BUILTIN


def builtin_text(name: str) -> str:
    """The TOML text of a built-in scenario."""
    if name not in ALL_BUILTIN:
        raise ConfigError(f"unknown scenario '{name}' (built-ins: {', '.join(ALL_BUILTIN)}; or give a .toml file)")
    return resources.files("wallslide.scenarios").joinpath(f"{name}.toml").read_text(encoding="utf-8")


MAX_FILE_BYTES = 2**20  #: a scenario or gains file is at most 1 MiB (the built-ins are about 3 KiB)


def read_source(name_or_path: str | Path) -> tuple[str, str]:
    """``(text, source)`` of a built-in scenario name or a file path: a regular file of at most
    MAX_FILE_BYTES (not a device, FIFO or socket, which could block or never end)."""
    if str(name_or_path) in ALL_BUILTIN:
        return builtin_text(str(name_or_path)), str(name_or_path)
    path = Path(name_or_path)
    mode = _stat_mode(path, "")
    if stat.S_ISDIR(mode):
        raise ConfigError(f"'{shown_name(name_or_path)}' is a directory, not a scenario file")
    if not stat.S_ISREG(mode):  # a device, a FIFO: not even opened
        raise ConfigError(f"'{shown_name(name_or_path)}' is not a regular file ({_file_kind(mode)})")
    try:  # non-blocking: had it become a FIFO meanwhile, opening it must not wait for a writer
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as err:
        raise ConfigError(f"cannot read '{shown_name(name_or_path)}': {err.strerror}") from None
    with os.fdopen(fd, "rb") as fh:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ConfigError(f"'{shown_name(name_or_path)}' is not a regular file ({_file_kind(info.st_mode)})")
        if info.st_size > MAX_FILE_BYTES:
            raise ConfigError(f"'{shown_name(name_or_path)}' is {info.st_size} bytes; a scenario or gains file may "
                              f"be at most {MAX_FILE_BYTES} (1 MiB)")
        try:
            data = fh.read(MAX_FILE_BYTES + 1)
        except OSError as err:
            raise ConfigError(f"cannot read '{shown_name(name_or_path)}': {err.strerror}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError(f"'{shown_name(name_or_path)}' is more than {MAX_FILE_BYTES} bytes (it grew while read); a "
                          "scenario or gains file may be at most 1 MiB")
    try:
        return data.decode("utf-8"), str(path)
    except UnicodeDecodeError as err:
        raise ConfigError(f"cannot read '{shown_name(name_or_path)}': {err}") from None


def _stat_mode(path: Path, what: str) -> int:
    """``os.stat(path).st_mode``, following symbolic links, or one line saying why there is no such file:
    missing, a symbolic-link loop, a name too long for the file system, no permission."""
    import errno

    where = f"{what}'{shown_name(path)}'"
    try:
        return os.stat(path).st_mode
    except OSError as err:
        if err.errno in (errno.ENOENT, errno.ENOTDIR):
            if os.path.islink(path):
                raise ConfigError(f"{where}: a symbolic link to a file that does not exist "
                                  f"('{shown_name(os.readlink(path))}')") from None
            raise ConfigError(f"no such scenario or file: {where} (built-ins: {', '.join(ALL_BUILTIN)})") from None
        if err.errno == errno.ELOOP:
            raise ConfigError(f"{where}: a loop of symbolic links (it never reaches a file)") from None
        if err.errno == errno.ENAMETOOLONG:
            raise ConfigError(f"{where}: file name too long for the file system (at most 255 bytes a name, "
                              "4096 a path)") from None
        raise ConfigError(f"cannot read {where}: {err.strerror}") from None


def _file_kind(mode: int) -> str:
    for test, kind in ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "not a regular file"
