"""Wilson intervals against published values; outcome rates and field summaries."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sna.campaign.stats import (
    field_summary,
    mcnemar_exact_p,
    numeric_values,
    outcome_rates,
    paired_outcomes,
    wilson_interval,
)

Z95 = 1.959963984540054


def test_zero_failures_in_300_runs_bound_the_rate_below_1_26_percent() -> None:
    low, high = wilson_interval(0, 300)
    assert low == 0.0
    assert high == pytest.approx(Z95**2 / (300 + Z95**2), rel=1e-12)
    assert round(100 * high, 2) == 1.26


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [  # Newcombe (1998), Stat. Med. 17:857, Table I, method 3 (Wilson score, no correction)
        (81, 263, 0.2553, 0.3662),
        (15, 148, 0.0624, 0.1605),
        (0, 20, 0.0000, 0.1611),
        (1, 29, 0.0061, 0.1718),
        (29, 29, 0.8830, 1.0000),
    ],
)
def test_wilson_matches_newcombes_table(k: int, n: int, low: float, high: float) -> None:
    got = wilson_interval(k, n)
    assert got == pytest.approx((low, high), abs=5e-5)


@given(st.integers(1, 5000).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
def test_wilson_bounds_solve_the_score_equation(case: tuple[int, int]) -> None:
    k, n = case
    low, high = wilson_interval(k, n)
    p_hat = k / n
    assert 0.0 <= low <= p_hat <= high <= 1.0
    for bound in (low, high):  # |p_hat - p| = z sqrt(p (1 - p) / n) at each open end
        if 0.0 < bound < 1.0:
            assert abs(p_hat - bound) == pytest.approx(
                Z95 * math.sqrt(bound * (1 - bound) / n), rel=1e-7, abs=1e-12
            )
    mirrored = wilson_interval(n - k, n)
    assert mirrored == pytest.approx((1 - high, 1 - low), abs=1e-12)


def test_wilson_edge_cases() -> None:
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(5, 3)
    narrow, wide = wilson_interval(10, 100, 0.8), wilson_interval(10, 100, 0.99)
    assert wide[0] < narrow[0] and narrow[1] < wide[1]


def test_outcome_rates_per_strategy_list_every_outcome() -> None:
    rows = [{"strategy": "a", "outcome": "collision"}] * 3 + [
        {"strategy": "a", "outcome": "reached_goal"}
    ] * 7
    rows += [{"strategy": "b", "outcome": "reached_goal"}] * 9 + [
        {"strategy": "b", "outcome": "error"}
    ]
    table = outcome_rates(rows, ["b", "a"])
    assert list(table) == ["b", "a"]
    assert sorted(table["a"]) == sorted(table["b"]) == ["collision", "error", "reached_goal"]
    collision = table["a"]["collision"]
    assert (collision.count, collision.n, collision.rate) == (3, 10, 0.3)
    assert (collision.low, collision.high) == wilson_interval(3, 10)
    assert table["b"]["collision"].count == 0 and table["b"]["error"].count == 1
    assert outcome_rates(rows, ["c"])["c"]["collision"].n == 0


def test_numeric_values_tolerate_missing_and_none() -> None:
    rows = [{"x": 1.0}, {"x": None}, {}, {"x": float("nan")}, {"x": True}, {"x": 3}]
    assert numeric_values(rows, "x") == ([1.0, 3.0], 4)


def test_field_summary_matches_numpy() -> None:
    values = list(np.random.default_rng(5).normal(50.0, 10.0, 101))
    summary = field_summary(values, missing=2)
    assert summary["n"] == 101 and summary["missing"] == 2
    assert summary["mean"] == pytest.approx(np.mean(values))
    assert summary["std"] == pytest.approx(np.std(values, ddof=1))
    assert summary["median"] == pytest.approx(np.median(values))
    assert summary["p05"] == pytest.approx(np.percentile(values, 5))
    assert summary["min"] == min(values) and summary["max"] == max(values)
    assert field_summary([4.0])["std"] is None
    empty = field_summary([], missing=3)
    assert empty["n"] == 0 and empty["mean"] is None and empty["max"] is None


def test_mcnemar_exact_p_against_the_binomial_sum() -> None:
    assert mcnemar_exact_p(1, 9) == pytest.approx(2 * (1 + 10) / 1024)  # 0.0215
    assert mcnemar_exact_p(9, 1) == mcnemar_exact_p(1, 9)
    assert mcnemar_exact_p(5, 5) == 1.0 and mcnemar_exact_p(0, 0) == 1.0
    assert mcnemar_exact_p(0, 6) == pytest.approx(2 / 64)


def test_paired_outcomes_count_the_same_worlds() -> None:
    outcomes_a = ["collision", "collision", "ok", "ok", "collision"]
    outcomes_b = ["collision", "ok", "ok", "ok", "ok"]
    rows = [{"index": i, "strategy": "a", "outcome": o} for i, o in enumerate(outcomes_a)]
    rows += [{"index": i, "strategy": "b", "outcome": o} for i, o in enumerate(outcomes_b)]
    rows.append({"index": 9, "strategy": "a", "outcome": "collision"})  # b missing: not paired
    table = paired_outcomes(rows, ["a", "b"])
    collision = table["collision"]["a vs b"]
    assert collision == {
        "runs": 5,
        "both": 1,
        "only_a": 2,
        "only_b": 0,
        "neither": 2,
        "mcnemar_p": mcnemar_exact_p(2, 0),
    }
    assert table["ok"]["a vs b"]["only_b"] == 2
