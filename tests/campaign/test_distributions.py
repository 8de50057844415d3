"""Distributions, their validation, and the deterministic override sampler."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sna.campaign.distributions import (
    CampaignDefinition,
    CampaignSpec,
    Choice,
    Constant,
    IntRange,
    Normal,
    Uniform,
    campaign_from_table,
    distribution_from_table,
    stream_name,
)
from sna.errors import CampaignError, InputError
from sna.randomness import stream

finite = st.floats(min_value=-1e9, max_value=1e9, allow_nan=False)


@given(finite, finite, st.integers(0, 2**32))
def test_uniform_stays_in_its_closed_interval(a: float, b: float, seed: int) -> None:
    low, high = min(a, b), max(a, b)
    value = Uniform(low, high).sample(np.random.default_rng(seed))
    assert isinstance(value, float) and low <= value <= high


def test_int_range_is_inclusive_at_both_ends() -> None:
    rng = np.random.default_rng(1)
    values = [IntRange(1, 3).sample(rng) for _ in range(300)]
    assert set(values) == {1, 2, 3} and all(type(v) is int for v in values)
    assert IntRange(4, 4).sample(rng) == 4


def test_normal_has_its_mean_and_sigma() -> None:
    rng = np.random.default_rng(2)
    values = np.array([Normal(10.0, 2.0).sample(rng) for _ in range(4000)])
    assert abs(values.mean() - 10.0) < 5 * 2.0 / np.sqrt(4000)
    assert abs(values.std() - 2.0) < 0.1
    assert Normal(3.0, 0.0).sample(rng) == 3.0


def test_choice_and_constant() -> None:
    rng = np.random.default_rng(3)
    assert {Choice(["a", "b", "c"]).sample(rng) for _ in range(200)} == {"a", "b", "c"}
    weighted = [Choice((1, 2, 3), weights=(0.0, 1.0, 3.0)).sample(rng) for _ in range(400)]
    assert 1 not in weighted and 250 < weighted.count(3) < 350
    assert Choice([True]).sample(rng) is True
    state = rng.bit_generator.state
    assert Constant("x").sample(rng) == "x" and rng.bit_generator.state == state


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: Uniform(5.0, 3.0), "uniform: low (5.0) must be <= high (3.0)"),
        (lambda: Uniform(0.0, float("inf")), "uniform: high must be finite"),
        (lambda: Uniform("0", 1.0), "uniform: low must be a number"),
        (lambda: Normal(0.0, -1.0), "normal: sigma must be >= 0, got -1.0"),
        (lambda: Normal(float("nan"), 1.0), "normal: mean must be finite"),
        (lambda: IntRange(5, 2), "int_range: low (5) must be <= high (2)"),
        (lambda: IntRange(1.5, 3), "int_range: low must be an integer"),
        (lambda: Choice([]), "choice: values must not be empty"),
        (lambda: Choice("abc"), "choice: values must be an array"),
        (lambda: Choice([1, 2], weights=[1.0]), "one entry per value"),
        (lambda: Choice([1, 2], weights=[0.0, 0.0]), "not all 0"),
        (lambda: Constant(None), "constant: value must be a number, string or boolean"),
    ],
)
def test_impossible_parameters_are_campaign_errors(make, message: str) -> None:
    with pytest.raises(CampaignError) as error:
        make()
    assert message in str(error.value)
    assert isinstance(error.value, InputError)  # the CLI reports it in one line, exit code 2


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"dist": "uniform", "low": 5, "high": 3}, "campaign.vary.a.b_m: uniform: low (5)"),
        ({"dist": "normal", "mean": 0, "sigma": -2}, "campaign.vary.a.b_m: normal: sigma"),
        ({"dist": "choice", "values": []}, "campaign.vary.a.b_m: choice: values must not be"),
        ({"dist": "uniform", "low": 1}, "campaign.vary.a.b_m.high: missing required key"),
        ({"dist": "uniform", "low": 1, "high": 2, "hi": 3}, "campaign.vary.a.b_m.hi: unknown"),
        ({"dist": "gauss", "mean": 0}, "campaign.vary.a.b_m.dist: must be one of uniform"),
        ([1, 2], "campaign.vary.a.b_m: must be a table"),
    ],
)
def test_table_errors_name_the_parameter(table, message: str) -> None:
    with pytest.raises(CampaignError) as error:
        distribution_from_table("campaign.vary.a.b_m", table)
    assert message in str(error.value)


def test_numbers_are_stored_as_float_or_int_so_equal_specs_hash_equal() -> None:
    assert repr(Uniform(0, 4)) == repr(Uniform(0.0, 4.0)) == "Uniform(low=0.0, high=4.0)"
    assert repr(Normal(1, 0)) == "Normal(mean=1.0, sigma=0.0)"
    assert repr(IntRange(np.int64(1), 3)) == "IntRange(low=1, high=3)"


def test_tables_build_every_kind() -> None:
    assert distribution_from_table("p", {"dist": "uniform", "low": 1, "high": 2}) == Uniform(1, 2)
    assert distribution_from_table("p", {"dist": "int_range", "low": 1, "high": 2}) == IntRange(
        1, 2
    )
    assert distribution_from_table("p", {"dist": "choice", "values": ["a"]}) == Choice(("a",))
    assert distribution_from_table("p", {"dist": "constant", "value": 4}) == Constant(4)
    assert distribution_from_table("p", {"dist": "normal", "mean": 1, "sigma": 0}) == Normal(1, 0)


SPEC = {
    "environment.wind_speed_mps": Uniform(0.0, 8.0),
    "obstacles[0].radius_m": Normal(4.0, 1.0),
    "forest.count": IntRange(5, 40),
    "sensor.mode": Choice(("fixed", "weave")),
}


def test_overrides_are_deterministic_sorted_and_seed_dependent() -> None:
    spec = CampaignSpec(SPEC, seed=7)
    first = spec.sample_overrides(123)
    assert first == spec.sample_overrides(123)
    assert list(first) == sorted(SPEC)
    assert first != spec.sample_overrides(124)
    for path, dist in SPEC.items():  # each path draws from its own named stream
        assert first[path] == dist.sample(stream(123, stream_name(path)))


def test_adding_or_reordering_parameters_never_shifts_another() -> None:
    base = CampaignSpec(SPEC).sample_overrides(99)
    reordered = CampaignSpec(dict(reversed(list(SPEC.items())))).sample_overrides(99)
    extended = CampaignSpec({**SPEC, "aa.first": Uniform(0, 1)}).sample_overrides(99)
    assert reordered == base
    assert {k: v for k, v in extended.items() if k != "aa.first"} == base


def test_spec_validation_and_pickling() -> None:
    spec = CampaignSpec(SPEC, seed=3)
    assert pickle.loads(pickle.dumps(spec)) == spec
    assert spec.paths == tuple(sorted(SPEC))
    with pytest.raises(CampaignError, match="not a dotted scenario path"):
        CampaignSpec({"wind speed": Uniform(0, 1)})
    with pytest.raises(CampaignError, match="appears twice"):
        CampaignSpec((("a", Uniform(0, 1)), ("a", Uniform(0, 2))))
    with pytest.raises(CampaignError, match="not a distribution"):
        CampaignSpec({"a": 3.0})
    with pytest.raises(CampaignError, match=r"campaign\.seed"):
        CampaignSpec(SPEC, seed=-1)
    built = CampaignSpec.from_tables({"a.b": {"dist": "uniform", "low": 0, "high": 1}}, seed=5)
    assert built == CampaignSpec({"a.b": Uniform(0, 1)}, seed=5)
    with pytest.raises(CampaignError, match=r"campaign\.vary\.a\.b: uniform: low"):
        CampaignSpec.from_tables({"a.b": {"dist": "uniform", "low": 2, "high": 1}}, seed=5)


SECTION = """
[campaign]
seed = 2026
runs = 300
strategies = ["none", "combined"]

[campaign.vary]
"environment.wind_speed_mps" = { dist = "uniform", low = 0.0, high = 6.0 }
"initial.heading_deg" = { dist = "normal", mean = 90.0, sigma = 3.0 }
"forest.count" = { dist = "int_range", low = 20, high = 60 }
"environment.turbulence" = { dist = "choice", values = ["none", "light"] }
"""


def test_a_campaign_section_reads_from_toml() -> None:
    import tomllib

    definition = campaign_from_table(tomllib.loads(SECTION)["campaign"])
    assert definition == CampaignDefinition(
        CampaignSpec(
            {
                "environment.wind_speed_mps": Uniform(0.0, 6.0),
                "initial.heading_deg": Normal(90.0, 3.0),
                "forest.count": IntRange(20, 60),
                "environment.turbulence": Choice(("none", "light")),
            },
            seed=2026,
        ),
        runs=300,
        strategies=("none", "combined"),
    )
    assert campaign_from_table({"seed": 1}) == CampaignDefinition(CampaignSpec((), 1))


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({}, "campaign.seed: missing required key"),
        ({"seed": 1, "run": 3}, "campaign.run: unknown key"),
        ({"seed": 1, "runs": 0}, "campaign.runs: must be an integer >= 1, got 0"),
        ({"seed": 1, "strategies": "none"}, "campaign.strategies: must be a non-empty array"),
        ({"seed": -3}, "campaign.seed: must be an integer >= 0"),
        (
            {"seed": 1, "vary": {"x.y": {"dist": "normal", "mean": 0, "sigma": -1}}},
            "campaign.vary.x.y: normal: sigma must be >= 0",
        ),
    ],
)
def test_campaign_section_errors_name_the_key(table, message: str) -> None:
    with pytest.raises(CampaignError) as error:
        campaign_from_table(table)
    assert message in str(error.value)
