"""The log's frequent messages written straight into the protobuf wire format, byte for byte
what ``SerializeToString`` writes for the messages of :mod:`sna.telemetry.topics`.

Building a protobuf message field by field costs about 0.1 µs per field in Python, and the
frequent topics (``/tf``, ``/aircraft/state``, ``/laser/range``, ``/scene/laser_beam``,
``/aircraft/fix``, ``/scene/trail``) have fixed layouts: every field of them is a scalar, a
constant string or a constant sub-message, so their bytes are a few ``struct.pack`` calls on
constant pieces. The rules of the format that matter here (proto3, as the upb runtime writes
it): fields in field-number order; a double or float field is left out when its bits are all
zero (+0.0; -0.0 is written), a float after rounding to single precision; a bool only when
true; a sub-message that was set is written even when empty; varint lengths; two's complement
for negative ``int64``. The constant pieces (strings, colours, the laser mount) are taken from
messages built by the converters of :mod:`sna.telemetry.topics` when an encoder is made, so
those converters stay the one definition of every message.

Every encoder returns ``None`` when it cannot write a value the way protobuf would (a float
beyond single precision's range, which protobuf writes as infinity, a value that is not a
number, a time beyond ``int64`` seconds): the caller then builds the message with the
converter, which writes it or raises as before. ``tests/telemetry/test_wire.py`` holds every
encoder to ``SerializeToString`` on random inputs (zeros of both signs, NaN, infinities,
subnormals, huge and tiny values, integers).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

from sna.dynamics.interface import AircraftState
from sna.telemetry import topics as tp
from sna.telemetry.frames import quat_enu_from_flu

__all__ = [
    "BeamEncoder",
    "FrameTransformsEncoder",
    "Scalars",
    "TrailEncoder",
    "laser_range",
    "location_fix",
    "telemetry",
    "timestamp",
    "varint",
]

_LONG = (1 << 64) - 1


def varint(n: int) -> bytes:
    """``n`` as a protobuf varint (a negative ``int64`` as its 64-bit two's complement)."""
    if n < 0:
        n &= _LONG
    if n < 0x80:
        return _BYTES[n]
    out = bytearray()
    while n >= 0x80:
        out.append((n & 0x7F) | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


_BYTES = tuple(bytes((n,)) for n in range(256))
_LENGTHS = tuple(varint(n) for n in range(1 << 12))
"""The varint of every length below 4096, looked up instead of computed."""


def _field(tag: bytes, body: bytes) -> bytes:
    """A length-delimited field: ``tag``, the varint length of ``body``, ``body``."""
    n = len(body)
    return tag + (_LENGTHS[n] if n < 0x1000 else varint(n)) + body


def _tag(number: int, wire_type: int) -> bytes:
    return varint(number << 3 | wire_type)


_SECONDS_MAX = 1 << 63
_NOT_A_DOUBLE = (OverflowError, struct.error, TypeError)


_U16 = struct.Struct("<H")
_U16_U8 = struct.Struct("<HB")
_U32 = struct.Struct("<I")
_U32_U8 = struct.Struct("<IB")


def _varint_nanos(n: int) -> bytes:
    """:func:`varint` of ``0 <= n < 2**35`` (the nanoseconds of a timestamp) in one pack."""
    if n < 0x80:
        return _BYTES[n]
    low = n & 0x7F | 0x80 | (n << 1 & 0x7F00)  # two 7-bit groups, the first continued
    if n < 0x4000:
        return _U16.pack(low)
    low |= 0x8000 | (n << 2 & 0x7F0000)
    if n < 0x200000:
        return _U16_U8.pack(low & 0xFFFF, low >> 16)
    low |= 0x800000 | (n << 3 & 0x7F000000)
    if n < 0x10000000:
        return _U32.pack(low)
    return _U32_U8.pack(low | 0x80000000, n >> 28)


_last_seconds: tuple[int, bytes] = (0, b"")  # the seconds part of the latest timestamp
_last_stamp: tuple[int, bytes | None] = (0, b"")  # the latest timestamp (several topics share it)


def timestamp(t_ns: int) -> bytes | None:
    """The body of a ``google.protobuf.Timestamp`` of ``t_ns`` ns since the Unix epoch, as
    ``topics._stamp`` sets it (seconds, nanos in [0, 1e9)); ``None`` past ``int64``."""
    global _last_stamp
    last_ns, stamp = _last_stamp  # one tuple, read at once: safe across threads
    if t_ns == last_ns:
        return stamp
    stamp = _timestamp(t_ns)
    _last_stamp = (t_ns, stamp)
    return stamp


def _timestamp(t_ns: int) -> bytes | None:
    """:func:`timestamp` computed (the seconds' varint kept from the last call)."""
    global _last_seconds
    seconds, nanos = divmod(t_ns, 1_000_000_000)
    known_seconds, head = _last_seconds  # one tuple, read at once: safe across threads
    if seconds != known_seconds:
        if not -_SECONDS_MAX <= seconds < _SECONDS_MAX:
            return None
        head = b"\x08" + varint(seconds) if seconds else b""
        _last_seconds = (seconds, head)
    return head + b"\x10" + _varint_nanos(nanos) if nanos else head


class Scalars:
    """Encoder of a run of implicit-presence double and float fields, in the order given
    (which must be the field-number order of the message).

    ``fields``: ``(number, is_float)`` pairs; the floats must be one contiguous run, after
    the doubles. One ``pack`` writes every field; the fields whose bits are all zero (+0.0,
    for a float after rounding to single precision, which ``pack`` does as protobuf does) are
    then cut out of it. They are found by searching the packed bytes: every value lies
    between two tags, and a tag has no zero byte, so eight zero bytes in a row among the
    doubles (four among the floats) are exactly a zero value.
    """

    def __init__(self, fields: Sequence[tuple[int, bool]]) -> None:
        tags = [_tag(number, 5 if is_float else 1) for number, is_float in fields]
        if any(len(t) > 2 for t in tags):
            raise ValueError("field numbers up to 2047 only")
        kinds = [is_float for _, is_float in fields]
        if kinds != sorted(kinds):
            raise ValueError("the float fields must be one contiguous run after the doubles")
        codes = [
            ("B" if len(t) == 1 else "H") + ("f" if f else "d")
            for t, f in zip(tags, kinds, strict=True)
        ]
        self._fmt = struct.Struct("<" + "".join(codes))
        self._template: list[Any] = []
        self._value_at: dict[int, int] = {}  # the offset of each value: the length of its tag
        offset = 0
        for tag, is_float in zip(tags, kinds, strict=True):
            self._template += (int.from_bytes(tag, "little"), None)
            offset += len(tag)
            self._value_at[offset] = len(tag)
            offset += 4 if is_float else 8
        doubles = kinds.count(False)
        self._floats_at = sum(len(t) + 8 for t in tags[:doubles])  # where the floats begin

    def encode(self, values: Sequence[Any]) -> bytes | None:
        """The fields' bytes for ``values`` (one per field), or ``None`` if a float is beyond
        single precision's range (protobuf writes infinity) or a value is not a number."""
        args = self._template.copy()
        args[1::2] = values
        try:
            data = self._fmt.pack(*args)
        except _NOT_A_DOUBLE:
            return None
        floats_at = self._floats_at
        zero = data.find(_ZERO8, 0, floats_at)
        if zero < 0:
            zero = data.find(_ZERO4, floats_at)
            if zero < 0:
                return data  # the common case: nothing left out
        return self._cut(data, zero)

    def _cut(self, data: bytes, zero: int) -> bytes:
        """``data`` without the zero fields, the first of whose values is at ``zero``."""
        floats_at = self._floats_at
        value_at = self._value_at
        pieces = []
        kept = 0
        while zero >= 0:
            tag_length = value_at[zero]
            pieces.append(data[kept : zero - tag_length])
            kept = zero + (8 if zero < floats_at else 4)
            if kept < floats_at:
                zero = data.find(_ZERO8, kept, floats_at)
                if zero >= 0:
                    continue
            zero = data.find(_ZERO4, max(kept, floats_at))
        pieces.append(data[kept:])
        return b"".join(pieces)


_ZERO8 = bytes(8)
_ZERO4 = bytes(4)
_XYZ = Scalars([(1, False), (2, False), (3, False)])
_XYZW = Scalars([(1, False), (2, False), (3, False), (4, False)])
_XYZ_ALL = struct.Struct("<BdBdBd")
_X = struct.Struct("<Bd")
_XYZW_ALL = struct.Struct("<BdBdBdBd")


def _xyz(x: float, y: float, z: float) -> bytes | None:
    """A ``Vector3`` / ``Point3`` body."""
    if x and y and z:  # no +0.0 or -0.0 (NaN is true): every field written
        try:
            return _XYZ_ALL.pack(9, x, 17, y, 25, z)
        except _NOT_A_DOUBLE:
            return None
    return _XYZ.encode((x, y, z))


def _xyzw(q: tuple[float, float, float, float]) -> bytes | None:
    """A ``Quaternion`` body."""
    x, y, z, w = q
    if x and y and z and w:
        try:
            return _XYZW_ALL.pack(9, x, 17, y, 25, z, 33, w)
        except _NOT_A_DOUBLE:
            return None
    return _XYZW.encode(q)


# --- /tf ----------------------------------------------------------------------------------


class FrameTransformsEncoder:
    """``/tf`` (:func:`topics.frame_transforms`) for one laser mount."""

    def __init__(
        self,
        laser_offset_flu_m: tuple[float, float, float],
        laser_quat_flu: tuple[float, float, float, float],
    ) -> None:
        state = AircraftState(*([1.0] * len(AircraftState._fields)))
        msg = tp.frame_transforms(state, 0, laser_offset_flu_m, laser_quat_flu)
        body, laser = msg.transforms
        for transform in (body, laser):
            transform.ClearField("timestamp")
        body.ClearField("translation")
        body.ClearField("rotation")
        self._body_frames = body.SerializeToString()  # parent and child frame ids
        self._laser = laser.SerializeToString()  # frame ids, the mount's translation, rotation

    def encode(self, state: AircraftState, t_ns: int) -> bytes | None:
        stamp = timestamp(t_ns)
        translation = _xyz(state.east_m, state.north_m, state.up_m)
        rotation = _xyzw(quat_enu_from_flu(state.roll_rad, state.pitch_rad, state.heading_rad))
        if stamp is None or translation is None or rotation is None:
            return None
        stamp = _field(b"\x0a", stamp)
        body = stamp + self._body_frames + _field(b"\x22", translation) + _field(b"\x2a", rotation)
        return _field(b"\x0a", body) + _field(b"\x0a", stamp + self._laser)


# --- /aircraft/state ------------------------------------------------------------------------

_TELEMETRY = Scalars(
    [
        (f.number, f.type == f.TYPE_FLOAT)
        for f in tp.AircraftTelemetry.DESCRIPTOR.fields
        if f.name != "timestamp"
    ]
)
_TELEMETRY_ORDER = tuple(
    f.name for f in tp.AircraftTelemetry.DESCRIPTOR.fields if f.name != "timestamp"
)
_EXPECTED_ORDER = (*tp.TELEMETRY_FIELDS, *tp.STATE_EXTRA_FIELDS, *tp.DEGREE_FIELDS)
if _TELEMETRY_ORDER != _EXPECTED_ORDER:  # the message is defined in topics.py in this order
    raise ImportError("sna.AircraftTelemetry's fields are not in the order wire.telemetry writes")
_TELEMETRY_NUMBERS = [f.number for f in tp.AircraftTelemetry.DESCRIPTOR.fields]
if _TELEMETRY_NUMBERS != sorted(_TELEMETRY_NUMBERS) or _TELEMETRY_NUMBERS[0] != 1:
    raise ImportError("sna.AircraftTelemetry's field numbers are not ascending from timestamp")


def telemetry(state: AircraftState, extras: Sequence[float], t_ns: int) -> bytes | None:
    """``/aircraft/state`` (:func:`topics.telemetry`): ``extras`` are the values of
    ``topics.STATE_EXTRA_FIELDS`` in that order (NaN for those not given), as floats."""
    stamp = timestamp(t_ns)
    if stamp is None:
        return None
    values = list(state)
    v_east, v_north = state.v_east_mps, state.v_north_mps
    groundspeed = math.hypot(v_east, v_north)
    course = math.atan2(v_east, v_north)
    flight_path = math.atan2(state.v_up_mps, groundspeed)
    values += (groundspeed, course, flight_path)
    values += extras
    # topics._degrees, from the same values as the fields read back (Python floats)
    degrees = math.degrees
    heading = float(state.heading_rad)
    drift = degrees(course - heading) % 360.0
    cmd_roll, cmd_pitch, cmd_course = extras[0], extras[1], extras[2]
    values += (
        degrees(state.roll_rad),
        degrees(state.pitch_rad),
        degrees(heading) % 360.0,
        degrees(course) % 360.0,
        degrees(state.alpha_rad),
        degrees(state.beta_rad),
        drift - 360.0 if drift > 180.0 else drift,
        degrees(flight_path),
        degrees(cmd_roll),
        degrees(cmd_pitch),
        degrees(cmd_course) % 360.0,
    )
    fields = _TELEMETRY.encode(values)
    if fields is None:
        return None
    return _field(b"\x0a", stamp) + fields


# --- /laser/range ---------------------------------------------------------------------------

_RANGE = Scalars([(2, False), (3, False)])
_RANGE_OR_MAX = Scalars([(5, False)])
_RANGE_HIT = struct.Struct("<BdBdBBBd")  # t_s, range_m, has_return, range_or_max_m
_RANGE_MISS = struct.Struct("<BdBdBd")  # t_s, range_m (NaN), range_or_max_m


def laser_range(
    t_s: float, range_m: float, has_return: bool, t_ns: int, max_range_m: float = math.nan
) -> bytes | None:
    """``/laser/range`` (:func:`topics.laser_range`)."""
    stamp = timestamp(t_ns)
    if stamp is None:
        return None
    if t_s and range_m and max_range_m:  # no zero: every field written, in one pack
        try:
            if has_return:
                fields = _RANGE_HIT.pack(0x11, t_s, 0x19, range_m, 0x20, 1, 0x29, range_m)
            else:
                fields = _RANGE_MISS.pack(0x11, t_s, 0x19, math.nan, 0x29, max_range_m)
        except _NOT_A_DOUBLE:
            return None
        return b"\x0a" + _LENGTHS[len(stamp)] + stamp + fields
    head = _RANGE.encode((t_s, range_m if has_return else math.nan))
    tail = _RANGE_OR_MAX.encode((range_m if has_return else max_range_m,))
    if head is None or tail is None:
        return None
    return _field(b"\x0a", stamp) + head + (b"\x20\x01" + tail if has_return else tail)


# --- /scene/laser_beam ----------------------------------------------------------------------


class BeamEncoder:
    """``/scene/laser_beam`` (:func:`topics.beam_scene`)."""

    def __init__(self) -> None:
        pieces = {}
        for hit in (True, False):
            line = tp.beam_scene(1.0, hit, 0).entities[0].lines[0]
            pieces[hit] = _field(b"\x32", line.color.SerializeToString())
        self._color = pieces
        entity = tp.beam_scene(1.0, True, 0).entities[0]
        line = entity.lines[0]
        del line.points[1]
        line.ClearField("color")
        self._line_head = line.SerializeToString()  # pose, thickness, ..., the first point
        entity.ClearField("timestamp")
        entity.ClearField("lines")
        self._entity_head = entity.SerializeToString()  # frame, id, frame_locked

    def encode(self, beam_length_m: float, has_return: bool, t_ns: int) -> bytes | None:
        stamp = timestamp(t_ns)
        try:  # the beam's end (length, 0, 0): x alone, unless it is zero
            end = _X.pack(9, beam_length_m) if beam_length_m else _XYZ.encode((beam_length_m, 0, 0))
        except _NOT_A_DOUBLE:
            return None
        if stamp is None or end is None:
            return None
        line = self._line_head + _field(b"\x2a", end) + self._color[bool(has_return)]
        entity = _field(b"\x0a", stamp) + self._entity_head + _field(b"\x5a", line)
        return _field(b"\x12", entity)


# --- /aircraft/fix --------------------------------------------------------------------------

_FIX = Scalars([(1, False), (2, False), (3, False)])


def location_fix(lat_deg: float, lon_deg: float, alt_m: float, t_ns: int) -> bytes | None:
    """``/aircraft/fix`` (:func:`topics.location_fix`) from its latitude, longitude and
    altitude."""
    stamp = timestamp(t_ns)
    if lat_deg and lon_deg and alt_m:  # no zero: all three written, in one pack
        try:
            fields: bytes | None = _XYZ_ALL.pack(9, lat_deg, 17, lon_deg, 25, alt_m)
        except _NOT_A_DOUBLE:
            return None
    else:
        fields = _FIX.encode((lat_deg, lon_deg, alt_m))
    if stamp is None or fields is None:
        return None
    return fields + _FIX_COVARIANCE + _field(b"\x32", stamp) + _FIX_FRAME


def _fix_pieces() -> tuple[bytes, bytes]:
    state = AircraftState(*([1.0] * len(AircraftState._fields)))
    msg = tp.location_fix(state, tp.GeoOrigin(1.0, 1.0, 1.0), 0)
    for name in ("timestamp", "latitude", "longitude", "altitude"):
        msg.ClearField(name)
    frame = type(msg)(frame_id=msg.frame_id).SerializeToString()
    msg.ClearField("frame_id")
    return msg.SerializeToString(), frame  # the covariance (and its type), the frame id


_FIX_COVARIANCE, _FIX_FRAME = _fix_pieces()


# --- /scene/trail ---------------------------------------------------------------------------

_POINT = np.dtype(
    [
        ("tag", "u1"),
        ("length", "u1"),
        ("tag_x", "u1"),
        ("x", "<f8"),
        ("tag_y", "u1"),
        ("y", "<f8"),
        ("tag_z", "u1"),
        ("z", "<f8"),
    ]
)  # a repeated Point3 field element with all three coordinates: 29 bytes, no padding


def points_field(tag: bytes, points_m: np.ndarray) -> bytes | None:
    """A repeated ``Point3`` field (one element per row of ``points_m``, shape (N, 3))."""
    if len(tag) != 1:
        raise ValueError("one-byte tags only")
    points = np.asarray(points_m, dtype=float).reshape(-1, 3)
    full = np.empty(len(points), dtype=_POINT)
    full["tag"], full["length"] = tag[0], 27
    full["tag_x"], full["tag_y"], full["tag_z"] = 9, 17, 25
    full["x"], full["y"], full["z"] = points[:, 0], points[:, 1], points[:, 2]
    sparse = ((points == 0.0) & ~np.signbit(points)).any(axis=1)  # a coordinate left out
    rows = full.tobytes()
    if not sparse.any():
        return rows
    out: list[bytes] = []
    kept = 0
    for i in np.flatnonzero(sparse).tolist():  # the rows with a coordinate left out
        body = _XYZ.encode(points[i].tolist())
        if body is None:
            return None
        out += (rows[29 * kept : 29 * i], _field(tag, body))
        kept = i + 1
    out.append(rows[29 * kept :])
    return b"".join(out)


class TrailEncoder:
    """``/scene/trail`` (:func:`topics.trail_scene`)."""

    def __init__(self) -> None:
        entity = tp.trail_scene(np.ones((2, 3)), 0).entities[0]
        line = entity.lines[0]
        color = line.color.SerializeToString()
        del line.points[:]
        line.ClearField("color")
        self._line_head = line.SerializeToString()
        self._color = _field(b"\x32", color)
        entity.ClearField("timestamp")
        entity.ClearField("lines")
        self._entity_head = entity.SerializeToString()

    def encode(self, points_enu_m: np.ndarray, t_ns: int) -> bytes | None:
        """The trail of the points ``points_enu_m``, shape (N, 3)."""
        points = points_field(b"\x2a", points_enu_m)
        return None if points is None else self.encode_points(points, t_ns)

    @staticmethod
    def point(x: float, y: float, z: float) -> bytes | None:
        """One point of the trail as its element of the line's points, for
        :meth:`encode_points` (a trail only grows, so its points are encoded once each)."""
        body = _xyz(x, y, z)
        return None if body is None else _field(b"\x2a", body)

    def encode_points(self, points: bytes, t_ns: int) -> bytes | None:
        """The trail from its points' elements (:meth:`point`, joined in order)."""
        stamp = timestamp(t_ns)
        if stamp is None:
            return None
        line = self._line_head + points + self._color
        entity = _field(b"\x0a", stamp) + self._entity_head + _field(b"\x5a", line)
        return _field(b"\x12", entity)
