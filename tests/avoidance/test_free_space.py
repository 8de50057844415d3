"""Free space between two hits (:mod:`sna.avoidance.free_space`) and its use by the one tracker
(:func:`sna.avoidance.detection.associate`): two neighbouring trees are two tracks, one tree is
one track, with the real laser sweeping across them."""

from __future__ import annotations

import math
from collections import defaultdict

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sna.avoidance.detection import (
    DetectionConfig,
    ReturnKind,
    Track,
    associate,
    observe_free_ray,
    perceive_return,
)
from sna.avoidance.free_space import FreeRay, free_length_m, passes_near, separates
from sna.dynamics.interface import AircraftState
from sna.errors import InputError
from sna.randomness import stream
from sna.sensing.laser import LaserConfig, LaserRangeFinder
from sna.world.raycast import Raycaster
from sna.world.shapes import VerticalCylinder, World

EAST = FreeRay(0.0, (0.0, 0.0, 100.0), (1.0, 0.0, 0.0), math.inf)


def test_a_beam_between_two_points_separates_them() -> None:
    assert separates(EAST, (100.0, 5.0, 100.0), (100.0, -5.0, 100.0), 0.5, 1.0)
    assert separates(EAST, (100.0, -5.0, 100.0), (120.0, 5.0, 100.0), 0.5, 1.0)  # either order
    # both on one side; within the margin of one; behind the origin
    assert not separates(EAST, (100.0, 5.0, 100.0), (100.0, 1.0, 100.0), 0.5, 1.0)
    assert not separates(EAST, (100.0, 0.3, 100.0), (100.0, -5.0, 100.0), 0.5, 1.0)
    assert not separates(EAST, (-100.0, 5.0, 100.0), (-100.0, -5.0, 100.0), 0.5, 1.0)


def test_a_beam_separates_only_where_it_was_free_and_at_the_height_of_the_points() -> None:
    a, b = (100.0, 5.0, 100.0), (100.0, -5.0, 100.0)
    short = EAST._replace(free_m=free_length_m(91.0, 1.0))  # a return at 91 m: free to 90 m
    assert not separates(short, a, b, 0.5, 1.0)
    assert separates(EAST._replace(free_m=free_length_m(102.0, 1.0)), a, b, 0.5, 1.0)
    # a beam that passed 3 m over the segment says nothing about it (a sphere's top)
    above = EAST._replace(origin_enu_m=(0.0, 0.0, 103.0))
    assert not separates(above, a, b, 0.5, 1.0)
    climbing = FreeRay(0.0, (0.0, 0.0, 97.0), (math.cos(0.03), 0.0, math.sin(0.03)), math.inf)
    assert separates(climbing, a, b, 0.5, 1.0)  # 97 + 100 tan(0.03 rad) = 100.0 m there
    assert free_length_m(None, 1.0) == math.inf and free_length_m(0.4, 1.0) == 0.0


def test_passes_near_looks_at_the_free_part_of_the_beam_only() -> None:
    assert passes_near(EAST, (200.0, 20.0), 24.0)
    assert not passes_near(EAST, (200.0, 30.0), 24.0)
    assert not passes_near(EAST._replace(free_m=100.0), (200.0, 5.0), 24.0)
    assert passes_near(EAST._replace(free_m=100.0), (110.0, 5.0), 24.0)


@given(
    st.floats(1.0, 10.0),  # radius
    st.floats(0.0, 2.0 * math.pi),  # two points of its surface
    st.floats(0.0, 2.0 * math.pi),
    st.floats(0.0, 2.0 * math.pi),  # where the beam starts, around the circle
    st.floats(1.0, 300.0),  # how far outside it
    st.floats(-0.5, 0.5),  # the beam's direction off the centre (rad)
    st.floats(-30.0, 30.0),  # the height of the points
)
def test_no_free_beam_separates_two_points_of_one_convex_object(
    radius: float, a1: float, a2: float, where: float, out: float, off: float, up: float
) -> None:
    """A vertical cylinder: a beam from outside that crosses the chord between two points of
    its surface enters the cylinder first, so it is never free there (the oracle: the exact
    distance to its first intersection)."""
    c = (50.0, -20.0)
    p = [(c[0] + radius * math.cos(a), c[1] + radius * math.sin(a), up) for a in (a1, a2)]
    o = (c[0] + (radius + out) * math.cos(where), c[1] + (radius + out) * math.sin(where), 0.0)
    heading = math.atan2(c[1] - o[1], c[0] - o[0]) + off
    d = (math.cos(heading), math.sin(heading), 0.0)
    # exact first intersection with the circle (inf: the beam misses it)
    fe, fn = o[0] - c[0], o[1] - c[1]
    b = fe * d[0] + fn * d[1]
    disc = b * b - (fe * fe + fn * fn - radius * radius)
    entry = -b - math.sqrt(disc) if disc > 0.0 and -b - math.sqrt(disc) > 0.0 else math.inf
    ray = FreeRay(0.0, o, d, entry)
    assert not separates(ray, p[0], p[1], 1e-6, math.inf)


def _pose(t_s: float, east_m: float, heading_rad: float) -> AircraftState:
    base = dict.fromkeys(AircraftState._fields, 0.0)
    base.update(
        t_s=t_s, east_m=east_m, up_m=100.0, heading_rad=heading_rad, v_east_mps=20.0,
        airspeed_mps=20.0, alt_msl_m=100.0, battery_soc=1.0,
    )  # fmt: skip
    return AircraftState(**base)


def _sweep(
    trees: tuple[VerticalCylinder, ...],
    seed: int,
    *,
    feed_misses: bool = True,
    dropout: float = 0.0,
) -> tuple[dict[int, set[int]], dict[int, set[int]]]:
    """Fly east at 20 m/s for 6 s with the real laser (50 Hz) whose beam sweeps +-8 deg at
    0.4 Hz across ``trees``; feed the tracker as a strategy does. ``(tracks of each tree, trees
    of each track)`` by the truth side of the samples."""
    world = World(obstacles=trees)
    config = LaserConfig(rate_hz=50.0, dropout_probability=dropout)
    laser = LaserRangeFinder(config, Raycaster(world), stream(seed, "laser"))
    cfg = DetectionConfig()
    tracks: tuple[Track, ...] = ()
    next_id = 0
    tracks_of: dict[int, set[int]] = defaultdict(set)
    trees_of: dict[int, set[int]] = defaultdict(set)
    for k in range(300):
        t = k / 50.0
        heading = math.pi / 2 + math.radians(8.0) * math.sin(2.0 * math.pi * 0.4 * t + seed)
        sample = laser.sample(_pose(t, 20.0 * t, heading))
        ret = perceive_return(sample.perceived, cfg)
        if ret is None:
            if feed_misses:
                tracks = observe_free_ray(tracks, sample.perceived, cfg)
            continue
        assert ret.kind is ReturnKind.OBSTACLE and sample.truth_obstacle_id is not None
        tracks, index, new = associate(tracks, ret, cfg, next_id)
        next_id += int(new)
        tracks_of[sample.truth_obstacle_id].add(tracks[index].id)
        trees_of[tracks[index].id].add(sample.truth_obstacle_id)
    return dict(tracks_of), dict(trees_of)


def _pair(gap_m: float, along_m: float = 0.0) -> tuple[VerticalCylinder, ...]:
    """Two trees (radius 3 and 4 m) side by side across the course, ``gap_m`` of free space
    between their trunks, the second ``along_m`` farther along the course."""
    return (
        VerticalCylinder(1, (220.0, 10.0), 3.0, 150.0),
        VerticalCylinder(2, (220.0 + along_m, 10.0 - 3.0 - gap_m - 4.0), 4.0, 150.0),
    )


@pytest.mark.parametrize(("gap_m", "along_m"), [(4.0, 0.0), (6.0, 4.0), (8.6, -1.2), (12.0, 8.0)])
@pytest.mark.parametrize("seed", [1, 2])
def test_two_neighbouring_trees_are_two_tracks(gap_m: float, along_m: float, seed: int) -> None:
    tracks_of, trees_of = _sweep(_pair(gap_m, along_m), seed)
    assert set(tracks_of) == {1, 2}  # the sweep saw both
    assert all(len(v) == 1 for v in tracks_of.values()), tracks_of
    assert all(len(v) == 1 for v in trees_of.values()), trees_of


def test_without_the_misses_the_gate_merges_the_two_trees() -> None:
    """What the clutter case of issue 14 met: the 12 m gate alone takes the second tree's first
    hit, 9-10 m from the first tree's last one, into the first tree's track."""
    _, trees_of = _sweep(_pair(8.6, -1.2), 1, feed_misses=False)
    assert {1, 2} in trees_of.values()


@pytest.mark.parametrize(
    ("radius_m", "dropout"), [(2.0, 0.0), (5.0, 0.0), (5.0, 0.1), (12.0, 0.05)]
)
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_one_tree_is_one_track_however_the_beam_leaves_and_comes_back(
    radius_m: float, dropout: float, seed: int
) -> None:
    """The beam crosses the tree from both sides, leaves it and comes back; dropouts inside it
    are misses through the object (one alone never separates)."""
    tree = (VerticalCylinder(7, (220.0, 6.0), radius_m, 150.0),)
    tracks_of, _ = _sweep(tree, seed, dropout=dropout)
    assert tracks_of and len(tracks_of[7]) == 1, tracks_of


@pytest.mark.parametrize(
    "kwargs",
    [
        {"free_space_gap_m": -1.0},
        {"free_space_rays": 0},
        {"max_free_rays_per_track": 2, "free_space_rays": 3},
        {"free_space_margin_m": -0.1},
        {"free_space_height_m": math.nan},
    ],
)
def test_bad_free_space_config_is_an_input_error(kwargs: dict[str, float]) -> None:
    with pytest.raises(InputError):
        DetectionConfig(**kwargs)
