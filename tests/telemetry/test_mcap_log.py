"""The run logger: content, both reference readers, rates, determinism, crash safety, size."""

from __future__ import annotations

import math
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.reader import make_reader
from mcap.records import Message as McapMessage
from mcap.stream_reader import StreamReader
from mcap.writer import Writer
from mcap_protobuf.decoder import DecoderFactory
from mcap_protobuf.schema import build_file_descriptor_set

from sna.errors import LogFileError
from sna.telemetry import ObstacleKind, RunLogger, SceneObstacle
from sna.telemetry import topics as tp
from sna.telemetry.frames import geodetic_to_enu, quat_rotate
from sna.telemetry.mcap_log import LIBRARY, read_messages, recover_log, scan_log

EPOCH = tp.SIM_EPOCH_NS


def _indexed(path: Path) -> list[tuple[str, int, int, object]]:
    """(topic, log_time, publish_time, decoded) of every message, with the python reader."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_summary() is not None
        return [
            (channel.topic, message.log_time, message.publish_time, obj)
            for _, channel, message, obj in reader.iter_decoded_messages(log_time_order=False)
        ]


def _counts(path: Path, before_ns: int | None = None) -> Counter[str]:
    return Counter(topic for topic, t, _, _ in _indexed(path) if before_ns is None or t < before_ns)


def _stream_messages(path: Path) -> list[tuple[int, int, bytes]]:
    """(channel id, log time, data) of every message a stream reader gets before it stops."""
    out = []
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, McapMessage):
                    out.append((record.channel_id, record.log_time, record.data))
        except Exception:  # the truncation point
            pass
    return out


def _stream_counts(path: Path) -> Counter[str]:
    scan = scan_log(path)
    return Counter({c.topic: c.count for c in scan.channels if c.count})


# --- content ---------------------------------------------------------------------------------


def test_python_reader_decodes_the_flight_and_it_matches_the_states(flight_20s, flight):
    messages = _indexed(flight_20s)
    assert len(messages) > 1900
    origin = flight.ORIGIN
    seen = Counter()
    for topic, log_time, publish_time, obj in messages:
        assert publish_time == log_time
        assert EPOCH <= log_time <= EPOCH + 20 * 10**9
        t_s = (log_time - EPOCH) / 1e9
        seen[topic] += 1
        stamp = getattr(obj, "timestamp", None)
        if stamp is not None and topic != "/scene/paths":
            assert stamp.seconds * 10**9 + stamp.nanos == log_time, topic
        if topic == "/tf":
            state = flight.steady_turn(t_s)
            body = obj.transforms[0]
            assert math.isclose(body.translation.x, state.east_m, abs_tol=1e-9)
            assert math.isclose(body.translation.y, state.north_m, abs_tol=1e-9)
            q = (body.rotation.x, body.rotation.y, body.rotation.z, body.rotation.w)
            nose = quat_rotate(q, (1.0, 0.0, 0.0))
            course = math.atan2(state.v_east_mps, state.v_north_mps)
            assert math.isclose(math.atan2(nose[0], nose[1]), course, abs_tol=1e-9)
            left = quat_rotate(q, (0.0, 1.0, 0.0))
            assert left[2] > 0.3  # right turn, right wing down
        elif topic == "/aircraft/state":
            assert abs(obj.t_s - t_s) < 1e-9
            state = flight.steady_turn(obj.t_s)
            assert (obj.east_m, obj.north_m, obj.heading_rad) == (
                state.east_m,
                state.north_m,
                state.heading_rad,
            )
            assert obj.airspeed_mps == flight.AIRSPEED_MPS
            assert obj.roll_rad == flight.BANK_RAD == obj.cmd_roll_rad
            assert math.isclose(obj.cross_track_m, 0.5 * math.sin(0.3 * t_s))
        elif topic == "/aircraft/fix":
            state = flight.steady_turn(t_s)
            e, n, _ = geodetic_to_enu(
                obj.latitude, obj.longitude, 0.0, origin.lat_deg, origin.lon_deg, 0.0
            )
            assert math.isclose(e, state.east_m, abs_tol=1e-5)
            assert math.isclose(n, state.north_m, abs_tol=1e-5)
    # Rates: slots on a fixed grid, and the loop calls often enough to fill each one.
    assert seen["/tf"] == seen["/aircraft/state"] == 25 * 20 + 1
    assert seen["/aircraft/fix"] == 5 * 20 + 1
    assert seen["/scene/trail"] == 20 + 1
    assert seen["/scene/laser_beam"] == 10 * 20 + 1
    assert seen["/scene/obstacles"] == 1
    assert seen["/scene/obstacles_moving"] == 5 * 20 + 1
    assert seen["/scene/paths"] == 3  # planned, + adapted, − adapted
    assert seen["/laser/hits"] > 0 and seen["/map/danger"] > 0
    assert seen["/events"] == 7


def test_header_metadata_and_attachment(flight_20s, flight):
    with open(flight_20s, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().library == LIBRARY
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = list(reader.iter_attachments())
    run = metadata["sna.run"]
    assert run["seed"] == "7"
    assert run["scenario_text"] == flight.SCENARIO_TEXT
    assert run["epoch_ns"] == str(EPOCH)
    assert list(run) == sorted(run)
    assert "version.mcap" in run and "version.sna" in run
    assert metadata["sna.outcome"]["outcome"] == "completed"
    (attachment,) = attachments
    assert attachment.data.decode() == flight.SCENARIO_TEXT
    assert attachment.log_time == attachment.create_time == EPOCH
    summary = scan_log(flight_20s)
    assert summary.complete and summary.readable_bytes == summary.file_bytes


def test_node_reference_reader_indexed_and_streaming(flight_20s, node_check):
    python_total = len(_indexed(flight_20s))
    for stream in (False, True):
        result = node_check(flight_20s, stream=stream)
        assert result["returncode"] == 0, result["errors"]
        assert result["ok"] and result["complete"]
        assert result["decode_errors"] == 0 and result["error_count"] == 0
        # Fields newer than the python schemas would only be warned about (none today).
        assert all("absent from the logged schema" in w for w in result["warnings"])
        assert result["messages"] == python_total
        assert result["library"] == LIBRARY
        topics = {c["topic"] for c in result["channels"]}
        assert topics == {t.name for t in tp.TOPICS.values()}
        assert result["start_ns"] == str(EPOCH)
        assert result["metadata"] == ["sna.run", "sna.outcome"]
        assert result["attachments"] == ["scenario.toml"]


def test_node_checker_catches_the_foxglove_pitfalls(tmp_path, node_check):
    """A log with a w = 0 quaternion, an alpha-0 colour and a wall-clock timestamp fails."""
    path = tmp_path / "bad.mcap"
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start(library="bad")
        ids = {}
        for name, cls in (("/tf", FrameTransforms), ("/scene", SceneUpdate), ("/log", Log)):
            schema = writer.register_schema(
                cls.DESCRIPTOR.full_name,
                "protobuf",
                build_file_descriptor_set(cls).SerializeToString(),
            )
            ids[name] = writer.register_channel(name, "protobuf", schema)
        tf = FrameTransforms()
        t = tf.transforms.add(parent_frame_id="world", child_frame_id="base_link")
        t.timestamp.seconds = EPOCH // 10**9
        t.rotation.z = 0.0  # all zero: w = 0
        writer.add_message(ids["/tf"], EPOCH, tf.SerializeToString(), EPOCH)
        scene = SceneUpdate()
        entity = scene.entities.add(id="box", frame_id="world")
        entity.timestamp.seconds = EPOCH // 10**9
        cube = entity.cubes.add(size={"x": 1, "y": 1, "z": 1}, color=Color(r=1.0))  # alpha 0
        cube.pose.orientation.w = 1.0
        assert isinstance(cube, CubePrimitive)
        writer.add_message(ids["/scene"], EPOCH, scene.SerializeToString(), EPOCH)
        entry = Log(level=2, message="wall clock", name="x")
        entry.timestamp.FromNanoseconds(time.time_ns())
        writer.add_message(ids["/log"], EPOCH, entry.SerializeToString(), EPOCH)
        writer.finish()
    result = node_check(path)
    assert result["returncode"] == 1
    text = "\n".join(result["errors"])
    assert "quaternion norm 0" in text
    assert "alpha 0: invisible" in text
    assert "/log#1.timestamp" in text and "!= log time" in text
    assert result["decode_errors"] == 0


# --- rates and on-change topics --------------------------------------------------------------


def test_rates_override_and_switch_off(tmp_path, flight):
    path = tmp_path / "run.mcap"
    flight.write_flight(path, 4.0, rates={"tf": 10.0, "beam": 0.0, "state": 50.0})
    counts = _counts(path)
    assert counts["/tf"] == 10 * 4 + 1
    assert counts["/aircraft/state"] == 40 * 4 + 1  # the loop calls at 40 Hz: every call
    assert "/scene/laser_beam" not in counts
    with pytest.raises(ValueError, match="unknown topic keys"):
        RunLogger(tmp_path / "x.mcap", origin=flight.ORIGIN, rates={"nope": 1.0})
    with pytest.raises(ValueError, match="must be finite"):
        RunLogger(tmp_path / "x.mcap", origin=flight.ORIGIN, rates={"tf": -1.0})


def test_unknown_state_extras_are_rejected(tmp_path, flight):
    log = RunLogger(tmp_path / "run.mcap", origin=flight.ORIGIN)
    log.open(seed=0, scenario_name="x", scenario_text="")
    with pytest.raises(ValueError, match="unknown state extras"):
        log.log_state(flight.steady_turn(0.0), cross_track=1.0)
    log.close()


def test_static_obstacles_only_on_change_and_deletions(tmp_path, flight):
    path = tmp_path / "run.mcap"
    log = RunLogger(path, origin=flight.ORIGIN)
    log.open(seed=0, scenario_name="x", scenario_text="")
    a = SceneObstacle("a", ObstacleKind.CYLINDER, (0.0, 0.0, 5.0), (2.0, 2.0, 10.0))
    b = SceneObstacle("b", ObstacleKind.BOX, (9.0, 0.0, 5.0), (2.0, 2.0, 10.0))
    for i in range(50):
        log.log_obstacles(i * 0.1, [a, b])
    log.log_obstacles(5.0, [a])
    log.close()
    updates = [obj for topic, _, _, obj in _indexed(path) if topic == "/scene/obstacles"]
    assert len(updates) == 2
    assert [e.id for e in updates[0].entities] == ["obstacle/a", "obstacle/b"]
    assert [d.id for d in updates[1].deletions] == ["obstacle/b"]
    assert [e.id for e in updates[1].entities] == ["obstacle/a"]


def test_trail_is_bounded_and_ends_at_the_aircraft(tmp_path, flight):
    path = tmp_path / "run.mcap"
    log = RunLogger(path, origin=flight.ORIGIN, rates={"tf": 0, "state": 0, "fix": 0})
    log.open(seed=0, scenario_name="x", scenario_text="")
    for i in range(2001):  # 1000 s at 2 Hz
        log.log_state(flight.steady_turn(i * 0.5))
    log.close()
    trails = [obj for topic, _, _, obj in _indexed(path) if topic == "/scene/trail"]
    assert len(trails) == 1001
    last = trails[-1].entities[0].lines[0].points
    assert len(last) <= 151
    assert max(len(t.entities[0].lines[0].points) for t in trails) <= 151
    start, end = flight.steady_turn(0.0), flight.steady_turn(1000.0)
    assert (last[0].x, last[0].y) == (start.east_m, start.north_m)
    assert (last[-1].x, last[-1].y) == (end.east_m, end.north_m)


def test_large_danger_map_is_max_pooled(tmp_path, flight):
    path = tmp_path / "run.mcap"
    log = RunLogger(path, origin=flight.ORIGIN)
    log.open(seed=0, scenario_name="x", scenario_text="")
    danger = np.zeros((450, 430))
    danger[301, 17] = 0.9
    log.log_danger_map(0.0, danger, (-100.0, -200.0), 2.0, 50.0)
    log.log_danger_map(0.5, danger, (-100.0, -200.0), 2.0, 50.0)  # not due at 0.5 Hz
    log.close()
    grids = [obj for topic, _, _, obj in _indexed(path) if topic == "/map/danger"]
    assert len(grids) == 1
    grid = grids[0]
    assert grid.column_count == 144 and grid.cell_size.x == 6.0
    cells = np.frombuffer(grid.data, dtype=np.uint8).reshape(-1, grid.column_count)
    assert cells.shape == (150, 144)
    assert cells[301 // 3, 17 // 3] == round(0.9 * 255) and cells.sum() == round(0.9 * 255)


def test_no_wall_clock_is_read_while_logging(tmp_path, flight, monkeypatch):
    def forbidden(*_: object) -> float:
        raise AssertionError("the logger read the wall clock")

    log = RunLogger(tmp_path / "run.mcap", origin=flight.ORIGIN)
    log.open(seed=0, scenario_name="x", scenario_text="")
    monkeypatch.setattr(time, "time", forbidden)
    monkeypatch.setattr(time, "time_ns", forbidden)
    for i in range(240):
        state = flight.steady_turn(i / 120.0)
        log.log_state(state)
        log.log_laser(state.t_s, 100.0, True, (1.0, 2.0, 3.0))
        log.log_event(state.t_s, tp.EventLevel.DEBUG, "tick")
    monkeypatch.undo()
    log.close()
    assert scan_log(tmp_path / "run.mcap").complete


# --- determinism -----------------------------------------------------------------------------


def test_identical_inputs_give_identical_bytes(tmp_path, flight):
    a, b = tmp_path / "a" / "run.mcap", tmp_path / "b" / "run.mcap"
    flight.write_flight(a, 6.0)
    flight.write_flight(b, 6.0)
    assert a.read_bytes() == b.read_bytes()


def test_bytes_identical_across_processes_and_hash_seeds(tmp_path, flight, flight_subprocess):
    paths = []
    for hash_seed in ("1", "12345"):
        out = tmp_path / hash_seed / "run.mcap"
        assert flight_subprocess(out, "--duration", "8", hash_seed=hash_seed) == 0
        paths.append(out)
    local = tmp_path / "local" / "run.mcap"
    flight.write_flight(local, 8.0)
    assert paths[0].read_bytes() == paths[1].read_bytes() == local.read_bytes()
    other = tmp_path / "other" / "run.mcap"
    assert flight_subprocess(other, "--duration", "8", "--seed", "8") == 0
    assert other.read_bytes() != local.read_bytes()
    # Another seed changes the noisy laser ranges only, not the deterministic aircraft.
    ranges = [
        [o.range_m for topic, _, _, o in _indexed(p) if topic == "/laser/range" and o.has_return]
        for p in (local, other)
    ]
    assert len(ranges[0]) == len(ranges[1]) > 0 and ranges[0] != ranges[1]
    states = [
        [o.SerializeToString() for topic, _, _, o in _indexed(p) if topic == "/aircraft/state"]
        for p in (local, other)
    ]
    assert states[0] == states[1]


# --- crash safety ----------------------------------------------------------------------------


def test_written_as_part_until_closed(tmp_path, flight):
    path = tmp_path / "run.mcap"
    log = RunLogger(path, origin=flight.ORIGIN)
    log.open(seed=0, scenario_name="x", scenario_text="")
    for i in range(421):  # 3.5 s
        log.log_state(flight.steady_turn(i / 120.0))
    part = tmp_path / "run.mcap.part"
    assert part.exists() and not path.exists()
    on_disk = scan_log(part)
    assert not on_disk.complete
    assert log.close() == path
    assert path.exists() and not part.exists()
    assert scan_log(path).complete
    # Everything before the last whole simulated second (3 s) was on disk before closing.
    expected = _counts(path, before_ns=EPOCH + 3 * 10**9)
    assert Counter({c.topic: c.count for c in on_disk.channels if c.count}) == expected
    assert max(c.last_log_time_ns for c in on_disk.channels) < EPOCH + 3 * 10**9


def test_sigkill_leaves_a_streamable_part_that_recovers(
    tmp_path, flight_20s, flight_subprocess, node_check
):
    out = tmp_path / "run.mcap"
    assert flight_subprocess(out, "--duration", "20", "--kill-at", "7.5") == -9
    part = tmp_path / "run.mcap.part"
    assert part.exists() and not out.exists()
    with pytest.raises(LogFileError):
        list(read_messages(part))
    # Up to the last simulated second: exactly what the finished run has before 7 s.
    expected = _counts(flight_20s, before_ns=EPOCH + 7 * 10**9)
    assert _stream_counts(part) == expected
    streamed = node_check(part, stream=True)
    assert streamed["ok"] and not streamed["complete"], streamed["errors"]
    assert streamed["messages"] == sum(expected.values())
    fixed = tmp_path / "fixed.mcap"
    recovered = recover_log(part, fixed)
    assert recovered.complete
    assert _counts(fixed) == expected
    indexed = node_check(fixed)
    assert indexed["returncode"] == 0 and indexed["complete"], indexed["errors"]
    assert indexed["messages"] == sum(expected.values())


@pytest.mark.parametrize("fraction", [0.003, 0.37, 0.81])
def test_cut_file_streams_to_the_cut_and_recovers(tmp_path, flight_20s, fraction, node_check):
    data = flight_20s.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * fraction)])
    scan = scan_log(cut)
    assert not scan.complete and scan.readable_bytes <= len(data) * fraction
    full = _counts(flight_20s)
    streamed = _stream_counts(cut)
    assert all(streamed[t] <= full[t] for t in streamed)
    # The streamed messages are a prefix of the file's: the full log's first ones, byte for byte.
    cut_messages = _stream_messages(cut)
    assert cut_messages == _stream_messages(flight_20s)[: len(cut_messages)]
    fixed = tmp_path / "fixed.mcap"
    recover_log(cut, fixed)
    assert _counts(fixed) == streamed
    result = node_check(fixed)
    assert result["returncode"] == 0, result["errors"]
    assert result["messages"] == sum(streamed.values())


# --- size ------------------------------------------------------------------------------------


@pytest.mark.parametrize("noise_map", [False, True], ids=["distance-map", "noise-map"])
def test_a_simulated_minute_at_default_rates_stays_under_2_mb(tmp_path, flight, noise_map):
    """Also with an incompressible 200 x 200 danger map (the largest the logger writes)."""
    path = tmp_path / "run.mcap"
    flight.write_flight(path, 60.0, noise_map=noise_map)
    size_mb = path.stat().st_size / 1e6
    counts = _counts(path)
    assert counts["/map/danger"] > 20 and counts["/laser/hits"] > 10  # all topics busy
    assert size_mb <= 2.0, f"{size_mb:.3f} MB per simulated minute"


def test_read_messages_decodes_a_topic_in_time_order(flight_20s):
    events = list(read_messages(flight_20s, topics=["/events"]))
    assert [m.decoded.name for m in events].count("detection") == 3
    assert [m.log_time_ns for m in events] == sorted(m.log_time_ns for m in events)
    assert all(m.schema_name == "foxglove.Log" and m.topic == "/events" for m in events)
    raw = list(read_messages(flight_20s, topics=["/aircraft/state"], decode=False))
    assert len(raw) == 501 and raw[0].decoded is None and raw[0].data
