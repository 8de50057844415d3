"""The live stream (``sna run --live``): a real WebSocket client speaks the Foxglove protocol to
the run while it flies (the real loop, forest with its danger map), decodes every topic with the
schemas the server advertises, and viewers never change the log's bytes."""

from __future__ import annotations

import asyncio
import base64
import json
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from sna.scenario import load_scenario
from sna.sim import run_scenario
from sna.telemetry.live import LiveStream, parse_address
from sna.telemetry.mcap_log import read_messages, scan_log
from sna.telemetry.topics import SIM_EPOCH_NS

REPO = Path(__file__).resolve().parents[2]
FOREST = REPO / "scenarios" / "forest.toml"
SUBPROTOCOL = "foxglove.sdk.v1"  # the Foxglove WebSocket protocol, as the SDK names it


def _decoder(channel: dict[str, Any]) -> Any:
    """The protobuf class of an advertised channel, built from its FileDescriptorSet alone."""
    assert channel["encoding"] == "protobuf" and channel["schemaEncoding"] == "protobuf"
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


class Viewer(threading.Thread):
    """A Foxglove WebSocket client on its own thread. ``mode``: ``read`` subscribes to every
    advertised channel and decodes every message; ``stall`` subscribes and then never reads;
    ``leave`` subscribes, reads a few messages and disconnects."""

    def __init__(self, url: str, mode: str = "read") -> None:
        super().__init__(daemon=True)
        self.url, self.mode = url, mode
        self.ready = threading.Event()
        self.decoded: dict[str, list[Any]] = {}
        self.log_times: dict[str, list[int]] = {}
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            asyncio.run(self._session())
        except BaseException as error:  # reported by the test
            self.error = error

    async def _session(self) -> None:
        max_queue = 1 if self.mode == "stall" else 4096
        async with websockets.connect(
            self.url, subprotocols=[SUBPROTOCOL], max_queue=max_queue, max_size=None
        ) as ws:
            assert ws.subprotocol == SUBPROTOCOL
            channels: dict[int, dict[str, Any]] = {}
            got = 0
            async for frame in ws:
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg["op"] == "serverInfo":
                        self.ready.set()
                    elif msg["op"] == "advertise":
                        subs = []
                        for ch in msg["channels"]:
                            ch["decoder"] = _decoder(ch)
                            channels[ch["id"]] = ch
                            subs.append({"id": ch["id"], "channelId": ch["id"]})
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                        if self.mode == "stall":
                            await asyncio.sleep(3600)  # subscribed, never reads again
                    continue
                assert frame[0] == 0x01  # MESSAGE_DATA
                sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
                ch = channels[sub_id]
                self.decoded.setdefault(ch["topic"], []).append(
                    ch["decoder"].FromString(bytes(frame[13:]))
                )
                self.log_times.setdefault(ch["topic"], []).append(log_time)
                got += 1
                if self.mode == "leave" and got >= 50:
                    return


def _fly(tmp: Path, name: str, live: LiveStream | None) -> Path:
    log = tmp / name / "run.mcap"
    run_scenario(
        load_scenario(FOREST), duration_s=12.0, dynamics="kinematic", log_path=log, live=live
    )
    return log


def _stream_with(url_viewers: list[str], speed: float | None) -> tuple[LiveStream, list[Viewer]]:
    stream = LiveStream("127.0.0.1", 0, speed=speed)
    viewers = [Viewer(stream.url, mode) for mode in url_viewers]
    for v in viewers:
        v.start()
        assert v.ready.wait(20), "no serverInfo from the live stream"
    return stream, viewers


def test_a_viewer_decodes_every_topic_of_the_log_while_it_flies(tmp_path):
    stream, (viewer,) = _stream_with(["read"], speed=6.0)
    started = time.monotonic()
    try:
        log = _fly(tmp_path, "live", stream)
    finally:
        stream.close()
    wall_s = time.monotonic() - started
    viewer.join(20)
    assert viewer.error is None or isinstance(viewer.error, websockets.ConnectionClosed)
    logged = {c.topic: c for c in scan_log(log).channels}
    assert set(viewer.decoded) == set(logged)  # every topic of the log, the same schemas
    assert len(logged) >= 13
    assert wall_s >= 12.0 / 6.0 * 0.9  # paced: 12 simulated seconds at 6x take >= ~2 s
    for topic in viewer.decoded:
        times = viewer.log_times[topic]
        assert times == sorted(times) and min(times) >= logged[topic].first_log_time_ns, topic
    # what arrived is what the log holds, message for message (the periodic topics)
    states = {m.log_time_ns: m.decoded for m in read_messages(log, ["/aircraft/state"])}
    for t_ns, msg in zip(
        viewer.log_times["/aircraft/state"], viewer.decoded["/aircraft/state"], strict=True
    ):
        assert msg.SerializeToString() == states[t_ns].SerializeToString()  # NaN-safe
    (aircraft,) = viewer.decoded["/scene/aircraft"][-1].entities
    assert aircraft.frame_id == "base_link"
    assert viewer.decoded["/map/danger"][-1].column_count > 0
    assert len(viewer.decoded["/scene/detections"][-1].entities) >= 1
    assert viewer.decoded["/aircraft/state"][-1].heading_deg >= 0.0


def test_a_late_viewer_still_gets_what_was_written_once(tmp_path):
    """Obstacles and the aircraft model are written at t = 0 only; a viewer joining later gets
    them re-sent when it subscribes."""
    stream = LiveStream("127.0.0.1", 0, speed=6.0)
    late = Viewer(stream.url)

    def join_when_flying() -> None:
        while stream.published < 300:  # a few simulated seconds into the flight
            time.sleep(0.01)
        late.start()

    threading.Thread(target=join_when_flying, daemon=True).start()
    try:
        _fly(tmp_path, "late", stream)
    finally:
        stream.close()
    late.join(20)
    assert late.ready.is_set()
    assert min(late.log_times["/aircraft/state"]) > SIM_EPOCH_NS + 2_000_000_000  # joined late
    for topic in ("/scene/obstacles", "/scene/aircraft", "/scene/paths"):
        assert late.decoded.get(topic), topic
    assert late.decoded["/scene/obstacles"][0].entities  # the whole forest


def test_slow_and_leaving_viewers_never_change_the_log(tmp_path):
    alone = _fly(tmp_path, "alone", None)
    stream, viewers = _stream_with(["stall", "leave", "read"], speed=None)
    try:
        watched = _fly(tmp_path, "watched", stream)
    finally:
        stream.close()
    assert stream.published > 1000  # the stream did send the run
    assert watched.read_bytes() == alone.read_bytes()
    reader = viewers[2]
    reader.join(20)
    assert reader.decoded["/aircraft/state"], "the reading viewer got nothing"


@pytest.mark.parametrize(
    ("text", "expected"),
    [("8765", ("127.0.0.1", 8765)), ("0.0.0.0:9000", ("0.0.0.0", 9000)), (":1", ("127.0.0.1", 1))],
)
def test_address_defaults_to_loopback(text, expected):
    assert parse_address(text) == expected


@pytest.mark.parametrize("text", ["host:", "x:y", "70000", "localhost:-1"])
def test_bad_address_is_rejected(text):
    with pytest.raises(ValueError):
        parse_address(text)


def test_cli_port_in_use_is_one_line_error_and_writes_nothing(tmp_path):
    with LiveStream("127.0.0.1", 0, speed=None) as busy:
        out = tmp_path / "out"
        proc = subprocess.run(
            [sys.executable, "-m", "sna", "run", str(FOREST), "--out", str(out),
             "--live", f"127.0.0.1:{busy.port}", "--duration", "1"],
            capture_output=True, text=True, timeout=300, cwd=tmp_path,
        )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--live" in lines[0], proc.stderr
    assert not out.exists()


def test_cli_live_run_streams_and_still_writes_the_log(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "sna", "run", str(FOREST), "--out", str(out),
         "--live", "127.0.0.1:0", "--speed", "max", "--duration", "2"],
        capture_output=True, text=True, timeout=300, cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "ws://127.0.0.1:" in proc.stderr
    assert scan_log(out / "run.mcap").complete and (out / "result.json").exists()


def test_cli_speed_without_live_is_refused(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "sna", "run", str(FOREST), "--speed", "2"],
        capture_output=True, text=True, timeout=300, cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 2 and "--speed goes with --live" in proc.stderr
    assert not (tmp_path / "logs").exists()
