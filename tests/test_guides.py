"""Every shell block of README.md and docs/*.md works when pasted, and the guides print what they show.

Every fenced block names its language (a bare fence fails the test, so no shell block hides from it).
Every ``sh``, ``bash`` or ``console`` block (for ``console``, the lines after a ``$ `` prompt) is

- checked by ``bash -n`` (its syntax: an unquoted ``mu0=uniform(0.1,0.45)`` is an error);
- dry-parsed: each ``wallslide ...`` command in it by the CLI's own argparse parser
  (:func:`wallslide.cli.build_parser`; a bad flag, choice or number fails), each ``pip install
  ".[x,y]"`` names extras of pyproject.toml, each path into the repository (``examples/...``,
  ``benchmarks/...``) exists;
- and run as written, by ``bash -e -o pipefail``, with the package under test first on the path, in
  a fresh directory per document that holds the repository's ``examples`` and ``benchmarks`` (as a
  checkout does); the blocks of a document run in order, in that directory. The exception is a
  block right below the comment ``<!-- docs-test: parse-only (reason) -->``, with a reason: installs,
  servers that never return, clusters, runs of minutes. The test lists them, so nothing is skipped
  silently, and a marker anywhere else (or malformed) fails.

A ``text`` block right after a block that runs is the standard output of its last command (numbers
within 1e-3 relative, or 1e-12 absolute for the tiny ones). The ``python`` blocks of the guides in
``PYTHON_GUIDES`` run too, in the same directory, in their place between the shell blocks.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

import wallslide
from wallslide.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = ["README.md"] + sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md"))
SHELL = ("sh", "bash", "console")
#: guides whose python blocks run here (between their shell blocks, which make the files they read)
PYTHON_GUIDES = ("docs/animate.md", "docs/compare.md", "docs/controllers.md")
MARKER = re.compile(r"<!--\s*docs-test:\s*parse-only\s*\((?P<reason>[^()]*(?:\([^()]*\)[^()]*)*)\)\s*-->")
FENCE = re.compile(r"^(?P<indent> *)```(?P<lang>[^\n`]*)\n(?P<body>.*?)^(?P=indent)```[ \t]*$", flags=re.M | re.S)
REPOSITORY_PATH = re.compile(r"^(examples|benchmarks|docs|tests)/")


@dataclass(frozen=True)
class Block:
    document: str
    line: int  #: line of the opening fence (1-based)
    lang: str
    body: str
    parse_only: str | None  #: the marker's reason, or None: the block runs
    followed_by_output: str | None  #: the body of a ``text`` block right after it

    @property
    def where(self) -> str:
        return f"{self.document}:{self.line}"

    @property
    def script(self) -> str:
        """The shell text: the body, or for a console block the commands after its ``$ `` prompts."""
        if self.lang != "console":
            return self.body
        return "".join(line[2:] + "\n" for line in self.body.splitlines() if line.startswith("$ "))


def blocks_of(document: str) -> list[Block]:
    text = (ROOT / document).read_text(encoding="utf-8")
    found = list(FENCE.finditer(text))
    out = []
    for i, m in enumerate(found):
        above = text[:m.start()].rstrip("\n").rsplit("\n", 4)[-4:]  # the lines right above the fence
        comments = [line for line in reversed(above)]
        reason = None
        for line in comments:  # consecutive HTML comment lines right above the fence
            if not line.strip().startswith("<!--"):
                break
            marker = MARKER.fullmatch(line.strip())
            if marker:
                reason = marker.group("reason").strip()
        nxt = found[i + 1] if i + 1 < len(found) else None
        output = (nxt.group("body") if nxt is not None and nxt.group("lang") == "text"
                  and not text[m.end():nxt.start()].strip() else None)
        out.append(Block(document, text[:m.start()].count("\n") + 1, m.group("lang").strip(), m.group("body"),
                         reason, output))
    return out


BLOCKS = [b for d in DOCUMENTS for b in blocks_of(d)]
SHELL_BLOCKS = [b for b in BLOCKS if b.lang in SHELL]


def test_every_block_names_its_language_and_every_marker_sits_on_a_shell_block() -> None:
    bare = [b.where for b in BLOCKS if not b.lang]
    assert not bare, f"fenced blocks without a language (name it: sh, text, toml, ...): {bare}"
    marked = {(b.document, b.line) for b in SHELL_BLOCKS if b.parse_only}
    assert all(b.parse_only for b in SHELL_BLOCKS if b.parse_only is not None)  # a reason is given
    for document in DOCUMENTS:
        text = (ROOT / document).read_text(encoding="utf-8")
        for m in re.finditer(r"<!--\s*docs-test.*?-->", text, flags=re.S):
            line = text[:m.start()].count("\n") + 1
            assert MARKER.fullmatch(m.group(0)), f"{document}:{line}: malformed marker {m.group(0)!r}"
            below = [b for b in BLOCKS if b.document == document and b.line > line]
            assert below and (document, below[0].line) in marked, \
                f"{document}:{line}: the marker is not right above a shell block"
    assert len(SHELL_BLOCKS) >= 19 and any(b.parse_only is None for b in SHELL_BLOCKS)


def commands(script: str) -> list[list[str]]:
    """The simple commands of ``script`` as words: continuations joined, comments, redirections
    (with their targets) and control operators (``|``, ``&&``, ``;``, ...) removed."""
    out: list[list[str]] = []
    for line in script.replace("\\\n", " ").splitlines():
        line = re.sub(r"(?<=\s)\d+(?=[<>])", "", line)  # the descriptor of 2>&1, 2> file
        lex = shlex.shlex(line, posix=True, punctuation_chars=True)
        lex.whitespace_split = True
        current: list[str] = []
        drop_next = False
        for token in lex:
            if drop_next:
                drop_next = False
            elif token and set(token) <= set("<>&|;()") and ("<" in token or ">" in token):
                drop_next = True  # a redirection and its target
            elif token and set(token) <= set("&|;()"):
                out.append(current)
                current = []
            else:
                current.append(token)
        out.append(current)
    return [c for c in out if c]


def _dry_parse(block: Block, words: list[str]) -> None:
    args = words[words.index("wallslide") + 1:]
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            build_parser().parse_args(args)
    except SystemExit as stop:
        raise AssertionError(f"{block.where}: `wallslide {shlex.join(args)}` is refused by the parser "
                             f"(exit {stop.code}): {err.getvalue().strip()}") from None


EXTRAS = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]


@pytest.mark.parametrize("block", SHELL_BLOCKS, ids=lambda b: b.where)
def test_the_shell_block_is_valid_bash_and_its_commands_parse(block: Block) -> None:
    r = subprocess.run(["bash", "-n"], input=block.script, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, f"{block.where}: bash -n: {r.stderr.strip()}"
    parsed = commands(block.script)
    assert parsed, block.where
    for words in parsed:
        if "wallslide" in words:
            _dry_parse(block, words)
        if "pip" in words and "install" in words:
            for word in words:
                extras = re.fullmatch(r"\.\[([a-z0-9_,-]+)\]", word)
                if extras:
                    unknown = [e for e in extras.group(1).split(",") if e not in EXTRAS]
                    assert not unknown, f"{block.where}: pip install names no such extra: {unknown}"
        for word in words:
            if REPOSITORY_PATH.match(word):
                assert (ROOT / word).exists(), f"{block.where}: {word} is not in the repository"


def test_the_dry_parse_finds_bad_commands() -> None:
    """The checks above can fail: the README's old unquoted --vary, an unknown flag, a path that is not there."""
    bad = Block("x.md", 1, "sh", "wallslide montecarlo piecewise --runs 10 --vary mu0=uniform(0.1,0.45)\n", None, None)
    assert subprocess.run(["bash", "-n"], input=bad.script, capture_output=True, text=True).returncode != 0
    with pytest.raises(AssertionError, match="unrecognized arguments: --rnus"):
        _dry_parse(bad, ["NUMBA_NUM_THREADS=4", "wallslide", "run", "sine", "--rnus", "3"])
    with pytest.raises(AssertionError, match="invalid choice: 'analog'"):
        _dry_parse(bad, ["/usr/bin/time", "-f", "%e s", "wallslide", "run", "sine", "--mode", "analog"])
    assert commands("wallslide show sine | sed 's/a/b/' > my.toml && wallslide run my.toml  # c\n"
                    "/usr/bin/time -f \"%e s\" wallslide run \\\n  sine --out out/x 2>&1\n") == [
        ["wallslide", "show", "sine"], ["sed", "s/a/b/"], ["wallslide", "run", "my.toml"],
        ["/usr/bin/time", "-f", "%e s", "wallslide", "run", "sine", "--out", "out/x"]]


def _same_output(got: str, want: str, where: str) -> None:
    got_lines, want_lines = got.strip().splitlines(), want.strip().splitlines()
    assert len(got_lines) == len(want_lines), (where, got)
    for g, w in zip(got_lines, want_lines):
        gt, wt = g.split(), w.split()
        assert len(gt) == len(wt), (where, g, w)
        for a, b in zip(gt, wt):
            try:
                x, y = float(a), float(b)
            except ValueError:
                assert a == b, (where, g, w)
                continue
            assert abs(x - y) <= 1e-3 * abs(y) + 1e-12, (where, g, w)


def _bash(script: str, cwd: Path, where: str) -> str:
    env = dict(os.environ, MPLBACKEND="Agg",
               PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]),
               PYTHONPATH=os.pathsep.join([str(Path(wallslide.__file__).resolve().parents[1]),
                                           os.environ.get("PYTHONPATH", "")]))
    r = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", script], cwd=cwd, env=env, capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, f"{where}: exit {r.returncode}:\n{script}\n{r.stderr[-3000:]}"
    return r.stdout


def _logical_lines(script: str) -> list[str]:
    lines = [line for line in script.replace("\\\n", " ").splitlines() if line.strip()]
    return [line for line in lines if not line.lstrip().startswith("#")]


RUN_DOCUMENTS = sorted({b.document for b in SHELL_BLOCKS if b.parse_only is None})


@pytest.mark.parametrize("document", RUN_DOCUMENTS)
def test_the_shell_blocks_run_as_written(document: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("examples", "benchmarks"):
        (tmp_path / name).symlink_to(ROOT / name, target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    ran = 0
    for block in blocks_of(document):
        if block.lang in SHELL and block.parse_only is None:
            lines = _logical_lines(block.script)
            if block.followed_by_output is None:
                _bash("\n".join(lines), tmp_path, block.where)
            else:  # the text block shows the standard output of the last command
                if lines[:-1]:
                    _bash("\n".join(lines[:-1]), tmp_path, block.where)
                _same_output(_bash(lines[-1], tmp_path, block.where), block.followed_by_output, block.where)
            ran += 1
        elif block.lang == "python" and document in PYTHON_GUIDES:
            exec(compile(block.body, document, "exec"), {})
    assert ran > 0


def test_installs_only_parse_and_the_compare_table_is_checked() -> None:
    """A block that installs (pip) is parse-only; compare.md's table is compared with a real run's."""
    installs = [b for b in SHELL_BLOCKS if any("pip" in w and "install" in w for w in commands(b.script))]
    assert len(installs) >= 4 and all(b.parse_only for b in installs), [b.where for b in installs]
    checked = [b for b in blocks_of("docs/compare.md") if b.lang in SHELL and b.followed_by_output is not None]
    assert len(checked) == 1 and checked[0].parse_only is None
