"""No function in the package is over 80 lines (issue: one job per module), except those listed in
``KNOWN_LONG``, each to go: a new long function fails the test, and so does a listed one that got
shorter without being struck off.

Run it as a script to see every function over the limit, longest first::

    python tests/test_function_length.py [LIMIT]
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "wallslide"
LIMIT = 80  #: lines from ``def`` to the function's last line, its docstring and nested functions included

#: "module:qualified.name" -> why it is still long. The engine's kernels and the hybrid supervisor are
#: being rewritten as one engine (issue "One hybrid engine"): they are split there, not here.
KNOWN_LONG = {
    "supervisor.py:fly_run_continuous": "the hybrid engine's rewrite",
    "supervisor.py:fly_run": "the hybrid engine's rewrite",
    "engine/continuous.py:integrate": "the hybrid engine's rewrite",
    "animate.py:build_scene": "not split yet (one figure: the scene, the gauges, the height, and the frame update)",
}


def long_functions(limit: int = LIMIT) -> list[tuple[int, str]]:
    """``(lines, "path:qualname")`` of every function of the package longer than ``limit`` lines."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()

        def visit(node: ast.AST, prefix: str) -> None:
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    name = f"{prefix}{child.name}"
                    lines = child.end_lineno - child.lineno + 1  # type: ignore[operator]
                    if lines > limit:
                        found.append((lines, f"{rel}:{name}"))
                    visit(child, f"{name}.")
                elif isinstance(child, ast.ClassDef):
                    visit(child, f"{prefix}{child.name}.")
                else:
                    visit(child, prefix)

        visit(ast.parse(path.read_text(encoding="utf-8")), "")
    return sorted(found, reverse=True)


def test_the_lister_counts_lines_from_def_to_the_end(tmp_path: Path) -> None:
    tree = ast.parse("def f():\n" + "    x = 1\n" * 80 + "\n\ndef g():\n    pass\n")
    f, g = (n for n in tree.body if isinstance(n, ast.FunctionDef))
    assert (f.end_lineno - f.lineno + 1, g.end_lineno - g.lineno + 1) == (81, 2)  # type: ignore[operator]


def test_no_function_is_over_80_lines() -> None:
    found = {name for _, name in long_functions()}
    assert found == set(KNOWN_LONG), (f"functions over {LIMIT} lines: {sorted(found - set(KNOWN_LONG))}; "
                                      f"no longer long (strike them off KNOWN_LONG): {sorted(set(KNOWN_LONG) - found)}")


if __name__ == "__main__":
    limit = int(sys.argv[1]) if len(sys.argv) > 1 else LIMIT
    rows = long_functions(limit)
    for lines, name in rows:
        print(f"{lines:5d}  {name}" + ("   (listed: " + KNOWN_LONG[name] + ")" if name in KNOWN_LONG else ""))
    print(f"{len(rows)} functions over {limit} lines")
