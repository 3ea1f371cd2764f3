"""config.toml as tomli-w writes it (wallslide.scenario_toml): every built-in round-trips exactly,
the header is comments, and what TOML cannot hold back is refused by name."""

from __future__ import annotations

import tomllib
from dataclasses import replace
from enum import Enum

import numpy as np
import pytest

from wallslide import config, scenario_toml


@pytest.mark.parametrize("name", config.ALL_BUILTIN)
def test_every_builtin_round_trips_and_rewrites_byte_identically(name: str) -> None:
    s = config.load(name)
    text = config.dumps(s, header=f"run of {name}\n\nline 3")
    assert text.startswith(f"# run of {name}\n#\n# line 3\n\n[scenario]\n")
    again = config.loads(text)
    assert again == s
    assert config.dumps(again, header=f"run of {name}\n\nline 3") == text
    assert tomllib.loads(text) == scenario_toml._plain(config.scenario_to_dict(s))


def test_strings_with_newlines_quotes_and_control_characters_round_trip() -> None:
    s = replace(config.load("sine"), description='two\nlines, a "quote", a tab\t, DEL \x7f, \\ and \u00e9')
    assert config.loads(config.dumps(s)).description == s.description


def test_plain_values_for_tomli_w() -> None:
    class Form(Enum):
        A = "derived"

    plain = scenario_toml._plain({"a": (1, np.int64(2)), "b": {"c": Form.A, "d": np.float64(0.5)}, "e": [True]})
    assert plain == {"a": [1, 2], "b": {"c": "derived", "d": 0.5}, "e": [True]}
    assert type(plain["a"][1]) is int and type(plain["b"]["d"]) is float
    for bad in (float("nan"), float("inf"), np.float64(-np.inf)):
        with pytest.raises(ValueError, match=r"cannot write non-finite engine\.rate = "):
            scenario_toml._plain({"engine": {"rate": bad}})
    with pytest.raises(TypeError, match="cannot write scenario.name of type NoneType"):
        scenario_toml._plain({"scenario": {"name": None}})
