"""Shared helpers for the tests."""

from __future__ import annotations

import hashlib
import os
import tempfile
from dataclasses import replace
from pathlib import Path

import wallslide as ws


def scenario(name: str, **engine: object) -> ws.Scenario:
    """A built-in scenario, optionally with engine settings replaced."""
    s = ws.load_scenario(name)
    if engine:
        s = replace(s, engine=replace(s.engine, **engine))
    return s


def shortened(s: ws.Scenario, duration: float) -> ws.Scenario:
    return replace(s, duration=duration)


def shared_files(files: dict[str, str]) -> Path:
    """A folder holding ``files`` (name -> text; ``a/b.py`` makes the subfolder), the same folder for the
    same texts in every test of the session and in every pytest-xdist worker (it is named by a digest of
    them, in the temporary directory).

    A plug-in's kernels are keyed by its file's path and text, so a plug-in written by each test into
    its own ``tmp_path`` is compiled again by each test (and by each parametrized case); written here,
    it is compiled once and loaded from numba's cache after. Tests write their outputs to ``tmp_path``
    as before."""
    digest = hashlib.sha256(repr(sorted(files.items())).encode()).hexdigest()[:16]
    folder = Path(tempfile.gettempdir()) / f"wallslide-tests-{getattr(os, 'getuid', lambda: 0)()}" / digest
    for name, text in files.items():
        path = folder / name
        if path.is_file() and path.read_text() == text:
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)  # atomic: another worker reads the whole file or none
    return folder


def run_cli(*args: object) -> tuple[int, str, str]:
    """``wallslide ARGS`` in this process: its exit code, standard output and standard error."""
    import io
    from contextlib import redirect_stderr, redirect_stdout

    from wallslide.cli import main

    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:
            code = int(exc.code or 0)
    return code, out.getvalue(), err.getvalue()


def study_alike_on_one_and_two_workers(args: list[str], tmp_path: Path, files: tuple[str, ...]) -> tuple[Path, str]:
    """``wallslide ARGS`` (a Monte Carlo study) with ``--workers 1`` and ``--workers 2``: asserts that both exit 0 and
    write ``files`` byte for byte alike; returns the first's folder and standard output."""
    import subprocess
    import sys

    env = dict(os.environ, PYTHONWARNINGS="ignore")
    outs = []
    for workers in ("1", "2"):
        out = tmp_path / f"workers-{workers}"
        r = subprocess.run([sys.executable, "-m", "wallslide", *args, "--workers", workers, "--out", str(out)],
                           capture_output=True, text=True, env=env, timeout=600)
        assert r.returncode == 0, r.stderr
        outs.append((out, r.stdout))
    for name in files:
        assert (outs[0][0] / name).read_bytes() == (outs[1][0] / name).read_bytes(), name
    return outs[0]

