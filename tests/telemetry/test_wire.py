"""sna.telemetry.wire writes what protobuf's SerializeToString writes for the messages of
sna.telemetry.topics, on random inputs with every value the wire format treats specially:
+0.0 (left out) and -0.0 (written), NaN of any payload and sign, infinities, subnormals, values
that round to zero or overflow in single precision, integers and numpy scalars, and times
before the epoch, on whole seconds and at the ends of int64."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from google.protobuf import timestamp_pb2

from sna.dynamics.interface import AircraftState
from sna.telemetry import topics as tp
from sna.telemetry import wire
from sna.telemetry.frames import enu_to_geodetic

CASES = 400

_SPECIAL = (
    0.0,
    -0.0,
    math.nan,
    -math.nan,
    struct.unpack("<d", struct.pack("<Q", 0x7FF0_0000_0000_0001))[0],  # a signalling NaN
    struct.unpack("<d", struct.pack("<Q", 0xFFF4_5678_9ABC_DEF0))[0],  # a NaN with payload
    math.inf,
    -math.inf,
    5e-324,  # the smallest subnormal double
    -5e-324,
    2.0**-150,  # rounds to +0.0 in single precision (a tie, to even)
    -(2.0**-150),  # rounds to -0.0
    1.5 * 2.0**-150,  # rounds to the smallest single subnormal
    1e-40,  # a single-precision subnormal
    3.5e38,  # beyond single precision (protobuf writes infinity)
    1e300,
    0,  # integers and numpy scalars are accepted as doubles too
    1,
    -7,
    np.float64(0.25),
    np.float32(-1.5),
    True,
)


def _value(rng: np.random.Generator, special: float) -> float:
    """A random double: often ordinary, now and then one of the special values."""
    if rng.random() < special:
        return _SPECIAL[int(rng.integers(len(_SPECIAL)))]  # type: ignore[return-value]
    return float(rng.normal() * 10.0 ** rng.integers(-5, 6))


def _ordinary(values: list[float]) -> bool:
    """No value beyond what an encoder must write itself (a float's range, with margin)."""
    return all(math.isnan(v) or abs(v) < 1e30 for v in values)


def _time_ns(rng: np.random.Generator) -> int:
    choice = int(rng.integers(6))
    if choice == 0:
        return tp.SIM_EPOCH_NS + int(rng.integers(0, 1000)) * 1_000_000_000  # whole seconds
    if choice == 1:
        return int(rng.integers(-(10**12), 10**12))  # around the Unix epoch, before it too
    if choice == 2:
        return int(rng.integers(0, 200))
    return tp.SIM_EPOCH_NS + int(rng.integers(0, 10**12))


def _state(rng: np.random.Generator, special: float = 0.15) -> AircraftState:
    return AircraftState(*(_value(rng, special) for _ in AircraftState._fields))


@pytest.mark.parametrize("t_ns", [0, 1, 10**9, -1, -(10**9), -(10**9) - 1, 2**62, -(2**62)])
def test_timestamp_edges(t_ns: int) -> None:
    expected = timestamp_pb2.Timestamp()
    tp._stamp(expected, t_ns)
    assert wire.timestamp(t_ns) == expected.SerializeToString()
    assert wire.timestamp(t_ns) == expected.SerializeToString()  # the remembered one
    assert wire.timestamp(t_ns + 1) != expected.SerializeToString()


def test_timestamp_random_and_beyond_int64() -> None:
    rng = np.random.default_rng(1)
    for _ in range(CASES):
        t_ns = int(rng.integers(-(2**62), 2**62)) * int(rng.choice([1, 10**9, 10**10]))
        expected = timestamp_pb2.Timestamp()
        try:
            tp._stamp(expected, t_ns)
        except ValueError:  # seconds beyond int64: protobuf refuses, the encoder declines
            assert wire.timestamp(t_ns) is None
            continue
        assert wire.timestamp(t_ns) == expected.SerializeToString()


@pytest.mark.parametrize("seed", range(4))
def test_telemetry(seed: int) -> None:
    rng = np.random.default_rng(seed)
    reused = None
    for n in range(CASES):
        state = _state(rng, special=0.3 if n % 2 else 0.02)
        extras = [float(_value(rng, 0.3)) for _ in tp.STATE_EXTRA_FIELDS]
        t_ns = _time_ns(rng)
        got = wire.telemetry(state, extras, t_ns)
        given = dict(zip(tp.STATE_EXTRA_FIELDS, extras, strict=True))
        if rng.random() < 0.2:  # a value left out reads NaN
            name = tp.STATE_EXTRA_FIELDS[int(rng.integers(len(extras)))]
            del given[name]
            extras[tp.STATE_EXTRA_FIELDS.index(name)] = math.nan
            got = wire.telemetry(state, extras, t_ns)
        reused = tp.telemetry(state, given, t_ns, reused)
        expected = tp.telemetry(state, given, t_ns).SerializeToString()
        assert reused.SerializeToString() == expected
        if _ordinary([*state, *extras]):
            assert got == expected, (state, extras, t_ns)
        else:
            assert got is None or got == expected


@pytest.mark.parametrize("seed", range(3))
def test_frame_transforms(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    for _ in range(20):  # a laser mount: zero offsets, the identity rotation, or random
        offset = tuple(float(v) if rng.random() < 0.7 else 0.0 for v in rng.normal(size=3))
        if rng.random() < 0.3:
            quat = (0.0, 0.0, 0.0, 1.0)
        else:
            q = rng.normal(size=4)
            quat = tuple(float(v) for v in q / np.linalg.norm(q))
        encoder = wire.FrameTransformsEncoder(offset, quat)  # type: ignore[arg-type]
        reused = None
        for n in range(CASES // 20):
            state = _state(rng, special=0.3 if n % 2 else 0.05)
            if rng.random() < 0.3:  # level flight due north: quaternion components of zero
                state = state._replace(roll_rad=0.0, pitch_rad=0.0, heading_rad=0.0)
            t_ns = _time_ns(rng)
            try:
                reused = tp.frame_transforms(state, t_ns, offset, quat, reused)  # type: ignore[arg-type]
            except ValueError:  # an infinite angle: math.cos refuses it, in both
                with pytest.raises(ValueError):
                    encoder.encode(state, t_ns)
                continue
            expected = reused.SerializeToString()
            got = encoder.encode(state, t_ns)
            if _ordinary([state.east_m, state.north_m, state.up_m]):
                assert got == expected, (state, t_ns)
            else:
                assert got is None or got == expected


@pytest.mark.parametrize("seed", range(3))
def test_laser_range(seed: int) -> None:
    rng = np.random.default_rng(200 + seed)
    for _ in range(CASES):
        t_s, range_m, max_m = (_value(rng, 0.3) for _ in range(3))
        has_return = bool(rng.random() < 0.5)
        t_ns = _time_ns(rng)
        expected = tp.laser_range(t_s, range_m, has_return, t_ns, max_m).SerializeToString()
        assert wire.laser_range(t_s, range_m, has_return, t_ns, max_m) == expected
    default = tp.laser_range(1.0, 5.0, True, 7).SerializeToString()  # no maximum range given
    assert wire.laser_range(1.0, 5.0, True, 7) == default


@pytest.mark.parametrize("seed", range(3))
def test_beam(seed: int) -> None:
    rng = np.random.default_rng(300 + seed)
    encoder = wire.BeamEncoder()
    reused = None
    for _ in range(CASES):
        length = _value(rng, 0.4)
        has_return = bool(rng.random() < 0.5)
        t_ns = _time_ns(rng)
        reused = tp.beam_scene(length, has_return, t_ns, reused)
        expected = tp.beam_scene(length, has_return, t_ns).SerializeToString()
        assert reused.SerializeToString() == expected
        assert encoder.encode(length, has_return, t_ns) == expected


@pytest.mark.parametrize("seed", range(3))
def test_location_fix(seed: int) -> None:
    rng = np.random.default_rng(400 + seed)
    reused = None
    for n in range(CASES):
        state = _state(rng, special=0.3 if n % 2 else 0.02)
        origin = tp.GeoOrigin(*(float(v) for v in rng.uniform(-80.0, 80.0, size=3)))
        if rng.random() < 0.2:
            origin = tp.GeoOrigin(0.0, 0.0, 0.0)
            state = state._replace(east_m=0.0, north_m=0.0)
        t_ns = _time_ns(rng)
        reused = tp.location_fix(state, origin, t_ns, reused)
        expected = reused.SerializeToString()
        lat, lon, _ = enu_to_geodetic(
            state.east_m, state.north_m, state.up_m, origin.lat_deg, origin.lon_deg, origin.alt_m
        )
        assert wire.location_fix(lat, lon, state.alt_msl_m, t_ns) == expected


@pytest.mark.parametrize("seed", range(4))
def test_trail(seed: int) -> None:
    rng = np.random.default_rng(500 + seed)
    encoder = wire.TrailEncoder()
    for _ in range(60):
        n = int(rng.choice([1, 2, 3, 50, 151, 400]))
        points = rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-3, 4, size=(n, 3))
        mask = rng.random(size=(n, 3)) < float(rng.choice([0.0, 0.05, 0.5]))
        special = np.array([0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324])
        points[mask] = rng.choice(special, size=int(mask.sum()))
        t_ns = _time_ns(rng)
        expected = tp.trail_scene(points, t_ns).SerializeToString()
        assert encoder.encode(points, t_ns) == expected
        elements = [encoder.point(*p) for p in points.tolist()]  # one at a time, as logged
        assert None not in elements
        assert encoder.encode_points(b"".join(elements), t_ns) == expected  # type: ignore[arg-type]


def test_scalars_field_numbers_and_runs() -> None:
    """Two-byte tags (fields 16 and up), doubles then floats, against a message built at
    run time with those fields."""
    fields = [(2, False), (15, False), (16, False), (300, False), (1999, True), (2047, True)]
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    pool = descriptor_pool.DescriptorPool()
    proto = descriptor_pb2.FileDescriptorProto(name="t.proto", package="t", syntax="proto3")
    message = proto.message_type.add(name="M")
    for number, is_float in fields:
        kind = descriptor_pb2.FieldDescriptorProto.TYPE_FLOAT if is_float else 1
        message.field.add(name=f"f{number}", number=number, type=kind, label=1)
    pool.Add(proto)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName("t.M"))
    scalars = wire.Scalars(fields)
    rng = np.random.default_rng(7)
    for _ in range(CASES):
        values = [_value(rng, 0.4) for _ in fields]
        expected = cls(**{f"f{n}": v for (n, _), v in zip(fields, values, strict=True)})
        got = scalars.encode(values)
        if _ordinary(values):
            assert got == expected.SerializeToString(), values
        else:
            assert got is None or got == expected.SerializeToString()
    with pytest.raises(ValueError, match="after the doubles"):
        wire.Scalars([(1, True), (2, False)])


def test_varints() -> None:
    """The one-pack varint of nanoseconds equals the general one at every length boundary and
    on random values; the general one equals protobuf's (an int64 field, negatives too)."""
    rng = np.random.default_rng(11)
    edges = [2**k + d for k in range(36) for d in (-1, 0, 1) if 0 <= 2**k + d < 2**35]
    for n in [*range(300), *edges, *(int(v) for v in rng.integers(0, 2**35, size=2000))]:
        assert wire._varint_nanos(n) == wire.varint(n), n
    for n in [0, 1, -1, 2**63 - 1, -(2**63), *(int(v) for v in rng.integers(-(2**63), 2**63, 500))]:
        expected = timestamp_pb2.Timestamp(seconds=n).SerializeToString()
        assert (b"\x08" + wire.varint(n) if n else b"") == expected, n
