"""The package's long functions and long modules, measured from its source (no import).

    python benchmarks/code_size.py            # names: functions over 80 lines, modules over 500
    python benchmarks/code_size.py --lines    # with their line counts, longest first

A function's length is from its ``def`` to its last line (docstring and nested functions
included); a module's is its number of lines. ``tests/test_function_length.py`` fails on a new
function over the limit, and docs/architecture.md says why each long module is one concept.
"""

from __future__ import annotations

import argparse
import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "wallslide"
FUNCTION_LIMIT = 80
MODULE_LIMIT = 500


def long_functions(limit: int = FUNCTION_LIMIT, package: Path = PACKAGE) -> list[tuple[int, str]]:
    """``(lines, "path:qualname")`` of every function of the package longer than ``limit`` lines,
    longest first (methods as ``Class.name``, nested functions as ``outer.inner``)."""
    found = []
    for path in sorted(package.rglob("*.py")):
        rel = path.relative_to(package).as_posix()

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
    return sorted(found, key=lambda row: (-row[0], row[1]))


def long_modules(limit: int = MODULE_LIMIT, package: Path = PACKAGE) -> list[tuple[int, str]]:
    """``(lines, path)`` of every module of the package longer than ``limit`` lines, longest first."""
    found = []
    for path in sorted(package.rglob("*.py")):
        lines = len(path.read_text(encoding="utf-8").splitlines())
        if lines > limit:
            found.append((lines, path.relative_to(package).as_posix()))
    return sorted(found, key=lambda row: (-row[0], row[1]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lines", action="store_true", help="print each one's line count, longest first")
    args = parser.parse_args()
    for what, rows, limit in (("functions", long_functions(), FUNCTION_LIMIT),
                              ("modules", long_modules(), MODULE_LIMIT)):
        print(f"{what} over {limit} lines: {len(rows)}")
        for lines, name in (rows if args.lines else sorted(rows, key=lambda row: row[1])):
            print(f"  {lines:5d}  {name}" if args.lines else f"  {name}")


if __name__ == "__main__":
    main()
