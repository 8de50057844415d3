"""Perceived returns → obstacle/terrain returns, tracks, closing speed and time to go."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sna.avoidance.detection import (
    DetectionConfig,
    ReturnKind,
    associate,
    closing_speed_mps,
    is_moving,
    memory_position_en_m,
    motion_threshold_mps,
    perceive_return,
    time_to_go_s,
    track_extent_m,
    track_velocity_en_mps,
)
from sna.dynamics.interface import AircraftState
from sna.randomness import stream
from sna.sensing.laser import LaserConfig, LaserRangeFinder, PerceivedSample
from sna.world.raycast import Raycaster
from sna.world.shapes import ConstantVelocity, VerticalCylinder, World

CFG = DetectionConfig()


def beam(elevation_deg: float, heading_deg: float = 90.0) -> tuple[float, float, float]:
    el, hd = math.radians(elevation_deg), math.radians(heading_deg)
    return (math.cos(el) * math.sin(hd), math.cos(el) * math.cos(hd), math.sin(el))


def sample(
    t_s: float,
    range_m: float | None,
    origin: tuple[float, float, float] = (0.0, 0.0, 50.0),
    direction: tuple[float, float, float] | None = None,
) -> PerceivedSample:
    return PerceivedSample(t_s, origin, beam(0.0) if direction is None else direction, range_m)


def pose(t_s: float, east_m: float, north_m: float, up_m: float, course_deg: float, v_mps: float):
    base = dict.fromkeys(AircraftState._fields, 0.0)
    c = math.radians(course_deg)
    base.update(
        t_s=t_s,
        east_m=east_m,
        north_m=north_m,
        up_m=up_m,
        heading_rad=c,
        v_east_mps=v_mps * math.sin(c),
        v_north_mps=v_mps * math.cos(c),
        airspeed_mps=v_mps,
        alt_msl_m=up_m,
        battery_soc=1.0,
    )
    return AircraftState(**base)


def test_no_return_is_no_detection() -> None:
    assert perceive_return(sample(0.0, None), CFG) is None


def test_level_beam_gives_the_range_as_distance_and_the_hit_point() -> None:
    ret = perceive_return(sample(1.0, 351.0, origin=(349.0, 100.0, 50.0)), CFG)
    assert ret is not None
    assert ret.kind is ReturnKind.OBSTACLE
    assert ret.distance_m == pytest.approx(351.0)
    assert ret.hit_enu_m == pytest.approx((700.0, 100.0, 50.0))
    assert ret.depression_rad == pytest.approx(0.0)


@given(
    st.floats(1.0, 360.0),
    st.floats(-80.0, 80.0),
    st.floats(-180.0, 180.0),
    st.floats(-500.0, 500.0),
    st.floats(-500.0, 500.0),
)
def test_distance_is_the_horizontal_distance_to_the_hit_point(
    range_m: float, el_deg: float, hd_deg: float, e0: float, n0: float
) -> None:
    ret = perceive_return(sample(0.0, range_m, (e0, n0, 300.0), beam(el_deg, hd_deg)), CFG)
    assert ret is not None
    he, hn, _ = ret.hit_enu_m
    assert ret.distance_m == pytest.approx(math.hypot(he - e0, hn - n0), abs=1e-9)
    assert ret.distance_m <= range_m + 1e-9
    assert math.dist(ret.hit_enu_m, (e0, n0, 300.0)) == pytest.approx(range_m)
    assert ret.depression_rad == pytest.approx(-math.radians(el_deg), abs=1e-9)


def test_a_down_pointing_beam_is_a_terrain_return() -> None:
    down = perceive_return(sample(0.0, 300.0, direction=beam(-6.0)), CFG)
    assert down is not None and down.kind is ReturnKind.TERRAIN
    # slightly down (4 deg) and the hit point well above the ground: an obstacle
    slight = perceive_return(sample(0.0, 200.0, direction=beam(-4.0)), CFG)
    assert slight is not None and slight.kind is ReturnKind.OBSTACLE
    assert slight.hit_enu_m[2] == pytest.approx(50.0 - 200.0 * math.sin(math.radians(4.0)))


def test_a_hit_near_the_ground_reference_is_a_terrain_return() -> None:
    low = perceive_return(sample(0.0, 100.0, origin=(0.0, 0.0, 8.0)), CFG)
    assert low is not None and low.kind is ReturnKind.TERRAIN
    raised = DetectionConfig(ground_ref_up_m=40.0)
    ret = perceive_return(sample(0.0, 100.0, origin=(0.0, 0.0, 45.0)), raised)
    assert ret is not None and ret.kind is ReturnKind.TERRAIN
    ret = perceive_return(sample(0.0, 100.0, origin=(0.0, 0.0, 55.0)), raised)
    assert ret is not None and ret.kind is ReturnKind.OBSTACLE


def test_returns_are_associated_by_the_proximity_of_their_hit_points() -> None:
    a = perceive_return(sample(0.0, 300.0), CFG)
    b = perceive_return(sample(0.1, 298.5, origin=(2.0, 0.5, 50.0)), CFG)
    c = perceive_return(sample(0.2, 296.0, origin=(4.0, 0.0, 50.0), direction=beam(0, 80)), CFG)
    assert a is not None and b is not None and c is not None
    tracks, i, new = associate((), a, CFG, 7)
    assert (i, new, tracks[0].id) == (0, True, 7)
    tracks, i, new = associate(tracks, b, CFG, 8)
    assert (i, new, len(tracks)) == (0, False, 1)
    assert tracks[0].n_returns == 2
    # 10 deg to the left at ~300 m: the hit point is ~50 m away, another object
    tracks, i, new = associate(tracks, c, CFG, 8)
    assert (i, new, len(tracks)) == (1, True, 2)
    assert tracks[1].id == 8
    assert track_extent_m(tracks[0]) == pytest.approx(math.hypot(0.5, 0.5))


def test_velocity_and_time_to_go_from_two_returns_of_a_closing_obstacle() -> None:
    # aircraft flying east at 20 m/s; the object comes head-on at 20 m/s
    # ranged every 0.1 s for 1 s (the hit moves 2 m per sample: one track); two returns 1 s
    # apart alone would be 20 m apart, outside the gate of a track of unknown motion
    tracks: tuple = ()
    second = None
    for k in range(11):
        t = 0.1 * k
        second = perceive_return(sample(t, 500.0 - 40.0 * t, origin=(20.0 * t, 0.0, 50.0)), CFG)
        assert second is not None
        tracks, _, new = associate(tracks, second, CFG, k)
        assert new is (k == 0)
    far = perceive_return(sample(2.0, 420.0, origin=(40.0, 0.0, 50.0)), CFG)
    assert associate(tracks[:1], far, CFG, 1)[2] is False  # a mover's gate follows it
    lone = perceive_return(sample(1.0, 460.0, origin=(20.0, 0.0, 50.0)), CFG)
    assert (
        associate(associate((), perceive_return(sample(0.0, 500.0), CFG), CFG, 0)[0], lone, CFG, 1)[
            2
        ]
        is True
    )
    track = tracks[0]
    assert track_velocity_en_mps(track, CFG) == pytest.approx((-20.0, 0.0))
    assert is_moving(track, CFG)
    closing = closing_speed_mps(track, (20.0, 0.0), (20.0, 0.0), 1.0, CFG)
    assert closing == pytest.approx(40.0)
    assert time_to_go_s(second.distance_m, closing) == pytest.approx(460.0 / 40.0)
    # its remembered position moves on with it
    assert memory_position_en_m(track, 2.0, CFG) == pytest.approx((460.0, 0.0))


def test_a_static_obstacle_closes_at_the_own_speed_and_noise_does_not_make_it_move() -> None:
    # two returns 0.1 s apart with 1 m of range noise: 10 m/s apparent, but the span is short
    first = perceive_return(sample(0.0, 300.0), CFG)
    second = perceive_return(sample(0.1, 299.0, origin=(2.0, 0.0, 50.0)), CFG)
    assert first is not None and second is not None
    tracks, _, _ = associate((), first, CFG, 0)
    tracks, _, _ = associate(tracks, second, CFG, 1)
    assert track_velocity_en_mps(tracks[0], CFG) is None
    assert not is_moving(tracks[0], CFG)
    closing = closing_speed_mps(tracks[0], (2.0, 0.0), (20.0, 0.0), 0.1, CFG)
    assert closing == pytest.approx(20.0, abs=1e-3)


def test_recent_hit_statistics_follow_the_track_and_the_config() -> None:
    """The velocity fit and mean of the recent hits are cached per track: a new return makes
    a new track with fresh statistics, and another config (window) gets its own."""
    # an object coming head-on at 20 m/s: hits at east = 500, 492, 484, 476 every 0.4 s
    tracks: tuple = ()
    for k in range(4):
        origin = (8.0 * k, 0.0, 50.0)
        ret = perceive_return(sample(0.4 * k, 500.0 - 16.0 * k, origin=origin), CFG)
        assert ret is not None
        tracks, _, _ = associate(tracks, ret, CFG, k)
        if k == 0:
            assert memory_position_en_m(tracks[0], 0.0, CFG) == pytest.approx((500.0, 0.0))
    track = tracks[0]
    assert track_velocity_en_mps(track, CFG) == pytest.approx((-20.0, 0.0))
    assert is_moving(track, CFG)
    assert memory_position_en_m(track, 3.0, CFG) == pytest.approx((440.0, 0.0))
    # a window holding only the last hit: no fit, so static, remembered at that hit
    short = DetectionConfig(motion_window_s=0.1)
    assert track_velocity_en_mps(track, short) is None
    assert not is_moving(track, short)
    assert memory_position_en_m(track, 3.0, short) == pytest.approx((476.0, 0.0))
    # and back: the first config's answers again
    assert is_moving(track, CFG)
    assert memory_position_en_m(track, 3.0, CFG) == pytest.approx((440.0, 0.0))


def test_opening_traffic_has_infinite_time_to_go() -> None:
    assert time_to_go_s(200.0, -3.0) == math.inf
    assert time_to_go_s(200.0, 0.0) == math.inf
    assert time_to_go_s(200.0, 10.0) == pytest.approx(20.0)


def test_a_moving_cylinder_seen_by_the_real_laser_shows_its_closing_speed() -> None:
    """The real sensor on a head-on cylinder (10 m/s west) from an aircraft flying east at
    20 m/s: the track moves, closing speed ~30 m/s, time to go ~ D / 30. After 0.5 s of
    returns the same motion does not yet count (a static tree's sliding footprint and the
    range noise could fake 18 m/s over 0.5 s)."""
    world = World(
        obstacles=(
            VerticalCylinder(3, (300.0, 0.0), 5.0, 100.0, motion=ConstantVelocity((-10.0, 0, 0))),
        )
    )
    laser = LaserRangeFinder(LaserConfig(rate_hz=10.0), Raycaster(world), stream(5, "laser"))
    tracks: tuple = ()
    next_id = 0
    state = None
    ret = None
    for k in range(20):  # 1.9 s: a 10 m/s radial motion beats what a static tree can fake
        t = k * 0.1
        state = pose(t, 20.0 * t, 0.0, 50.0, 90.0, 20.0)
        ret = perceive_return(laser.sample(state).perceived, CFG)
        assert ret is not None and ret.kind is ReturnKind.OBSTACLE
        tracks, _, new = associate(tracks, ret, CFG, next_id)
        next_id += int(new)
        if k == 5:
            assert not is_moving(tracks[0], CFG)
    assert len(tracks) == 1
    assert is_moving(tracks[0], CFG)
    ve, vn = track_velocity_en_mps(tracks[0], CFG)
    assert ve == pytest.approx(-10.0, abs=2.0)
    assert vn == pytest.approx(0.0, abs=1e-6)
    closing = closing_speed_mps(
        tracks[0], (state.east_m, state.north_m), (20.0, 0.0), state.t_s, CFG
    )
    assert closing == pytest.approx(30.0, abs=2.0)
    assert time_to_go_s(ret.distance_m, closing) == pytest.approx(ret.distance_m / 30.0, rel=0.08)
    # two hits 0.5 s apart: 2 m/s + 3 standard errors of the slope + a 5 m slide
    sigma = (1.0 / math.sqrt(3.0)) / math.sqrt(0.5 * 0.5**2)
    assert motion_threshold_mps(0.5, CFG) == pytest.approx(2.0 + 3.0 * sigma + 5.0 / 0.5)
    # a track whose hits do not spread across the line of sight cannot be a sliding footprint
    assert motion_threshold_mps(0.5, CFG, across_spread_m=0.0) == pytest.approx(2.0 + 3 * sigma)


@pytest.mark.parametrize(
    "kwargs",
    [{"association_gate_m": 0.0}, {"moving_speed_mps": -1.0}, {"max_hits_per_track": 1}],
)
def test_bad_detection_config_is_an_input_error(kwargs: dict[str, float]) -> None:
    from sna.errors import InputError

    with pytest.raises(InputError):
        DetectionConfig(**kwargs)
