"""ParamStore: the table of FSW parameters, and the one door (`set`) every value goes through."""

from __future__ import annotations

import math
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fsw.params import PARAMS, ParamError, ParamStore

NAMES = sorted(PARAMS)
MAVLINK_PARAM_ID_LEN = 16  # PARAM_SET/PARAM_VALUE param_id is char[16]


def test_table_is_not_empty_and_names_are_unique() -> None:
    # PARAMS is a dict built from a tuple: a duplicated name would silently drop a definition.
    from fsw import params as module

    defs = module._DEFS
    assert len(defs) > 0
    assert len({d.name for d in defs}) == len(defs)


@pytest.mark.parametrize("name", NAMES)
def test_default_inside_its_range(name: str) -> None:
    d = PARAMS[name]
    assert math.isfinite(d.low) and math.isfinite(d.high)
    assert d.low < d.high, f"{name}: empty range"
    assert d.low <= d.default <= d.high, f"{name}: default {d.default} outside [{d.low}, {d.high}]"


@pytest.mark.parametrize("name", NAMES)
def test_name_fits_a_mavlink_param_id(name: str) -> None:
    assert len(name) <= MAVLINK_PARAM_ID_LEN
    assert name.isascii() and name == name.upper()
    assert PARAMS[name].name == name


def test_store_starts_at_the_defaults() -> None:
    store = ParamStore()
    assert store.names() == list(PARAMS)
    for name in NAMES:
        assert store[name] == PARAMS[name].default
    # index() is the PARAM_VALUE param_index: position in the table, round trip through names().
    for i, name in enumerate(store.names()):
        assert store.index(name) == i


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("name", ["ATT_KP", "SEQ_TD_ALT_M", "ALLOC_W_RATE"])
def test_set_refuses_non_finite_and_keeps_the_old_value(name: str, bad: float) -> None:
    store = ParamStore()
    before = store[name]
    with pytest.raises(ParamError, match=re.escape(name)) as info:
        store.set(name, bad)
    # Said as such, not as "nan outside [...]" (NaN fails every comparison, so a range check alone would refuse it).
    assert "not finite" in str(info.value)
    assert store[name] == before


@pytest.mark.parametrize("name", NAMES)
def test_set_refuses_out_of_range_naming_parameter_and_range(name: str) -> None:
    d = PARAMS[name]
    store = ParamStore()
    before = store[name]
    # The nearest floats outside the range: the bounds themselves are inclusive, one ulp past is not.
    for value in (math.nextafter(d.low, -math.inf), math.nextafter(d.high, math.inf), d.high + 1e6):
        with pytest.raises(ParamError) as info:
            store.set(name, value)
        message = str(info.value)
        assert name in message
        assert str(d.low) in message and str(d.high) in message, message
        assert store[name] == before


@pytest.mark.parametrize("name", NAMES)
def test_bounds_are_inclusive(name: str) -> None:
    d = PARAMS[name]
    store = ParamStore()
    assert store.set(name, d.low) == d.low
    assert store[name] == d.low
    assert store.set(name, d.high) == d.high
    assert store[name] == d.high


@pytest.mark.parametrize("name", ["", "att_kp", "ATT_KP ", "NOT_A_PARAM", "X" * 17])
def test_set_refuses_unknown_names(name: str) -> None:
    store = ParamStore()
    before = {n: store[n] for n in NAMES}
    with pytest.raises(ParamError, match="unknown"):
        store.set(name, 1.0)
    assert {n: store[n] for n in NAMES} == before
    with pytest.raises(KeyError):
        store[name]


@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_set_accepts_exactly_the_range(data: st.DataObject) -> None:
    name = data.draw(st.sampled_from(NAMES))
    d = PARAMS[name]
    span = d.high - d.low
    value = data.draw(st.floats(d.low - span, d.high + span, allow_nan=False))
    store = ParamStore()
    before = store[name]
    if d.low <= value <= d.high:
        assert store.set(name, value) == value
        assert store[name] == value
        assert isinstance(store[name], float)
    else:
        with pytest.raises(ParamError):
            store.set(name, value)
        assert store[name] == before


def test_overrides_from_a_mapping_are_applied() -> None:
    overrides = {"ATT_KP": 2.5, "SEQ_COAST_S": 10.0, "ALLOC_PINV": 1.0}
    store = ParamStore(overrides)
    for name, value in overrides.items():
        assert store[name] == value
    for name in set(NAMES) - set(overrides):
        assert store[name] == PARAMS[name].default
    # The store reads the mapping, it does not keep it: later edits to the mapping change nothing.
    overrides["ATT_KP"] = 3.0
    assert store["ATT_KP"] == 2.5


@pytest.mark.parametrize(
    ("overrides", "pattern"),
    [
        ({"ATT_KP": 99.0}, r"ATT_KP.*\[0\.0, 20\.0\]"),
        ({"NOPE": 1.0}, "unknown parameter 'NOPE'"),
        ({"ATT_KP": 1.0, "GDN_LAND_ACC": math.nan}, "GDN_LAND_ACC"),
    ],
)
def test_overrides_are_validated(overrides: dict[str, float], pattern: str) -> None:
    with pytest.raises(ParamError, match=pattern):
        ParamStore(overrides)


def test_param_error_is_a_value_error() -> None:
    # Callers (the mission loader, PARAM_SET) catch ValueError.
    assert issubclass(ParamError, ValueError)


def test_version_counts_changes_only() -> None:
    """The executive re-derives the FSW's settings when the version moves: a change moves it, setting the value
    it already has or a refused value does not."""
    store = ParamStore()
    start = store.version
    store.set("GDN_MAX_TILT", store["GDN_MAX_TILT"])
    assert store.version == start
    store.set("GDN_MAX_TILT", 12.0)
    assert store.version == start + 1
    with pytest.raises(ParamError):
        store.set("GDN_MAX_TILT", 99.0)
    assert store.version == start + 1 and store["GDN_MAX_TILT"] == 12.0
