"""The RS 400 laser range finder of Table 1 (issue 4, section 3).

Table 1: max. range 360 m, accuracy +-1 m, 10-200 Hz, divergence 5 x 5 cm at 100 m. The sensor
is fixed to the airframe along the body x-axis (mount offset and boresight angles configurable),
so the beam follows the full attitude: in a climb, dive or bank it leaves the horizon and may hit
the ground.

Frames: the pose is an :class:`~sna.dynamics.interface.AircraftState` (ENU position; FRD body
attitude as Euler angles relative to NED). The beam direction is the body vector
``(cos el cos az, cos el sin az, -sin el)`` (FRD; ``az`` > 0 to the right, ``el`` > 0 up)
rotated body -> NED by ``Rz(heading) Ry(pitch) Rx(roll)`` and then NED -> ENU.

Mounting (issue 14, item 3). The beam follows the body x-axis, and in level flight the nose
is up by the trim angle of attack: for the P 200 at 100 m MSL (the twin's lift curve, fitted to
the JSBSim trims, :func:`sna.dynamics.kinematic.trim_alpha_rad`)

=========  =========  =======  =======  =======  =======
mass       15.3 m/s   18 m/s   20 m/s   22 m/s   25 m/s
=========  =========  =======  =======  =======  =======
4.5 kg     3.6 deg    1.6 deg  0.6 deg  -0.2     -1.0
5.0 kg     4.4 deg    2.2 deg  1.1 deg  0.2      -0.7
=========  =========  =======  =======  =======  =======

so a beam along the nose climbs 5.5 m per 300 m at the paper's Fig. 7 cruise (20 m/s, 5 kg
take-off mass with its 1 kg payload) and passes over a small intruder at flight level. The
RS 400 should be mounted depressed by the cruise angle of attack, ``boresight_elevation_deg =
-1.1`` for Fig. 7 (-0.6 with 0.5 kg of payload); the shipped scenarios with a sensor do so.
At the paper's average 55 km/h (15.3 m/s) it would be -4.4 deg. Off the design speed the beam
tilts with alpha again (about 1 deg per 2 m/s near 20 m/s).

Measurement model (stated, per sample, in this order):

1. Exact geometry: the nearest return of the beam within ``max_range_m`` (see
   :mod:`sna.world.raycast`). With ``divergence_rad`` > 0 the beam is a thin cone of that full
   angle (Table 1: 0.05 m / 100 m = 5e-4 rad), cast as its centre ray plus ``n_rim_rays`` rays
   evenly spaced on its rim; the nearest of their returns is the return, so a footprint that
   clips an edge returns the edge.
2. Dropout: with probability ``dropout_probability`` the return is lost (no return).
3. Noise: ``measured = clip(true + clip(sigma * z, -clip_m, +clip_m), 0, max_range_m)`` with
   ``z ~ N(0, 1)``; default ``sigma = 0.5 m`` and ``clip_m = 1 m`` (the +-1 m of Table 1 as a
   hard bound, so about 4.6 % of samples sit exactly on +-1 m).
4. Nothing within range, or a dropout: the sample has ``range_m = None``. A no-return is never
   reported as a fake maximum range.

Randomness: only from the generator passed in, which should be ``sna.randomness.stream(seed,
"laser")``. Every sample draws exactly one uniform and one normal whether or not it hits, so the
stream stays aligned whatever the world looks like.

Timing: samples are taken at exact sensor times ``t_first_s + k / rate_hz`` whatever the
dynamics rate. The loop asks :attr:`LaserRangeFinder.next_sample_time_s`, builds the pose at that
time (:func:`interpolate_pose` between two dynamics steps) and calls
:meth:`LaserRangeFinder.sample`; or it calls :meth:`LaserRangeFinder.samples_between` with the
states before and after a dynamics step, which does both. :meth:`LaserRangeFinder.samples_in_step`
(what :class:`LaserSensor` hands the loop) takes the same samples, bit for bit, all those of a
step in one numba call (:mod:`sna.sensing.laser_batch`).

Truth and perception stay apart: :class:`LaserSample` carries ``truth_obstacle_id``,
``truth_range_m`` and ``dropped`` for metrics and evaluation ONLY. Mapping and avoidance must
never read them; hand them :attr:`LaserSample.perceived` (a :class:`PerceivedSample` without
any truth field).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, Literal, NamedTuple

import numpy as np
from pydantic import Field

from sna.config import ConfigModel
from sna.config import Vec3 as SpecVec3
from sna.dynamics.interface import AircraftState
from sna.errors import InputError
from sna.randomness import stream
from sna.sensing import laser_batch
from sna.sensing.base import RangeMount, SampleBatch
from sna.sensing.faults import Faults

if TYPE_CHECKING:
    from sna.world.raycast import Raycaster

__all__ = [
    "RATE_MAX_HZ",
    "RATE_MIN_HZ",
    "LaserConfig",
    "LaserRangeFinder",
    "LaserSample",
    "LaserSensor",
    "LaserSpec",
    "NoiseDraws",
    "PerceivedSample",
    "SensorConfigError",
    "beam_direction_enu",
    "beam_origin_enu_m",
    "interpolate_pose",
    "measure_ranges",
    "noise_stream_name",
    "return_point_enu_m",
]

RATE_MIN_HZ = 10.0
"""Lowest measuring frequency of the RS 400 (Table 1)."""
RATE_MAX_HZ = 200.0
"""Highest measuring frequency of the RS 400 (Table 1)."""

Vec3 = tuple[float, float, float]
_TIME_TOL_S = 1e-9
_BLOCK = 256
_ROWS = 16  # rows of the batched path's output buffers (samples per kernel call)


class SensorConfigError(InputError):
    """A laser configuration value out of range; the message starts with the field name."""


@dataclass(frozen=True, slots=True)
class LaserConfig:
    """Configuration of the RS 400 model (SI units, radians; the scenario file uses ``_deg``).

    - ``rate_hz``: measuring frequency, 10-200 Hz (Table 1); default 10 Hz as in Fig. 7.
    - ``max_range_m``: 360 m (Table 1).
    - ``noise_sigma_m`` / ``noise_clip_m``: Gaussian range noise and its hard clip (+-1 m).
    - ``dropout_probability``: chance that a sample's return is lost, in [0, 1].
    - ``divergence_rad``: full cone angle, 0 = a thin line; Table 1's 5 cm at 100 m is
      :attr:`TABLE1_DIVERGENCE_RAD`. ``n_rim_rays`` rays on the rim when it is on.
    - ``mount_offset_body_m``: sensor position in the body frame FRD from the reference point.
    - ``boresight_azimuth_rad`` (> 0 right) / ``boresight_elevation_rad`` (> 0 up): the beam's
      angles from the body x-axis.
    - ``t_first_s``: sim time of the first sample.
    """

    rate_hz: float = 10.0
    max_range_m: float = 360.0
    noise_sigma_m: float = 0.5
    noise_clip_m: float = 1.0
    dropout_probability: float = 0.0
    divergence_rad: float = 0.0
    n_rim_rays: int = 4
    mount_offset_body_m: Vec3 = (0.0, 0.0, 0.0)
    boresight_azimuth_rad: float = 0.0
    boresight_elevation_rad: float = 0.0
    t_first_s: float = 0.0

    TABLE1_DIVERGENCE_RAD = 0.05 / 100.0

    def __post_init__(self) -> None:
        def num(name: str) -> float:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise SensorConfigError(f"{name}: must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
            return float(v)

        rate = num("rate_hz")
        if not RATE_MIN_HZ <= rate <= RATE_MAX_HZ:
            raise SensorConfigError(
                f"rate_hz: must be within {RATE_MIN_HZ:g}-{RATE_MAX_HZ:g} Hz (Table 1), "
                f"got {rate:g}"
            )
        if num("max_range_m") <= 0.0:
            raise SensorConfigError(f"max_range_m: must be > 0, got {self.max_range_m:g}")
        for name in ("noise_sigma_m", "noise_clip_m", "divergence_rad"):
            if num(name) < 0.0:
                raise SensorConfigError(f"{name}: must be >= 0, got {getattr(self, name):g}")
        if not 0.0 <= num("dropout_probability") <= 1.0:
            raise SensorConfigError(
                f"dropout_probability: must be within [0, 1], got {self.dropout_probability:g}"
            )
        if self.divergence_rad >= 0.1:
            raise SensorConfigError(
                f"divergence_rad: a thin cone must be < 0.1 rad, got {self.divergence_rad:g}"
            )
        if isinstance(self.n_rim_rays, bool) or not isinstance(self.n_rim_rays, int):
            raise SensorConfigError(f"n_rim_rays: must be an integer, got {self.n_rim_rays!r}")
        if self.n_rim_rays < 3:
            raise SensorConfigError(f"n_rim_rays: must be >= 3, got {self.n_rim_rays}")
        for name in ("boresight_azimuth_rad", "boresight_elevation_rad", "t_first_s"):
            num(name)
        try:
            off = tuple(float(c) for c in self.mount_offset_body_m)
        except (TypeError, ValueError):
            raise SensorConfigError(
                f"mount_offset_body_m: must be 3 numbers, got {self.mount_offset_body_m!r}"
            ) from None
        if len(off) != 3 or not all(math.isfinite(c) for c in off):
            raise SensorConfigError(
                f"mount_offset_body_m: must be 3 finite numbers, got {self.mount_offset_body_m!r}"
            )
        object.__setattr__(self, "mount_offset_body_m", off)

    @property
    def period_s(self) -> float:
        """Time between samples."""
        return 1.0 / self.rate_hz


class PerceivedSample(NamedTuple):
    """What the aircraft's side may see of a sample: time, beam geometry (ENU) and the
    measured range (``None`` = no return)."""

    t_s: float
    origin_enu_m: Vec3
    direction_enu: Vec3
    range_m: float | None


def return_point_enu_m(
    origin_enu_m: Vec3, direction_enu: Vec3, range_m: float | None
) -> Vec3 | None:
    """The point ``origin + range * direction`` (ENU m) of a return, ``None`` without one."""
    if range_m is None:
        return None
    o, d, r = origin_enu_m, direction_enu, range_m
    return (o[0] + r * d[0], o[1] + r * d[1], o[2] + r * d[2])


@dataclass(frozen=True, slots=True)
class LaserSample:
    """One measurement at sim time ``t_s``: beam origin (ENU m), unit direction (ENU), the
    measured range (``None`` = no return) and, TRUTH SIDE ONLY (metrics, evaluation; never
    avoidance or mapping), the exact range and id of what the beam hit and whether a return
    was lost to a dropout."""

    t_s: float
    origin_enu_m: Vec3
    direction_enu: Vec3
    range_m: float | None
    truth_range_m: float | None
    truth_obstacle_id: int | None
    dropped: bool = False

    @property
    def has_return(self) -> bool:
        """True when the sensor reported a range."""
        return self.range_m is not None

    @property
    def point_enu_m(self) -> Vec3 | None:
        """The measured return point ``origin + range * direction`` (ENU m), or ``None``."""
        return return_point_enu_m(self.origin_enu_m, self.direction_enu, self.range_m)

    @property
    def perceived(self) -> PerceivedSample:
        """The sample without its truth fields: what mapping and avoidance may read."""
        # tuple.__new__: the NamedTuple without its Python-level __new__ (called per sample)
        return _tuple_new(
            PerceivedSample, (self.t_s, self.origin_enu_m, self.direction_enu, self.range_m)
        )


# ------------------------------------------------------------------------------------ geometry


def _enu_rows(roll: float, pitch: float, heading: float) -> tuple[float, ...]:
    """Rows (e, n, u) of the body FRD -> ENU rotation: NED = Rz(psi) Ry(theta) Rx(phi) FRD."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    cp, sp = math.cos(heading), math.sin(heading)
    return (
        ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp,
        ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp,
        st, -sf * ct, -cf * ct,
    )  # fmt: skip


def _apply(m: tuple[float, ...], v: Vec3) -> Vec3:
    x, y, z = v
    return (
        m[0] * x + m[1] * y + m[2] * z,
        m[3] * x + m[4] * y + m[5] * z,
        m[6] * x + m[7] * y + m[8] * z,
    )


def _body_to_enu(roll: float, pitch: float, heading: float, v: Vec3) -> Vec3:
    """Rotate an FRD body vector into ENU (body -> NED by Rz(psi) Ry(theta) Rx(phi))."""
    return _apply(_enu_rows(roll, pitch, heading), v)


def _beam_body(config: LaserConfig) -> Vec3:
    az, el = config.boresight_azimuth_rad, config.boresight_elevation_rad
    ce = math.cos(el)
    return (ce * math.cos(az), ce * math.sin(az), -math.sin(el))


def beam_direction_enu(pose: AircraftState, config: LaserConfig) -> Vec3:
    """Unit beam direction in ENU for the attitude of ``pose`` and the boresight of
    ``config``."""
    return _body_to_enu(pose.roll_rad, pose.pitch_rad, pose.heading_rad, _beam_body(config))


def beam_origin_enu_m(pose: AircraftState, config: LaserConfig) -> Vec3:
    """Beam origin in ENU metres: the pose's position plus the rotated mount offset."""
    ox, oy, oz = _body_to_enu(
        pose.roll_rad, pose.pitch_rad, pose.heading_rad, config.mount_offset_body_m
    )
    return (pose.east_m + ox, pose.north_m + oy, pose.up_m + oz)


_ANGLE_FIELDS = ("roll_rad", "heading_rad")
_ANGLE_INDICES = tuple(AircraftState._fields.index(name) for name in _ANGLE_FIELDS)
_TWO_PI = 2.0 * math.pi
_tuple_new = tuple.__new__  # a NamedTuple from a list of its fields without *args
assert AircraftState._fields[0] == "t_s"


def interpolate_pose(a: AircraftState, b: AircraftState, t_s: float) -> AircraftState:
    """The state at ``t_s`` in ``[a.t_s, b.t_s]``, linear in every field between two
    consecutive dynamics steps; roll and heading along the shorter way round (wrapped to
    (-pi, pi]). Exact at the ends. Raises ``ValueError`` outside the interval."""
    ta, tb = a[0], b[0]
    if not (ta - _TIME_TOL_S <= t_s <= tb + _TIME_TOL_S):
        raise ValueError(f"interpolate_pose: t_s = {t_s!r} outside [{ta!r}, {tb!r}]")
    if tb - ta <= 0.0:
        return b
    w = min(max((t_s - ta) / (tb - ta), 0.0), 1.0)
    if w == 0.0:
        return a._replace(t_s=t_s)
    if w == 1.0:
        return b._replace(t_s=t_s)
    vals = [va + w * (vb - va) for va, vb in zip(a, b, strict=True)]
    vals[0] = t_s
    remainder = math.remainder
    for i in _ANGLE_INDICES:
        va = a[i]
        v = remainder(va + w * remainder(b[i] - va, _TWO_PI), _TWO_PI)
        vals[i] = math.pi if v == -math.pi else v
    return _tuple_new(AircraftState, vals)


def _rim_directions(d: Vec3, half_angle: float, n: int) -> list[Vec3]:
    dx, dy, dz = d
    # a unit vector perpendicular to d, then the second one by a cross product
    if abs(dz) < 0.9:
        ex, ey, ez = -dy, dx, 0.0
    else:
        ex, ey, ez = 0.0, -dz, dy
    ne = math.sqrt(ex * ex + ey * ey + ez * ez)
    ex, ey, ez = ex / ne, ey / ne, ez / ne
    fx, fy, fz = dy * ez - dz * ey, dz * ex - dx * ez, dx * ey - dy * ex
    ca, sa = math.cos(half_angle), math.sin(half_angle)
    out = []
    for k in range(n):
        phi = 2.0 * math.pi * k / n
        c, s = math.cos(phi), math.sin(phi)
        out.append(
            (
                ca * dx + sa * (c * ex + s * fx),
                ca * dy + sa * (c * ey + s * fy),
                ca * dz + sa * (c * ez + s * fz),
            )
        )
    return out


# ------------------------------------------------------------------- the model as arrays


class NoiseDraws:
    """The laser's random draws for sensors that take many samples at once: uniforms and
    normals in blocks of 256 (first the block's uniforms, then its normals), exactly as
    :class:`LaserRangeFinder` draws them one at a time, so a sample's numbers do not depend on
    how many are taken per call."""

    __slots__ = ("_pos", "_rng", "_u", "_z")

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._pos = _BLOCK
        self._u = np.empty(0)
        self._z = np.empty(0)

    def take(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The next ``n`` (uniform, normal) pairs, as two arrays."""
        us, zs = [], []
        while n > 0:
            if self._pos >= _BLOCK:
                self._u = self._rng.random(_BLOCK)
                self._z = self._rng.standard_normal(_BLOCK)
                self._pos = 0
            p = self._pos
            m = min(n, _BLOCK - p)
            us.append(self._u[p : p + m])
            zs.append(self._z[p : p + m])
            self._pos += m
            n -= m
        if not us:
            return np.empty(0), np.empty(0)
        return np.concatenate(us), np.concatenate(zs)


def measure_ranges(
    true_range_m: np.ndarray,
    u: np.ndarray,
    z: np.ndarray,
    *,
    max_range_m: float,
    noise_sigma_m: float,
    noise_clip_m: float,
    dropout_probability: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Steps 2-4 of the measurement model (module docstring) for many exact ranges at once
    (``inf`` = no return), with one uniform ``u`` and one normal ``z`` each: ``(measured_m,
    dropped)``, NaN where there is no return or a dropout. The same arithmetic as
    :meth:`LaserRangeFinder.sample` (the tests hold them equal)."""
    r = np.asarray(true_range_m, dtype=float)
    hit = np.isfinite(r)
    dropped = hit & (u < dropout_probability)
    noise = np.minimum(np.maximum(noise_sigma_m * z, -noise_clip_m), noise_clip_m)
    with np.errstate(invalid="ignore"):
        measured = np.minimum(np.maximum(r + noise, 0.0), max_range_m)
    measured[~hit | dropped] = np.nan
    return measured, dropped


# -------------------------------------------------------------------------------------- sensor


class LaserRangeFinder:
    """The RS 400 model: explicit state (next sample index, noise buffers), stepped by the loop.

    Contract with the loop: :attr:`next_sample_time_s` says when the next sample is due; the
    loop passes the pose AT that time to :meth:`sample` (which then advances), or lets
    :meth:`samples_between` interpolate between two dynamics steps.
    """

    __slots__ = (
        "_body",
        "_draws",
        "_ids",
        "_k",
        "_last_raw",
        "_last_state",
        "_offset",
        "_packed",
        "_pos",
        "_rate_hz",
        "_rng",
        "_rows",
        "_step",
        "_t_first_s",
        "_u",
        "_world",
        "_z",
        "config",
        "raycaster",
    )

    def __init__(self, config: LaserConfig, raycaster: Raycaster, rng: np.random.Generator) -> None:
        self.config = config
        self.raycaster = raycaster
        self._rng = rng
        self._k = 0
        self._pos = _BLOCK
        self._u: list[float] = []
        self._z: list[float] = []
        self._draws = np.empty((2, 0))
        self._body = _beam_body(config)
        off = config.mount_offset_body_m
        self._offset = None if off == (0.0, 0.0, 0.0) else off
        # the batched path (samples_in_step): packed config, world arrays, output buffers
        self._packed = laser_batch.pack_config(config, self._body, self._offset)
        self._world = raycaster.packed
        self._rows = np.empty((_ROWS, laser_batch.ROW_SIZE))
        self._ids = np.empty(_ROWS, dtype=np.int64)
        self._step = laser_batch.compiled_step(
            *self._world, self._packed, self._draws, self._rows, self._ids
        )
        self._t_first_s, self._rate_hz = config.t_first_s, config.rate_hz
        self._last_state: AircraftState | None = None
        self._last_raw = b""

    @property
    def next_sample_time_s(self) -> float:
        """Sim time of the next sample, ``t_first_s + k / rate_hz`` (no accumulated drift)."""
        return self.config.t_first_s + self._k / self.config.rate_hz

    def _refill(self) -> None:
        """The next block of draws: its uniforms, then its normals, as arrays (``_draws``, for
        :mod:`sna.sensing.laser_batch`) and as Python floats (``_u``, ``_z``: the same values
        as float() of each element)."""
        u = self._rng.random(_BLOCK)
        z = self._rng.standard_normal(_BLOCK)
        self._draws = np.stack((u, z))
        self._u = u.tolist()
        self._z = z.tolist()
        self._pos = 0

    def _draw(self) -> tuple[float, float]:
        if self._pos >= _BLOCK:
            self._refill()
        p = self._pos
        self._pos += 1
        return self._u[p], self._z[p]

    def sample(self, pose: AircraftState) -> LaserSample:
        """Measure at ``pose.t_s``, which must equal :attr:`next_sample_time_s` (within 1 ns);
        then advance to the next sample time. Raises ``ValueError`` otherwise."""
        cfg = self.config
        due = cfg.t_first_s + self._k / cfg.rate_hz
        if abs(pose.t_s - due) > _TIME_TOL_S:
            raise ValueError(f"laser sample due at t = {due!r} s, got a pose at {pose.t_s!r} s")
        m = _enu_rows(pose.roll_rad, pose.pitch_rad, pose.heading_rad)
        d = _apply(m, self._body)
        ox, oy, oz = pose.east_m, pose.north_m, pose.up_m
        if self._offset is not None:
            dx, dy, dz = _apply(m, self._offset)
            ox, oy, oz = ox + dx, oy + dy, oz + dz
        origin = (ox, oy, oz)
        rng_max = cfg.max_range_m
        cast = self.raycaster.cast_range
        r, oid = cast(ox, oy, oz, d[0], d[1], d[2], due, rng_max)
        if cfg.divergence_rad > 0.0:
            for rd in _rim_directions(d, 0.5 * cfg.divergence_rad, cfg.n_rim_rays):
                rr, rid = cast(ox, oy, oz, rd[0], rd[1], rd[2], due, rng_max)
                if rr < r:
                    r, oid = rr, rid
        u, z = self._draw()
        self._k += 1
        if r == math.inf:
            return LaserSample(due, origin, d, None, None, None, False)
        if u < cfg.dropout_probability:
            return LaserSample(due, origin, d, None, r, int(oid), True)
        clip = cfg.noise_clip_m
        noise = min(max(cfg.noise_sigma_m * z, -clip), clip)
        measured = min(max(r + noise, 0.0), rng_max)
        return LaserSample(due, origin, d, measured, r, int(oid), False)

    def samples_in_step(
        self, before: AircraftState, after: AircraftState
    ) -> tuple[list[LaserSample], list[AircraftState]]:
        """As :meth:`samples_with_poses_between` (the same samples and poses, bit for bit),
        the samples and their poses as two lists, every sample of the step taken in one call of
        :func:`sna.sensing.laser_batch.step_kernel` (the draws and the noise included), through
        its compiled entry for this finder's argument types
        (:func:`~sna.sensing.laser_batch.compiled_step`)."""
        t_first, rate = self._t_first_s, self._rate_hz
        t_end = after.t_s + _TIME_TOL_S
        t = t_first + self._k / rate
        if t > t_end:
            return [], []
        if t < before.t_s - _TIME_TOL_S:
            raise ValueError(
                f"laser sample due at t = {t!r} s was missed (states from {before.t_s!r} s)"
            )
        a = self._last_raw if before is self._last_state else laser_batch.pack_state(*before)
        b = self._last_raw = laser_batch.pack_state(*after)
        self._last_state = after  # the next step's before, packed already
        fa, ia = self._world
        rows, ids = self._rows, self._ids
        samples: list[LaserSample] = []
        poses: list[AircraftState] = []
        while t <= t_end:
            if self._pos >= _BLOCK:
                self._refill()
            n = self._step(
                fa, ia, a, b, self._k, t_end, self._packed, self._draws, self._pos, rows, ids
            )
            self._k += n
            self._pos += n
            _append_samples(samples, poses, rows[:n].tolist(), ids)
            t = t_first + self._k / rate
        return samples, poses

    def samples_between(self, before: AircraftState, after: AircraftState) -> list[LaserSample]:
        """Every sample due in ``(before.t_s, after.t_s]`` (and at ``before.t_s`` if it is
        still due), each at its exact time from poses interpolated between the two states."""
        return [sample for sample, _ in self.samples_with_poses_between(before, after)]

    def samples_with_poses_between(
        self, before: AircraftState, after: AircraftState
    ) -> list[tuple[LaserSample, AircraftState]]:
        """As :meth:`samples_between`, each sample with the interpolated pose it was taken
        from (what a consumer of the sample needs as the aircraft's state at its time)."""
        out = []
        while self.next_sample_time_s <= after.t_s + _TIME_TOL_S:
            t = self.next_sample_time_s
            if t < before.t_s - _TIME_TOL_S:
                raise ValueError(
                    f"laser sample due at t = {t!r} s was missed (states from {before.t_s!r} s)"
                )
            pose = interpolate_pose(before, after, t)
            out.append((self.sample(pose), pose))
        return out


_NO_RETURN, _DROPPED = laser_batch.KIND_NO_RETURN, laser_batch.KIND_DROPPED
assert laser_batch.R_ORIGIN == len(AircraftState._fields)  # the row unpacked in _append_samples
assert laser_batch.ROW_SIZE == laser_batch.R_ORIGIN + 10
_sample_setters = tuple(getattr(LaserSample, f.name).__set__ for f in fields(LaserSample))
_new_object = object.__new__


def _new_sample(
    t_s: float,
    origin: Vec3,
    direction: Vec3,
    range_m: float | None,
    truth_range_m: float | None,
    truth_obstacle_id: int | None,
    dropped: bool,
) -> LaserSample:
    """``LaserSample(...)`` without the frozen dataclass's ``__init__``, which sets each field
    through ``object.__setattr__`` (0.8 -> 0.4 us): the same object, its slots set directly."""
    s = _new_object(LaserSample)
    set_t, set_o, set_d, set_r, set_tr, set_id, set_dropped = _sample_setters
    set_t(s, t_s)
    set_o(s, origin)
    set_d(s, direction)
    set_r(s, range_m)
    set_tr(s, truth_range_m)
    set_id(s, truth_obstacle_id)
    set_dropped(s, dropped)
    return s


def _append_samples(
    samples: list[LaserSample],
    poses: list[AircraftState],
    rows: list[list[float]],
    ids: np.ndarray,
) -> None:
    """The kernel's rows (:func:`sna.sensing.laser_batch.step_kernel`) as samples and poses;
    ``ids`` (its obstacle ids) is read for the samples with a return only."""
    new = _new_sample
    for j, (*pose, ox, oy, oz, dx, dy, dz, due, true_m, measured_m, kind) in enumerate(rows):
        poses.append(_tuple_new(AircraftState, pose))
        if kind == _NO_RETURN:
            samples.append(new(due, (ox, oy, oz), (dx, dy, dz), None, None, None, False))
        elif kind == _DROPPED:
            oid = int(ids[j])
            samples.append(new(due, (ox, oy, oz), (dx, dy, dz), None, true_m, oid, True))
        else:
            oid = int(ids[j])
            samples.append(new(due, (ox, oy, oz), (dx, dy, dz), measured_m, true_m, oid, False))


# ------------------------------------------------------------------- the scenario's [[sensors]]

RS400_POWER_W = 1.5
"""Electrical power of one range finder (W). Table 1 gives the RS 400's supply only as 7-9 V DC,
no current; 1.5 W is 0.2 A at 7.5 V, an ASSUMED figure in the range of pulsed 905 nm range
finders of its class. Override it with the datasheet's value where one is known."""


class LaserSpec(ConfigModel):
    """A laser range finder along a boresight of the body (Table 1: Opti-Logic RS 400): its
    table in the scenario's ``[[sensors]]`` (``kind = "laser"``), and the schema-1 ``[sensor]``
    table without ``kind`` and ``id``. Degrees here, radians in :class:`LaserConfig`."""

    kind: Literal["laser"] = "laser"
    id: str = Field(
        "laser",
        min_length=1,
        max_length=40,
        pattern=r"^[a-z][a-z0-9_]*$",
        description="names the sensor's topics and frame (the first laser's: /laser/...)",
    )
    rate_hz: float = Field(10.0, ge=RATE_MIN_HZ, le=RATE_MAX_HZ, description="measuring frequency")
    max_range_m: float = Field(360.0, gt=0.0, le=360.0, description="measuring range")
    noise_sigma_m: float = Field(0.5, ge=0.0, le=10.0, description="Gaussian range noise")
    noise_clip_m: float = Field(1.0, ge=0.0, le=10.0, description="noise clipped at ±this")
    dropout_probability: float = Field(0.0, ge=0.0, le=1.0, description="a return is lost")
    divergence_deg: float = Field(
        0.0, ge=0.0, le=1.0, description="full cone angle; Table 1's 5 cm at 100 m is 0.02865"
    )
    mount_offset_m: SpecVec3 = Field((0.0, 0.0, 0.0), description="body FRD offset from the CG")
    boresight_azimuth_deg: float = Field(0.0, ge=-90.0, le=90.0, description="right positive")
    boresight_elevation_deg: float = Field(0.0, ge=-90.0, le=90.0, description="up positive")
    faults: Faults = Field((), description="scheduled or random faults (sna.sensing.faults)")
    power_w: float = Field(
        RS400_POWER_W, gt=0.0, le=50.0, description="electrical power, drawn from the battery"
    )

    @property
    def divergence_rad(self) -> float:
        return math.radians(self.divergence_deg)

    def laser_config(self) -> LaserConfig:
        """The model's SI configuration."""
        return LaserConfig(
            rate_hz=self.rate_hz,
            max_range_m=self.max_range_m,
            noise_sigma_m=self.noise_sigma_m,
            noise_clip_m=self.noise_clip_m,
            dropout_probability=self.dropout_probability,
            divergence_rad=self.divergence_rad,
            mount_offset_body_m=self.mount_offset_m,
            boresight_azimuth_rad=math.radians(self.boresight_azimuth_deg),
            boresight_elevation_rad=math.radians(self.boresight_elevation_deg),
        )


def noise_stream_name(sensor_id: str) -> str:
    """The named random stream of a laser: ``"laser"`` for the first (id ``laser``, as before
    there were several), ``"sensor.<id>"`` for any other."""
    return "laser" if sensor_id == "laser" else f"sensor.{sensor_id}"


class LaserSensor:
    """A :class:`~sna.sensing.base.Sensor` around :class:`LaserRangeFinder`."""

    kind = "laser"
    __slots__ = ("_empty", "finder", "id", "mount")

    def __init__(self, sensor_id: str, finder: LaserRangeFinder) -> None:
        self.id = sensor_id
        self.finder = finder
        self._empty = SampleBatch(sensor_id, (), ())
        c = finder.config
        self.mount = RangeMount(
            c.mount_offset_body_m,
            c.boresight_azimuth_rad,
            c.boresight_elevation_rad,
            c.max_range_m,
        )

    @classmethod
    def from_spec(cls, spec: LaserSpec, context: Any) -> LaserSensor:
        """The laser of ``spec`` over the run's world, with its own noise stream."""
        finder = LaserRangeFinder(
            spec.laser_config(),
            context.raycaster(),
            stream(context.seed, noise_stream_name(spec.id)),
        )
        return cls(spec.id, finder)

    def samples_between(self, before: AircraftState, after: AircraftState) -> SampleBatch:
        """Every sample due in the step, each with its interpolated pose (all of them in one
        kernel call: :meth:`LaserRangeFinder.samples_in_step`)."""
        samples, poses = self.finder.samples_in_step(before, after)
        return _tuple_new(SampleBatch, (self.id, samples, poses)) if samples else self._empty
