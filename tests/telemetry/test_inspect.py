"""``sna inspect``: the summary of a log, bad input, and ``--recover``."""

from __future__ import annotations

import io
from argparse import Namespace

import pytest

from sna.errors import InputError, LogFileError
from sna.telemetry import topics as tp
from sna.telemetry.inspect import format_summary, main_inspect, recover, summarize


def test_summary_of_a_flight(flight_20s):
    s = summarize(flight_20s)
    assert s.scenario_name == "synthetic turn" and s.seed == "7"
    assert s.library == "sna-telemetry/1"
    assert s.start_t_s == 0.0 and s.end_t_s == 20.0 and s.duration_s == 20.0
    by_topic = {t.topic: t for t in s.topics}
    assert set(by_topic) == {t.name for t in tp.TOPICS.values()}
    tf = by_topic["/tf"]
    assert tf.count == 501 and tf.schema_name == "foxglove.FrameTransforms"
    assert tf.rate_hz == pytest.approx(25.0)
    assert by_topic["/aircraft/fix"].rate_hz == pytest.approx(5.0)
    assert s.message_count == sum(t.count for t in s.topics)
    assert s.outcome == "completed"
    assert dict(s.outcome_details)["detections"] == "3"
    sources = [e.source for e in s.events]
    assert sources.count("detection") == 3 and sources[-1] == "outcome"
    assert [e.t_s for e in s.events] == sorted(e.t_s for e in s.events)
    assert s.events[0].text == "manoeuvre start: turn away from tower_a"
    assert s.events[0].level == "INFO" and s.events[0].t_s == 5.0
    assert s.attachments == ("scenario.toml",)
    assert s.metadata_names == ("sna.run", "sna.outcome")
    text = format_summary(s)
    for needle in ("/tf", "foxglove.Grid", "25.00", "outcome   completed", "detection tower_a"):
        assert needle in text


def _one_line_error(path) -> str:
    with pytest.raises(LogFileError) as info:
        summarize(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    assert isinstance(info.value, InputError)  # the CLI's exit code 2
    return message


def test_bad_input_gives_one_line(tmp_path):
    assert "no such file" in _one_line_error(tmp_path / "missing.mcap")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    assert "empty" in _one_line_error(empty)
    text = tmp_path / "notes.mcap"
    text.write_text("schema_version = 1\n")
    assert "not an MCAP file" in _one_line_error(text)
    magic_only = tmp_path / "magic.mcap"
    magic_only.write_bytes(b"\x89MCAP0\r\n")
    assert "no header" in _one_line_error(magic_only)


def test_truncated_log_names_what_is_readable_and_the_fix(tmp_path, flight_20s):
    data = flight_20s.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    message = _one_line_error(cut)
    assert "truncated" in message and "--recover" in message
    assert "topics readable by streaming" in message
    assert "sim time 0.00–" in message


def test_main_inspect_prints_the_summary(flight_20s):
    out = io.StringIO()
    assert main_inspect(Namespace(log=str(flight_20s), recover=None), out) == 0
    assert "/aircraft/state" in out.getvalue() and "completed" in out.getvalue()


def test_main_inspect_recover_rebuilds_and_summarizes(tmp_path, flight_20s):
    data = flight_20s.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    fixed = tmp_path / "fixed.mcap"
    out = io.StringIO()
    assert main_inspect(Namespace(log=None, recover=(str(cut), str(fixed))), out) == 0
    assert out.getvalue().startswith("recovered ")
    whole = summarize(fixed)
    assert 0 < whole.message_count < summarize(flight_20s).message_count
    assert whole.scenario_name == "synthetic turn"  # metadata kept
    assert whole.attachments == ("scenario.toml",)
    assert recover(cut, tmp_path / "again.mcap").message_count == whole.message_count
    with pytest.raises(LogFileError, match="must not overwrite"):
        recover(cut, cut)
    with pytest.raises(LogFileError, match="no such file"):
        main_inspect(Namespace(log=None, recover=(str(tmp_path / "nope.mcap"), str(fixed))))
