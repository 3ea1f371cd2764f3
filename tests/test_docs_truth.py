"""What the README and docs/*.md name exists: every path of the repository they state, and every
``wallslide.xxx`` module or name (issue 18 item 6: the README named two modules that were gone).

Paths are the backquoted ones (``src/wallslide/dynamics.py``, ``tests/test_flight.py``,
``engine/kernels.py``, ``controllers/friction_blind_pd.py``), looked for from the repository's root,
from ``src/``, from ``src/wallslide/``, from ``examples/`` and beside the page; a bare file name
(``projection.py``) must be a file somewhere in the repository. Files of other projects that the
docs cite by name are listed in ``ELSEWHERE``.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "wallslide"
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

#: file names of other projects the docs cite (each page says whose), and placeholders
ELSEWHERE = {
    "vehicles/hummingbird_params.py", "crazyflie_params.py",  # RotorPy (docs/actuators.md)
    "mixer_multirotor.py",  # PX4 (docs/actuators.md)
    "module.py",  # docs/controllers.md: "a `module.py` beside the scenario", any name
}
#: dotted names under wallslide that are not modules or attributes: entry-point groups
ENTRY_POINT_GROUPS = {"wallslide.friction_laws", "wallslide.controllers", "wallslide.actuators"}
_PATH = re.compile(r"`([A-Za-z0-9_.][A-Za-z0-9_./-]*\.(?:py|toml|md|yml|c|h|json|csv))`")
_DOTTED = re.compile(r"(?<![\w./-])wallslide((?:\.[A-Za-z_][A-Za-z0-9_]*)+)")
_OUTPUT_DIRS = ("out/", "configs/", "OUT/", "DIR/")


def _text(page: Path) -> str:
    return page.read_text(encoding="utf-8")


def _exists(path: str, page: Path) -> bool:
    if path in ELSEWHERE:
        return True
    if "/" not in path:  # a bare name: a module of the package, an example, a benchmark, a test
        if not path.endswith(".py"):
            return True  # what runs write (summary.json, config.toml, report.md) is named bare
        dirs = (PACKAGE, ROOT / "examples", ROOT / "examples" / "controllers", ROOT / "benchmarks", ROOT / "tests")
        return any((d / path).is_file() for d in dirs)
    bases = (ROOT, ROOT / "src", PACKAGE, ROOT / "examples", page.parent)
    return any((base / path).exists() for base in bases)


def paths_named(page: Path) -> list[str]:
    return [p for p in _PATH.findall(_text(page)) if not p.startswith(_OUTPUT_DIRS)]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_path_a_page_names_exists(page: Path) -> None:
    missing = sorted({p for p in paths_named(page) if not _exists(p, page)})
    assert not missing, f"{page.relative_to(ROOT)} names files that do not exist: {missing}"


def test_every_src_path_exists() -> None:
    missing = []
    for page in PAGES:
        for path in re.findall(r"src/wallslide/[A-Za-z0-9_/.-]*[A-Za-z0-9_/]", _text(page)):
            if not (ROOT / path).exists():
                missing.append(f"{page.name}: {path}")
    assert not missing, missing


def _definitions(path: Path) -> set[str]:
    """Top-level names a module defines or imports."""
    names: set[str] = set()
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                names |= {n.id for n in ast.walk(t) if isinstance(n, ast.Name)}
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
    return names


def resolves(dotted: str) -> bool:
    """``wallslide.a.b.c`` is a module of the package, or a name defined at the top of one (read
    from its source, so that optional dependencies need not be installed)."""
    if dotted in ENTRY_POINT_GROUPS:
        return True
    parts = dotted.split(".")[1:]
    for cut in range(len(parts), -1, -1):
        base = PACKAGE.joinpath(*parts[:cut])
        module = base / "__init__.py" if (base / "__init__.py").is_file() else base.with_suffix(".py")
        if cut and not module.is_file():
            continue
        if cut == 0:
            module = PACKAGE / "__init__.py"
        rest = parts[cut:]
        return not rest or rest[0] in _definitions(module)
    return False  # pragma: no cover


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_wallslide_module_a_page_names_exists(page: Path) -> None:
    names = {"wallslide" + m.rstrip(".") for m in _DOTTED.findall(_text(page))}
    missing = sorted(n for n in names if not resolves(n))
    assert not missing, f"{page.relative_to(ROOT)} names what the package does not have: {missing}"


def test_the_checks_catch_what_was_wrong() -> None:
    """The two names the README once gave, and a module that is gone, are caught."""
    readme = ROOT / "README.md"
    assert not _exists("friction.py", readme) and not _exists("control.py", readme)  # interop/control.py is another
    assert not _exists("src/wallslide/control.py", readme) and not _exists("tests/test_no_such.py", readme)
    assert _exists("projection.py", readme) and _exists("friction_blind_pd.py", readme)
    assert _exists("engine/kernels.py", readme) and _exists("controllers/friction_blind_pd.py", readme)
    assert not resolves("wallslide.control") and not resolves("wallslide.config.no_such_name")
    assert resolves("wallslide.controllers.known_friction.thrust") and resolves("wallslide.layout.Y")
    assert resolves("wallslide.simulate") and resolves("wallslide.friction.magic_formula.magic_formula")


def test_flight_stop_reason_names_real_stop_reasons() -> None:
    from wallslide import flight
    from wallslide.layout import EVENT_NAMES

    doc = " ".join((flight.FlightResult.__doc__ or "").split())
    listed = re.findall(r"``([a-z_<>]+)``", doc[doc.index("stop_reason :"):doc.index("t_stop :")])
    assert "completed" in listed and len(listed) >= 4, listed
    unknown = [n for n in listed if n != "completed" and n not in EVENT_NAMES
               and not (n.startswith("<part>_") and any(e.endswith(n[len("<part>"):]) for e in EVENT_NAMES))]
    assert not unknown, f"FlightResult.stop_reason names what is no stop reason: {unknown}"


def test_friction_md_quotes_the_refusals_as_they_are() -> None:
    from wallslide import config

    text = " ".join(_text(ROOT / "docs" / "friction.md").split())
    d = config.scenario_to_dict(config.load("sine"))
    d["controller"]["model"]["friction"] = {"law": "coulomb_viscous", "b": 0.1}
    with pytest.raises(config.ConfigError) as info:
        config.scenario_from_dict(d)
    quoted = "controller.model.friction.law = 'coulomb_viscous': f(-100 m/s) = -11 exceeds 1 in magnitude"
    assert quoted in text and str(info.value).startswith(quoted), str(info.value)
