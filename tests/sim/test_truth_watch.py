"""The loop computes the truth separation only where its floor does not decide
(:class:`sna.world.separation_watch.SeparationWatch`): every result is the same as when the
separation is read at every step (an observer that does so forces the old work), for static,
moving and colliding worlds, both backends."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sna.scenario import LoadedScenario, parse_scenario
from sna.sim import Outcome, run_scenario
from sna.world.separation_watch import SeparationWatch


def _scenario(seed: int, dynamics: str, collide: bool) -> LoadedScenario:
    rng = np.random.default_rng(seed)
    speed = float(rng.uniform(16.0, 24.0))
    obstacles = []
    for k in range(12):
        east = float(rng.uniform(150.0, 1400.0))
        north = float(rng.choice([-1.0, 1.0]) * rng.uniform(40.0, 150.0))  # clear of the path
        kind = ("cylinder", "sphere", "box")[k % 3]
        motion = ""
        if k % 4 == 1:
            motion = f"velocity_enu_mps = [{rng.uniform(-8, 8):.2f}, 0.0, {rng.uniform(-1, 1):.2f}]"
        elif k % 4 == 2:
            motion = (
                f"track_times_s = [0.0, 30.0, 60.0]\ntrack_positions_enu_m = [[{east}, {north}, "
                f"100.0], [{east - 200.0}, {north * 0.5}, 95.0], [{east - 250.0}, {north}, 100.0]]"
            )
        shape = {
            "cylinder": f"centre_en_m = [{east}, {north}]\nradius_m = 4.0\nheight_m = 150.0",
            "sphere": f"centre_enu_m = [{east}, {north}, 100.0]\nradius_m = 6.0",
            "box": f"centre_enu_m = [{east}, {north}, 50.0]\nsize_m = [20.0, 10.0, 100.0]",
        }[kind]
        obstacles.append(f'[[obstacles]]\nkind = "{kind}"\nid = {k + 1}\n{shape}\n{motion}\n')
    if collide:  # a tower on the path
        obstacles.append(
            '[[obstacles]]\nkind = "cylinder"\nid = 99\ncentre_en_m = [900.0, 0.0]\n'
            "radius_m = 8.0\nheight_m = 200.0\n"
        )
    text = f"""
schema_version = 2
name = "truth_watch"
seed = {seed}
dynamics = "{dynamics}"
[sim]
duration_s = 70.0
[initial]
position_m = [0.0, 0.0]
alt_msl_m = 100.0
heading_deg = 90.0
airspeed_mps = {speed:.2f}
[path]
waypoints_m = [[0.0, 0.0], [1500.0, 0.0]]
alt_msl_m = 100.0
[avoidance]
strategy = "none"
""" + "\n".join(obstacles)
    return LoadedScenario(parse_scenario(text, source="w.toml"), Path("w.toml"), text)


class EveryStep:
    """Reads the separation at every step, as the loop did before the watch."""

    def __init__(self) -> None:
        self.separations: list[float] = []

    def on_step(self, flight: Any) -> None:
        self.separations.append(flight.separation_m)

    def __getattr__(self, name: str) -> Any:  # every other call: nothing to do
        if name.startswith("on_"):
            return lambda flight, *rest: rest[0] if name == "on_finish" else None
        raise AttributeError(name)


@pytest.mark.parametrize("dynamics", ["kinematic", "jsbsim"])
@pytest.mark.parametrize(("seed", "collide"), [(1, False), (2, False), (3, True), (4, True)])
def test_the_results_are_those_of_a_separation_at_every_step(
    dynamics: str, seed: int, collide: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    loaded = _scenario(seed, dynamics, collide)
    computed = []
    exact_m = SeparationWatch.exact_m
    monkeypatch.setattr(
        SeparationWatch, "exact_m", lambda self, *p: computed.append(p) or exact_m(self, *p)
    )
    watched = run_scenario(loaded)
    n_computed = len(computed)
    every = EveryStep()
    forced = run_scenario(loaded, observers=(every,))
    assert watched.to_json() == forced.to_json()
    assert watched.min_separation_m == min(every.separations)
    if collide:
        assert watched.outcome is Outcome.COLLISION
    if watched.outcome is Outcome.COLLISION:  # at the first step within the wing's half span
        assert every.separations[-1] <= 1.0 < min(every.separations[:-1])
    else:
        assert watched.outcome is Outcome.TIMEOUT
        assert watched.min_separation_m > 1.0
    assert all(math.isfinite(s) for s in every.separations)
    # the watch decided most steps: computed are the approaches to a new smallest separation
    assert n_computed < (1.0 if collide else 0.5) * len(every.separations)
