"""ENU/FLU quaternions and the flat-earth geodetic conversion."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from sna.dynamics.interface import AircraftState
from sna.sensing.laser import LaserConfig, beam_direction_enu, beam_origin_enu_m
from sna.telemetry.frames import (
    enu_to_geodetic,
    geodetic_to_enu,
    laser_mount_flu,
    quat_enu_from_flu,
    quat_from_yaw,
    quat_multiply,
    quat_rotate,
)

angles = st.floats(-math.pi, math.pi, allow_nan=False)
pitches = st.floats(-1.5, 1.5, allow_nan=False)


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array(((1, 0, 0), (0, c, -s), (0, s, c)))


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array(((c, 0, s), (0, 1, 0), (-s, 0, c)))


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array(((c, -s, 0), (s, c, 0), (0, 0, 1)))


ENU_FROM_NED = np.array(((0, 1, 0), (1, 0, 0), (0, 0, -1)))
FRD_FROM_FLU = np.diag((1, -1, -1))


@given(angles, pitches, angles)
def test_quaternion_matches_the_ned_frd_rotation_matrix(roll, pitch, heading):
    """Oracle: T · Rz(ψ) Ry(θ) Rx(φ) · F, the textbook NED/FRD matrix moved to ENU/FLU."""
    r = ENU_FROM_NED @ _rz(heading) @ _ry(pitch) @ _rx(roll) @ FRD_FROM_FLU
    q = quat_enu_from_flu(roll, pitch, heading)
    assert math.isclose(math.sqrt(sum(c * c for c in q)), 1.0, abs_tol=1e-12)
    assert q[3] >= 0.0
    for axis in np.eye(3):
        np.testing.assert_allclose(quat_rotate(q, tuple(axis)), r @ axis, atol=1e-12)


@given(angles, pitches, angles)
def test_nose_points_along_heading_and_pitch(roll, pitch, heading):
    q = quat_enu_from_flu(roll, pitch, heading)
    nose = quat_rotate(q, (1.0, 0.0, 0.0))
    expected = (
        math.cos(pitch) * math.sin(heading),
        math.cos(pitch) * math.cos(heading),
        math.sin(pitch),
    )
    np.testing.assert_allclose(nose, expected, atol=1e-12)


@given(st.floats(0.05, 1.4), angles)
def test_positive_roll_lowers_the_right_wing(roll, heading):
    q = quat_enu_from_flu(roll, 0.0, heading)
    left_wing = quat_rotate(q, (0.0, 1.0, 0.0))  # FLU y is the left wing
    assert left_wing[2] > 0.0
    assert math.isclose(left_wing[2], math.sin(roll), abs_tol=1e-12)


def test_level_north_is_a_quarter_turn_about_up():
    # FLU x (nose) onto ENU y (north): +90° about up.
    np.testing.assert_allclose(
        quat_enu_from_flu(0.0, 0.0, 0.0), (0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4))
    )
    np.testing.assert_allclose(quat_enu_from_flu(0.0, 0.0, math.pi / 2), (0, 0, 0, 1), atol=1e-15)


@given(angles, angles)
def test_yaw_quaternions_compose(a, b):
    composed = quat_multiply(quat_from_yaw(a), quat_from_yaw(b))
    expected = quat_from_yaw(a + b)
    sign = 1.0 if composed[3] * expected[3] >= 0 else -1.0
    np.testing.assert_allclose([sign * c for c in composed], expected, atol=1e-12)


@given(st.floats(-2000, 2000), st.floats(-2000, 2000), st.floats(-100, 500), st.floats(-70, 70))
def test_geodetic_round_trip(east, north, up, lat0):
    lat, lon, alt = enu_to_geodetic(east, north, up, lat0, 10.0, 80.0)
    back = geodetic_to_enu(lat, lon, alt, lat0, 10.0, 80.0)
    np.testing.assert_allclose(back, (east, north, up), atol=1e-6)


def test_one_degree_of_latitude_is_about_111_km():
    lat, lon, _ = enu_to_geodetic(0.0, 111_250.0, 0.0, 52.0, 10.0, 0.0)
    assert abs(lat - 53.0) < 0.01
    assert lon == 10.0
    # At 52° N a degree of longitude is about 68.7 km.
    _, lon, _ = enu_to_geodetic(68_700.0, 0.0, 0.0, 52.0, 10.0, 0.0)
    assert abs(lon - 11.0) < 0.01


@given(
    angles,
    pitches,
    angles,
    st.floats(-0.5, 0.5),
    st.floats(-0.5, 0.5),
    st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-2, 2)),
)
def test_laser_frame_matches_the_sensor_model(roll, pitch, heading, az, el, offset_frd):
    """Oracle: the laser model's own beam origin and direction (sna.sensing.laser)."""
    values = dict.fromkeys(AircraftState._fields, 0.0)
    values.update(east_m=10.0, north_m=-20.0, up_m=100.0)
    values.update(roll_rad=roll, pitch_rad=pitch, heading_rad=heading)
    pose = AircraftState(**values)
    config = LaserConfig(
        mount_offset_body_m=offset_frd, boresight_azimuth_rad=az, boresight_elevation_rad=el
    )
    offset_flu, q_mount = laser_mount_flu(offset_frd, az, el)
    q_body = quat_enu_from_flu(roll, pitch, heading)
    beam = quat_rotate(quat_multiply(q_body, q_mount), (1.0, 0.0, 0.0))
    np.testing.assert_allclose(beam, beam_direction_enu(pose, config), atol=1e-12)
    origin = np.add((10.0, -20.0, 100.0), quat_rotate(q_body, offset_flu))
    np.testing.assert_allclose(origin, beam_origin_enu_m(pose, config), atol=1e-9)
