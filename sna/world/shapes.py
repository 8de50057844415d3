"""Obstacle geometry and motion as plain values (issue 4, section 1).

Everything here is ground truth: the shapes, their ids and their motion are what the world *is*.
The sensor and the metrics read them; nothing on the aircraft's side (avoidance, mapping) may.

Frame and units: world ENU (x east, y north, z up) in metres, time in seconds of sim time.

Shapes

- :class:`VerticalCylinder` (tower, tree): a solid upright circular cylinder.
- :class:`Box` (building): a solid cuboid, rotated about the vertical axis by ``yaw_rad``
  (counter-clockwise seen from above; at 0 the ``size_m[0]`` edge lies along east).
- :class:`Sphere` (balloon, or a crude stand-in for another aircraft).
- :class:`Terrain`: a heightfield of node heights on a regular grid, interpolated bilinearly in
  every cell. Outside its footprint the terrain does not exist (the ground plane, if any, is
  still there). It is solid below its surface.
- :class:`GroundPlane`: the half-space ``z <= height_m``.

Motion (for the paper's dynamic obstacles; another aircraft is a moving obstacle)

- :data:`STATIC`, :class:`ConstantVelocity`, :class:`WaypointTrack` (piecewise linear in time,
  held at the first/last waypoint outside its time span). A motion gives the shape's
  *displacement* from its stated position at time ``t_s``; shapes keep their orientation.

Every obstacle carries an integer ``id`` (unique within a :class:`World`) and a ``known`` flag
(known before take-off, for offline planning). Both are truth-side only.

Bad values raise :class:`ObstacleError` / :class:`TerrainFileError` (both
:class:`sna.errors.InputError`), whose message starts with the offending field name, so the
scenario loader can prefix the dotted path (``obstacles[2].radius_m: must be > 0, got -1``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeAlias

import numpy as np

from sna.errors import InputError

__all__ = [
    "STATIC",
    "Box",
    "ConstantVelocity",
    "GroundPlane",
    "Motion",
    "Obstacle",
    "ObstacleError",
    "Sphere",
    "Static",
    "Terrain",
    "TerrainFileError",
    "VerticalCylinder",
    "WaypointTrack",
    "World",
]

Vec3: TypeAlias = tuple[float, float, float]
Vec2: TypeAlias = tuple[float, float]


class ObstacleError(InputError):
    """An obstacle, terrain or world definition with an impossible value.

    The message starts with the field name (``radius_m: must be > 0, got -1``).
    """


class TerrainFileError(InputError):
    """A terrain heightfield file that is missing, unreadable, of the wrong dtype or not finite."""


# ----------------------------------------------------------------------------- validation helpers


def _finite(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ObstacleError(f"{name}: must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ObstacleError(f"{name}: must be finite, got {value!r}")
    return v


def _positive(name: str, value: float) -> float:
    v = _finite(name, value)
    if v <= 0.0:
        raise ObstacleError(f"{name}: must be > 0, got {value!r}")
    return v


def _vec(name: str, value: object, n: int) -> tuple[float, ...]:
    try:
        items: tuple[Any, ...] = tuple(value)  # type: ignore[arg-type]
    except TypeError:
        raise ObstacleError(f"{name}: must be a sequence of {n} numbers, got {value!r}") from None
    if len(items) != n:
        raise ObstacleError(f"{name}: must have {n} components, got {len(items)}")
    return tuple(_finite(f"{name}[{k}]", c) for k, c in enumerate(items))


def _check_id(value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ObstacleError(f"id: must be an integer, got {value!r}")
    return int(value)


# ----------------------------------------------------------------------------------------- motion


@dataclass(frozen=True, slots=True)
class Static:
    """No motion: the shape stays where it is stated."""

    def displacement_enu_m(self, t_s: float) -> Vec3:
        """Displacement from the stated position at sim time ``t_s``: always zero."""
        return (0.0, 0.0, 0.0)


STATIC = Static()


@dataclass(frozen=True, slots=True)
class ConstantVelocity:
    """Straight-line motion: displacement ``vel_enu_mps * (t_s - t_ref_s)``.

    At ``t_ref_s`` the shape is at its stated position (before it, it is behind it).
    """

    vel_enu_mps: Vec3
    t_ref_s: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "vel_enu_mps", _vec("vel_enu_mps", self.vel_enu_mps, 3))
        object.__setattr__(self, "t_ref_s", _finite("t_ref_s", self.t_ref_s))

    def displacement_enu_m(self, t_s: float) -> Vec3:
        """Displacement from the stated position at sim time ``t_s``, ENU metres."""
        dt = t_s - self.t_ref_s
        vx, vy, vz = self.vel_enu_mps
        return (vx * dt, vy * dt, vz * dt)


@dataclass(frozen=True, slots=True)
class WaypointTrack:
    """Timed waypoints, linear in between; held at the first/last one outside the time span.

    ``times_s`` strictly increasing (at least two); ``offsets_enu_m[k]`` is the displacement from
    the shape's stated position at ``times_s[k]``. :meth:`from_positions` builds one from
    absolute positions of the shape's reference point.
    """

    times_s: tuple[float, ...]
    offsets_enu_m: tuple[Vec3, ...]

    def __post_init__(self) -> None:
        times = tuple(_finite(f"times_s[{k}]", t) for k, t in enumerate(self.times_s))
        if len(times) < 2:
            raise ObstacleError(f"times_s: a waypoint track needs >= 2 waypoints, got {len(times)}")
        for k in range(1, len(times)):
            if times[k] <= times[k - 1]:
                raise ObstacleError(
                    f"times_s[{k}]: must be strictly increasing, got {times[k]} after "
                    f"{times[k - 1]}"
                )
        offsets = tuple(_vec(f"offsets_enu_m[{k}]", p, 3) for k, p in enumerate(self.offsets_enu_m))
        if len(offsets) != len(times):
            raise ObstacleError(
                f"offsets_enu_m: needs one offset per time ({len(times)}), got {len(offsets)}"
            )
        object.__setattr__(self, "times_s", times)
        object.__setattr__(self, "offsets_enu_m", offsets)

    @classmethod
    def from_positions(
        cls,
        times_s: tuple[float, ...] | list[float],
        positions_enu_m: tuple[Vec3, ...] | list[Vec3],
        reference_enu_m: Vec3,
    ) -> WaypointTrack:
        """A track through absolute positions of a shape whose stated position is
        ``reference_enu_m`` (e.g. a sphere's centre)."""
        ref = _vec("reference_enu_m", reference_enu_m, 3)
        offs = []
        for k, p in enumerate(positions_enu_m):
            q = _vec(f"positions_enu_m[{k}]", p, 3)
            offs.append((q[0] - ref[0], q[1] - ref[1], q[2] - ref[2]))
        return cls(tuple(times_s), tuple(offs))

    def displacement_enu_m(self, t_s: float) -> Vec3:
        """Displacement from the stated position at sim time ``t_s``, ENU metres."""
        times = self.times_s
        offs = self.offsets_enu_m
        if t_s <= times[0]:
            return offs[0]
        if t_s >= times[-1]:
            return offs[-1]
        k = int(np.searchsorted(times, t_s, side="right")) - 1
        w = (t_s - times[k]) / (times[k + 1] - times[k])
        a, b = offs[k], offs[k + 1]
        return (a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2]))


Motion: TypeAlias = Static | ConstantVelocity | WaypointTrack


def _check_motion(motion: object) -> None:
    if not isinstance(motion, Static | ConstantVelocity | WaypointTrack):
        raise ObstacleError(
            f"motion: must be a Static, ConstantVelocity or WaypointTrack, got {motion!r}"
        )


# ----------------------------------------------------------------------------------------- shapes


@dataclass(frozen=True, slots=True)
class VerticalCylinder:
    """A solid upright cylinder: ``|xy - centre_en_m| <= radius_m``, ``base_up_m <= z <=
    base_up_m + height_m`` (ENU metres), displaced by ``motion``."""

    id: int
    centre_en_m: Vec2
    radius_m: float
    height_m: float
    base_up_m: float = 0.0
    known: bool = False
    motion: Motion = STATIC

    def __post_init__(self) -> None:
        object.__setattr__(self, "id", _check_id(self.id))
        object.__setattr__(self, "centre_en_m", _vec("centre_en_m", self.centre_en_m, 2))
        object.__setattr__(self, "radius_m", _positive("radius_m", self.radius_m))
        object.__setattr__(self, "height_m", _positive("height_m", self.height_m))
        object.__setattr__(self, "base_up_m", _finite("base_up_m", self.base_up_m))
        object.__setattr__(self, "known", bool(self.known))
        _check_motion(self.motion)

    @property
    def reference_enu_m(self) -> Vec3:
        """The stated position of the reference point (centre of the base disc)."""
        return (self.centre_en_m[0], self.centre_en_m[1], self.base_up_m)

    def xy_bounds_m(self, t_s: float = 0.0) -> tuple[float, float, float, float]:
        """Footprint bounding box ``(x_min, y_min, x_max, y_max)`` at ``t_s``."""
        dx, dy, _ = self.motion.displacement_enu_m(t_s)
        x, y, r = self.centre_en_m[0] + dx, self.centre_en_m[1] + dy, self.radius_m
        return (x - r, y - r, x + r, y + r)


@dataclass(frozen=True, slots=True)
class Box:
    """A solid cuboid centred on ``centre_enu_m`` with edge lengths ``size_m`` (along its own
    x, y, z), rotated counter-clockwise about the vertical by ``yaw_rad`` (at 0 its x edge lies
    along east), displaced by ``motion``."""

    id: int
    centre_enu_m: Vec3
    size_m: Vec3
    yaw_rad: float = 0.0
    known: bool = False
    motion: Motion = STATIC

    def __post_init__(self) -> None:
        object.__setattr__(self, "id", _check_id(self.id))
        object.__setattr__(self, "centre_enu_m", _vec("centre_enu_m", self.centre_enu_m, 3))
        size = _vec("size_m", self.size_m, 3)
        for k, s in enumerate(size):
            if s <= 0.0:
                raise ObstacleError(f"size_m[{k}]: must be > 0, got {s!r}")
        object.__setattr__(self, "size_m", size)
        object.__setattr__(self, "yaw_rad", _finite("yaw_rad", self.yaw_rad))
        object.__setattr__(self, "known", bool(self.known))
        _check_motion(self.motion)

    @property
    def reference_enu_m(self) -> Vec3:
        """The stated position of the reference point (the centre)."""
        return self.centre_enu_m

    def xy_bounds_m(self, t_s: float = 0.0) -> tuple[float, float, float, float]:
        """Footprint bounding box ``(x_min, y_min, x_max, y_max)`` at ``t_s``."""
        dx, dy, _ = self.motion.displacement_enu_m(t_s)
        c, s = abs(math.cos(self.yaw_rad)), abs(math.sin(self.yaw_rad))
        hx = 0.5 * (self.size_m[0] * c + self.size_m[1] * s)
        hy = 0.5 * (self.size_m[0] * s + self.size_m[1] * c)
        x, y = self.centre_enu_m[0] + dx, self.centre_enu_m[1] + dy
        return (x - hx, y - hy, x + hx, y + hy)


@dataclass(frozen=True, slots=True)
class Sphere:
    """A solid ball of ``radius_m`` about ``centre_enu_m``, displaced by ``motion``."""

    id: int
    centre_enu_m: Vec3
    radius_m: float
    known: bool = False
    motion: Motion = STATIC

    def __post_init__(self) -> None:
        object.__setattr__(self, "id", _check_id(self.id))
        object.__setattr__(self, "centre_enu_m", _vec("centre_enu_m", self.centre_enu_m, 3))
        object.__setattr__(self, "radius_m", _positive("radius_m", self.radius_m))
        object.__setattr__(self, "known", bool(self.known))
        _check_motion(self.motion)

    @property
    def reference_enu_m(self) -> Vec3:
        """The stated position of the reference point (the centre)."""
        return self.centre_enu_m

    def xy_bounds_m(self, t_s: float = 0.0) -> tuple[float, float, float, float]:
        """Footprint bounding box ``(x_min, y_min, x_max, y_max)`` at ``t_s``."""
        dx, dy, _ = self.motion.displacement_enu_m(t_s)
        x, y, r = self.centre_enu_m[0] + dx, self.centre_enu_m[1] + dy, self.radius_m
        return (x - r, y - r, x + r, y + r)


Obstacle: TypeAlias = VerticalCylinder | Box | Sphere


@dataclass(frozen=True, slots=True)
class GroundPlane:
    """The solid half-space ``z <= height_m`` (ENU metres)."""

    height_m: float = 0.0
    id: int = -1
    known: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "height_m", _finite("height_m", self.height_m))
        object.__setattr__(self, "id", _check_id(self.id))


@dataclass(frozen=True, slots=True, eq=False)
class Terrain:
    """A heightfield: ``heights_m[j, i]`` is the surface height (ENU z, metres) at the node
    ``(origin_en_m[0] + i * cell_m, origin_en_m[1] + j * cell_m)``; rows go north, columns
    east. Between nodes the surface is bilinear in each cell; below it the terrain is solid.
    Outside the footprint ``[x0, x0 + (nx-1) cell] x [y0, y0 + (ny-1) cell]`` there is no
    terrain. The array is copied to float64 and made read-only. Compared by identity.
    """

    heights_m: np.ndarray
    cell_m: float
    origin_en_m: Vec2 = (0.0, 0.0)
    id: int = -2
    known: bool = True
    _max_height_m: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        h = np.array(self.heights_m, dtype=np.float64, copy=True)
        if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2:
            raise ObstacleError(
                f"heights_m: must be a 2-D grid of at least 2 x 2, got shape {h.shape}"
            )
        bad = ~np.isfinite(h)
        if bad.any():
            j, i = np.argwhere(bad)[0]
            raise ObstacleError(
                f"heights_m: {int(bad.sum())} non-finite heights, first at row {j}, column {i}"
            )
        h.setflags(write=False)
        object.__setattr__(self, "heights_m", h)
        object.__setattr__(self, "cell_m", _positive("cell_m", self.cell_m))
        object.__setattr__(self, "origin_en_m", _vec("origin_en_m", self.origin_en_m, 2))
        object.__setattr__(self, "id", _check_id(self.id))
        object.__setattr__(self, "known", bool(self.known))
        object.__setattr__(self, "_max_height_m", float(h.max()))

    # ---------------------------------------------------------------------------- geometry

    @property
    def shape(self) -> tuple[int, int]:
        """Number of nodes ``(ny, nx)``."""
        return (int(self.heights_m.shape[0]), int(self.heights_m.shape[1]))

    @property
    def max_height_m(self) -> float:
        """Highest node (and therefore surface) height."""
        return self._max_height_m

    def xy_bounds_m(self) -> tuple[float, float, float, float]:
        """Footprint ``(x_min, y_min, x_max, y_max)``."""
        ny, nx = self.shape
        x0, y0 = self.origin_en_m
        return (x0, y0, x0 + (nx - 1) * self.cell_m, y0 + (ny - 1) * self.cell_m)

    def contains_xy(self, x_m: float, y_m: float) -> bool:
        """True when ``(x_m, y_m)`` lies on the footprint (edges included)."""
        x0, y0, x1, y1 = self.xy_bounds_m()
        return x0 <= x_m <= x1 and y0 <= y_m <= y1

    def height_at(self, x_m: float, y_m: float) -> float | None:
        """Bilinear surface height at ``(x_m, y_m)``, or ``None`` off the footprint."""
        ny, nx = self.heights_m.shape
        u = (x_m - self.origin_en_m[0]) / self.cell_m
        v = (y_m - self.origin_en_m[1]) / self.cell_m
        if not (0.0 <= u <= nx - 1 and 0.0 <= v <= ny - 1):
            return None
        i = min(int(u), nx - 2)
        j = min(int(v), ny - 2)
        fu, fv = u - i, v - j
        h = self.heights_m
        return float(
            (h[j, i] * (1.0 - fu) + h[j, i + 1] * fu) * (1.0 - fv)
            + (h[j + 1, i] * (1.0 - fu) + h[j + 1, i + 1] * fu) * fv
        )

    def heights_at(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Vectorized bilinear height; NaN off the footprint (arrays of one shape)."""
        ny, nx = self.shape
        u = (np.asarray(x_m, dtype=np.float64) - self.origin_en_m[0]) / self.cell_m
        v = (np.asarray(y_m, dtype=np.float64) - self.origin_en_m[1]) / self.cell_m
        inside = (u >= 0.0) & (u <= nx - 1) & (v >= 0.0) & (v <= ny - 1)
        i = np.clip(np.floor(u).astype(np.int64), 0, nx - 2)
        j = np.clip(np.floor(v).astype(np.int64), 0, ny - 2)
        fu = np.clip(u - i, 0.0, 1.0)
        fv = np.clip(v - j, 0.0, 1.0)
        h = self.heights_m
        z = (
            h[j, i] * (1 - fu) * (1 - fv)
            + h[j, i + 1] * fu * (1 - fv)
            + h[j + 1, i] * (1 - fu) * fv
            + h[j + 1, i + 1] * fu * fv
        )
        return np.where(inside, z, np.nan)

    # -------------------------------------------------------------------------- generators

    @classmethod
    def flat(
        cls,
        shape: tuple[int, int],
        cell_m: float,
        origin_en_m: Vec2 = (0.0, 0.0),
        height_m: float = 0.0,
        *,
        id: int = -2,
        known: bool = True,
    ) -> Terrain:
        """A level heightfield of ``shape = (ny, nx)`` nodes at ``height_m``."""
        ny, nx = _grid_shape(shape)
        return cls(np.full((ny, nx), _finite("height_m", height_m)), cell_m, origin_en_m, id, known)

    @classmethod
    def ridge(
        cls,
        shape: tuple[int, int],
        cell_m: float,
        origin_en_m: Vec2 = (0.0, 0.0),
        *,
        crest_point_en_m: Vec2,
        crest_heading_rad: float,
        crest_height_m: float,
        half_width_m: float,
        base_height_m: float = 0.0,
        id: int = -2,
        known: bool = True,
    ) -> Terrain:
        """A straight ridge: ``base + crest * exp(-(d / half_width)^2)`` where ``d`` is the
        horizontal distance to the crest line through ``crest_point_en_m`` along heading
        ``crest_heading_rad`` (clockwise from north)."""
        ny, nx = _grid_shape(shape)
        cell = _positive("cell_m", cell_m)
        w = _positive("half_width_m", half_width_m)
        px, py = _vec("crest_point_en_m", crest_point_en_m, 2)
        hd = _finite("crest_heading_rad", crest_heading_rad)
        x0, y0 = _vec("origin_en_m", origin_en_m, 2)
        xs = x0 + cell * np.arange(nx)
        ys = y0 + cell * np.arange(ny)
        gx, gy = np.meshgrid(xs, ys)
        ex, ey = math.sin(hd), math.cos(hd)
        d = (gx - px) * ey - (gy - py) * ex
        h = _finite("base_height_m", base_height_m) + _finite(
            "crest_height_m", crest_height_m
        ) * np.exp(-((d / w) ** 2))
        return cls(h, cell, (x0, y0), id, known)

    @classmethod
    def hills(
        cls,
        shape: tuple[int, int],
        cell_m: float,
        rng: np.random.Generator,
        origin_en_m: Vec2 = (0.0, 0.0),
        *,
        n_hills: int = 8,
        max_height_m: float = 60.0,
        min_radius_m: float = 30.0,
        max_radius_m: float = 150.0,
        base_height_m: float = 0.0,
        id: int = -2,
        known: bool = True,
    ) -> Terrain:
        """Seeded rolling hills: ``n_hills`` Gaussian bumps with centres uniform on the
        footprint, heights uniform in ``[0.2, 1] * max_height_m`` and radii uniform in
        ``[min_radius_m, max_radius_m]``, all drawn from ``rng`` (pass a named stream)."""
        ny, nx = _grid_shape(shape)
        cell = _positive("cell_m", cell_m)
        if n_hills < 0:
            raise ObstacleError(f"n_hills: must be >= 0, got {n_hills}")
        top = _positive("max_height_m", max_height_m)
        rmin = _positive("min_radius_m", min_radius_m)
        rmax = _positive("max_radius_m", max_radius_m)
        if rmax < rmin:
            raise ObstacleError(f"max_radius_m: must be >= min_radius_m ({rmin}), got {rmax}")
        x0, y0 = _vec("origin_en_m", origin_en_m, 2)
        xs = x0 + cell * np.arange(nx)
        ys = y0 + cell * np.arange(ny)
        gx, gy = np.meshgrid(xs, ys)
        h = np.full((ny, nx), _finite("base_height_m", base_height_m))
        cx = rng.uniform(xs[0], xs[-1], n_hills)
        cy = rng.uniform(ys[0], ys[-1], n_hills)
        hh = rng.uniform(0.2 * top, top, n_hills)
        rr = rng.uniform(rmin, rmax, n_hills)
        for k in range(n_hills):
            h += hh[k] * np.exp(-((gx - cx[k]) ** 2 + (gy - cy[k]) ** 2) / rr[k] ** 2)
        return cls(h, cell, (x0, y0), id, known)

    @classmethod
    def from_npy(
        cls,
        path: str | Path,
        cell_m: float,
        origin_en_m: Vec2 = (0.0, 0.0),
        *,
        id: int = -2,
        known: bool = True,
    ) -> Terrain:
        """Load node heights (metres, ENU z, rows north, columns east) from a ``.npy`` file.

        Raises :class:`TerrainFileError` when the file is missing or unreadable, holds a
        non-floating dtype, is not 2-D of at least 2 x 2, or contains NaN / infinity.
        """
        from sna.files import read_npy
        from sna.limits import MAX_TERRAIN_NODES

        p = Path(path)
        if not p.exists():
            raise TerrainFileError(f"terrain file not found: {p}")
        arr = read_npy(p, max_elements=MAX_TERRAIN_NODES, error=TerrainFileError, what="terrain")
        if not isinstance(arr, np.ndarray):
            raise TerrainFileError(f"terrain file {p}: holds an archive, not one .npy array")
        if arr.dtype.kind != "f":
            raise TerrainFileError(
                f"terrain file {p}: dtype must be float32 or float64 heights in metres, "
                f"got {arr.dtype}"
            )
        if arr.ndim != 2 or arr.shape[0] < 2 or arr.shape[1] < 2:
            raise TerrainFileError(
                f"terrain file {p}: must be a 2-D grid of at least 2 x 2, got shape {arr.shape}"
            )
        bad = ~np.isfinite(arr)
        if bad.any():
            j, i = np.argwhere(bad)[0]
            raise TerrainFileError(
                f"terrain file {p}: {int(bad.sum())} NaN/infinite heights, first at row {j}, "
                f"column {i}"
            )
        return cls(arr, cell_m, origin_en_m, id, known)


def _grid_shape(shape: tuple[int, int]) -> tuple[int, int]:
    try:
        ny, nx = (int(s) for s in shape)
    except (TypeError, ValueError):
        raise ObstacleError(f"shape: must be (ny, nx), got {shape!r}") from None
    if ny < 2 or nx < 2:
        raise ObstacleError(f"shape: needs at least 2 x 2 nodes, got {shape!r}")
    return ny, nx


# ------------------------------------------------------------------------------------------ world


@dataclass(frozen=True, slots=True)
class World:
    """Everything solid in a scenario: obstacles, an optional terrain and an optional ground.

    Checks: ids unique across obstacles, terrain and ground; with a terrain, every obstacle's
    footprint at ``t = 0`` (and at every waypoint of a track) lies on the terrain's footprint.
    """

    obstacles: tuple[Obstacle, ...] = ()
    terrain: Terrain | None = None
    ground: GroundPlane | None = GroundPlane()

    def __post_init__(self) -> None:
        obstacles = tuple(self.obstacles)
        object.__setattr__(self, "obstacles", obstacles)
        seen: dict[int, str] = {}
        named: list[tuple[int, str]] = [(o.id, f"obstacles[{k}]") for k, o in enumerate(obstacles)]
        for k, o in enumerate(obstacles):
            if not isinstance(o, VerticalCylinder | Box | Sphere):
                raise ObstacleError(f"obstacles[{k}]: not an obstacle shape: {o!r}")
        if self.terrain is not None:
            named.append((self.terrain.id, "terrain"))
        if self.ground is not None:
            named.append((self.ground.id, "ground"))
        for oid, where in named:
            if oid in seen:
                raise ObstacleError(f"{where}.id: {oid} already used by {seen[oid]}")
            seen[oid] = where
        if self.terrain is not None:
            tx0, ty0, tx1, ty1 = self.terrain.xy_bounds_m()
            for k, o in enumerate(obstacles):
                times = [0.0]
                if isinstance(o.motion, WaypointTrack):
                    times.extend(o.motion.times_s)
                for t in times:
                    x0, y0, x1, y1 = o.xy_bounds_m(t)
                    if x0 < tx0 or y0 < ty0 or x1 > tx1 or y1 > ty1:
                        raise ObstacleError(
                            f"obstacles[{k}]: footprint ({x0:.1f}, {y0:.1f})-({x1:.1f}, "
                            f"{y1:.1f}) m at t = {t:g} s lies outside the terrain grid "
                            f"({tx0:.1f}, {ty0:.1f})-({tx1:.1f}, {ty1:.1f}) m"
                        )

    def by_id(self, obstacle_id: int) -> Obstacle | Terrain | GroundPlane:
        """The obstacle, terrain or ground with ``obstacle_id`` (KeyError if none)."""
        for o in self.obstacles:
            if o.id == obstacle_id:
                return o
        if self.terrain is not None and self.terrain.id == obstacle_id:
            return self.terrain
        if self.ground is not None and self.ground.id == obstacle_id:
            return self.ground
        raise KeyError(obstacle_id)
