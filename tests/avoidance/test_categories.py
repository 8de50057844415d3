"""Table 2 as configuration: exact boundaries, drift angles, time-to-go categories."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sna.avoidance.categories import Category, CategoryTable, more_severe
from sna.errors import InputError

TABLE = CategoryTable()


@pytest.mark.parametrize(
    ("distance_m", "expected"),
    [
        (0.0, Category.I),
        (149.999, Category.I),
        (math.nextafter(150.0, 0.0), Category.I),
        (150.0, Category.II),
        (200.0, Category.II),
        (math.nextafter(300.0, 0.0), Category.II),
        (300.0, Category.III),
        (351.0, Category.III),
        (1e6, Category.III),
    ],
)
def test_table2_boundaries_belong_to_the_farther_category(
    distance_m: float, expected: Category
) -> None:
    assert TABLE.classify(distance_m) is expected


def test_drift_angles_are_the_papers() -> None:
    assert math.degrees(TABLE.drift_rad(Category.I)) == pytest.approx(15.0)
    assert math.degrees(TABLE.drift_rad(Category.II)) == pytest.approx(10.0)
    assert math.degrees(TABLE.drift_rad(Category.III)) == pytest.approx(5.0)


def test_thresholds_and_angles_are_configurable() -> None:
    table = CategoryTable.from_degrees(
        near_m=100.0, far_m=200.0, drift_i_deg=20.0, drift_ii_deg=12.0, drift_iii_deg=4.0
    )
    assert table.classify(99.0) is Category.I
    assert table.classify(100.0) is Category.II
    assert table.classify(150.0) is Category.II
    assert table.classify(200.0) is Category.III
    assert math.degrees(table.drift_rad(Category.I)) == pytest.approx(20.0)
    assert math.degrees(table.drift_rad(Category.III)) == pytest.approx(4.0)


@pytest.mark.parametrize(
    ("tau_s", "expected"),
    [
        (0.0, Category.I),
        (10.0, Category.I),
        (10.01, Category.II),
        (20.0, Category.II),
        (20.01, Category.III),
        (math.inf, Category.III),
    ],
)
def test_time_to_go_categories_use_the_tcas_times(tau_s: float, expected: Category) -> None:
    assert TABLE.classify_time_to_go(tau_s) is expected


def test_moving_obstacle_gets_the_more_severe_category() -> None:
    # far by distance (III) but closing fast (tau 8 s -> I)
    assert TABLE.classify_moving(340.0, 8.0) is Category.I
    # near by distance (I) although slowly closing (tau inf -> III)
    assert TABLE.classify_moving(100.0, math.inf) is Category.I
    assert TABLE.classify_moving(250.0, 15.0) is Category.II
    assert more_severe(Category.III, Category.II) is Category.II
    assert more_severe(Category.I, Category.III) is Category.I


@given(st.floats(0.0, 2000.0), st.floats(0.0, 2000.0))
def test_severity_never_grows_with_distance(a: float, b: float) -> None:
    near, far = min(a, b), max(a, b)
    assert TABLE.classify(near).severity >= TABLE.classify(far).severity


@pytest.mark.parametrize(
    "kwargs",
    [
        {"near_m": 300.0, "far_m": 150.0},
        {"near_m": -1.0},
        {"drift_iii_deg": 20.0},
        {"ra_time_to_go_s": 30.0},
        {"drift_i_deg": 95.0},
    ],
)
def test_inconsistent_tables_are_input_errors(kwargs: dict[str, float]) -> None:
    with pytest.raises(InputError):
        CategoryTable.from_degrees(**kwargs)


def test_bad_distances_are_rejected() -> None:
    with pytest.raises(ValueError):
        TABLE.classify(-1.0)
    with pytest.raises(ValueError):
        TABLE.classify(math.nan)
    with pytest.raises(ValueError):
        TABLE.classify_time_to_go(-0.5)
