"""The package's layers (docs/architecture.md): each module belongs to one layer and imports only
modules of its own layer or of the layers below it, at module level or inside a function.

The layers are the folders of the agreed tree; until every module has moved into its folder the
table below names each module's layer. The wrong-way edges that exist today are listed one by one
in ``KNOWN_WRONG_WAY``: a new one fails the test, and so does removing one without striking it off.
"""

from __future__ import annotations

import ast
from pathlib import Path

import wallslide

PACKAGE = Path(wallslide.__file__).resolve().parent

#: bottom to top
LAYERS = ("core", "model", "scenario", "engine", "analysis", "io", "studies", "interop", "cli", "api")

#: module (relative to the package, without ``wallslide.``) or folder prefix -> layer
LAYER_OF = {
    "_version": "core", "_jit": "core", "_validate": "core", "plugins": "core", "errors": "core",
    "layout": "model", "dynamics": "model", "freeflight": "model", "impact": "model", "projection": "model",
    "trajectories": "model", "sensors": "model", "gains": "model", "friction": "model", "controllers": "model",
    "actuators": "model", "spatial": "model",
    "scenario": "scenario", "scenarios": "scenario", "config": "scenario", "flightplan": "scenario",
    "templates": "scenario",
    "scenario_schema": "scenario", "scenario_validate": "scenario", "scenario_build": "scenario",
    "scenario_overrides": "scenario", "scenario_toml": "scenario", "scenario_files": "scenario",
    "scenario_gains": "scenario",
    "spaceplan": "scenario", "space_certificate": "scenario", "space": "engine", "space_report": "studies",
    "engine": "engine", "supervisor": "engine", "flight": "engine", "result": "engine",
    "metrics": "analysis", "space_metrics": "analysis", "certify": "analysis", "sampling": "analysis", "claims": "analysis",
    "_outdir": "io", "outputs": "io", "rundir": "io", "plotting": "io", "animate": "io", "compare": "io", "viewer": "io", "viewer_page": "io", "animate3d": "io",
    "compare_space": "io",
    "reproduce": "studies", "report": "studies", "robustness": "studies", "montecarlo": "studies",
    "cluster": "studies", "_resources": "studies", "flight_report": "studies",
    "interop": "interop", "crosscheck": "interop", "codegen": "interop",
    "cli": "cli", "__main__": "cli", "plugin_check": "cli",
    "": "api",  # wallslide/__init__.py: the public API re-exports from every layer below the command line
}

#: (importer, imported) edges that run the wrong way today; each is to go (issue: the house)
KNOWN_WRONG_WAY = {
    ("outputs", "montecarlo"),   # the Monte Carlo writer belongs to the study, not to the run writer
}


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _is_module(dotted: str) -> bool:
    path = PACKAGE.joinpath(*dotted.strip(".").split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def layer_of(module: str) -> str:
    head = module.split(".")[0]
    if module in LAYER_OF:
        return LAYER_OF[module]
    if head in LAYER_OF:
        return LAYER_OF[head]
    raise KeyError(module)


def imports(module: str, path: Path) -> set[str]:
    """The package's modules that ``module`` imports anywhere in its file (module level or lazily)."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name.partition(".")[2] for a in node.names if a.name.split(".")[0] == "wallslide"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".") if package else []
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            elif (node.module or "").split(".")[0] == "wallslide":
                target = (node.module or "").partition(".")[2]
            else:
                continue
            submodules = {f"{target}.{a.name}".lstrip(".") for a in node.names if _is_module(f"{target}.{a.name}")}
            found |= submodules
            if len(submodules) < len(node.names):  # a name the module itself defines or re-exports
                found.add(target)
    return {m for m in found if m != module}


def edges() -> list[tuple[str, str, str, str]]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = _module_name(path)
        for target in sorted(imports(module, path)):
            out.append((module, target, layer_of(module), layer_of(target)))
    return out


def test_every_module_has_a_layer() -> None:
    missing = []
    for path in sorted(PACKAGE.rglob("*.py")):
        try:
            layer_of(_module_name(path))
        except KeyError:
            missing.append(_module_name(path))
    assert not missing, f"modules with no layer in LAYER_OF (docs/architecture.md): {missing}"


def test_imports_run_down_the_layers_only() -> None:
    wrong = {(module, target) for module, target, a, b in edges() if LAYERS.index(b) > LAYERS.index(a)}
    assert wrong == KNOWN_WRONG_WAY, (f"new wrong-way imports: {sorted(wrong - KNOWN_WRONG_WAY)}; "
                                      f"gone (strike them off KNOWN_WRONG_WAY): {sorted(KNOWN_WRONG_WAY - wrong)}")
