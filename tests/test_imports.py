"""The package's import graph has no cycle: statically, and by importing each module alone."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import wallslide

PACKAGE = Path(wallslide.__file__).resolve().parent


def modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def module_level_imports(name: str, path: Path) -> set[str]:
    """Package modules imported at module level (not inside functions) by ``name``."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found: set[str] = set()
    known = modules()
    for node in tree.body:  # module level only; also inside try/if at module level
        for sub in ast.walk(node) if isinstance(node, (ast.If, ast.Try)) else [node]:
            if isinstance(sub, ast.Import):
                found |= {a.name for a in sub.names if a.name.split(".")[0] == "wallslide"}
            elif isinstance(sub, ast.ImportFrom):
                if sub.level:
                    base = package.split(".")
                    base = base[: len(base) - sub.level + 1]
                    target = ".".join(base + ([sub.module] if sub.module else []))
                else:
                    target = sub.module or ""
                if target.split(".")[0] != "wallslide":
                    continue
                found.add(target)
                for alias in sub.names:  # `from . import closed_loop` imports a module
                    if f"{target}.{alias.name}" in known:
                        found.add(f"{target}.{alias.name}")
    return {m for m in found if m in known and m != name}


def test_the_module_level_import_graph_is_acyclic() -> None:
    graph = {name: module_level_imports(name, path) for name, path in modules().items()}
    # a module imports its parent packages implicitly; a package importing its own submodule then
    # closes a cycle whenever the submodule imports the package back
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph[n]):
            if state.get(m) == 1:
                cycle = stack[stack.index(m):] + [m]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n)
    assert "wallslide.engine" in graph["wallslide"] and "wallslide.layout" in graph["wallslide.result"]


def optional_dependencies() -> set[str]:
    """Import names of the extras' packages (pyproject.toml), e.g. control, gymnasium."""
    extras = tomllib.loads((PACKAGE.parents[1] / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    names = {re.split(r"[\s<>=!~;\[]", req, maxsplit=1)[0] for reqs in extras.values() for req in reqs}
    return {n.lower().replace("-", "_") for n in names if n != "wallslide"}


# a module of an extra (wallslide.interop.gym needs gymnasium) passes when only that extra is missing
_CHILD = ("import importlib, sys\ntry:\n    importlib.import_module(sys.argv[1])\nexcept ModuleNotFoundError as err:\n"
          "    if (err.name or '').split('.')[0] in sys.argv[2:]:\n        sys.exit(0)\n    raise\n")


def _import_alone(name: str) -> tuple[str, int, str]:
    r = subprocess.run([sys.executable, "-c", _CHILD, name, *sorted(optional_dependencies())], capture_output=True,
                       text=True, timeout=300)
    return name, r.returncode, r.stderr.strip().splitlines()[-1:] and r.stderr.strip().splitlines()[-1] or ""


def test_each_module_imports_alone_in_a_fresh_interpreter() -> None:
    names = sorted(n for n in modules() if not n.endswith("__main__"))  # __main__ runs the CLI
    with ThreadPoolExecutor(max_workers=4) as pool:
        results = list(pool.map(_import_alone, names))
    failed = [(n, err) for n, code, err in results if code != 0]
    assert not failed, failed
    assert len(results) > 30
