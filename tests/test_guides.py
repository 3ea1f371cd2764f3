"""The examples of docs/animate.md and docs/compare.md run, and print what the guides show.

Each ``sh`` block's ``wallslide`` lines run in a fresh folder (in order, in this process); a
``text`` block right after an ``sh`` block is the standard output of its last command (numbers
within 1e-3 relative, or 1e-12 absolute for the tiny ones). Each ``python`` block runs there too.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from wallslide.cli import main

ROOT = Path(__file__).resolve().parents[1]
GUIDES = ["docs/animate.md", "docs/compare.md"]


def blocks(text: str) -> list[tuple[str, str, int]]:
    """(language, body, end offset) of each fenced block."""
    return [(m.group(1), m.group(2), m.end()) for m in re.finditer(r"```(\w+)\n(.*?)```", text, flags=re.S)]


def _same_output(got: str, want: str) -> None:
    got_lines, want_lines = got.strip().splitlines(), want.strip().splitlines()
    assert len(got_lines) == len(want_lines), got
    for g, w in zip(got_lines, want_lines):
        gt, wt = g.split(), w.split()
        assert len(gt) == len(wt), (g, w)
        for a, b in zip(gt, wt):
            try:
                x, y = float(a), float(b)
            except ValueError:
                assert a == b, (g, w)
                continue
            assert abs(x - y) <= 1e-3 * abs(y) + 1e-12, (g, w)


@pytest.mark.parametrize("guide", GUIDES)
def test_the_guide_examples_run(guide: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                capsys: pytest.CaptureFixture[str]) -> None:
    text = (ROOT / guide).read_text()
    found = blocks(text)
    assert {lang for lang, _, _ in found} >= {"sh", "python"}
    monkeypatch.chdir(tmp_path)
    checked = 0
    for i, (lang, body, end) in enumerate(found):
        if lang == "sh":
            commands = [line for line in body.splitlines() if line.startswith("wallslide ")]
            assert commands, body
            stdout = ""
            for line in commands:
                args = shlex.split(line, comments=True)[1:]
                code = main(args)
                stdout, err = capsys.readouterr()
                assert code == 0, (line, err)
            after = found[i + 1] if i + 1 < len(found) else None
            if after is not None and after[0] == "text" and not text[end:text.index("```text", end)].strip():
                _same_output(stdout, after[1])
                checked += 1
        elif lang == "python":
            exec(compile(body, guide, "exec"), {})
    if guide.endswith("compare.md"):
        assert checked == 1  # the table printed by `wallslide compare`
