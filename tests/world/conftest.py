"""Shared helpers for the world tests: seeded random scenes and a dense ray-marching oracle."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from sna.world.shapes import (
    STATIC,
    Box,
    ConstantVelocity,
    GroundPlane,
    Obstacle,
    Sphere,
    Terrain,
    VerticalCylinder,
    WaypointTrack,
    World,
)


def random_obstacles(
    rng: np.random.Generator,
    n: int,
    extent_m: float = 400.0,
    moving_fraction: float = 0.0,
    first_id: int = 0,
) -> list[Obstacle]:
    """``n`` mixed cylinders, boxes and spheres in ``[0, extent]^2``, some of them moving."""
    out: list[Obstacle] = []
    for k in range(n):
        x, y = rng.uniform(0.1 * extent_m, 0.9 * extent_m, 2)
        motion = STATIC
        if rng.random() < moving_fraction:
            if rng.random() < 0.5:
                motion = ConstantVelocity(tuple(rng.uniform(-5.0, 5.0, 3)))
            else:
                times = tuple(np.cumsum(rng.uniform(1.0, 5.0, 3)).tolist())
                offs = tuple(tuple(rng.uniform(-20.0, 20.0, 3)) for _ in times)
                motion = WaypointTrack(times, offs)
        kind = k % 3
        oid = first_id + k
        if kind == 0:
            out.append(
                VerticalCylinder(
                    oid,
                    (x, y),
                    radius_m=rng.uniform(1.0, 15.0),
                    height_m=rng.uniform(5.0, 80.0),
                    base_up_m=rng.uniform(-5.0, 20.0),
                    motion=motion,
                )
            )
        elif kind == 1:
            out.append(
                Box(
                    oid,
                    (x, y, rng.uniform(0.0, 50.0)),
                    tuple(rng.uniform(2.0, 30.0, 3)),
                    yaw_rad=rng.uniform(-math.pi, math.pi),
                    motion=motion,
                )
            )
        else:
            out.append(
                Sphere(oid, (x, y, rng.uniform(5.0, 60.0)), rng.uniform(1.0, 15.0), motion=motion)
            )
    return out


def random_world(
    seed: int,
    n: int = 30,
    *,
    terrain: bool = False,
    ground: bool = True,
    moving_fraction: float = 0.0,
    extent_m: float = 400.0,
) -> World:
    rng = np.random.default_rng(seed)
    obs = random_obstacles(rng, n, extent_m, moving_fraction)
    ter = None
    if terrain:
        ter = Terrain.hills(
            (65, 65),
            extent_m / 64.0,
            rng,
            origin_en_m=(0.0, 0.0),
            n_hills=6,
            max_height_m=40.0,
            min_radius_m=20.0,
            max_radius_m=80.0,
            base_height_m=-2.0,
        )
        if moving_fraction > 0.0:
            ter = None  # moving shapes may leave the terrain grid; keep the world valid
    return World(tuple(obs), ter, GroundPlane(0.0) if ground else None)


def random_beam(rng: np.random.Generator, extent_m: float = 400.0) -> tuple[np.ndarray, np.ndarray]:
    o = np.array([rng.uniform(0.0, extent_m), rng.uniform(0.0, extent_m), rng.uniform(1.0, 70.0)])
    d = rng.normal(size=3)
    d[2] *= 0.3
    return o, d / np.linalg.norm(d)


def inside_mask(world: World, pts: np.ndarray, t_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(any_inside (n,), id_of_first_solid_inside (n,)) for points (n, 3); touching counts."""
    inside = np.zeros(len(pts), dtype=bool)
    ids = np.full(len(pts), -(10**9), dtype=np.int64)

    def mark(m: np.ndarray, oid: int) -> None:
        new = m & ~inside
        ids[new] = oid
        inside[:] |= m

    if world.ground is not None:
        mark(pts[:, 2] <= world.ground.height_m, world.ground.id)
    if world.terrain is not None:
        h = world.terrain.heights_at(pts[:, 0], pts[:, 1])
        mark(np.nan_to_num(pts[:, 2] - h, nan=1.0) <= 0.0, world.terrain.id)
    for o in world.obstacles:
        q = pts - np.array(o.motion.displacement_enu_m(t_s))
        if isinstance(o, Sphere):
            m = ((q - np.array(o.centre_enu_m)) ** 2).sum(axis=1) <= o.radius_m**2
        elif isinstance(o, VerticalCylinder):
            cx, cy = o.centre_en_m
            m = (
                ((q[:, 0] - cx) ** 2 + (q[:, 1] - cy) ** 2 <= o.radius_m**2)
                & (q[:, 2] >= o.base_up_m)
                & (q[:, 2] <= o.base_up_m + o.height_m)
            )
        else:
            c, s = math.cos(o.yaw_rad), math.sin(o.yaw_rad)
            p = q - np.array(o.centre_enu_m)
            lx = c * p[:, 0] + s * p[:, 1]
            ly = -s * p[:, 0] + c * p[:, 1]
            hx, hy, hz = (0.5 * v for v in o.size_m)
            m = (np.abs(lx) <= hx) & (np.abs(ly) <= hy) & (np.abs(p[:, 2]) <= hz)
        mark(m, o.id)
    return inside, ids


def march(
    world: World,
    origin: np.ndarray,
    direction: np.ndarray,
    t_s: float,
    max_range_m: float,
    step_m: float,
) -> tuple[float | None, int | None]:
    """First marched sample inside a solid: (range, id) or (None, None)."""
    s = np.arange(0.0, max_range_m + 0.5 * step_m, step_m)
    s = s[s <= max_range_m]
    pts = origin[None, :] + s[:, None] * direction[None, :]
    inside, ids = inside_mask(world, pts, t_s)
    if not inside.any():
        return None, None
    k = int(np.argmax(inside))
    return float(s[k]), int(ids[k])


@pytest.fixture(scope="session")
def world_factory() -> Callable[..., World]:
    return random_world


@pytest.fixture(scope="session")
def beam_factory() -> Callable[..., tuple[np.ndarray, np.ndarray]]:
    return random_beam


@pytest.fixture(scope="session")
def marcher() -> Callable[..., tuple[float | None, int | None]]:
    return march


@pytest.fixture(scope="session")
def obstacles_factory() -> Callable[..., list[Obstacle]]:
    return random_obstacles
