"""The adapted manager's cheap ``replace`` of its state (issue 16): the same state as
:func:`dataclasses.replace`, field for field, whatever fields change."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sna.avoidance.adapted_path import AdaptedPathConfig, AvoidanceState, Phase, replace
from sna.avoidance.categories import Category, Direction
from sna.paths.bezier import BezierPath

_NAMES = tuple(f.name for f in dataclasses.fields(AvoidanceState))
_ORIGINAL = BezierPath.from_points([(0.0, 0.0), (300.0, 0.0), (600.0, 200.0)])
_OTHER = BezierPath.from_points([(0.0, 0.0), (100.0, 50.0)])
_VALUES = {
    "original": _OTHER,
    "path": _OTHER,
    "phase": Phase.DRIFT,
    "tracks": (),
    "next_track_id": 7,
    "manoeuvre_tracks": frozenset({1, 2}),
    "category": Category.II,
    "side": Direction.LEFT,
    "pending_path": _OTHER,
    "pending_events": (),
    "replan_requested": True,
    "decided_tracks": frozenset({3}),
}


def _value(name: str, k: int) -> object:
    return _VALUES.get(name, float(k) + 0.25)  # the float fields: any number


def _base() -> AvoidanceState:
    return AvoidanceState(
        original=_ORIGINAL, path=_ORIGINAL, record_start_s=1.5, last_warning_s=-math.inf
    )


@given(st.sets(st.sampled_from(_NAMES)))
def test_replace_is_dataclasses_replace(names: set[str]) -> None:
    state = _base()
    changes = {name: _value(name, k) for k, name in enumerate(sorted(names))}
    mine = replace(state, **changes)
    reference = dataclasses.replace(state, **changes)
    assert type(mine) is AvoidanceState
    for name in _NAMES:
        assert getattr(mine, name) is getattr(reference, name), name
    # the original is left as it was (frozen state, a new object)
    assert mine is not state and state == _base()


def test_replace_rejects_an_unknown_field_and_other_types_fall_back() -> None:
    with pytest.raises(TypeError):
        replace(_base(), no_such_field=1.0)
    config = AdaptedPathConfig()
    assert replace(config, clearance_m=33.0) == dataclasses.replace(config, clearance_m=33.0)
