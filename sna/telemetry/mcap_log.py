"""The MCAP adapter: writes a run's log for Foxglove and reads logs back (the only module of sna
that imports ``mcap``).

Writing (:class:`RunLogger`): the loop hands over plain SI values at whatever rate it likes; the
logger keeps each topic to its rate (:data:`sna.telemetry.topics.TOPICS`), converts with the
functions of :mod:`sna.telemetry.topics` and writes protobuf messages with Foxglove's schemas.

- Deterministic bytes: fixed writer library string (:data:`LIBRARY`), every time from simulated
  time on a fixed epoch (log time = publish time = the message's timestamp, never the wall
  clock: the ``mcap_protobuf`` writer helper would fill missing times with it, so it is not
  used), channels registered in the order of first use, metadata keys sorted, zstd chunks.
- Crash safety: the log is written to ``<final>.part`` and renamed on :meth:`RunLogger.close`,
  so a finished log is recognisable; every ``flush_period_s`` of simulated time the open chunk
  is closed and handed to the OS, so a process killed with SIGKILL leaves a file readable by
  streaming up to the last simulated second; :func:`recover_log` rebuilds a whole log from it.

Reading (:func:`scan_log`, :func:`read_messages`, :func:`recover_log`) streams the records, so it
works on truncated files and stops cleanly at the first unreadable record.
"""

from __future__ import annotations

import collections
import contextlib
import functools
import importlib.metadata
import logging
import math
import os
import platform
import struct
import zlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Protocol

import numpy as np
from google.protobuf.message import DecodeError, Message
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Footer, Header, Metadata, Schema
from mcap.records import Message as McapMessage
from mcap.stream_reader import StreamReader
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer
from mcap_protobuf.decoder import DecoderFactory
from mcap_protobuf.schema import build_file_descriptor_set
from zstandard import ZstdError

from sna.dynamics.interface import AircraftState
from sna.errors import LogFileError
from sna.outputs import create_exclusive
from sna.telemetry import topics as tp
from sna.telemetry import wire
from sna.telemetry.fast_writer import FastWriter
from sna.telemetry.frames import enu_to_geodetic

__all__ = [
    "LIBRARY",
    "PART_SUFFIX",
    "AttachmentScan",
    "ChannelScan",
    "LogScan",
    "LoggedMessage",
    "RunLogger",
    "read_messages",
    "recover_log",
    "scan_log",
]

logger = logging.getLogger(__name__)

LIBRARY = "sna-telemetry/1"
"""The writer library string recorded in every header (fixed, for byte-identical logs)."""
PART_SUFFIX = ".part"
"""A log being written is ``<final>.part`` until :meth:`RunLogger.close` renames it."""
PROFILE = ""
_MAGIC = b"\x89MCAP0\r\n"
_CHUNK_SIZE = 4 * 1024 * 1024  # chunks are closed by the once-a-second flush, not by size
_TRAIL_SAMPLE_HZ = 2.0
_TRAIL_MAX_POINTS = 150
_PATH_MAX_POINTS = 500
_GRID_MAX_CELLS = 200
_NEVER = 2**63  # the next slot of a topic that is switched off
_HIT_VOXEL_M = 1.0  # /laser/hits keeps one return per 1 m voxel
_HIT_MAX_POINTS = 20_000  # ... and coarsens its voxels past this many
_HISTORY_MAX = 200  # newest events kept in /events/history
_EXTRA_NAMES = frozenset(tp.STATE_EXTRA_FIELDS)
_VERSIONED = ("sna", "numpy", "jsbsim", "mcap", "protobuf", "foxglove-schemas-protobuf")


@functools.cache
def _version(dist: str) -> str:
    """The installed version of ``dist`` (looked up once per process: the modules imported
    do not change while it runs)."""
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "absent"


_DESCRIPTOR_SETS: dict[type[Message], bytes] = {}


def _descriptor_set(message_type: type[Message]) -> bytes:
    """The serialized ``FileDescriptorSet`` of a message type (its schema record's data),
    built once per process."""
    data = _DESCRIPTOR_SETS.get(message_type)
    if data is None:
        data = _DESCRIPTOR_SETS[message_type] = build_file_descriptor_set(
            message_type
        ).SerializeToString()
    return data


class LiveSink(Protocol):
    """A second sink of every message the logger writes (see :mod:`sna.telemetry.live`)."""

    def add_channel(self, key: str, topic: str, schema_name: str, schema_data: bytes) -> None:
        """Advertise a topic (called once per topic, before its first message)."""

    def publish(self, key: str, data: bytes, t_ns: int) -> None:
        """One serialized message of topic ``key`` at simulated time ``t_ns``."""


class _VoxelPoints:
    """Points kept one per voxel (the first seen), in a growing float32 buffer: every laser
    return so far at a bounded size. Past :data:`_HIT_MAX_POINTS` the voxel doubles."""

    def __init__(self, voxel_m: float) -> None:
        self.voxel_m = voxel_m
        self._seen: set[tuple[int, int, int]] = set()
        self._buf = np.empty((256, 3), dtype=np.float32)
        self._n = 0

    def extend(self, points: Sequence[tuple[float, float, float]]) -> None:
        for p in points:
            key = (
                math.floor(p[0] / self.voxel_m),
                math.floor(p[1] / self.voxel_m),
                math.floor(p[2] / self.voxel_m),
            )
            if key in self._seen:
                continue
            self._seen.add(key)
            if self._n == len(self._buf):
                self._buf = np.concatenate((self._buf, np.empty_like(self._buf)))
            self._buf[self._n] = p
            self._n += 1
        if self._n > _HIT_MAX_POINTS:
            kept = self._buf[: self._n].copy()
            self.voxel_m *= 2.0
            self._seen.clear()
            self._n = 0
            self.extend([(float(p[0]), float(p[1]), float(p[2])) for p in kept])

    def points(self) -> np.ndarray:
        return self._buf[: self._n]


def _block_danger(values: np.ndarray, factor: int, normalized: bool) -> np.ndarray | None:
    """The greatest danger of each ``factor`` x ``factor`` block of a map of danger (or of
    the normalized map, danger = 1 - value), the last blocks short where the map ends; None
    if a value is NaN. The Grid quantizes it to the same cells as the block maxima of the
    map with NaN as 0 and zeros as padding (``_write_grid``'s written-out reduction): both
    end clipped to [0, 1], and clipping commutes with the maximum (so a padding zero or an
    infinity changes nothing), and 1 - x falls as x rises (so the maximum of 1 - x is 1 - the
    minimum, exactly, in floating point). Two passes (rows first, then columns), no copy of
    the map when its sides are multiples of ``factor``."""
    n_rows, n_cols = values.shape
    rows, cols = -(-n_rows // factor) * factor, -(-n_cols // factor) * factor
    if (rows, cols) != (n_rows, n_cols):
        padded = np.full((rows, cols), math.inf if normalized else -math.inf)
        padded[:n_rows, :n_cols] = values
        values = padded
    reduce = np.min if normalized else np.max
    strips = reduce(values.reshape(rows // factor, factor, cols), axis=1)
    blocks = reduce(strips.reshape(rows // factor, cols // factor, factor), axis=2)
    if np.isnan(blocks).any():
        return None
    return 1.0 - blocks if normalized else blocks


class RunLogger:
    """Writes one run's MCAP log.

    Usage from the loop (all times ``t_s`` are simulated seconds)::

        log = RunLogger(run_dir / "run.mcap", origin=GeoOrigin(52.3, 10.5, 80.0))
        log.open(seed=seed, scenario_name="demo", scenario_text=text)
        log.log_obstacles(0.0, obstacles)          # once, and again when they change
        log.log_path(0.0, "planned", PathKind.PLANNED, points_enu_m)
        for each step:
            log.log_state(state, cmd_roll_rad=..., cross_track_m=..., alt_error_m=...)
        log.log_event(t_s, EventLevel.INFO, "...")
        log.log_outcome(t_s, "completed", {"min_separation_m": 41.2})
        log.close()                                # renames run.mcap.part → run.mcap

    Every ``log_*`` method may be called as often as convenient: it writes only when the
    topic is due under its rate (``rates`` overrides the defaults of ``TOPICS`` by key;
    a rate of 0 switches a topic off). :meth:`due` tells the loop whether building the
    arguments is worth it.

    ``laser_offset_flu_m`` / ``laser_quat_flu``: the ``base_link → laser`` transform; from a
    ``LaserConfig`` use ``frames.laser_mount_flu(config.mount_offset_body_m,
    config.boresight_azimuth_rad, config.boresight_elevation_rad)``.
    ``laser_max_range_m`` is the beam's drawn length when there is no return.

    ``live``: one more sink (:class:`sna.telemetry.live.LiveStream`, the Foxglove WebSocket
    server) that gets every message written, the same bytes on the same topics and schemas;
    it only reads, so the log is byte-identical with or without it.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        origin: tp.GeoOrigin,
        rates: Mapping[str, float] | None = None,
        epoch_ns: int = tp.SIM_EPOCH_NS,
        flush_period_s: float = 1.0,
        laser_offset_flu_m: tuple[float, float, float] = (0.3, 0.0, 0.0),
        laser_quat_flu: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0),
        laser_max_range_m: float = 360.0,
        live: LiveSink | None = None,
    ) -> None:
        self.path = Path(path)
        self.part_path = self.path.with_name(self.path.name + PART_SUFFIX)
        self.origin = origin
        self.epoch_ns = int(epoch_ns)
        self._topics: dict[str, tp.Topic] = dict(tp.TOPICS)
        unknown = sorted(set(rates or {}) - set(tp.TOPICS))
        if unknown:
            raise ValueError(f"unknown topic keys in rates: {unknown}; known: {list(tp.TOPICS)}")
        self._period_ns: dict[str, int | None] = {}
        for key, topic in tp.TOPICS.items():
            rate = (rates or {}).get(key, topic.rate_hz)
            if rate is not None and (not math.isfinite(rate) or rate < 0):
                raise ValueError(f"rate of {key!r} must be finite and >= 0, got {rate}")
            # None: every call is written; 0: switched off; else the slot length in ns.
            if rate is None:
                self._period_ns[key] = None
            else:
                self._period_ns[key] = 0 if rate == 0 else max(1, round(1e9 / rate))
        if not flush_period_s > 0:
            raise ValueError(f"flush_period_s must be > 0, got {flush_period_s}")
        self._flush_period_ns = round(flush_period_s * 1e9)
        norm = math.sqrt(sum(c * c for c in laser_quat_flu))
        if not 0.999 < norm < 1.001:
            raise ValueError(f"laser_quat_flu must be a unit quaternion, got {laser_quat_flu}")
        ox, oy, oz = (float(v) for v in laser_offset_flu_m)
        self.laser_offset_flu_m = (ox, oy, oz)
        qx, qy, qz, qw = (float(v) / norm for v in laser_quat_flu)
        self.laser_quat_flu = (qx, qy, qz, qw)
        self.laser_max_range_m = float(laser_max_range_m)
        self._tf_wire = wire.FrameTransformsEncoder(self.laser_offset_flu_m, self.laser_quat_flu)
        self._beam_wire, self._trail_wire = wire.BeamEncoder(), wire.TrailEncoder()
        self._stream: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._closed = False
        self._schema_ids: dict[str, int] = {}
        self._channels: dict[str, list[int]] = {}  # per topic key: [channel id, next sequence]
        # Next free slot per rate-limited topic (_NEVER when switched off).
        self._next_ns: dict[str, int] = {
            key: (_NEVER if period == 0 else self.epoch_ns)
            for key, period in self._period_ns.items()
            if period is not None
        }
        self.state_gate_ns = self.epoch_ns  # (read-only) log_state writes nothing before it
        self._laser_gate_ns = self.epoch_ns  # earliest slot of range / beam
        self._next_flush_ns = self.epoch_ns + self._flush_period_ns
        self._trail: list[tuple[float, float, float]] = []
        self._trail_elements: list[bytes] | None = []  # its wire elements (None: protobuf's)
        self._trail_stride = 1
        self._trail_ticks = 0
        self._next_trail_sample_ns = self.epoch_ns
        self._static: dict[str, tp.SceneObstacle] = {}
        self._moving_ids: tuple[str, ...] = ()
        self._paths: dict[str, tuple[tp.PathKind, np.ndarray]] = {}
        self._hits: list[tuple[float, float, float]] = []
        self._extra_hits: dict[str, list[tuple[float, ...]]] = {}
        self._extra_range_m: dict[str, float] = {}
        self._adsb_latest: dict[str, dict[int, tuple[int, Any, Any, float]]] = {}
        self._extra_last: dict[str, collections.deque[Any]] = {}
        self._outcome: dict[str, str] | None = None
        self._all_hits = _VoxelPoints(_HIT_VOXEL_M)  # every return so far, for /laser/hits
        self._last_return: tuple[float, float, float] | None = None
        self.last_state: AircraftState | None = None  # where a detection is marked from
        self._detections: list[tp.DetectionMark] = []
        self._history: list[tp.EventRecord] = []
        self._live = live
        self.message_count = 0

    # --- life cycle ---------------------------------------------------------------------------

    def open(
        self,
        *,
        seed: int,
        scenario_name: str,
        scenario_text: str,
        scenario_file_name: str = "scenario.toml",
        metadata: Mapping[str, str] | None = None,
    ) -> RunLogger:
        """Create ``<path>.part``, write the header, the run's metadata record ``sna.run``
        (scenario text, seed, versions, origin, epoch) and the scenario file as an attachment
        (at simulated time 0), and flush them to disk."""
        if self._writer is not None or self._closed:
            raise RuntimeError("RunLogger.open() called twice")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # exclusive, never through a link planted in the folder (sna.outputs)
        self._stream = os.fdopen(create_exclusive(self.part_path), "wb")  # closed in close()
        self._writer = FastWriter(
            self._stream, chunk_size=_CHUNK_SIZE, compression=CompressionType.ZSTD
        )
        self._writer.start(profile=PROFILE, library=LIBRARY)
        record = {
            "scenario_name": scenario_name,
            "scenario_text": scenario_text,
            "seed": str(int(seed)),
            "epoch_ns": str(self.epoch_ns),
            "origin_lat_deg": repr(self.origin.lat_deg),
            "origin_lon_deg": repr(self.origin.lon_deg),
            "origin_alt_m": repr(self.origin.alt_m),
            "python": platform.python_version(),
            **{f"version.{d}": _version(d) for d in _VERSIONED},
            **dict(metadata or {}),
        }
        self._writer.add_metadata("sna.run", {k: str(record[k]) for k in sorted(record)})
        self._writer.add_attachment(
            create_time=self.epoch_ns,
            log_time=self.epoch_ns,
            name=scenario_file_name,
            media_type="application/toml",
            data=scenario_text.encode("utf-8"),
        )
        self._write("aircraft", tp.aircraft_scene(self.epoch_ns), self.epoch_ns)
        self._writer.flush()
        return self

    def __enter__(self) -> RunLogger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def flush(self) -> None:
        """Close the open chunk and hand everything to the OS (called by the logger itself
        every ``flush_period_s`` of simulated time)."""
        if self._writer is not None and not self._closed:
            self._writer.flush()

    def close(self) -> Path:
        """Write the outcome metadata (if any), the summary and footer, close the file and
        rename it to its final name. Idempotent. Returns the final path."""
        if self._closed:
            return self.path
        self._closed = True
        if self._writer is None:
            return self.path
        if self._outcome is not None:
            self._writer.add_metadata("sna.outcome", self._outcome)
        self._writer.finish()
        assert self._stream is not None
        self._stream.close()
        os.replace(self.part_path, self.path)
        logger.info("wrote %s (%d messages)", self.path, self.message_count)
        return self.path

    def abandon(self) -> None:
        """Close the file without finishing it: ``<path>.part`` stays as far as it was written
        (``sna inspect --recover`` rebuilds it), nothing is renamed. Idempotent."""
        if self._closed:
            return
        self._closed = True
        if self._stream is not None:
            with contextlib.suppress(OSError):
                self._stream.close()

    # --- rate keeping -------------------------------------------------------------------------

    def due(self, key: str, t_s: float) -> bool:
        """Would the topic ``key`` be written at ``t_s``? (No state changes.)"""
        next_ns = self._next_ns.get(key)
        return next_ns is None or tp.time_ns(t_s, self.epoch_ns) >= next_ns

    def next_slot_ns(self, key: str) -> int:
        """The earliest time (ns on the epoch) at which the rate-limited topic ``key`` would be
        written (``2**63`` when it is switched off); it moves only when the topic is written."""
        return self._next_ns[key]

    def _take(self, key: str, t_ns: int) -> bool:
        """Due check that also books the next slot (slots on a fixed grid from the epoch)."""
        next_ns = self._next_ns.get(key)
        if next_ns is None:
            return True
        if t_ns < next_ns:
            return False
        period = self._period_ns[key]
        assert period  # rate-limited and switched on
        self._next_ns[key] = self.epoch_ns + ((t_ns - self.epoch_ns) // period + 1) * period
        return True

    def _write(self, key: str, msg: Message, t_ns: int) -> None:
        self._write_data(key, msg.SerializeToString(), t_ns)

    def _write_data(self, key: str, data: bytes, t_ns: int) -> None:
        """Write the serialized message ``data`` of topic ``key`` at ``t_ns``."""
        writer = self._writer
        if writer is None or self._closed:
            raise RuntimeError("RunLogger is not open")
        if t_ns >= self._next_flush_ns:
            writer.flush()
            k = (t_ns - self.epoch_ns) // self._flush_period_ns + 1
            self._next_flush_ns = self.epoch_ns + k * self._flush_period_ns
        channel = self._channels.get(key)
        if channel is None:
            channel = self._channels[key] = [self._register(writer, key), 0]
        sequence = channel[1]
        channel[1] = sequence + 1
        writer.add_message(channel[0], t_ns, data, t_ns, sequence)
        self.message_count += 1
        if self._live is not None:
            self._live.publish(key, data, t_ns)

    def _register(self, writer: Writer, key: str) -> int:
        """Register the channel of topic ``key`` (and its schema, the first time); its id."""
        topic = self._topics[key]
        type_name = topic.message_type.DESCRIPTOR.full_name
        schema_data = _descriptor_set(topic.message_type)
        schema_id = self._schema_ids.get(type_name)
        if schema_id is None:
            schema_id = writer.register_schema(
                name=type_name, encoding=SchemaEncoding.Protobuf, data=schema_data
            )
            self._schema_ids[type_name] = schema_id
        channel_id = writer.register_channel(
            topic=topic.name, message_encoding=MessageEncoding.Protobuf, schema_id=schema_id
        )
        if self._live is not None:
            self._live.add_channel(key, topic.name, type_name, schema_data)
        return channel_id

    # --- the aircraft ---------------------------------------------------------------------------

    def state_due(self, state: AircraftState) -> bool:
        """Would :meth:`log_state` write anything for ``state``? Remembers it as the aircraft's
        last state either way (where a detection is marked from), so a caller may skip
        building the extras of :meth:`log_state` when this is False."""
        self.last_state = state
        return self.epoch_ns + round(state.t_s * 1e9) >= self.state_gate_ns

    def log_state(self, state: AircraftState, **extras: float) -> None:
        """Transforms, telemetry, location fix and trail from one aircraft state (call every
        step). ``extras``: guidance values named in ``topics.STATE_EXTRA_FIELDS``
        (``cmd_roll_rad``, ``cmd_alt_msl_m``, ``cross_track_m``, ``alt_error_m``, ...)."""
        if not _EXTRA_NAMES.issuperset(extras):
            unknown = set(extras) - _EXTRA_NAMES
            raise ValueError(f"unknown state extras {sorted(unknown)}")
        nan = math.nan
        self.log_state_values(
            state, [float(extras.get(name, nan)) for name in tp.STATE_EXTRA_FIELDS]
        )

    def log_state_values(self, state: AircraftState, extras: Sequence[float]) -> None:
        """:meth:`log_state` with the extras as floats in the order of
        ``topics.STATE_EXTRA_FIELDS`` (NaN for one not given), as the loop hands them over."""
        t_ns = self.epoch_ns + round(state.t_s * 1e9)
        self.last_state = state  # where a detection is marked from
        if t_ns < self.state_gate_ns:
            return  # the common case when called every dynamics step: nothing due
        if self._take("tf", t_ns):
            data = self._tf_wire.encode(state, t_ns)
            if data is None:  # a value the wire encoder leaves to protobuf
                offset, quat = self.laser_offset_flu_m, self.laser_quat_flu
                data = tp.frame_transforms(state, t_ns, offset, quat).SerializeToString()
            self._write_data("tf", data, t_ns)
        if self._take("state", t_ns):
            data = wire.telemetry(state, extras, t_ns)
            if data is None:
                named = dict(zip(tp.STATE_EXTRA_FIELDS, extras, strict=True))
                data = tp.telemetry(state, named, t_ns).SerializeToString()
            self._write_data("state", data, t_ns)
        if self._take("fix", t_ns):
            o = self.origin
            lat_deg, lon_deg, _ = enu_to_geodetic(
                state.east_m, state.north_m, state.up_m, o.lat_deg, o.lon_deg, o.alt_m
            )
            data = wire.location_fix(lat_deg, lon_deg, state.alt_msl_m, t_ns)
            if data is None:
                data = tp.location_fix(state, o, t_ns).SerializeToString()
            self._write_data("fix", data, t_ns)
        if t_ns >= self._next_trail_sample_ns:
            self._sample_trail(state, t_ns)
        if self._take("trail", t_ns):
            here = (state.east_m, state.north_m, state.up_m)
            elements, data = self._trail_elements, None
            last = None if elements is None else self._trail_wire.point(*here)
            if elements is not None and last is not None:
                data = self._trail_wire.encode_points(b"".join(elements) + last, t_ns)
            if data is None:
                points = np.array([*self._trail, here])
                data = tp.trail_scene(points, t_ns).SerializeToString()
            self._write_data("trail", data, t_ns)
        nx = self._next_ns
        self.state_gate_ns = min(
            nx["tf"], nx["state"], nx["fix"], nx["trail"], self._next_trail_sample_ns
        )

    def _sample_trail(self, state: AircraftState, t_ns: int) -> None:
        period = round(1e9 / _TRAIL_SAMPLE_HZ)
        k = (t_ns - self.epoch_ns) // period + 1
        self._next_trail_sample_ns = self.epoch_ns + k * period
        if self._trail_ticks % self._trail_stride == 0:
            point = (state.east_m, state.north_m, state.up_m)
            self._trail.append(point)
            if self._trail_elements is not None:
                element = self._trail_wire.point(*point)
                if element is None:
                    self._trail_elements = None
                else:
                    self._trail_elements.append(element)
            if len(self._trail) >= _TRAIL_MAX_POINTS:
                # Halve the resolution of the whole trail: bounded size for any run length.
                self._trail = self._trail[::2]
                if self._trail_elements is not None:
                    self._trail_elements = self._trail_elements[::2]
                self._trail_stride *= 2
                self._trail_ticks = 0
        self._trail_ticks += 1

    # --- the world --------------------------------------------------------------------------

    def log_obstacles(self, t_s: float, obstacles: Sequence[tp.SceneObstacle]) -> None:
        """The obstacles now. Static ones (``moving=False``) are written to
        ``/scene/obstacles`` whenever they differ from the last write (so once, normally);
        moving ones to ``/scene/obstacles_moving`` at its rate, all of them in each message."""
        t_ns = tp.time_ns(t_s, self.epoch_ns)
        static = {o.obstacle_id: o for o in obstacles if not o.moving}
        if static != self._static and self._take("obstacles", t_ns):
            gone = sorted(set(self._static) - set(static))
            current = [static[i] for i in sorted(static)]
            self._write("obstacles", tp.obstacles_scene(current, t_ns, gone), t_ns)
            self._static = static
        moving = sorted((o for o in obstacles if o.moving), key=lambda o: o.obstacle_id)
        moving_ids = tuple(o.obstacle_id for o in moving)
        if (moving or self._moving_ids) and self._take("moving", t_ns):
            gone = sorted(set(self._moving_ids) - set(moving_ids))
            self._write("moving", tp.obstacles_scene(moving, t_ns, gone), t_ns)
            self._moving_ids = moving_ids

    def log_path(
        self, t_s: float, path_id: str, kind: tp.PathKind, points_enu_m: np.ndarray
    ) -> None:
        """Add or replace the path ``path_id`` (points (N, 3), world frame, N >= 2; decimated
        to at most 500) and write all current paths to ``/scene/paths``."""
        points = np.asarray(points_enu_m, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
            raise ValueError(f"points_enu_m must have shape (N >= 2, 3), got {points.shape}")
        if len(points) > _PATH_MAX_POINTS:
            idx = np.unique(np.linspace(0, len(points) - 1, _PATH_MAX_POINTS).round().astype(int))
            points = points[idx]
        self._paths[path_id] = (kind, points)
        self._write_paths(t_s, ())

    def clear_path(self, t_s: float, path_id: str) -> None:
        """Remove the path ``path_id`` (no-op if absent)."""
        if self._paths.pop(path_id, None) is not None:
            self._write_paths(t_s, (path_id,))

    def _write_paths(self, t_s: float, deleted: Sequence[str]) -> None:
        t_ns = tp.time_ns(t_s, self.epoch_ns)
        if self._take("paths", t_ns):
            self._write("paths", tp.paths_scene(self._paths, t_ns, deleted), t_ns)

    # --- sensing and mapping ----------------------------------------------------------------

    def log_laser(
        self,
        t_s: float,
        range_m: float,
        has_return: bool,
        hit_enu_m: tuple[float, float, float] | np.ndarray | None = None,
    ) -> None:
        """One laser sample (call at the sensor rate): the range for the Plot panel, the beam in
        the 3D panel, and the return point ``hit_enu_m`` (world frame) collected into
        ``/laser/hits`` point clouds."""
        t_ns = self.epoch_ns + round(t_s * 1e9)
        if has_return and hit_enu_m is not None:
            x, y, z = float(hit_enu_m[0]), float(hit_enu_m[1]), float(hit_enu_m[2])
            self._hits.append((x, y, z))
            self._last_return = (x, y, z)
        if t_ns < self._laser_gate_ns and (not self._hits or t_ns < self._next_ns["hits"]):
            return  # nothing due
        self._laser_topics(t_s, t_ns, range_m, has_return)

    def log_laser_samples(self, samples: Sequence[Any]) -> None:
        """:meth:`log_laser` for each sample of a batch in turn (samples with ``t_s``,
        ``range_m``, ``None`` without a return, and ``point_enu_m``): one call per batch."""
        epoch_ns = self.epoch_ns
        hits = self._hits
        if not samples:
            return
        last_ns = epoch_ns + round(samples[-1].t_s * 1e9)
        if last_ns < self._laser_gate_ns and last_ns < self._next_ns["hits"]:
            # nothing due at any sample (they are in time order): only the returns to keep
            for sample in samples:
                if sample.range_m is not None:
                    p = sample.point_enu_m
                    x, y, z = float(p[0]), float(p[1]), float(p[2])
                    hits.append((x, y, z))
                    self._last_return = (x, y, z)
            return
        nan = math.nan
        for sample in samples:
            range_m = sample.range_m
            t_ns = epoch_ns + round(sample.t_s * 1e9)
            if range_m is not None:
                p = sample.point_enu_m
                x, y, z = float(p[0]), float(p[1]), float(p[2])
                hits.append((x, y, z))
                self._last_return = (x, y, z)
            if t_ns < self._laser_gate_ns and (not hits or t_ns < self._next_ns["hits"]):
                continue  # nothing due: the common case
            if range_m is None:
                self._laser_topics(sample.t_s, t_ns, nan, False)
            else:
                self._laser_topics(sample.t_s, t_ns, range_m, True)

    def _laser_topics(self, t_s: float, t_ns: int, range_m: float, has_return: bool) -> None:
        """The laser's topics due at ``t_ns``: range, beam, the returns so far."""
        if self._take("range", t_ns):
            far = self.laser_max_range_m
            data = wire.laser_range(t_s, range_m, has_return, t_ns, far)
            if data is None:
                data = tp.laser_range(t_s, range_m, has_return, t_ns, far).SerializeToString()
            self._write_data("range", data, t_ns)
        if self._take("beam", t_ns):
            length = range_m if has_return else self.laser_max_range_m
            data = self._beam_wire.encode(length, has_return, t_ns)
            if data is None:
                data = tp.beam_scene(length, has_return, t_ns).SerializeToString()
            self._write_data("beam", data, t_ns)
        if self._hits and self._take("hits", t_ns):
            self._all_hits.extend(self._hits)
            self._write("hits", tp.hits_cloud(self._all_hits.points(), t_ns), t_ns)
            self._hits.clear()
        self._laser_gate_ns = min(self._next_ns["range"], self._next_ns["beam"])

    def add_range_sensor(self, sensor_id: str, max_range_m: float) -> None:
        """Topics for one more range sensor (``/<id>/range``, ``/<id>/hits`` and its beam
        ``/scene/<id>_beam`` in the world frame), at the rates of the first laser's topics.
        Call before :meth:`open`."""
        if self._writer is not None:
            raise RuntimeError("add_range_sensor goes before open()")
        topics = tp.range_sensor_topics(sensor_id)
        if set(topics) & set(self._topics):
            raise ValueError(f"sensor {sensor_id!r} has topics already")
        for key, topic in topics.items():
            self._topics[key] = topic
            assert topic.rate_hz is not None
            self._period_ns[key] = max(1, round(1e9 / topic.rate_hz))
            self._next_ns[key] = self.epoch_ns
        self._extra_hits[sensor_id] = []
        self._extra_range_m[sensor_id] = float(max_range_m)

    def add_navigation(self) -> None:
        """The navigation topics (:func:`topics.navigation_topics`), at their rates; allowed
        after :meth:`open` (a channel is registered on its first message)."""
        for key, topic in tp.navigation_topics().items():
            self._topics[key] = topic
            assert topic.rate_hz is not None
            self._period_ns[key] = max(1, round(1e9 / topic.rate_hz))
            self._next_ns[key] = self.epoch_ns

    def log_navigation(self, estimate: AircraftState, errors: Mapping[str, float]) -> None:
        """The estimated state and its errors (``topics.NAVIGATION_ERROR_FIELDS``), each topic
        when due."""
        t_ns = self.epoch_ns + round(estimate.t_s * 1e9)
        if self._take("nav.state", t_ns):
            self._write("nav.state", tp.telemetry(estimate, {}, t_ns), t_ns)
        if self._take("nav.error", t_ns):
            msg = tp.NavigationError(t_s=estimate.t_s, **errors)
            tp._stamp(msg.timestamp, t_ns)
            self._write("nav.error", msg, t_ns)

    def log_range_sensor(self, sensor_id: str, sample: Any) -> None:
        """One sample of a range sensor added with :meth:`add_range_sensor` (a sample with
        ``t_s``, ``range_m`` (None without a return), ``origin_enu_m``, ``direction_enu``)."""
        t_ns = self.epoch_ns + round(sample.t_s * 1e9)
        hit = sample.range_m is not None
        hits = self._extra_hits[sensor_id]
        if hit:
            hits.append(tuple(float(v) for v in sample.point_enu_m))
        key = f"{sensor_id}.range"
        if self._take(key, t_ns):
            msg = tp.laser_range(sample.t_s, sample.range_m if hit else math.nan, hit, t_ns)
            self._write(key, msg, t_ns)
        key = f"{sensor_id}.beam"
        if self._take(key, t_ns):
            length = sample.range_m if hit else self._extra_range_m[sensor_id]
            o, d = sample.origin_enu_m, sample.direction_enu
            end = (o[0] + length * d[0], o[1] + length * d[1], o[2] + length * d[2])
            self._write(key, tp.world_beam_scene(sensor_id, o, end, hit, t_ns), t_ns)
        key = f"{sensor_id}.hits"
        if hits and self._take(key, t_ns):
            self._write(key, tp.hits_cloud(np.array(hits), t_ns), t_ns)
            hits.clear()

    def add_adsb_receiver(self, sensor_id: str) -> None:
        """The topic of an ADS-B receiver (``/scene/<id>_targets``). Call before :meth:`open`."""
        if self._writer is not None:
            raise RuntimeError("add_adsb_receiver goes before open()")
        for key, topic in tp.adsb_topics(sensor_id).items():
            if key in self._topics:
                raise ValueError(f"sensor {sensor_id!r} has topics already")
            self._topics[key] = topic
            assert topic.rate_hz is not None
            self._period_ns[key] = max(1, round(1e9 / topic.rate_hz))
            self._next_ns[key] = self.epoch_ns
        self._adsb_latest[sensor_id] = {}

    def log_adsb_reports(self, sensor_id: str, samples: Sequence[Any]) -> None:
        """A step's reports of a receiver added with :meth:`add_adsb_receiver`: the latest of
        each target, all targets heard so far as entities at the topic's rate."""
        if not samples:
            return
        latest = self._adsb_latest[sensor_id]
        for s in samples:
            latest[s.address] = (s.address, s.point_enu_m, s.velocity_enu_mps, s.t_s)
        t_ns = self.epoch_ns + round(samples[-1].t_s * 1e9)
        key = f"{sensor_id}.targets"
        if self._take(key, t_ns):
            now = samples[-1].t_s
            targets = [latest[a] for a in sorted(latest) if now - latest[a][3] <= 5.0]
            self._write(key, tp.adsb_targets_scene(targets, t_ns), t_ns)

    def log_range_batch(self, sensor_id: str, samples: Sequence[Any], beams: int = 1) -> None:
        """One step's samples of a fan or a scanner added with :meth:`add_range_sensor`: every
        return into the ``/<id>/hits`` point cloud, the nearest return of the step on
        ``/<id>/range``, and the latest ``beams`` samples' beams as lines (a fan's N beams, a
        scanner's current ray) on ``/scene/<id>_beam``, each topic at its rate."""
        if not samples:
            return
        hits = self._extra_hits[sensor_id]
        hits.extend(
            tuple(float(v) for v in s.point_enu_m) for s in samples if s.range_m is not None
        )
        shown = self._extra_last.get(sensor_id)
        if shown is None or shown.maxlen != beams:
            shown = self._extra_last[sensor_id] = collections.deque(maxlen=beams)
        shown.extend(samples)
        last = samples[-1]
        t_ns = self.epoch_ns + round(last.t_s * 1e9)
        key = f"{sensor_id}.range"
        if self._take(key, t_ns):
            ranges = [s.range_m for s in samples if s.range_m is not None]
            near = min(ranges) if ranges else math.nan
            self._write(key, tp.laser_range(last.t_s, near, bool(ranges), t_ns), t_ns)
        key = f"{sensor_id}.beam"
        if self._take(key, t_ns):
            far = self._extra_range_m[sensor_id]
            origins = [s.origin_enu_m for s in shown]
            ends = [
                tuple(o + (far if s.range_m is None else s.range_m) * d
                      for o, d in zip(s.origin_enu_m, s.direction_enu, strict=True))
                for s in shown
            ]  # fmt: skip
            hit = [s.range_m is not None for s in shown]
            self._write(key, tp.world_beams_scene(sensor_id, origins, ends, hit, t_ns), t_ns)
        key = f"{sensor_id}.hits"
        if hits and self._take(key, t_ns):
            self._write(key, tp.hits_cloud(np.array(hits), t_ns), t_ns)
            hits.clear()

    def log_danger_map(
        self,
        t_s: float,
        danger: np.ndarray,
        origin_enu_m: tuple[float, float],
        cell_size_m: float,
        up_m: float = 0.0,
    ) -> None:
        """The danger map (values in [0, 1], ``danger[row, col]``, rows north, columns east,
        cell (0, 0)'s south-west corner at ``origin_enu_m``) as a Grid at its rate. Maps
        larger than 200 cells a side are reduced by block maxima (danger is never hidden)."""
        t_ns = tp.time_ns(t_s, self.epoch_ns)
        if self._take("grid", t_ns):
            values = np.asarray(danger, dtype=float)
            self._write_grid(t_ns, values, False, origin_enu_m, cell_size_m, up_m)

    def log_normalized_map(
        self,
        t_s: float,
        normalized: np.ndarray,
        origin_enu_m: tuple[float, float],
        cell_size_m: float,
        up_m: float = 0.0,
    ) -> None:
        """:meth:`log_danger_map` of ``1 - normalized``: the normalized map of Fig. 9 (1 free,
        0 an obstacle) as the strategies keep it, the same Grid without building the danger
        map at full size (a block's greatest danger is one minus its least value)."""
        t_ns = tp.time_ns(t_s, self.epoch_ns)
        if self._take("grid", t_ns):
            values = np.asarray(normalized, dtype=float)
            self._write_grid(t_ns, values, True, origin_enu_m, cell_size_m, up_m)

    def _write_grid(
        self,
        t_ns: int,
        values: np.ndarray,
        normalized: bool,
        origin_enu_m: tuple[float, float],
        cell_size_m: float,
        up_m: float,
    ) -> None:
        factor = max(1, math.ceil(max(values.shape) / _GRID_MAX_CELLS))
        reduced = _block_danger(values, factor, normalized) if factor > 1 else None
        if reduced is None:  # not reduced, or a NaN in the map: the reduction written out
            reduced = 1.0 - values if normalized else values
            if factor > 1:
                rows, cols = (-(-n // factor) * factor for n in reduced.shape)
                padded = np.zeros((rows, cols))
                padded[: reduced.shape[0], : reduced.shape[1]] = np.nan_to_num(reduced, nan=0.0)
                blocks = padded.reshape(rows // factor, factor, cols // factor, factor)
                reduced = blocks.max(axis=(1, 3))
        grid = tp.danger_grid(reduced, origin_enu_m, cell_size_m * factor, up_m, t_ns)
        self._write("grid", grid, t_ns)

    # --- events -------------------------------------------------------------------------------

    def log_event(self, t_s: float, level: tp.EventLevel, text: str, source: str = "sna") -> None:
        """A line in the Log panel (and in ``sna inspect``'s event list)."""
        t_ns = tp.time_ns(t_s, self.epoch_ns)
        if self._take("events", t_ns):
            self._write("events", tp.log_entry(level, text, source, t_ns), t_ns)
            self._history.append(tp.EventRecord(float(t_s), source, level, text))
            del self._history[:-_HISTORY_MAX]
            self._write("history", tp.event_history(self._history, t_ns), t_ns)

    def log_detection(
        self,
        t_s: float,
        category: str,
        range_m: float,
        bearing_rad: float = 0.0,
        *,
        direction: str = "",
        heading_change_rad: float | None = None,
        obstacle: str = "",
    ) -> None:
        """A detection: Table 2 category (``I``, ``II``, ``III``), range D, bearing of the
        return relative to the nose (clockwise), and the chosen reaction: ``direction``
        (``left``/``right`` from the curvature sign, eq. (3)) and the heading change dθ.
        ``obstacle`` names the truth obstacle when known (for the reader, not the aircraft)."""
        what = f" {obstacle}" if obstacle else ""
        text = (
            f"detection{what}: category {category}, range {range_m:.1f} m, "
            f"bearing {math.degrees(bearing_rad):+.1f} deg"
        )
        if direction:
            text += f", turn {direction}"
        if heading_change_rad is not None:
            text += f" {math.degrees(heading_change_rad):.1f} deg"
        self.log_event(t_s, tp.EventLevel.WARNING, text, "detection")
        self._mark_detection(t_s, category, range_m)

    def _mark_detection(self, t_s: float, category: str, range_m: float) -> None:
        """Add the detection to ``/scene/detections`` (all detections so far), drawn at the
        latest return and from the latest aircraft position the logger has seen."""
        state = self.last_state
        if self._last_return is None or state is None:
            return  # no return or no state seen yet: nothing to draw it at
        n = len(self._detections) + 1
        self._detections.append(
            tp.DetectionMark(
                (state.east_m, state.north_m, state.up_m),
                self._last_return,
                f"D{n} {category} {range_m:.0f} m t={t_s:.1f} s",
            )
        )
        t_ns = tp.time_ns(t_s, self.epoch_ns)
        self._write("detections", tp.detections_scene(self._detections, t_ns), t_ns)

    def log_advisory(self, t_s: float, text: str) -> None:
        """An advisory (traffic / resolution advisory text)."""
        self.log_event(t_s, tp.EventLevel.WARNING, text, "advisory")

    def log_manoeuvre(self, t_s: float, phase: str, text: str = "") -> None:
        """Manoeuvre ``phase``: ``start``, ``end`` or ``rejoin``."""
        if phase not in ("start", "end", "rejoin"):
            raise ValueError(f"phase must be start, end or rejoin, got {phase!r}")
        text = f"manoeuvre {phase}: {text}" if text else f"manoeuvre {phase}"
        self.log_event(t_s, tp.EventLevel.INFO, text, "manoeuvre")

    def log_outcome(
        self,
        t_s: float,
        outcome: str,
        details: Mapping[str, Any] | None = None,
        level: tp.EventLevel | None = None,
    ) -> None:
        """The run's outcome: a Log event now and the metadata record ``sna.outcome`` (outcome,
        t_s and the ``details`` as strings) at close. ``level`` defaults to INFO for
        ``completed``/``success`` and ERROR otherwise."""
        fields = {"outcome": outcome, "t_s": repr(float(t_s))}
        fields.update({k: str(v) for k, v in (details or {}).items()})
        self._outcome = {k: fields[k] for k in sorted(fields)}
        extra = ", ".join(f"{k}={fields[k]}" for k in sorted(fields) if k not in ("outcome", "t_s"))
        if level is None:
            ok = outcome in ("completed", "success")
            level = tp.EventLevel.INFO if ok else tp.EventLevel.ERROR
        text = f"outcome: {outcome}" + (f" ({extra})" if extra else "")
        self.log_event(t_s, level, text, "outcome")


# --- reading --------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ChannelScan:
    """What streaming found on one channel."""

    topic: str
    schema_name: str
    message_encoding: str
    count: int
    first_log_time_ns: int
    last_log_time_ns: int


@dataclass(frozen=True, slots=True)
class AttachmentScan:
    name: str
    media_type: str
    size_bytes: int
    log_time_ns: int


@dataclass(frozen=True, slots=True)
class LoggedMessage:
    """One message read back: topic, schema name, times (ns) and the decoded protobuf (or
    ``None`` when not decoded)."""

    topic: str
    schema_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    decoded: Any = None


@dataclass(frozen=True, slots=True)
class LogScan:
    """Everything streaming a log found, up to where it could read.

    ``complete`` is True when the footer and the closing magic were read; otherwise
    ``stop_reason`` says why reading stopped and ``readable_bytes`` how far it got.
    ``collected`` holds the messages whose schema name was asked for, in file order.
    """

    path: str
    file_bytes: int
    readable_bytes: int
    library: str
    profile: str
    channels: tuple[ChannelScan, ...]
    metadata: tuple[tuple[str, tuple[tuple[str, str], ...]], ...]
    attachments: tuple[AttachmentScan, ...]
    collected: tuple[LoggedMessage, ...]
    complete: bool
    stop_reason: str | None


_READ_ERRORS = (
    McapError,
    struct.error,
    EOFError,
    ValueError,  # UnicodeDecodeError among them
    zlib.error,
    KeyError,
    IndexError,
    ZstdError,
    RuntimeError,  # lz4.frame's decompression errors
    OverflowError,
    DecodeError,  # a protobuf message that does not decode
)
"""What reading a corrupt log can raise (the chunk decompressors included): a LogFileError."""


def _describe(exc: BaseException, offset: int) -> str:
    """One line on why streaming stopped after byte ``offset``."""
    if isinstance(exc, EndOfFile | EOFError | struct.error):
        return f"the file ends inside the record after byte {offset}"
    text = " ".join(str(exc).split())
    return (
        f"unreadable record after byte {offset} ({type(exc).__name__}{': ' + text if text else ''})"
    )


def _check_file(path: Path) -> int:
    if not path.exists():
        raise LogFileError(f"{path}: no such file")
    if not path.is_file():
        raise LogFileError(f"{path}: not a file")
    size = path.stat().st_size
    if size == 0:
        raise LogFileError(f"{path}: empty file (0 bytes), not an MCAP log")
    with open(path, "rb") as f:
        head = f.read(len(_MAGIC))
    if head != _MAGIC:
        raise LogFileError(f"{path}: not an MCAP file (no MCAP magic at the start)")
    return size


class _Counter:
    """Counts how many bytes the stream reader consumed (to report how far a file is readable)."""

    def __init__(self, f: IO[bytes], size: int) -> None:
        self._f = f
        self._size = size
        self.offset = 0

    def read(self, n: int = -1) -> bytes:
        # a corrupt length field asks for up to 2**64 bytes: never more than the file has
        left = max(self._size - self.offset, 0)
        data = self._f.read(left if n < 0 else min(n, left))
        self.offset += len(data)
        return data


def _records(path: Path) -> Iterator[tuple[Any, int]]:
    """Stream the records of ``path`` with the byte offset after each top-level record; stops
    at the first unreadable record, raising the underlying error."""
    with open(path, "rb") as f:
        counter = _Counter(f, os.fstat(f.fileno()).st_size)
        reader = StreamReader(counter, validate_crcs=True)  # type: ignore[arg-type]
        yield from ((record, counter.offset) for record in reader.records)


def scan_log(path: str | os.PathLike[str], *, collect: Sequence[str] = ()) -> LogScan:
    """Stream ``path`` and report what is readable; messages whose schema name is in
    ``collect`` are returned (raw bytes). Raises :class:`LogFileError` for a missing, empty or
    non-MCAP file; a truncated one is reported with ``complete=False``."""
    p = Path(path)
    size = _check_file(p)
    header: Header | None = None
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    counts: dict[int, list[int]] = {}
    metadata: list[tuple[str, tuple[tuple[str, str], ...]]] = []
    attachments: list[AttachmentScan] = []
    collected: list[LoggedMessage] = []
    complete = False
    stop_reason: str | None = None
    readable = len(_MAGIC)
    try:
        # The stream reader yields a chunk's records only after the whole chunk was read and its
        # CRC checked, so every record seen here is sound.
        for record, offset in _records(p):
            readable = offset
            if isinstance(record, Header):
                header = record
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, McapMessage):
                c = counts.setdefault(record.channel_id, [0, record.log_time, record.log_time])
                c[0] += 1
                c[1] = min(c[1], record.log_time)
                c[2] = max(c[2], record.log_time)
                ch = channels.get(record.channel_id)
                schema = schemas.get(ch.schema_id) if ch else None
                if ch is not None and schema is not None and schema.name in collect:
                    collected.append(
                        LoggedMessage(
                            ch.topic, schema.name, record.log_time, record.publish_time, record.data
                        )
                    )
            elif isinstance(record, Metadata):
                metadata.append((record.name, tuple(sorted(record.metadata.items()))))
            elif isinstance(record, Attachment):
                attachments.append(
                    AttachmentScan(
                        record.name, record.media_type, len(record.data), record.log_time
                    )
                )
            elif isinstance(record, Footer):
                complete = True
    except _READ_ERRORS as exc:
        stop_reason = _describe(exc, readable)
    if complete and readable < size:
        readable = size  # the closing magic
    if header is None:
        raise LogFileError(f"{p}: not a readable MCAP log (no header record)")
    out_channels = tuple(
        ChannelScan(
            topic=ch.topic,
            schema_name=schemas[ch.schema_id].name if ch.schema_id in schemas else "",
            message_encoding=ch.message_encoding,
            count=counts.get(cid, [0, 0, 0])[0],
            first_log_time_ns=counts.get(cid, [0, 0, 0])[1],
            last_log_time_ns=counts.get(cid, [0, 0, 0])[2],
        )
        for cid, ch in sorted(channels.items())
    )
    return LogScan(
        path=str(p),
        file_bytes=size,
        readable_bytes=readable,
        library=header.library,
        profile=header.profile,
        channels=out_channels,
        metadata=tuple(metadata),
        attachments=tuple(attachments),
        collected=tuple(collected),
        complete=complete,
        stop_reason=None if complete else (stop_reason or "end of file before the footer"),
    )


def read_messages(
    path: str | os.PathLike[str], topics: Sequence[str] | None = None, *, decode: bool = True
) -> Iterator[LoggedMessage]:
    """The messages of a finished log in log-time order (indexed reading), decoded to protobuf
    objects when ``decode``. Raises :class:`LogFileError` if the file is not a whole log."""
    p = Path(path)
    _check_file(p)
    try:
        with open(p, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            if reader.get_summary() is None:
                raise LogFileError(f"{p}: no summary (truncated?); use `sna inspect --recover`")
            records = (
                reader.iter_decoded_messages(topics=topics)
                if decode
                else ((s, c, m, None) for s, c, m in reader.iter_messages(topics=topics))
            )
            for schema, channel, message, obj in records:
                yield LoggedMessage(
                    channel.topic,
                    schema.name if schema else "",
                    message.log_time,
                    message.publish_time,
                    message.data,
                    obj,
                )
    except _READ_ERRORS as exc:
        raise LogFileError(f"{p}: unreadable MCAP log ({type(exc).__name__}: {exc})") from exc


def read_run_metadata(path: str | os.PathLike[str]) -> dict[str, str]:
    """The ``sna.run`` metadata record of the log ``path`` (scenario, seed, versions, run_id),
    read from the summary's index when there is one (no message is read). Raises
    :class:`LogFileError` when the file is not a readable MCAP log; ``{}`` when it has none."""
    p = Path(path)
    _check_file(p)
    try:
        with open(p, "rb") as f:
            for record in make_reader(f).iter_metadata():
                if record.name == "sna.run":
                    return dict(record.metadata)
    except _READ_ERRORS as exc:
        raise LogFileError(f"{p}: unreadable MCAP log ({type(exc).__name__}: {exc})") from None
    return {}


def recover_log(
    broken: str | os.PathLike[str], fixed: str | os.PathLike[str], *, force: bool = False
) -> LogScan:
    """Rebuild a whole, indexed log at ``fixed`` from everything readable in ``broken`` (a
    truncated log, e.g. the ``.part`` of a killed run): same header, schemas, channels,
    messages (times and sequence numbers kept), metadata and attachments. Returns the scan of
    the rebuilt file. Raises :class:`LogFileError` if ``broken`` has no readable header, and
    when ``fixed`` exists, unless ``force`` (it is then replaced by a rename, never written
    through: a link there is replaced, not followed)."""
    src = Path(broken)
    dst = Path(fixed)
    _check_file(src)
    if src.resolve() == dst.resolve():
        raise LogFileError(f"{dst}: the recovered log must not overwrite the broken one")
    if os.path.lexists(dst) and not force:
        raise LogFileError(f"{dst}: exists; pass --force to replace it, or give another name")
    if dst.is_dir():
        raise LogFileError(f"{dst}: is a folder; give the recovered log a file name")
    tmp = dst.with_name(dst.name + PART_SUFFIX)
    schema_map: dict[int, int] = {}
    channel_map: dict[int, int] = {}
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    try:
        dst.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LogFileError(f"{dst.parent}: cannot create the folder: {exc.strerror}") from None

    def emit(record: Any, w: Writer) -> None:
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, McapMessage):
            ch = channels[record.channel_id]
            if record.channel_id not in channel_map:
                if ch.schema_id and ch.schema_id not in schema_map:
                    s = schemas[ch.schema_id]
                    schema_map[ch.schema_id] = w.register_schema(s.name, s.encoding, s.data)
                channel_map[record.channel_id] = w.register_channel(
                    ch.topic, ch.message_encoding, schema_map.get(ch.schema_id, 0), ch.metadata
                )
            w.add_message(
                channel_map[record.channel_id],
                record.log_time,
                record.data,
                record.publish_time,
                record.sequence,
            )
        elif isinstance(record, Metadata):
            w.add_metadata(record.name, dict(record.metadata))
        elif isinstance(record, Attachment):
            w.add_attachment(
                record.create_time, record.log_time, record.name, record.media_type, record.data
            )

    try:
        _rebuild(src, tmp, emit)
        os.replace(tmp, dst)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise LogFileError(f"{dst}: cannot write: {exc.strerror or exc}") from None
        raise
    return scan_log(dst)


def _rebuild(src: Path, tmp: Path, emit: Any) -> None:
    """Stream ``src`` into a new indexed log at ``tmp`` (created exclusively)."""
    header: Header | None = None
    writer: Writer | None = None
    readable = len(_MAGIC)
    with os.fdopen(create_exclusive(tmp), "wb") as out:
        try:
            for record, offset in _records(src):
                if isinstance(record, Header):
                    header = record
                    writer = Writer(out, chunk_size=1024 * 1024, compression=CompressionType.ZSTD)
                    writer.start(profile=record.profile, library=record.library)
                    readable = offset
                    continue
                if writer is None:
                    break
                if isinstance(record, Footer):
                    break
                emit(record, writer)
                readable = offset
        except _READ_ERRORS as exc:
            logger.info("%s: stopped reading at byte %d (%s)", src, readable, exc)
        if writer is None or header is None:
            raise LogFileError(f"{src}: not a readable MCAP log (no header record)")
        writer.finish()
