"""Eq. (2): the Magic-Formula friction shape and the mu0 schedule."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wallslide import MagicFormula, Mu0Schedule, magic_formula
from wallslide._validate import ParameterError

finite = st.floats(-50.0, 50.0, allow_nan=False)
params = st.tuples(st.floats(0.1, 100.0), st.floats(0.1, 3.0), st.floats(-2.0, 1.0))


@given(v=finite, p=params)
def test_f_is_odd_and_bounded(v: float, p: tuple[float, float, float]) -> None:
    A, C, E = p
    f = magic_formula(v, A, C, E)
    assert abs(f) <= 1.0 + 1e-15
    assert magic_formula(-v, A, C, E) == pytest.approx(-f, abs=1e-15)


def test_f_zero_at_zero_and_known_values() -> None:
    law = MagicFormula()
    assert law(0.0) == 0.0
    # f(1 m/s) = 0.915 for the dry-road set (docs/paper-errata.md#unspecified), by hand:
    x = 10.0
    expected = math.sin(1.9 * math.atan(x - 0.97 * (x - math.atan(x))))
    assert law(1.0) == pytest.approx(expected, rel=1e-15)
    assert float(law(1.0)) == pytest.approx(0.915, abs=5e-4)
    # slope at the origin is C*A (the E-term is third order)
    h = 1e-7
    assert (law(h) - law(-h)) / (2 * h) == pytest.approx(1.9 * 10.0, rel=1e-6)


def test_f_peak_near_018() -> None:
    v = np.linspace(0.0, 2.0, 200_001)
    f = MagicFormula()(v)
    assert v[np.argmax(f)] == pytest.approx(0.18, abs=0.01)
    assert f.max() == pytest.approx(1.0, abs=1e-6)  # C = 1.9 < 2: the sine reaches 1 at C atan(.) = pi/2


@settings(max_examples=50)
@given(t=st.floats(-10, 100, allow_nan=False))
def test_schedule_right_continuous(t: float) -> None:
    s = Mu0Schedule(values=(0.1, 0.3), switch_times=(20.0,))
    assert s(t) == (0.1 if t < 20.0 else 0.3)
    assert s(20.0) == 0.3


def test_schedule_validation() -> None:
    with pytest.raises(ParameterError, match="switch_times"):
        Mu0Schedule(values=(0.1, 0.3))
    with pytest.raises(ParameterError, match="mu0 = -0.1"):
        Mu0Schedule(values=(-0.1,))
    with pytest.raises(ParameterError, match="increase"):
        Mu0Schedule(values=(0.1, 0.2, 0.3), switch_times=(5.0, 5.0))
    with pytest.raises(ParameterError, match="A = 0"):
        MagicFormula(A=0.0)
