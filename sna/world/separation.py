"""Distances between a point (the aircraft) and the world, for metrics and outcomes (issue 4).

- :meth:`Separation.min_separation` -- the smallest Euclidean distance from the point to any
  obstacle *surface* (ground and terrain excluded), negative when the point is inside a solid
  (a signed distance), with the id of that obstacle. This is ``min_separation_m`` of
  ``result.json``.
- :meth:`Separation.height_above_ground_m` -- the vertical clearance ``z - surface(x, y)`` above
  the ground plane and the terrain (the higher of the two under the point), ``inf`` when there
  is neither. This is ``min_terrain_clearance_m``. It is vertical, not the Euclidean distance to a
  sloping surface.
- :meth:`Separation.contact` -- ``COLLISION`` when the signed distance to an obstacle is
  ``<= radius_m``, else ``GROUND_IMPACT`` when the height above ground/terrain is ``<=
  radius_m``, else ``NONE``. Obstacles take precedence when both hold.

Truth side only (uses the obstacle ids). Moving obstacles are evaluated at ``t_s``. The hot path
is a numba kernel over the same packed arrays as :class:`sna.world.raycast.Raycaster`, searching
the xy grid index ring by ring outwards until the ring is farther than the best distance;
:func:`brute_force_min_separation` is the plain reference.
"""

from __future__ import annotations

import enum
import math

from sna.kernel_cache import njit
from sna.world import raycast as rc
from sna.world.raycast import NO_HIT_ID, PackedWorld, pack_world
from sna.world.shapes import Box, ConstantVelocity, Sphere, Terrain, VerticalCylinder, World

__all__ = [
    "Contact",
    "Separation",
    "brute_force_height_above_ground_m",
    "brute_force_min_separation",
    "compile_kernels",
    "signed_distance_m",
    "time_to_go_s",
]

_INF = math.inf
_CV0 = ConstantVelocity((0.0, 0.0, 0.0))
_jit = njit(nogil=True)


class Contact(enum.Enum):
    """What the aircraft is touching."""

    NONE = "none"
    COLLISION = "collision"
    GROUND_IMPACT = "ground_impact"


# ------------------------------------------------------------------------------ pure reference


def signed_distance_m(
    obstacle: VerticalCylinder | Box | Sphere, point_enu_m: tuple[float, float, float], t_s: float
) -> float:
    """Exact signed distance (metres, negative inside) from ``point_enu_m`` to the surface of
    ``obstacle`` at sim time ``t_s``."""
    ddx, ddy, ddz = obstacle.motion.displacement_enu_m(t_s)
    px, py, pz = point_enu_m[0] - ddx, point_enu_m[1] - ddy, point_enu_m[2] - ddz
    if isinstance(obstacle, Sphere):
        cx, cy, cz = obstacle.centre_enu_m
        return math.dist((px, py, pz), (cx, cy, cz)) - obstacle.radius_m
    if isinstance(obstacle, VerticalCylinder):
        cx, cy = obstacle.centre_en_m
        dr = math.hypot(px - cx, py - cy) - obstacle.radius_m
        z0 = obstacle.base_up_m
        dz = max(z0 - pz, pz - (z0 + obstacle.height_m))
        return math.hypot(max(dr, 0.0), max(dz, 0.0)) + min(max(dr, dz), 0.0)
    if isinstance(obstacle, Box):
        cx, cy, cz = obstacle.centre_enu_m
        c, s = math.cos(obstacle.yaw_rad), math.sin(obstacle.yaw_rad)
        lx = c * (px - cx) + s * (py - cy)
        ly = -s * (px - cx) + c * (py - cy)
        q = (
            abs(lx) - 0.5 * obstacle.size_m[0],
            abs(ly) - 0.5 * obstacle.size_m[1],
            abs(pz - cz) - 0.5 * obstacle.size_m[2],
        )
        return math.hypot(*(max(v, 0.0) for v in q)) + min(max(q), 0.0)
    raise TypeError(f"not an obstacle shape: {obstacle!r}")


def time_to_go_s(
    obstacle: VerticalCylinder | Box | Sphere,
    position_enu_m: tuple[float, float, float],
    velocity_enu_mps: tuple[float, float, float],
    t_s: float,
    dt_s: float = 0.05,
) -> float:
    """The true time to go ``tau = -r / r_dot`` (s) of an aircraft at ``position_enu_m`` moving
    at ``velocity_enu_mps`` to ``obstacle`` at ``t_s``: ``r`` the distance to its surface
    (:func:`signed_distance_m`), ``r_dot`` its rate (central difference over ``dt_s``, both
    moving). ``inf`` when the distance does not shrink. The aircraft's side estimates the same
    quantity (:func:`sna.avoidance.detection.time_to_go_s`)."""
    r = signed_distance_m(obstacle, position_enu_m, t_s)

    def at(dt: float) -> float:
        p = tuple(c + v * dt for c, v in zip(position_enu_m, velocity_enu_mps, strict=True))
        return signed_distance_m(obstacle, p, t_s + dt)  # type: ignore[arg-type]

    r_dot = (at(dt_s) - at(-dt_s)) / (2.0 * dt_s)
    if r_dot >= 0.0:
        return math.inf
    return max(r, 0.0) / -r_dot


def brute_force_height_above_ground_m(
    world: World, point_enu_m: tuple[float, float, float]
) -> float:
    """Reference clearance from the shapes themselves (``Terrain.height_at``)."""
    x, y, z = point_enu_m
    g = world.ground
    hg = _INF if g is None else z - g.height_m
    return min(hg, _terrain_clearance(world.terrain, x, y, z))


def brute_force_min_separation(
    world: World, point_enu_m: tuple[float, float, float], t_s: float
) -> tuple[float, int]:
    """``(distance_m, obstacle_id)`` over every obstacle, one by one (``(inf, NO_HIT_ID)`` when
    there are none)."""
    best, bid = _INF, NO_HIT_ID
    for o in world.obstacles:
        d = signed_distance_m(o, point_enu_m, t_s)
        if d < best:
            best, bid = d, o.id
    return best, bid


def _terrain_clearance(terrain: Terrain | None, x: float, y: float, z: float) -> float:
    if terrain is None:
        return _INF
    h = terrain.height_at(x, y)
    return _INF if h is None else z - h


# ------------------------------------------------------------------------------------ kernels


@_jit
def _sd_prim(fa, ia, k, px, py, pz):
    kind = ia[ia[rc.H_OFF_KIND] + k]
    b = ia[rc.H_OFF_PRM] + rc._NPRM * k
    if kind == rc._SPH:
        ex = px - fa[b]
        ey = py - fa[b + 1]
        ez = pz - fa[b + 2]
        return math.sqrt(ex * ex + ey * ey + ez * ez) - fa[b + 3]
    if kind == rc._CYL:
        dr = math.hypot(px - fa[b], py - fa[b + 1]) - fa[b + 4]
        dz = max(fa[b + 2] - pz, pz - fa[b + 3])
        return math.hypot(max(dr, 0.0), max(dz, 0.0)) + min(max(dr, dz), 0.0)
    cs = fa[b + 6]
    sn = fa[b + 7]
    ux = px - fa[b]
    uy = py - fa[b + 1]
    qx = abs(cs * ux + sn * uy) - fa[b + 3]
    qy = abs(-sn * ux + cs * uy) - fa[b + 4]
    qz = abs(pz - fa[b + 2]) - fa[b + 5]
    ox = max(qx, 0.0)
    oy = max(qy, 0.0)
    oz = max(qz, 0.0)
    return math.sqrt(ox * ox + oy * oy + oz * oz) + min(max(qx, max(qy, qz)), 0.0)


@_jit
def _min_sep_kernel(fa, ia, px, py, pz, t):
    best = _INF
    bid = NO_HIT_ID
    ib = ia[rc.H_OFF_IDS]
    mb = ia[rc.H_OFF_MOVIDX]
    for q in range(ia[rc.H_NMOV]):
        k = ia[mb + q]
        ddx, ddy, ddz = rc._displacement(fa, ia, k, t)
        d = _sd_prim(fa, ia, k, px - ddx, py - ddy, pz - ddz)
        if d < best:
            best = d
            bid = ia[ib + k]
    gnx = ia[rc.H_GNX]
    gny = ia[rc.H_GNY]
    if gnx == 0:
        return best, bid
    gf = ia[rc.H_OFF_GRIDF]
    gx0 = fa[gf]
    gy0 = fa[gf + 1]
    gc = fa[gf + 2]
    cs = ia[rc.H_OFF_CSTART]
    ci = ia[rc.H_OFF_CITEMS]
    cx = min(max(int((px - gx0) // gc), 0), gnx - 1)
    cy = min(max(int((py - gy0) // gc), 0), gny - 1)
    rmax = max(max(cx, gnx - 1 - cx), max(cy, gny - 1 - cy))
    for r in range(rmax + 1):
        ring_lb = _INF
        for j in range(cy - r, cy + r + 1):
            if j < 0 or j >= gny:
                continue
            on_edge_row = j == cy - r or j == cy + r
            i = cx - r
            while i <= cx + r:
                if 0 <= i < gnx:
                    # lower bound: xy distance from the point to the cell rectangle
                    xl = gx0 + i * gc
                    yl = gy0 + j * gc
                    ex = max(max(xl - px, px - (xl + gc)), 0.0)
                    ey = max(max(yl - py, py - (yl + gc)), 0.0)
                    lb = math.sqrt(ex * ex + ey * ey)
                    ring_lb = min(ring_lb, lb)
                    if lb < best:
                        for q in range(ia[cs + j * gnx + i], ia[cs + j * gnx + i + 1]):
                            k = ia[ci + q]
                            d = _sd_prim(fa, ia, k, px, py, pz)
                            if d < best:
                                best = d
                                bid = ia[ib + k]
                if on_edge_row or r == 0:
                    i += 1
                else:
                    i += 2 * r  # interior rows of a ring: only its two end cells
        if ring_lb >= best:
            break
    return best, bid


@_jit
def _clearance_kernel(fa, ia, x, y, z):
    best = _INF
    if ia[rc.H_HAS_GROUND] == 1:
        best = z - fa[ia[rc.H_OFF_GROUNDF]]
    if ia[rc.H_HAS_TERRAIN] == 1:
        tf = ia[rc.H_OFF_TERRF]
        c = fa[tf + 2]
        nx = ia[rc.H_TNX]
        ny = ia[rc.H_TNY]
        u = (x - fa[tf]) / c
        v = (y - fa[tf + 1]) / c
        if 0.0 <= u <= nx - 1 and 0.0 <= v <= ny - 1:
            i = min(int(u), nx - 2)
            j = min(int(v), ny - 2)
            fu = u - i
            fv = v - j
            b = ia[rc.H_OFF_THEIGHTS]
            h = (fa[b + j * nx + i] * (1.0 - fu) + fa[b + j * nx + i + 1] * fu) * (1.0 - fv) + (
                fa[b + (j + 1) * nx + i] * (1.0 - fu) + fa[b + (j + 1) * nx + i + 1] * fu
            ) * fv
            best = min(best, z - h)
    return best


class Separation:
    """Distance queries against one :class:`World` (packed once, or share a raycaster's
    ``packed`` arrays)."""

    __slots__ = ("_F", "_I", "_flat", "_ground_up_m", "world")

    def __init__(self, world: World, *, packed: PackedWorld | None = None) -> None:
        self.world = world
        p = packed if packed is not None else pack_world(world)
        self._F = p.floats
        self._I = p.ints
        self._flat = world.terrain is None
        self._ground_up_m = None if world.ground is None else float(world.ground.height_m)

    def min_separation(
        self, point_enu_m: tuple[float, float, float], t_s: float
    ) -> tuple[float, int]:
        """``(distance_m, obstacle_id)``: signed distance to the nearest obstacle surface
        (negative inside; ground and terrain excluded) at sim time ``t_s``; ``(inf,
        NO_HIT_ID)`` without obstacles. The id is ground truth."""
        x, y, z = point_enu_m
        return _min_sep_kernel(self._F, self._I, float(x), float(y), float(z), float(t_s))

    def height_above_ground_m(self, point_enu_m: tuple[float, float, float]) -> float:
        """Vertical clearance above the ground plane and the terrain under the point, metres
        (negative below the surface; ``inf`` when there is neither)."""
        x, y, z = point_enu_m
        if self._flat:  # the ground plane alone: the kernel's one subtraction, done here
            g = self._ground_up_m
            return _INF if g is None else float(z) - g
        return _clearance_kernel(self._F, self._I, float(x), float(y), float(z))

    def contact(
        self, point_enu_m: tuple[float, float, float], t_s: float, radius_m: float = 0.0
    ) -> Contact:
        """``COLLISION`` if within ``radius_m`` of an obstacle (touching counts), else
        ``GROUND_IMPACT`` if within ``radius_m`` above ground/terrain, else ``NONE``."""
        d, _ = self.min_separation(point_enu_m, t_s)
        if d <= radius_m:
            return Contact.COLLISION
        if self.height_above_ground_m(point_enu_m) <= radius_m:
            return Contact.GROUND_IMPACT
        return Contact.NONE


def compile_kernels() -> None:
    """Compile the separation kernel now (about 2 s; a load from :mod:`sna.kernel_cache` when
    it is warm) instead of at the first query."""
    w = World((Sphere(0, (0.0, 10.0, 0.0), 1.0), Sphere(1, (9.0, 9.0, 9.0), 1.0, motion=_CV0)))
    Separation(w).min_separation((0.0, 0.0, 0.0), 0.0)
    Separation(w).height_above_ground_m((0.0, 0.0, 0.0))
