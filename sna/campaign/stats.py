"""Campaign statistics: Wilson score intervals, outcome rates, distribution summaries.

Pure functions over result rows (dicts as stored in ``results.jsonl``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from statistics import NormalDist
from typing import Any

import numpy as np

__all__ = [
    "OutcomeRate",
    "field_summary",
    "mcnemar_exact_p",
    "numeric_values",
    "outcome_rates",
    "paired_outcomes",
    "wilson_interval",
]

_QUANTILES = (("p05", 5.0), ("p25", 25.0), ("median", 50.0), ("p75", 75.0), ("p95", 95.0))


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval (Wilson 1927; Newcombe 1998 method 3, no continuity correction)
    for a binomial proportion ``successes / n``, as ``(low, high)`` fractions in [0, 1].

    For ``n == 0`` nothing is known: ``(0.0, 1.0)``.
    """
    if n < 0 or not 0 <= successes <= max(n, 0):
        raise ValueError(f"need 0 <= successes <= n, got {successes} of {n}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if n == 0:
        return 0.0, 1.0
    z = NormalDist().inv_cdf(0.5 + confidence / 2.0)
    p = successes / n
    z2n = z * z / n
    centre = (p + z2n / 2.0) / (1.0 + z2n)
    half = z / (1.0 + z2n) * math.sqrt(p * (1.0 - p) / n + z2n / (4.0 * n))
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


@dataclass(frozen=True, slots=True)
class OutcomeRate:
    """How often one outcome happened for one strategy, with its Wilson interval."""

    strategy: str
    outcome: str
    count: int
    n: int
    rate: float
    low: float
    high: float

    def to_json(self) -> dict[str, Any]:
        return {
            "count": self.count,
            "n": self.n,
            "rate": self.rate,
            "low": self.low,
            "high": self.high,
        }


def outcome_rates(
    rows: Iterable[Mapping[str, Any]],
    strategies: Sequence[str] | None = None,
    confidence: float = 0.95,
) -> dict[str, dict[str, OutcomeRate]]:
    """``{strategy: {outcome: OutcomeRate}}`` over all rows (errors included as outcome
    ``"error"``). Every strategy lists every outcome seen in any strategy, sorted by name, so
    strategies compare side by side; ``strategies`` fixes their order (default: sorted)."""
    counts: dict[str, dict[str, int]] = {}
    outcomes: set[str] = set()
    for row in rows:
        strategy, outcome = str(row["strategy"]), str(row["outcome"])
        counts.setdefault(strategy, {})
        counts[strategy][outcome] = counts[strategy].get(outcome, 0) + 1
        outcomes.add(outcome)
    order = list(strategies) if strategies is not None else sorted(counts)
    table: dict[str, dict[str, OutcomeRate]] = {}
    for strategy in order:
        per = counts.get(strategy, {})
        n = sum(per.values())
        table[strategy] = {}
        for outcome in sorted(outcomes):
            k = per.get(outcome, 0)
            low, high = wilson_interval(k, n, confidence)
            rate = k / n if n else 0.0
            table[strategy][outcome] = OutcomeRate(strategy, outcome, k, n, rate, low, high)
    return table


def numeric_values(rows: Iterable[Mapping[str, Any]], name: str) -> tuple[list[float], int]:
    """The finite numbers in field ``name`` of ``rows`` and how many rows lacked one (missing,
    ``None``, non-numeric or non-finite)."""
    values: list[float] = []
    missing = 0
    for row in rows:
        value = row.get(name)
        if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value):
            values.append(float(value))
        else:
            missing += 1
    return values, missing


def field_summary(values: Sequence[float], missing: int = 0) -> dict[str, Any]:
    """Summary of a numeric field: ``n``, ``missing``, ``mean``, ``std`` (sample, ddof = 1),
    ``min``, ``p05``, ``p25``, ``median``, ``p75``, ``p95``, ``max`` (linear-interpolated
    percentiles); statistics are ``None`` when there are no values (``std`` when n < 2)."""
    summary: dict[str, Any] = {"n": len(values), "missing": missing}
    if not values:
        for key in ("mean", "std", "min", *(k for k, _ in _QUANTILES), "max"):
            summary[key] = None
        return summary
    array = np.asarray(values, dtype=float)
    summary["mean"] = float(array.mean())
    summary["std"] = float(array.std(ddof=1)) if array.size > 1 else None
    summary["min"] = float(array.min())
    for key, q in _QUANTILES:
        summary[key] = float(np.percentile(array, q))
    summary["max"] = float(array.max())
    return summary


def mcnemar_exact_p(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value from the discordant pair counts: the binomial test of
    ``only_a`` successes in ``only_a + only_b`` trials at p = 1/2 (1.0 without discordance)."""
    if only_a < 0 or only_b < 0:
        raise ValueError(f"counts must be >= 0, got {only_a}, {only_b}")
    n = only_a + only_b
    if n == 0:
        return 1.0
    k = min(only_a, only_b)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def paired_outcomes(
    rows: Iterable[Mapping[str, Any]], strategies: Sequence[str]
) -> dict[str, dict[str, dict[str, Any]]]:
    """Paired comparison of strategies over the same sampled worlds (common random numbers).

    For every outcome and every pair ``"a vs b"`` of ``strategies`` (in their order): over the
    runs that have a row for both, how many had the outcome with both, only with ``a``, only
    with ``b``, with neither, and the exact McNemar p-value of the difference. Returns
    ``{outcome: {"a vs b": {...}}}``.
    """
    by_run: dict[int, dict[str, str]] = {}
    outcomes: set[str] = set()
    for row in rows:
        by_run.setdefault(int(row["index"]), {})[str(row["strategy"])] = str(row["outcome"])
        outcomes.add(str(row["outcome"]))
    table: dict[str, dict[str, dict[str, Any]]] = {}
    for outcome in sorted(outcomes):
        table[outcome] = {}
        for i, a in enumerate(strategies):
            for b in strategies[i + 1 :]:
                both = only_a = only_b = neither = 0
                for per in by_run.values():
                    if a not in per or b not in per:
                        continue
                    in_a, in_b = per[a] == outcome, per[b] == outcome
                    both += in_a and in_b
                    only_a += in_a and not in_b
                    only_b += in_b and not in_a
                    neither += not (in_a or in_b)
                table[outcome][f"{a} vs {b}"] = {
                    "runs": both + only_a + only_b + neither,
                    "both": both,
                    f"only_{a}": only_a,
                    f"only_{b}": only_b,
                    "neither": neither,
                    "mcnemar_p": mcnemar_exact_p(only_a, only_b),
                }
    return table
