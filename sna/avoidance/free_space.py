"""Free space between two hit points: the evidence that they belong to two objects (issue 14,
item 6: one tree must be one track, and two trees two tracks).

Every obstacle of the world is convex (a vertical cylinder, a box, a sphere): the straight
segment between two points of its surface lies inside it, so no beam can cross that segment
without returning from the object first. A beam that DID cross the segment between two hit
points, and flew on without a return there (no return at all, or one from farther away),
proves free space between them: they are two objects, however close (two neighbouring trees
whose gap the scan weave sweeps through). Nothing else is assumed: not a gap width, not a tree
size.

:func:`separates` is that test for one beam (a :class:`FreeRay`, ENU metres, unit direction)
and two points ``a``, ``b`` (ENU m), horizontally (the plane of the paper's x, y), with
allowances for what the range noise can fake:

- the beam passes BETWEEN the points, at least ``margin_m`` from each (the perpendicular
  distance to the beam's horizontal line; a hit point is displaced by the range noise along its
  own beam, which is nearly parallel to the others, so noise hardly changes that distance, and
  a beam grazing a surface between two noisy hits of that surface passes within a few
  centimetres of one of them);
- it crosses the segment within its free length (a miss: ``inf``; a return: the measured range
  less the noise bound, :func:`free_length_m`) and in front of its origin;
- at the crossing its height is within ``height_m`` of the segment's (a beam that passed over
  or under an object, a sphere, proves nothing about the segment).
"""

from __future__ import annotations

import math
from typing import NamedTuple

__all__ = ["FreeRay", "crossing", "free_length_m", "passes_near", "separates"]

Vec3 = tuple[float, float, float]


class FreeRay(NamedTuple):
    """A beam that found nothing along its first ``free_m`` (ENU m, unit direction)."""

    t_s: float
    origin_enu_m: Vec3
    direction_enu: Vec3
    free_m: float
    """Length along the beam known free: ``inf`` for a beam without a return."""


def free_length_m(range_m: float | None, range_noise_m: float) -> float:
    """How far along a beam is known free (m): all of it without a return, else the measured
    range less the noise bound (the surface may lie up to that much nearer)."""
    if range_m is None:
        return math.inf
    return max(range_m - range_noise_m, 0.0)


def passes_near(ray: FreeRay, point_en_m: tuple[float, float], distance_m: float) -> bool:
    """True when the free part of ``ray`` passes within ``distance_m`` of ``point_en_m``
    (horizontally): only such beams can separate a hit near that point from it."""
    ox, oy, _ = ray.origin_enu_m
    dx, dy, _ = ray.direction_enu
    h = math.hypot(dx, dy)
    if h < 1e-9:
        return False
    ux, uy = dx / h, dy / h
    pe, pn = point_en_m[0] - ox, point_en_m[1] - oy
    reach = ray.free_m * h
    s = min(max(pe * ux + pn * uy, 0.0), reach)
    return math.hypot(pe - s * ux, pn - s * uy) <= distance_m


def separates(ray: FreeRay, a_enu_m: Vec3, b_enu_m: Vec3, margin_m: float, height_m: float) -> bool:
    """True when ``ray`` crossed the segment ``a``-``b`` in free space (see the module
    docstring): the two points cannot be of one convex object."""
    return crossing(ray, a_enu_m, b_enu_m, margin_m, height_m) is not None


def crossing(
    ray: FreeRay, a_enu_m: Vec3, b_enu_m: Vec3, margin_m: float, height_m: float
) -> float | None:
    """Where ``ray`` crossed the segment ``a``-``b`` in free space, as the fraction of the way
    from ``a`` (0) to ``b`` (1); None when it did not (:func:`separates`)."""
    ox, oy, oz = ray.origin_enu_m
    dx, dy, dz = ray.direction_enu
    h = math.hypot(dx, dy)
    if h < 1e-9:
        return None
    ux, uy = dx / h, dy / h
    ae, an, au = a_enu_m
    be, bn, bu = b_enu_m
    ca = (ae - ox) * uy - (an - oy) * ux  # signed distances from the beam's horizontal line
    cb = (be - ox) * uy - (bn - oy) * ux
    if ca * cb >= 0.0 or abs(ca) < margin_m or abs(cb) < margin_m:
        return None
    f = ca / (ca - cb)  # where the line crosses the segment, from a (0) to b (1)
    xe, xn = ae + f * (be - ae), an + f * (bn - an)
    s = (xe - ox) * ux + (xn - oy) * uy  # horizontal distance along the beam
    along = s / h  # the same along the (possibly inclined) beam
    if s <= 0.0 or along > ray.free_m:
        return None
    if abs(oz + along * dz - (au + f * (bu - au))) > height_m:
        return None
    return f
