"""The compiled plant kernels against their own Python source, to the bit.

booster/jit.py compiles the force model and the integrator; the source stays the one description of the
physics, and these tests hold the machine code to it: every IEEE operation the same, in the same order.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from booster.jit import python_function
from plant.atmosphere import air_by_code, us76_air
from plant.dynamics import STATE_SIZE, InputsTuple, RigidBodyModel, rk4, terms
from tests.conftest import make_mission

F9 = RigidBodyModel(make_mission("f9_downrange"))
THESIS = RigidBodyModel(make_mission("thesis_openloop", environment__atmosphere="exponential"))
NO_AIR = RigidBodyModel(make_mission("thesis_openloop", environment__aerodynamics=False))

finite = st.floats(allow_nan=False, allow_infinity=False)
unit = st.floats(-1.0, 1.0)


@st.composite
def states(draw: st.DrawFn) -> np.ndarray:
    q = np.array([draw(st.floats(-1.0, 1.0)) for _ in range(4)])
    norm = float(np.linalg.norm(q))
    q = q / norm if norm > 1e-3 else np.array([1.0, 0.0, 0.0, 0.0])
    pos = [draw(st.floats(-5e4, 5e4)), draw(st.floats(-5e4, 5e4)), -draw(st.floats(-900.0, 160_000.0))]
    vel = [draw(st.floats(-2500.0, 2500.0)) for _ in range(3)]
    rates = [draw(st.floats(-2.0, 2.0)) for _ in range(3)]
    mass = draw(st.floats(20_000.0, 450_000.0))
    return np.array([*pos, *vel, *q, *rates, mass])


@st.composite
def inputs(draw: st.DrawFn) -> InputsTuple:
    def four(scale: float) -> tuple[float, float, float, float]:
        a, b, c, d = (draw(unit) * scale for _ in range(4))
        return a, b, c, d

    def three(scale: float) -> tuple[float, float, float]:
        a, b, c = (draw(unit) * scale for _ in range(3))
        return a, b, c

    return (
        draw(st.sampled_from([0.0, 1.0])) * draw(st.floats(0.0, 2.6e6)),
        draw(unit) * 0.1,
        draw(unit) * 0.1,
        four(0.4),
        draw(st.sampled_from([0.0, 0.5, 1.0])),
        four(1.3) if draw(st.booleans()) else (0.0, 0.0, 0.0, 0.0),
        (draw(unit) * 1e5, draw(unit) * 1e5, draw(unit) * 1e5, draw(unit) * 1e6, draw(unit) * 1e6, draw(unit) * 1e6),
        three(30.0),
        three(1e4),
    )


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


@settings(max_examples=300, deadline=None)
@given(y=states(), inp=inputs(), which=st.sampled_from(["f9", "thesis", "no_air"]), with_air=st.booleans())
def test_the_compiled_derivative_is_its_source_to_the_bit(
    y: np.ndarray, inp: InputsTuple, which: str, with_air: bool
) -> None:
    model = {"f9": F9, "thesis": THESIS, "no_air": NO_AIR}[which]
    dy, extra = terms(y, inp, model.params, with_air)
    dy_py, extra_py = python_function(terms)(y, inp, model.params, with_air)
    assert dy.shape == (STATE_SIZE,)
    assert np.array_equal(dy, dy_py, equal_nan=True)
    assert all(_same(a, b) for a, b in zip(extra, extra_py, strict=True))


@settings(max_examples=150, deadline=None)
@given(y=states(), inp=inputs(), h=st.floats(1e-5, 0.02))
def test_the_compiled_rk4_step_is_its_source_to_the_bit(y: np.ndarray, inp: InputsTuple, h: float) -> None:
    out = rk4(y, inp, F9.params, h)
    assert np.array_equal(out, python_function(rk4)(y, inp, F9.params, h), equal_nan=True)
    assert math.isclose(float(np.linalg.norm(out[6:10])), 1.0, abs_tol=1e-12) or not np.all(np.isfinite(out))


@settings(max_examples=300, deadline=None)
@given(alt_m=st.floats(-1000.0, 400_000.0), code=st.sampled_from([0, 1]))
def test_the_compiled_atmosphere_is_its_source_to_the_bit(alt_m: float, code: int) -> None:
    assert air_by_code(code, alt_m) == python_function(air_by_code)(code, alt_m)


@pytest.mark.parametrize("alt_m", [-1000.5, math.nan])
def test_the_compiled_atmosphere_refuses_what_the_model_does_not_cover(alt_m: float) -> None:
    """Below the floor, or not a number: a bug upstream, raised inside the compiled derivative too."""
    with pytest.raises(ValueError, match="altitude"):
        us76_air(alt_m)
    y = np.array([0.0, 0.0, -alt_m, 0.0, 0.0, 10.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 30_000.0])
    no_input: InputsTuple = (0.0, 0.0, 0.0, (0.0,) * 4, 0.0, (0.0,) * 4, (0.0,) * 6, (0.0,) * 3, (0.0,) * 3)
    with pytest.raises(ValueError, match="altitude"):
        terms(y, no_input, F9.params, True)
