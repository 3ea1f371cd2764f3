"""No function in the package is over 80 lines (issue: one job per module), except those listed in
``KNOWN_LONG``, each to go: a new long function fails the test, and so does a listed one that got
shorter without being struck off. The long modules are those docs/architecture.md names, each with
why it is one concept. The measurement is ``benchmarks/code_size.py`` (run it to see them)."""

from __future__ import annotations

import ast
import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("code_size", ROOT / "benchmarks" / "code_size.py")
assert _spec is not None and _spec.loader is not None
code_size = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(code_size)

#: "path:qualified.name" -> why it is still long. The engine's kernels and the hybrid supervisor are
#: being rewritten as one engine (issue "One hybrid engine"): they are split there, not here.
KNOWN_LONG = {
    "engine/continuous.py:integrate": "Radau IIA's step loop, a flight's guards in it: its step attempt to go",
    "spaceplan.py:plan_from_table": "the [space] table's checks in one pass: its surfaces' and its path's to go",
    "spatial/wall_kernel.py:wall_command": "the wall law (W1)-(W8) in scalars, compiled: its slip and press terms to go",
}


def test_the_measure_counts_lines_from_def_to_the_end(tmp_path: Path) -> None:
    (tmp_path / "m.py").write_text("def f():\n" + "    x = 1\n" * 80 + "\n\nclass C:\n    def g(self):\n"
                                   + "        y = 2\n" * 80 + "\n\ndef h():\n    pass\n", encoding="utf-8")
    assert code_size.long_functions(80, tmp_path) == [(81, "m.py:C.g"), (81, "m.py:f")]
    assert code_size.long_modules(100, tmp_path) == [(len((tmp_path / "m.py").read_text().splitlines()), "m.py")]
    assert code_size.long_functions(81, tmp_path) == [] and ast.parse((tmp_path / "m.py").read_text())


def test_no_function_is_over_80_lines() -> None:
    found = {name for _, name in code_size.long_functions()}
    assert found == set(KNOWN_LONG), (f"functions over 80 lines: {sorted(found - set(KNOWN_LONG))}; "
                                      f"no longer long (strike them off KNOWN_LONG): {sorted(set(KNOWN_LONG) - found)}")


def test_architecture_md_names_every_module_over_500_lines() -> None:
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    table = text[text.index("**Modules over about 500 lines**"):]
    named = set(re.findall(r"^\| `([\w/]+)` \|", table, flags=re.M))
    measured = {path.removesuffix(".py") for _, path in code_size.long_modules()}
    assert named == measured, f"over 500 lines but not in the table: {sorted(measured - named)}; " \
                              f"in the table but not over 500 lines: {sorted(named - measured)}"
