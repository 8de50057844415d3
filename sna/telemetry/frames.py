"""Frame conventions for the log: ENU world, FLU body, and the quaternions Foxglove wants.

sna's dynamics report the attitude as Euler angles of the body frame FRD (x forward, y right,
z down) relative to the local NED frame (``roll_rad``, ``pitch_rad``, ``heading_rad``, aviation
order yaw-pitch-roll). Foxglove is z-up, so the log uses the world frame ENU (x east, y north,
z up) and the body frame FLU (x forward, y left, z up). With ENU = T·NED and FLU = F·FRD
(T swaps x, y and negates z; F = diag(1, -1, -1)) the body-to-world rotation is

    R_enu_flu = T · Rz(ψ) Ry(θ) Rx(φ) · F = Rz(π/2 − ψ) · Ry(−θ) · Rx(φ),

so the FLU nose axis points along (cos θ sin ψ, cos θ cos ψ, sin θ) in ENU and a positive roll
(right wing down) lifts the left wing.

The flat-earth conversion from ENU to geodetic coordinates (for the Map panel) uses the WGS-84
radii of curvature at the scenario origin: adequate within a few kilometres of it, which is the
scale of every sna scenario.
"""

from __future__ import annotations

import math

__all__ = [
    "WGS84_A_M",
    "WGS84_E2",
    "enu_to_geodetic",
    "geodetic_to_enu",
    "laser_mount_flu",
    "quat_enu_from_flu",
    "quat_from_yaw",
    "quat_multiply",
    "quat_rotate",
]

WGS84_A_M = 6_378_137.0
"""WGS-84 semi-major axis, m."""
WGS84_E2 = 6.694_379_990_14e-3
"""WGS-84 first eccentricity squared."""


def quat_multiply(
    a: tuple[float, float, float, float], b: tuple[float, float, float, float]
) -> tuple[float, float, float, float]:
    """Hamilton product ``a ⊗ b`` of quaternions given as (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quat_rotate(
    q: tuple[float, float, float, float], v: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Rotate the vector ``v`` by the unit quaternion ``q`` (x, y, z, w): q v q*."""
    x, y, z, _ = quat_multiply(
        quat_multiply(q, (v[0], v[1], v[2], 0.0)), (-q[0], -q[1], -q[2], q[3])
    )
    return (x, y, z)


def quat_from_yaw(yaw_enu_rad: float) -> tuple[float, float, float, float]:
    """Rotation about the ENU up axis by ``yaw_enu_rad`` (counter-clockwise from east)."""
    half = 0.5 * yaw_enu_rad
    return (0.0, 0.0, math.sin(half), math.cos(half))


def quat_enu_from_flu(
    roll_rad: float, pitch_rad: float, heading_rad: float
) -> tuple[float, float, float, float]:
    """Orientation of the FLU body frame in the ENU world frame, as (x, y, z, w).

    Arguments are the NED-relative Euler angles of the FRD body (``AircraftState``): roll
    positive right wing down, pitch positive nose up, heading clockwise from north. The result
    is ``qz(π/2 − ψ) ⊗ qy(−θ) ⊗ qx(φ)``, unit norm, with ``w >= 0``.
    """
    hz = 0.5 * (0.5 * math.pi - heading_rad)
    hy = -0.5 * pitch_rad
    hx = 0.5 * roll_rad
    cz, sz = math.cos(hz), math.sin(hz)
    cy, sy = math.cos(hy), math.sin(hy)
    cx, sx = math.cos(hx), math.sin(hx)
    # qz ⊗ qy ⊗ qx written out (ZYX intrinsic order).
    w = cz * cy * cx + sz * sy * sx
    x = cz * cy * sx - sz * sy * cx
    y = cz * sy * cx + sz * cy * sx
    z = sz * cy * cx - cz * sy * sx
    if w < 0.0:
        return (-x, -y, -z, -w)
    return (x, y, z, w)


def laser_mount_flu(
    mount_offset_frd_m: tuple[float, float, float],
    boresight_azimuth_rad: float = 0.0,
    boresight_elevation_rad: float = 0.0,
) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """The ``base_link → laser`` transform in FLU from the sensor's FRD mount offset and its
    boresight (azimuth > 0 right, elevation > 0 up, as in ``sna.sensing.laser.LaserConfig``):
    translation and the quaternion ``qz(−az) ⊗ qy(−el)`` that turns the laser frame's x axis
    onto the beam."""
    x, y, z = mount_offset_frd_m
    half_az = -0.5 * boresight_azimuth_rad
    half_el = -0.5 * boresight_elevation_rad
    q = quat_multiply(
        (0.0, 0.0, math.sin(half_az), math.cos(half_az)),
        (0.0, math.sin(half_el), 0.0, math.cos(half_el)),
    )
    return (x, -y, -z), q


def _radii_m(lat0_rad: float) -> tuple[float, float]:
    """Meridional and prime-vertical radii of curvature of WGS-84 at ``lat0_rad``."""
    s2 = math.sin(lat0_rad) ** 2
    d = 1.0 - WGS84_E2 * s2
    r_north = WGS84_A_M * (1.0 - WGS84_E2) / d**1.5
    r_east = WGS84_A_M / math.sqrt(d)
    return r_north, r_east


def enu_to_geodetic(
    east_m: float,
    north_m: float,
    up_m: float,
    origin_lat_deg: float,
    origin_lon_deg: float,
    origin_alt_m: float,
) -> tuple[float, float, float]:
    """Flat-earth ENU (about the origin) to (latitude_deg, longitude_deg, altitude_m)."""
    lat0 = math.radians(origin_lat_deg)
    r_north, r_east = _radii_m(lat0)
    lat_deg = origin_lat_deg + math.degrees(north_m / r_north)
    lon_deg = origin_lon_deg + math.degrees(east_m / (r_east * math.cos(lat0)))
    return lat_deg, lon_deg, origin_alt_m + up_m


def geodetic_to_enu(
    lat_deg: float,
    lon_deg: float,
    alt_m: float,
    origin_lat_deg: float,
    origin_lon_deg: float,
    origin_alt_m: float,
) -> tuple[float, float, float]:
    """Inverse of :func:`enu_to_geodetic` (same flat-earth model)."""
    lat0 = math.radians(origin_lat_deg)
    r_north, r_east = _radii_m(lat0)
    north_m = math.radians(lat_deg - origin_lat_deg) * r_north
    east_m = math.radians(lon_deg - origin_lon_deg) * r_east * math.cos(lat0)
    return east_m, north_m, alt_m - origin_alt_m
