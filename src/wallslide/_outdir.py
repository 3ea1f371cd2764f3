"""Output directories written whole or not at all, by one writer at a time.

:func:`reserve_output` checks a target before any work (a name the file system takes, a place that
can be written, nothing that ``force`` may not replace) and holds a lock file beside it,
``.wallslide-KEY.lock`` (KEY: 16 hex digits of a hash of the target's name, so that every name of
ours fits whatever the target's length), until the block ends; a second writer fails at once.
:func:`atomic_dir` writes into ``.wallslide-KEY.tmp-PID-*`` and renames it into place at the end;
a replaced directory is moved aside to ``.wallslide-KEY.old-PID-*`` and deleted. The next writer
into the same folder removes those temporaries whose process is gone. SIGINT and SIGTERM are held
during the renames, so a directory is never left half-replaced.
"""

from __future__ import annotations

import errno
import hashlib
import os
import re
import shutil
import signal
import stat
import sys
import tempfile
import threading
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import OutputBusy, OutputError, OutputExists  # noqa: F401 - raised here, defined there

MAX_NAME_BYTES = 255  #: longest file name most file systems take (NAME_MAX)
MAX_PATH_BYTES = 4000  #: a little under PATH_MAX (4096), leaving room for the names inside
DEFAULT_NAME_CHARS = 100  #: a default output name (from scenario.name) is cut to this length
#: our own entries beside an output directory: its lock, and temporaries that carry the writer's pid
#: (a temporary file keeps the extension of its target: writers that choose a format by it see it)
_OWN_ENTRY = re.compile(r"\.wallslide-([0-9a-f]{16})\.(?:(?:tmp|old)-([0-9]+)-[A-Za-z0-9_]+(?:\.[A-Za-z0-9]{1,8})?|lock)")
_FS_IOC_GETFLAGS = 0x80086601
_FS_PINNED_FL = 0x10 | 0x20  # FS_IMMUTABLE_FL | FS_APPEND_FL (chattr +i, +a)


def _show(path: Any) -> str:
    """A path for a message: whole if short, else its start and end and its length."""
    text = str(path)
    return text if len(text) <= 120 else f"{text[:60]}...{text[-30:]} ({len(text)} characters)"


def _key(name: str) -> str:
    """A short fixed-length tag of a directory name: our temporaries beside it are named by it, so
    they fit in a file name however long the directory's own name is."""
    return hashlib.sha256(os.fsencode(name)).hexdigest()[:16]


def _mount_points() -> set[str]:
    """Mount points of this process (Linux: /proc/self/mountinfo; elsewhere none are known)."""
    try:
        with open("/proc/self/mountinfo", encoding="utf-8", errors="surrogateescape") as fh:
            lines = fh.read().splitlines()
    except OSError:
        return set()
    points = set()
    for line in lines:
        fields = line.split(" ")
        if len(fields) > 4:
            points.add(re.sub(r"\\([0-7]{3})", lambda m: chr(int(m.group(1), 8)), fields[4]))
    return points


def _pinned(path: Path) -> bool:
    """An immutable or append-only file or directory (``chattr +i`` / ``+a``): it cannot be renamed
    or deleted, not even by root. Only known on Linux; False when the flags cannot be read."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        mode = os.lstat(path).st_mode
        if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
            return False
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        import fcntl

        flags = int.from_bytes(fcntl.ioctl(fd, _FS_IOC_GETFLAGS, bytes(8))[:4], sys.byteorder)
    except (OSError, ImportError):
        return False
    finally:
        os.close(fd)
    return bool(flags & _FS_PINNED_FL)


def _replace_problem(target: Path, whole_tree: bool, limit: int = 20000) -> str | None:
    """Why the existing directory ``target`` (resolved) could not be renamed away and, if
    ``whole_tree``, deleted with everything in it; None when nothing stands in the way."""
    mounts = _mount_points()
    if str(target) in mounts or os.path.ismount(target):
        return f"'{target}' is a mount point"
    if _pinned(target):
        return f"'{target}' is immutable or append-only"
    uid = os.geteuid() if hasattr(os, "geteuid") else 0
    parent = os.lstat(target.parent)
    if uid != 0 and parent.st_mode & stat.S_ISVTX and uid not in (parent.st_uid, os.lstat(target).st_uid):
        return f"'{target}' belongs to another user in a sticky directory"
    if not whole_tree:
        return None
    stack, seen = [target], 0
    while stack:
        folder = stack.pop()
        try:
            entries = list(os.scandir(folder))
            info = os.lstat(folder)
        except OSError as err:
            return f"cannot list '{folder}': {err.strerror}"
        if entries and not os.access(folder, os.W_OK | os.X_OK):
            return f"'{folder}' is not writable, so what is in it cannot be deleted"
        for entry in entries:
            seen += 1
            if seen > limit:  # a huge tree: stop checking, the final step still fails cleanly
                return None
            path = Path(entry.path)
            if entry.is_dir(follow_symlinks=False):
                if entry.path in mounts:
                    return f"'{path}' is a mount point"
                stack.append(path)
            if _pinned(path):
                return f"'{path}' is immutable or append-only"
            if uid != 0 and info.st_mode & stat.S_ISVTX and uid not in (
                    info.st_uid, entry.stat(follow_symlinks=False).st_uid):
                return f"'{path}' belongs to another user in a sticky directory"
    return None


def _check_lengths(path: Path) -> None:
    for part in path.parts:
        n = len(os.fsencode(part))
        if n > MAX_NAME_BYTES:
            raise OutputError(f"--out = '{_show(path)}': the name '{_show(part)}' is {n} bytes long; "
                              f"a file name has at most {MAX_NAME_BYTES}")
    n = len(os.fsencode(str(path.absolute())))
    if n > MAX_PATH_BYTES:
        raise OutputError(f"--out = '{_show(path)}': the path is {n} bytes long; at most {MAX_PATH_BYTES}")


def check_output_dir(path: Path, force: bool, inputs: tuple[Path, ...] = ()) -> None:
    """Refuse, before any work: a name too long for the file system, a path that is a file or
    lies under one, a place that cannot be written, an existing non-empty directory (unless
    ``force``), a directory that cannot be replaced (a mount point, immutable, or with files that
    cannot be deleted), and, even with ``force``, a symbolic link, the current directory, one of
    its parents, or a directory holding one of the ``inputs``."""
    try:
        _check_output_dir(path, force, inputs)
    except (OSError, RuntimeError) as err:  # e.g. a parent that cannot be searched, a symlink loop
        reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        raise OutputError(f"--out = '{_show(path)}': cannot check it ({reason})") from None


def _check_output_dir(path: Path, force: bool, inputs: tuple[Path, ...]) -> None:
    shown = _show(path)
    _check_lengths(path)
    if path.is_symlink():
        dest = os.readlink(path)
        if force:
            raise OutputError(f"--out = '{shown}': is a symbolic link to '{_show(dest)}'; --force does not replace "
                              "a directory through a link (give the directory itself)")
        if not path.exists():
            raise OutputError(f"--out = '{shown}': is a symbolic link to '{_show(dest)}', which does not resolve "
                              "to an existing directory")
    if path.exists() and not path.is_dir():
        raise OutputError(f"--out = '{shown}': exists and is not a directory")
    ancestor = path.resolve().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(f"--out = '{shown}': '{_show(ancestor)}' is not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputError(f"--out = '{shown}': cannot create it ('{_show(ancestor)}' is not writable)")
    if not path.is_dir():
        return
    target = path.resolve()
    try:
        non_empty = any(path.iterdir())
    except OSError as err:
        raise OutputError(f"--out = '{shown}': cannot list it ({err.strerror})") from None
    if non_empty:
        if not force:
            raise OutputExists(f"--out = '{shown}': directory exists and is not empty (use --force to replace it)")
        cwd = Path.cwd().resolve()
        if target == cwd or target in cwd.parents:
            raise OutputError(f"--out = '{shown}': is the current directory or one of its parents; "
                              "--force would delete it")
        for item in inputs:
            if item.exists() and target in item.resolve().parents:
                raise OutputError(f"--out = '{shown}': holds the input '{item}'; --force would delete it")
    problem = _replace_problem(target, whole_tree=non_empty)
    if problem is not None:
        raise OutputError(f"--out = '{shown}': cannot be replaced: {problem}")


def default_dir_name(name: str, suffix: str = "") -> str:
    """A scenario name made safe as one directory name (no separators, no '..', never empty, at
    most DEFAULT_NAME_CHARS characters), then ``suffix``."""
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._")[:DEFAULT_NAME_CHARS].rstrip("._-")
    return (safe or "scenario") + suffix


def fresh_default_dir(base: Path) -> Path:
    """``base`` if it is free, else ``base-2``, ``base-3``, ... (the default --out never overwrites)."""
    k = 1
    while True:
        cand = base if k == 1 else base.with_name(f"{base.name}-{k}")
        if not cand.exists() or (cand.is_dir() and not any(cand.iterdir())):
            return cand
        k += 1


# --- reserving an output directory ---------------------------------------------------------------

def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # e.g. another user's process
        return True
    return True


def _read_pid(lock: Path) -> int | None:
    try:
        text = lock.read_text(encoding="ascii", errors="replace").strip()
    except OSError:
        return None
    return int(text) if text.isascii() and text.isdigit() and len(text) < 12 else None


def _try_lock(lock: Path) -> int | None:
    """Hold ``lock`` exclusively: an open descriptor, or None when another process holds it.
    The lock goes with the process (a killed writer leaves the file, never the lock)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - no flock: the file's existence is the lock
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o644)
        except FileExistsError:
            return None
        os.write(fd, f"{os.getpid()}\n".encode())
        return fd
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        try:  # the holder before us may have removed the file between our open and our flock
            same = os.path.samestat(os.fstat(fd), os.stat(lock, follow_symlinks=False))
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            return fd
        os.close(fd)


def _unlock(lock: Path, fd: int) -> None:
    try:
        os.unlink(lock)
    except OSError:
        pass
    os.close(fd)


def _discard(path: Path) -> None:
    with _signals_deferred():
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            try:
                path.unlink()
            except OSError:
                pass


def _clean_stale(parent: Path, own_key: str, target: Path) -> None:
    """Remove temporaries of ours left in ``parent`` by writers that are gone (killed, or a
    machine that went down): those of our own ``target`` (we hold its lock, so nobody else is
    writing it), and others whose writer's pid is dead and whose lock nobody holds.

    One is not removed but put back: a replaced directory moved aside (``.old-``) when the
    target itself is missing, i.e. its writer was killed between the two renames."""
    try:
        names = os.listdir(parent)
    except OSError:
        return
    groups: dict[str, list[tuple[str, int | None]]] = {}
    for name in names:
        m = _OWN_ENTRY.fullmatch(name)
        if m:
            groups.setdefault(m.group(1), []).append((name, int(m.group(2)) if m.group(2) else None))
    for key, entries in groups.items():
        lock_name = f".wallslide-{key}.lock"
        debris = [parent / name for name, _ in entries if name != lock_name]
        if key == own_key:
            olds = sorted(p for p in debris if ".old-" in p.name)
            if olds and not os.path.lexists(target):
                try:
                    os.rename(olds[0], target)
                    debris.remove(olds[0])
                except OSError:
                    pass
            for path in debris:
                _discard(path)
            continue
        if any(pid is not None and _pid_alive(pid) for _, pid in entries):
            continue
        if any(name == lock_name for name, _ in entries):
            holder = _read_pid(parent / lock_name)
            if holder is None or _pid_alive(holder):
                continue
        try:
            fd = _try_lock(parent / lock_name)
        except OSError:
            continue
        if fd is None:
            continue
        try:
            for path in debris:
                _discard(path)
        finally:
            _unlock(parent / lock_name, fd)


def _make_parents(folder: Path, shown: str) -> list[Path]:
    """Create ``folder`` and its missing parents; the ones created, outermost first."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    created: list[Path] = []
    for d in reversed(missing):
        try:
            d.mkdir()
        except FileExistsError:
            continue
        except OSError as err:
            _remove_created(created)
            raise OutputError(f"--out = '{shown}': cannot create '{_show(d)}' ({err.strerror})") from None
        created.append(d)
    return created


def _remove_created(created: list[Path]) -> None:
    for d in reversed(created):
        try:
            d.rmdir()
        except OSError:
            break


@dataclass(frozen=True)
class Reservation:
    """An output directory claimed for one writer, from the checks before a run to its end."""

    path: Path  #: as given (for messages)
    target: Path  #: resolved: the directory that the outputs will become
    replace: bool  #: an existing (non-empty) target may be replaced (``--force``)
    lock: Path  #: the lock file beside the target, held while the reservation lasts


def _hold_lock(lock: Path, parent: Path, named: str, shown: str) -> tuple[list[Path], int]:
    """Create the missing parents of an output (``parent``) and take its ``lock``: ``(created, fd)``.
    One line naming the output (``named``, e.g. ``--out = 'x'``) if another process holds it or the
    lock cannot be made; the parents created are removed again then."""
    created = _make_parents(parent, shown)
    try:
        try:
            fd = _try_lock(lock)
        except OSError as err:
            raise OutputError(f"{named}: cannot reserve it ('{_show(lock)}': {err.strerror})") from None
        if fd is None:
            pid = _read_pid(lock)
            raise OutputBusy(f"{named}: another wallslide process{f' (pid {pid})' if pid else ''} "
                             "is writing it; nothing was changed")
    except BaseException:
        _remove_created(created)
        raise
    return created, fd


@contextmanager
def reserve_output(path: Path, force: bool = False, inputs: tuple[Path, ...] = ()) -> Iterator[Reservation]:
    """Check ``path`` (see :func:`check_output_dir`) and hold it for this process until the block
    ends: a second writer of the same directory fails at once with :class:`OutputBusy`, whatever
    ``force``. Parents created for it are removed again if the block fails; stale temporaries of
    ours beside it are removed."""
    path = Path(path)
    shown = _show(path)
    check_output_dir(path, force, inputs)
    target = path.resolve()
    key = _key(target.name)
    lock = target.parent / f".wallslide-{key}.lock"
    created, fd = _hold_lock(lock, target.parent, f"--out = '{shown}'", shown)
    done = False
    try:
        _clean_stale(target.parent, key, target)
        check_output_dir(path, force, inputs)  # again: it may have changed before we held it
        yield Reservation(path, target, force, lock)
        done = True
    finally:
        with _signals_deferred():
            _unlock(lock, fd)
        if not done:
            _remove_created(created)


@contextmanager
def reserve_default(base: Path) -> Iterator[Reservation]:
    """Reserve ``base``, or ``base-2``, ``base-3``, ... : the first that is free (not existing or
    empty) and not being written by another process."""
    k = 1
    while True:
        cand = base if k == 1 else base.with_name(f"{base.name}-{k}")
        k += 1
        if cand.exists() and not (cand.is_dir() and not any(cand.iterdir())):
            continue
        manager = reserve_output(cand, False)
        try:
            res = manager.__enter__()
        except (OutputBusy, OutputExists):
            continue
        break
    with ExitStack() as stack:
        stack.push(manager)
        yield res


@contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM for the block (a rename pair, a clean-up), then deliver them."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, lambda signum, frame: pending.append(signum))
        except (ValueError, OSError):  # pragma: no cover
            pass
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if pending:
            signal.raise_signal(pending[0])


@contextmanager
def atomic_dir(target: Path, *, reservation: Reservation | None = None) -> Iterator[Path]:
    """Yield a temporary directory that becomes ``target`` if the block succeeds (else vanishes).

    With a ``reservation`` (see :func:`reserve_output`) the target is the reserved one and is
    replaced only if the reservation allows it (``force``): without it, a directory that appeared
    meanwhile is left alone and the block's outputs are discarded with an :class:`OutputExists`.
    Without a reservation, ``target`` is reserved here and replaced if it exists.
    A failure to write or to put the result in place is an :class:`OutputError`, nothing left behind.
    """
    if reservation is None:
        with reserve_output(Path(target), force=True) as res, atomic_dir(target, reservation=res) as tmp:
            yield tmp
        return
    dest = reservation.target
    shown = _show(reservation.path)
    key = _key(dest.name)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".wallslide-{key}.tmp-{os.getpid()}-", dir=dest.parent))
    except OSError as err:
        raise OutputError(f"--out = '{shown}': cannot create a temporary directory in '{_show(dest.parent)}' "
                          f"({err.strerror})") from None
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it private; the result is an ordinary directory
    try:
        yield tmp
    except OSError as err:
        _discard(tmp)
        raise OutputError(f"--out = '{shown}': writing failed ({err}); nothing was written") from None
    except BaseException:
        _discard(tmp)
        raise
    with _signals_deferred():
        old = _put_in_place(tmp, dest, reservation.replace, shown, key)
        if old is not None:
            _discard(old)
            if os.path.lexists(old):
                sys.stderr.write(f"wallslide: warning: the replaced directory could not be deleted whole; "
                                 f"what is left of it is in '{old}'\n")


def _put_in_place(tmp: Path, dest: Path, replace: bool, shown: str, key: str) -> Path | None:
    """Rename ``tmp`` to ``dest``; returns the old ``dest`` moved aside (to delete), if any."""
    old = None
    try:
        if replace and os.path.lexists(dest):
            old = dest.with_name(f".wallslide-{key}.old-{os.getpid()}-{tmp.name.rsplit('-', 1)[-1]}")
            os.rename(dest, old)
        try:
            os.rename(tmp, dest)  # replaces an empty directory only, atomically
        except OSError:
            if old is not None:
                try:
                    os.rename(old, dest)  # put the old one back
                except OSError:
                    _discard(tmp)
                    raise OutputError(f"--out = '{shown}': cannot put the outputs in place, nor the old "
                                      f"directory back: it is now '{old}'") from None
                old = None
            raise
    except OSError as err:
        _discard(tmp)
        if err.errno in (errno.ENOTEMPTY, errno.EEXIST, errno.ENOTDIR, errno.EISDIR) and not replace:
            raise OutputExists(f"--out = '{shown}': appeared while this run was going and is not empty; "
                               "left as it is, nothing written") from None
        raise OutputError(f"--out = '{shown}': cannot put the outputs in place ({err.strerror}); "
                          "left as it was, nothing written") from None
    return old


# --- a single output file (an animation, say) ------------------------------------------------------

def _check_output_file(path: Path, force: bool, what: str) -> None:
    shown = _show(path)
    _check_lengths(path)
    if path.is_symlink():
        raise OutputError(f"{what} = '{shown}': is a symbolic link to '{_show(os.readlink(path))}'; give the file "
                          "itself")
    if path.exists():
        if path.is_dir():
            raise OutputError(f"{what} = '{shown}': is a directory; give a file name")
        if not path.is_file():
            raise OutputError(f"{what} = '{shown}': exists and is not a regular file")
        if not force:
            raise OutputExists(f"{what} = '{shown}': exists (use --force to replace it)")
        if _pinned(path):
            raise OutputError(f"{what} = '{shown}': cannot be replaced: it is immutable or append-only")
    ancestor = path.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(f"{what} = '{shown}': '{_show(ancestor)}' is not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputError(f"{what} = '{shown}': cannot write there ('{_show(ancestor)}' is not writable)")


def check_output_file(path: Path, force: bool = False, what: str = "--out") -> None:
    """Refuse, before any work, a file name that cannot be written whole: too long, a directory, a
    symbolic link, a special file, an existing file (unless ``force``), a place that is not writable."""
    try:
        _check_output_file(Path(path), force, what)
    except (OSError, RuntimeError) as err:
        reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        raise OutputError(f"{what} = '{_show(path)}': cannot check it ({reason})") from None


@contextmanager
def atomic_file(path: Path, force: bool = False, what: str = "--out") -> Iterator[Path]:
    """Hold the output file ``path`` for this process (the lock beside it, as for a directory) and
    yield a temporary name in the same directory, with the same extension; when the block succeeds
    the temporary becomes ``path`` (replacing it only with ``force``), else it is removed and
    ``path`` is left as it was. Checked before the block: :func:`check_output_file`."""
    path = Path(path)
    shown = _show(path)
    check_output_file(path, force, what)
    target = path.absolute()
    key = _key(target.name)
    parent = target.parent
    lock = parent / f".wallslide-{key}.lock"
    created, fd = _hold_lock(lock, parent, f"{what} = '{shown}'", shown)
    done = False
    tmp: Path | None = None
    try:
        _clean_stale(parent, key, target)
        check_output_file(path, force, what)
        suffix = target.suffix if re.fullmatch(r"\.[A-Za-z0-9]{1,8}", target.suffix) else ""
        try:
            handle, name = tempfile.mkstemp(prefix=f".wallslide-{key}.tmp-{os.getpid()}-", suffix=suffix, dir=parent)
        except OSError as err:
            raise OutputError(f"{what} = '{shown}': cannot create a temporary file in '{_show(parent)}' "
                              f"({err.strerror})") from None
        os.close(handle)
        tmp = Path(name)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        try:
            yield tmp
        except OSError as err:
            raise OutputError(f"{what} = '{shown}': writing failed ({err}); nothing was written") from None
        with _signals_deferred():
            _put_file_in_place(tmp, target, force, shown, what)
        done = True
    finally:
        if tmp is not None and not done:
            _discard(tmp)
        with _signals_deferred():
            _unlock(lock, fd)
        if not done:
            _remove_created(created)


def _put_file_in_place(tmp: Path, target: Path, replace: bool, shown: str, what: str) -> None:
    try:
        if replace:
            os.replace(tmp, target)
            return
        try:
            os.link(tmp, target)  # never replaces a file that appeared meanwhile
        except FileExistsError:
            raise OutputExists(f"{what} = '{shown}': appeared while this command was going; left as it is, "
                               "nothing written") from None
        except OSError:  # a file system without hard links
            if os.path.lexists(target):
                raise OutputExists(f"{what} = '{shown}': appeared while this command was going; left as it is, "
                                   "nothing written") from None
            os.rename(tmp, target)
            return
        os.unlink(tmp)
    except OSError as err:
        raise OutputError(f"{what} = '{shown}': cannot put the file in place ({err.strerror}); nothing "
                          "written") from None
