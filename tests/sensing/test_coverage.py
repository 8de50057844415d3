"""Corridor coverage: exact cases, a dense-sampling oracle and invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sna.randomness import stream
from sna.sensing.coverage import (
    corridor_coverage,
    corridor_coverage_reference,
    segments_from_samples,
)
from sna.sensing.laser import LaserConfig, LaserRangeFinder
from sna.world.raycast import Raycaster
from sna.world.shapes import VerticalCylinder, World

KW = {"window_s": 10.0, "width_m": 100.0}


def fan(n: int, half_angle: float, r: float = 360.0, heading: float = 0.0):
    """n beams from the origin at t = 0..n-1 ms spread over +-half_angle about heading."""
    ang = heading + np.linspace(-half_angle, half_angle, n)
    t = np.arange(n) * 1e-3
    a = np.zeros((n, 2))
    b = np.stack([r * np.sin(ang), r * np.cos(ang)], axis=1)
    return t, a, b


def test_straight_beam_sweeps_one_column() -> None:
    t, a, b = fan(1, 0.0)
    a[:, 0] = b[:, 0] = 2.5  # inside the 11th of 20 columns (each 5 m wide)
    assert corridor_coverage(0.0, (0.0, 0.0), 0.0, t, a, b, **KW) == pytest.approx(1 / 20)


def test_wide_fan_sweeps_everything_and_short_beams_nothing() -> None:
    t, a, b = fan(400, math.radians(25.0))
    assert corridor_coverage(0.5, (0.0, 0.0), 0.0, t, a, b, **KW) == 1.0
    t, a, b = fan(400, math.radians(25.0), r=140.0)  # ended on something at 140 m
    assert corridor_coverage(0.5, (0.0, 0.0), 0.0, t, a, b, **KW) == 0.0


def test_window_forgets_old_samples() -> None:
    t, a, b = fan(400, math.radians(25.0))
    assert corridor_coverage(100.0, (0.0, 0.0), 0.0, t, a, b, **KW) == 0.0
    assert corridor_coverage(0.2, (0.0, 0.0), 0.0, t, a, b, **KW) < 1.0  # future ones ignored
    assert corridor_coverage(0.0, (0.0, 0.0), 0.0, t[:0], a[:0], b[:0], **KW) == 0.0


def test_corridor_follows_position_and_heading() -> None:
    t, a, b = fan(400, math.radians(25.0), heading=math.pi / 2)
    a += (1000.0, 50.0)
    b += (1000.0, 50.0)
    assert corridor_coverage(0.5, (1000.0, 50.0), math.pi / 2, t, a, b, **KW) == 1.0
    assert corridor_coverage(0.5, (1000.0, 50.0), 0.0, t, a, b, **KW) == 0.0


def test_bad_arguments() -> None:
    t, a, b = fan(3, 0.1)
    with pytest.raises(ValueError, match="near_m < far_m"):
        corridor_coverage(0.0, (0, 0), 0.0, t, a, b, window_s=1.0, width_m=10, near_m=400)


def _dense_oracle(t_now, pos, heading, t, a, b, window, width, near, far, na, nc):
    ex, ey = math.sin(heading), math.cos(heading)
    swept = np.zeros((na, nc), dtype=bool)
    for k in range(len(t)):
        if not (t_now - window < t[k] <= t_now):
            continue
        u = np.linspace(0.0, 1.0, 20001)
        p = a[k][None, :] + u[:, None] * (b[k] - a[k])[None, :]
        s = (p[:, 0] - pos[0]) * ex + (p[:, 1] - pos[1]) * ey
        lat = (p[:, 0] - pos[0]) * ey - (p[:, 1] - pos[1]) * ex
        i = np.floor((s - near) / ((far - near) / na)).astype(int)
        j = np.floor((lat + 0.5 * width) / (width / nc)).astype(int)
        ok = (i >= 0) & (i < na) & (j >= 0) & (j < nc)
        swept[i[ok], j[ok]] = True
    return swept.mean()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_against_dense_point_sampling(seed) -> None:
    rng = np.random.default_rng(seed)
    n = 25
    t = np.sort(rng.uniform(0.0, 12.0, n))
    a = rng.uniform(-50.0, 50.0, (n, 2))
    ang = rng.uniform(-0.4, 0.4, n)
    r = rng.uniform(100.0, 360.0, n)
    b = a + np.stack([r * np.sin(ang), r * np.cos(ang)], axis=1)
    args = (11.0, (5.0, -3.0), 0.05, t, a, b)
    exact = corridor_coverage(*args, window_s=8.0, width_m=80.0, n_along=12, n_across=10)
    dense = _dense_oracle(*args, 8.0, 80.0, 150.0, 360.0, 12, 10)
    # sampling can only miss cells a segment merely clips at a corner
    assert dense <= exact + 1e-12
    assert exact - dense <= 2 / 120
    ref = corridor_coverage_reference(*args, window_s=8.0, width_m=80.0, n_along=12, n_across=10)
    assert ref == exact


@pytest.mark.parametrize("seed", range(5))
def test_fast_sweep_equals_the_all_pairs_reference(seed) -> None:
    rng = np.random.default_rng(seed)
    n = 300
    t = np.sort(rng.uniform(0.0, 20.0, n))
    a = rng.uniform(-80.0, 80.0, (n, 2)) + rng.uniform(-100, 400, (n, 1)) * np.array([0.2, 1.0])
    ang = rng.uniform(-math.pi, math.pi, n)
    r = rng.uniform(0.0, 360.0, n)
    b = a + np.stack([r * np.sin(ang), r * np.cos(ang)], axis=1)
    heading = float(rng.uniform(-math.pi, math.pi))
    for win in (1.0, 5.0, 30.0):
        args = (15.0, (3.0, 7.0), heading, t, a, b)
        kw = {"window_s": win, "width_m": 120.0, "n_along": 21, "n_across": 24}
        assert corridor_coverage(*args, **kw) == corridor_coverage_reference(*args, **kw)


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), rot=st.floats(-math.pi, math.pi))
def test_more_samples_never_lower_coverage_and_rotation_is_invariant(seed, rot) -> None:
    rng = np.random.default_rng(seed)
    n = 30
    t = np.sort(rng.uniform(0.0, 5.0, n))
    a = rng.uniform(-30.0, 30.0, (n, 2))
    ang = rng.uniform(-0.5, 0.5, n)
    b = a + 360.0 * np.stack([np.sin(ang), np.cos(ang)], axis=1)
    c0 = corridor_coverage(5.0, (0.0, 0.0), 0.0, t[: n // 2], a[: n // 2], b[: n // 2], **KW)
    c1 = corridor_coverage(5.0, (0.0, 0.0), 0.0, t, a, b, **KW)
    assert 0.0 <= c0 <= c1 <= 1.0
    # rotate the samples and the corridor heading together (clockwise by rot)
    cr, sr = math.cos(rot), math.sin(rot)

    def turn(p: np.ndarray) -> np.ndarray:
        return np.stack([cr * p[:, 0] + sr * p[:, 1], -sr * p[:, 0] + cr * p[:, 1]], axis=1)

    c2 = corridor_coverage(5.0, (0.0, 0.0), rot, t, turn(a), turn(b), **KW)
    assert c2 == pytest.approx(c1, abs=1.5 / 420)  # a corner touch may flip in rounding


def test_from_laser_samples_occlusion_by_an_obstacle(pose) -> None:
    tower = World((VerticalCylinder(1, (0.0, 120.0), 10.0, 300.0),), ground=None)
    s = LaserRangeFinder(LaserConfig(rate_hz=100.0), Raycaster(tower), stream(0, "laser"))
    smp = [s.sample(pose(s.next_sample_time_s)) for _ in range(20)]
    t, a, b = segments_from_samples(smp)
    assert corridor_coverage(0.19, (0.0, 0.0), 0.0, t, a, b, **KW) == 0.0  # all stop at 110 m
    sky = LaserRangeFinder(LaserConfig(rate_hz=100.0), Raycaster(World(())), stream(0, "laser"))
    smp = [sky.sample(pose(sky.next_sample_time_s, east_m=1.0)) for _ in range(20)]
    t, a, b = segments_from_samples(smp)
    # no return: the beam looked the full 360 m; 1 m east of the centre line is one column
    assert corridor_coverage(0.19, (0.0, 0.0), 0.0, t, a, b, **KW) == pytest.approx(1 / 20)


def test_tracker_equals_the_pure_function_and_forgets(pose) -> None:
    from sna.sensing.coverage import CoverageTracker

    s = LaserRangeFinder(LaserConfig(rate_hz=50.0), Raycaster(World(())), stream(0, "laser"))
    tracker = CoverageTracker(window_s=2.0, width_m=100.0, capacity=101)
    smp = []
    for _ in range(200):  # a 4 s weave of +-20 deg with a 2 s period
        t = s.next_sample_time_s
        x = s.sample(pose(t, heading_rad=math.radians(20.0) * math.sin(math.pi * t)))
        smp.append(x)
        tracker.add(x)
    t_now = smp[-1].t_s
    t, a, b = segments_from_samples(smp)
    kw = {"window_s": 2.0, "width_m": 100.0}
    ref = corridor_coverage(t_now, (0.0, 0.0), 0.0, t, a, b, **kw)
    assert tracker.coverage(t_now, (0.0, 0.0), 0.0) == ref
    assert 0.5 < ref < 1.0
    assert tracker.coverage(t_now + 5.0, (0.0, 0.0), 0.0) == 0.0


def _numpy_sweep_coverage(t_s, position_en_m, heading_rad, ts, a, b, *, window_s, width_m,
                          near_m=150.0, far_m=360.0, n_along=21, n_across=20):  # fmt: skip
    """:func:`corridor_coverage` as it was before its window and grid moved into the kernel
    (numpy selection and corridor frame, then the same cell walk)."""
    from sna.sensing.coverage import _sweep

    keep = (ts > t_s - window_s) & (ts <= t_s)
    if not keep.any():
        return 0.0
    a, b = a[keep], b[keep]
    ex, ey = math.sin(heading_rad), math.cos(heading_rad)
    px, py = position_en_m
    ds, dl = (far_m - near_m) / n_along, width_m / n_across

    def grid(p):  # type: ignore[no-untyped-def]
        s = (p[:, 0] - px) * ex + (p[:, 1] - py) * ey
        lat = (p[:, 0] - px) * ey - (p[:, 1] - py) * ex
        return (s - near_m) / ds, (lat + 0.5 * width_m) / dl

    gx0, gy0 = grid(a)
    gx1, gy1 = grid(b)
    swept = np.zeros((n_along, n_across), dtype=np.bool_)
    _sweep(gx0, gy0, gx1, gy1, n_along, n_across, swept)
    return float(swept.mean())


@pytest.mark.parametrize("seed", range(8))
def test_the_kernel_window_equals_the_numpy_one_exactly(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 3000))
    ts = np.where(rng.uniform(size=n) < 0.1, -np.inf, rng.uniform(0.0, 30.0, n))
    origin = rng.uniform(-2000.0, 2000.0, 2)
    a = origin + rng.normal(0.0, 50.0, (n, 2))
    ang = rng.uniform(0.0, 2.0 * np.pi) + rng.normal(0.0, 0.4, n)
    r = rng.uniform(0.0, 400.0, n)
    b = a + r[:, None] * np.stack([np.sin(ang), np.cos(ang)], axis=1)
    for _ in range(20):
        t_s = float(rng.uniform(0.0, 35.0))
        kw = {"window_s": float(rng.uniform(0.5, 12.0)), "width_m": float(rng.uniform(10, 120))}
        kw["near_m"] = float(rng.choice([0.0, 150.0]))
        kw["far_m"] = kw["near_m"] + float(rng.uniform(50.0, 400.0))
        pose = ((origin + rng.normal(0.0, 30.0, 2)).tolist(), float(rng.uniform(-7.0, 7.0)))
        fast = corridor_coverage(t_s, *pose, ts, a, b, **kw)
        assert fast == _numpy_sweep_coverage(t_s, *pose, ts, a, b, **kw)


def test_the_kernels_grid_units_are_the_numpy_ones_bit_for_bit() -> None:
    from sna.sensing.coverage import _grid

    rng = np.random.default_rng(3)
    p = rng.uniform(-5000.0, 5000.0, (4000, 2))
    for _ in range(5):
        px, py = rng.uniform(-5000.0, 5000.0, 2).tolist()
        heading = float(rng.uniform(-7.0, 7.0))
        ex, ey = math.sin(heading), math.cos(heading)
        near, far, width = 150.0, float(rng.uniform(200.0, 500.0)), float(rng.uniform(10, 120))
        ds, dl = (far - near) / 21, width / 20
        s = (p[:, 0] - px) * ex + (p[:, 1] - py) * ey
        lat = (p[:, 0] - px) * ey - (p[:, 1] - py) * ex
        want = np.stack([(s - near) / ds, (lat + 0.5 * width) / dl], axis=1)
        corridor = (px, py, ex, ey, near, ds, 0.5 * width, dl)
        got = np.array([_grid(x, y, corridor) for x, y in p.tolist()])
        assert np.array_equal(got.view(np.uint64), want.view(np.uint64))
