"""The laser's samples of one dynamics step in one numba call (issue 16).

:meth:`sna.sensing.laser.LaserRangeFinder.sample` measures one sample from a pose the caller
interpolated; at 200 Hz against a 120 Hz dynamics step that is one or two samples a step, each
costing about ten Python-level calls (the pose's 24 fields, the rotation, the cast, the draws,
the noise). :func:`step_kernel` does all of that for every sample due in a step at once: it
interpolates the pose at each sample time between the step's two states, rotates the beam,
casts it (and its rim rays) with the ray caster's own kernel, and applies the draws and the
noise, writing one row of floats and one of ints per sample. The Python side
(:meth:`sna.sensing.laser.LaserSensor.samples_between`) only turns the rows into the
:class:`~sna.sensing.laser.LaserSample` objects and poses the loop hands on.

Bit-identity with the per-sample path. Every number is computed with the same operations in
the same order as :func:`~sna.sensing.laser.interpolate_pose` and
:meth:`~sna.sensing.laser.LaserRangeFinder.sample`: ``+ - * /`` and ``sqrt`` are exact in
IEEE arithmetic whatever runs them (the kernels are compiled without fast-math, so nothing is
fused or reordered); ``cos`` and ``sin`` are the same libm calls CPython's ``math`` makes;
``min``/``max`` keep Python's choice on ties (:func:`_py_max`); ``math.remainder`` (which numba
lacks) is :func:`ieee_remainder`, exact from ``fmod``. ``tests/sensing/test_laser_batch.py``
holds the two paths equal, field by field, on random flights, sensors and seeds.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numba import typeof

from sna.kernel_cache import njit
from sna.world.raycast import _cast_kernel

if TYPE_CHECKING:
    from sna.sensing.laser import LaserConfig

__all__ = [
    "CFG_SIZE",
    "KIND_DROPPED",
    "KIND_MEASURED",
    "KIND_NO_RETURN",
    "ROW_SIZE",
    "compile_kernels",
    "compiled_step",
    "ieee_remainder",
    "pack_config",
    "pack_state",
    "step_kernel",
]

_INF = math.inf
_PI = math.pi
_TWO_PI = 2.0 * math.pi
_N_FIELDS = 24  # AircraftState's fields (t_s first; roll 7, pitch 8, heading 9)

# one row of floats per sample: the pose's 24 fields (AircraftState's order), then
R_ORIGIN = _N_FIELDS  # 3: beam origin (ENU m)
R_DIRECTION = R_ORIGIN + 3  # 3: unit beam direction (ENU)
R_DUE = R_DIRECTION + 3  # the sample time t_first + k / rate
R_TRUE = R_DUE + 1  # exact range (inf: no return)
R_MEASURED = R_TRUE + 1  # measured range (when KIND_MEASURED)
R_KIND = R_MEASURED + 1  # KIND_* (a small integer, exact as a float)
ROW_SIZE = R_KIND + 1
KIND_NO_RETURN, KIND_DROPPED, KIND_MEASURED = 0, 1, 2
# and one int per sample: the obstacle id (NO_HIT_ID without a return)

# the configuration as one float array (pack_config)
C_T_FIRST = 0
C_RATE = 1
C_BODY = 2  # 3: beam direction in the body frame (FRD)
C_OFFSET = 5  # 3: mount offset (body FRD m)
C_HAS_OFFSET = 8  # 1.0 when the offset is not (0, 0, 0)
C_MAX_RANGE = 9
C_HALF_DIVERGENCE = 10  # half the cone angle
C_N_RIM = 11  # rays on the rim; 0 for a thin line (no divergence)
C_SIGMA = 12
C_CLIP = 13
C_DROPOUT = 14
CFG_SIZE = 15


def pack_config(
    config: LaserConfig,
    body: tuple[float, float, float],
    offset: tuple[float, float, float] | None,
) -> np.ndarray:
    """The laser's configuration as the kernel's
    float array: ``body`` is the beam in the body frame, ``offset`` the mount offset (None at
    the reference point)."""
    cfg = np.zeros(CFG_SIZE)
    cfg[C_T_FIRST] = config.t_first_s
    cfg[C_RATE] = config.rate_hz
    cfg[C_BODY : C_BODY + 3] = body
    if offset is not None:
        cfg[C_OFFSET : C_OFFSET + 3] = offset
        cfg[C_HAS_OFFSET] = 1.0
    cfg[C_MAX_RANGE] = config.max_range_m
    if config.divergence_rad > 0.0:
        cfg[C_HALF_DIVERGENCE] = 0.5 * config.divergence_rad
        cfg[C_N_RIM] = config.n_rim_rays
    cfg[C_SIGMA] = config.noise_sigma_m
    cfg[C_CLIP] = config.noise_clip_m
    cfg[C_DROPOUT] = config.dropout_probability
    cfg.setflags(write=False)
    return cfg


_STATE = struct.Struct(f"{_N_FIELDS}d")
pack_state = _STATE.pack
"""``pack_state(*state)``: an AircraftState's 24 fields as native doubles (bytes), exact."""

_jit = njit(fastmath=False, nogil=True)


@_jit
def ieee_remainder(x: float, y: float) -> float:
    """``math.remainder(x, y)`` for finite ``x`` and ``y > 0``: ``x - n y`` with ``n`` the
    integer nearest ``x / y`` (ties to even), exact. ``fmod`` is exact; the correction by ``y``
    is exact too (Sterbenz: the remainder lies within ``[y / 2, y]``), and the parity of the
    quotient on a tie is read from ``fmod(x, 2 y)``."""
    r = np.fmod(x, y)
    ar = abs(r)
    half = 0.5 * y
    if ar > half or (ar == half and abs(np.fmod(x, 2.0 * y)) >= y):
        r = r - y if r > 0.0 else r + y
    return r


@_jit
def _py_max(a: float, b: float) -> float:
    """Python's ``max(a, b)``: ``b`` only when it is greater (a tie keeps ``a``)."""
    return b if b > a else a


@_jit
def _py_min(a: float, b: float) -> float:
    """Python's ``min(a, b)``: ``b`` only when it is smaller (a tie keeps ``a``)."""
    return b if b < a else a


@_jit
def _pose_row(a, b, t, row):
    """``interpolate_pose(a, b, t)`` into ``row[:24]`` (``t`` within the step; ``a`` and ``b``
    the two states' 24 fields)."""
    ta = a[0]
    tb = b[0]
    if tb - ta <= 0.0:
        row[:_N_FIELDS] = b
        return
    w = _py_min(_py_max((t - ta) / (tb - ta), 0.0), 1.0)
    if w == 0.0 or w == 1.0:
        row[:_N_FIELDS] = a if w == 0.0 else b
        row[0] = t
        return
    for i in range(_N_FIELDS):
        row[i] = a[i] + w * (b[i] - a[i])
    row[0] = t
    for i in (7, 9):  # roll and heading, the shorter way round
        va = a[i]
        v = ieee_remainder(va + w * ieee_remainder(b[i] - va, _TWO_PI), _TWO_PI)
        row[i] = _PI if v == -_PI else v


@_jit
def _beam(row, cfg):
    """The beam of the pose in ``row``: origin and unit direction (ENU), as the laser's
    ``_enu_rows`` and ``_apply`` compute them."""
    roll = row[7]
    pitch = row[8]
    heading = row[9]
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    cp, sp = math.cos(heading), math.sin(heading)
    m0 = ct * sp
    m1 = sf * st * sp + cf * cp
    m2 = cf * st * sp - sf * cp
    m3 = ct * cp
    m4 = sf * st * cp - cf * sp
    m5 = cf * st * cp + sf * sp
    m6 = st
    m7 = -sf * ct
    m8 = -cf * ct
    x, y, z = cfg[C_BODY], cfg[C_BODY + 1], cfg[C_BODY + 2]
    dx = m0 * x + m1 * y + m2 * z
    dy = m3 * x + m4 * y + m5 * z
    dz = m6 * x + m7 * y + m8 * z
    ox, oy, oz = row[1], row[2], row[3]
    if cfg[C_HAS_OFFSET] != 0.0:
        x, y, z = cfg[C_OFFSET], cfg[C_OFFSET + 1], cfg[C_OFFSET + 2]
        ox = ox + (m0 * x + m1 * y + m2 * z)
        oy = oy + (m3 * x + m4 * y + m5 * z)
        oz = oz + (m6 * x + m7 * y + m8 * z)
    return ox, oy, oz, dx, dy, dz


@_jit
def _cast_cone(fa, ia, ox, oy, oz, dx, dy, dz, t, cfg):
    """The nearest return of the centre ray and, with a divergence, of the rim rays (as the
    laser's ``_rim_directions``): ``(range, id)``."""
    rng_max = cfg[C_MAX_RANGE]
    r, oid = _cast_kernel(fa, ia, ox, oy, oz, dx, dy, dz, t, rng_max)
    n = int(cfg[C_N_RIM])
    if n > 0:
        if abs(dz) < 0.9:
            ex, ey, ez = -dy, dx, 0.0
        else:
            ex, ey, ez = 0.0, -dz, dy
        ne = math.sqrt(ex * ex + ey * ey + ez * ez)
        ex, ey, ez = ex / ne, ey / ne, ez / ne
        fx, fy, fz = dy * ez - dz * ey, dz * ex - dx * ez, dx * ey - dy * ex
        half = cfg[C_HALF_DIVERGENCE]
        ca, sa = math.cos(half), math.sin(half)
        for k in range(n):
            phi = 2.0 * math.pi * k / n
            c, s = math.cos(phi), math.sin(phi)
            rx = ca * dx + sa * (c * ex + s * fx)
            ry = ca * dy + sa * (c * ey + s * fy)
            rz = ca * dz + sa * (c * ez + s * fz)
            rr, rid = _cast_kernel(fa, ia, ox, oy, oz, rx, ry, rz, t, rng_max)
            if rr < r:
                r, oid = rr, rid
    return r, oid


@_jit
def step_kernel(fa, ia, a_raw, b_raw, k0, t_end, cfg, draws, pos, out, out_id):
    """Every sample ``k0, k0 + 1, ...`` due by ``t_end`` (times ``t_first + k / rate``), each
    from the pose interpolated between the states ``a_raw`` and ``b_raw`` (each its 24 fields
    as native doubles, :func:`pack_state`: bytes unbox faster than a tuple of floats), with
    the draws ``draws[0, pos + j]`` (uniform) and ``draws[1, pos + j]`` (normal): one row of
    ``out`` (pose, origin, direction, time, exact and measured range, kind) and one obstacle
    id in ``out_id`` per sample. Stops early when the rows or the draws run out; returns the
    number of samples taken."""
    a = np.frombuffer(a_raw, dtype=np.float64)
    b = np.frombuffer(b_raw, dtype=np.float64)
    t_first = cfg[C_T_FIRST]
    rate = cfg[C_RATE]
    n_max = min(out.shape[0], draws.shape[1] - pos)
    j = 0
    while j < n_max:
        due = t_first + (k0 + j) / rate
        if not due <= t_end:
            break
        row = out[j]
        _pose_row(a, b, due, row)
        ox, oy, oz, dx, dy, dz = _beam(row, cfg)
        r, oid = _cast_cone(fa, ia, ox, oy, oz, dx, dy, dz, due, cfg)
        row[R_ORIGIN] = ox
        row[R_ORIGIN + 1] = oy
        row[R_ORIGIN + 2] = oz
        row[R_DIRECTION] = dx
        row[R_DIRECTION + 1] = dy
        row[R_DIRECTION + 2] = dz
        row[R_DUE] = due
        row[R_TRUE] = r
        out_id[j] = oid
        if r == _INF:
            row[R_KIND] = KIND_NO_RETURN
        elif draws[0, pos + j] < cfg[C_DROPOUT]:
            row[R_KIND] = KIND_DROPPED
        else:
            clip = cfg[C_CLIP]
            noise = _py_min(_py_max(cfg[C_SIGMA] * draws[1, pos + j], -clip), clip)
            row[R_MEASURED] = _py_min(_py_max(r + noise, 0.0), cfg[C_MAX_RANGE])
            row[R_KIND] = KIND_MEASURED
        j += 1
    return j


def compiled_step(
    fa: np.ndarray,
    ia: np.ndarray,
    cfg: np.ndarray,
    draws: np.ndarray,
    out: np.ndarray,
    out_id: np.ndarray,
) -> Callable[..., int]:
    """:func:`step_kernel` compiled (or loaded from the disk cache) for the types of these
    arrays, bytes for the states, an int for ``k0`` and ``pos`` and a float for ``t_end``: its
    compiled entry point, which takes the same arguments. Calling it skips numba's dispatch,
    which resolves the types of all eleven arguments on every call (about 1.3 of the call's
    2 us); the caller must keep passing arguments of exactly these types."""
    state = typeof(pack_state(*(0.0,) * _N_FIELDS))
    count, time = typeof(0), typeof(0.0)
    world, buffers = (typeof(fa), typeof(ia)), (typeof(out), typeof(out_id))
    sig = (*world, state, state, count, time, typeof(cfg), typeof(draws), count, *buffers)
    entry: Callable[..., int] = step_kernel.compile(sig)
    return entry


def compile_kernels() -> None:
    """Compile :func:`step_kernel` now (or load it from the on-disk cache) for the types a
    laser passes, instead of at the first sample (see
    :func:`sna.world.raycast.compile_kernels`); and :func:`ieee_remainder` alone."""
    from sna.dynamics.interface import AircraftState
    from sna.sensing.laser import LaserConfig, LaserRangeFinder
    from sna.world.raycast import Raycaster
    from sna.world.shapes import Sphere, World

    rc = Raycaster(World((Sphere(0, (0.0, 10.0, 0.0), 1.0),), None))
    finder = LaserRangeFinder(LaserConfig(rate_hz=100.0), rc, np.random.default_rng(0))
    state = AircraftState(*(0.0,) * _N_FIELDS)
    finder.samples_in_step(state, state._replace(t_s=0.01))
    ieee_remainder(1.0, _TWO_PI)
