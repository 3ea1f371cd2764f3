"""What `pip install` brings: numba as a core dependency, the `fast` extra kept for old commands, an
`all` extra naming every other one; and without numba, one notice and the same run as plain Python."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

from wallslide import config

ROOT = Path(__file__).resolve().parents[1]


def _name(requirement: str) -> str:
    return re.split(r"[<>=!~\[; ]", requirement, maxsplit=1)[0].lower()


def test_numba_is_a_core_dependency_and_all_names_every_extra() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert "numba" in {_name(r) for r in project["dependencies"]}
    extras = project["optional-dependencies"]
    assert extras["fast"] == []  # kept: `pip install ".[fast]"` (the README's command) still works
    (everything,) = extras["all"]
    named = re.fullmatch(r"wallslide\[([a-z0-9_,-]+)\]", everything)
    assert named, everything
    assert sorted(named.group(1).split(",")) == sorted(k for k in extras if k != "all")


def test_the_readme_install_commands_name_existing_extras() -> None:
    readme = (ROOT / "README.md").read_text()
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    used = re.findall(r'pip install (?:-e )?"\.\[([a-z,]+)\]"', readme)
    assert used and all(e in extras for group in used for e in group.split(","))


def test_without_numba_one_notice_and_the_run_completes(tmp_path: Path) -> None:
    scenario = tmp_path / "short.toml"
    scenario.write_text(config.builtin_text("sine").replace("duration = 20.0", "duration = 0.2", 1))
    code = ("import sys\nsys.modules['numba'] = None\nfrom wallslide.cli import main\n"
            f"raise SystemExit(main(['run', {str(scenario)!r}, '--out', {str(tmp_path / 'out')!r}, '--no-figures']))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("wallslide: notice: numba cannot be imported (ModuleNotFoundError: ")
    assert lines[0].endswith("so the simulation runs as plain Python (much slower); `pip install numba` brings it "
                             "back")
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert summary["engine"]["backend"] == "python (numba not available or disabled)"
