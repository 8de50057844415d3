"""Per-run seeds: replayable alone, equal to SeedSequence.spawn."""

from __future__ import annotations

import numpy as np
import pytest

from sna.campaign.seeds import run_seed, run_seed_sequence, run_seeds
from sna.errors import CampaignError


@pytest.mark.parametrize("campaign_seed", [0, 7, 2**40 + 3])
def test_run_i_alone_equals_the_ith_spawned_child(campaign_seed: int) -> None:
    children = np.random.SeedSequence(campaign_seed).spawn(50)
    for i in (0, 1, 17, 49):
        alone = run_seed_sequence(campaign_seed, i)
        assert alone.spawn_key == children[i].spawn_key
        assert np.array_equal(alone.generate_state(4), children[i].generate_state(4))


def test_run_seeds_are_distinct_stable_and_in_range() -> None:
    seeds = run_seeds(2026, 1000)
    assert len(set(seeds)) == 1000
    assert all(0 <= s < 2**63 for s in seeds)
    assert seeds[123] == run_seed(2026, 123)
    assert run_seeds(2027, 3) != seeds[:3]


def test_bad_seed_inputs_are_campaign_errors() -> None:
    with pytest.raises(CampaignError, match="campaign seed"):
        run_seed(-1, 0)
    with pytest.raises(CampaignError, match="run index"):
        run_seed(1, -2)
    with pytest.raises(CampaignError, match="number of runs must be an integer >= 1, got 0"):
        run_seeds(1, 0)
