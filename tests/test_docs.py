"""The examples in the docstrings and the README run and print what they claim."""

import doctest
import importlib
import re
from pathlib import Path

import pytest

MODULES = ["wallslide", "wallslide.dynamics", "wallslide.controllers.adaptive", "wallslide.controllers.known_friction",
           "wallslide.impact"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def test_readme_python_example_runs() -> None:
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, flags=re.S)
    assert blocks, "the README has a Python example"
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})
