"""Per-run seeds of a campaign, derived from one campaign seed.

Run ``i`` of a campaign with seed ``S`` gets the ``SeedSequence`` ``SeedSequence(S,
spawn_key=(i,))``: exactly the ``i``-th child of ``SeedSequence(S).spawn(n)`` for any
``n > i``, but computable for run ``i`` alone, so ``sna run SCENARIO --campaign-run i``
replays one run without generating the others. The run's scenario seed (the root of all its
named streams, :mod:`sna.randomness`) is a 63-bit integer drawn from that child.
"""

from __future__ import annotations

import numpy as np

from sna.errors import CampaignError

__all__ = ["run_seed", "run_seed_sequence", "run_seeds"]


def _check(campaign_seed: int, index: int) -> None:
    if isinstance(campaign_seed, bool) or not isinstance(campaign_seed, int) or campaign_seed < 0:
        raise CampaignError(f"campaign seed must be an integer >= 0, got {campaign_seed!r}")
    if isinstance(index, bool) or not isinstance(index, int) or index < 0:
        raise CampaignError(f"campaign run index must be an integer >= 0, got {index!r}")


def run_seed_sequence(campaign_seed: int, index: int) -> np.random.SeedSequence:
    """The ``SeedSequence`` of run ``index``: ``SeedSequence(campaign_seed).spawn(...)[index]``."""
    _check(campaign_seed, index)
    return np.random.SeedSequence(entropy=campaign_seed, spawn_key=(index,))


def run_seed(campaign_seed: int, index: int) -> int:
    """The scenario seed (an integer in [0, 2**63)) of run ``index`` of the campaign."""
    state = run_seed_sequence(campaign_seed, index).generate_state(1, dtype=np.uint64)
    return int(state[0]) >> 1


def run_seeds(campaign_seed: int, runs: int) -> list[int]:
    """The scenario seeds of runs ``0 .. runs - 1`` (same values as :func:`run_seed`)."""
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise CampaignError(f"number of runs must be an integer >= 1, got {runs!r}")
    return [run_seed(campaign_seed, i) for i in range(runs)]
