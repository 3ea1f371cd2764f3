"""Shared helpers for the tests."""

from __future__ import annotations

from dataclasses import replace

import wallslide as ws


def scenario(name: str, **engine: object) -> ws.Scenario:
    """A built-in scenario, optionally with engine settings replaced."""
    s = ws.load_scenario(name)
    if engine:
        s = replace(s, engine=replace(s.engine, **engine))
    return s


def shortened(s: ws.Scenario, duration: float) -> ws.Scenario:
    return replace(s, duration=duration)
