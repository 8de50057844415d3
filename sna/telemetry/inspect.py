"""``sna inspect``: what a run log holds (topics, schemas, counts, rates, time range, events,
outcome), and the rebuilding of a truncated log.

Times are reported as simulated seconds: log times minus the run's epoch (recorded in the
``sna.run`` metadata; :data:`sna.telemetry.topics.SIM_EPOCH_NS` for logs without it).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from foxglove_schemas_protobuf.Log_pb2 import Log

from sna.errors import LogFileError
from sna.outputs import check_same_run
from sna.telemetry.mcap_log import _READ_ERRORS, LogScan, recover_log, scan_log
from sna.telemetry.topics import SIM_EPOCH_NS, EventLevel

__all__ = [
    "EventSummary",
    "LogSummary",
    "TopicSummary",
    "format_summary",
    "main_inspect",
    "recover",
    "summarize",
]


@dataclass(frozen=True, slots=True)
class TopicSummary:
    """One topic: message count, mean rate over its own span (Hz), first and last time (s)."""

    topic: str
    schema_name: str
    count: int
    rate_hz: float
    first_t_s: float
    last_t_s: float


@dataclass(frozen=True, slots=True)
class EventSummary:
    """One Log-panel event."""

    t_s: float
    level: str
    source: str
    text: str


@dataclass(frozen=True, slots=True)
class LogSummary:
    """What :func:`summarize` found in a whole log."""

    path: str
    size_bytes: int
    library: str
    scenario_name: str
    seed: str
    epoch_ns: int
    topics: tuple[TopicSummary, ...]
    message_count: int
    start_t_s: float
    end_t_s: float
    events: tuple[EventSummary, ...]
    outcome: str | None
    outcome_details: tuple[tuple[str, str], ...]
    metadata_names: tuple[str, ...]
    attachments: tuple[str, ...]

    @property
    def duration_s(self) -> float:
        return self.end_t_s - self.start_t_s


def _level_name(level: int) -> str:
    try:
        return EventLevel(level).name
    except ValueError:
        return "UNKNOWN"


def _summary_from_scan(scan: LogScan) -> LogSummary:
    meta = {name: dict(items) for name, items in scan.metadata}
    run = meta.get("sna.run", {})
    try:
        epoch_ns = int(run.get("epoch_ns", SIM_EPOCH_NS))
    except ValueError:
        epoch_ns = SIM_EPOCH_NS
    topics = []
    for ch in scan.channels:
        first = (ch.first_log_time_ns - epoch_ns) / 1e9
        last = (ch.last_log_time_ns - epoch_ns) / 1e9
        span = last - first
        rate = (ch.count - 1) / span if ch.count > 1 and span > 0 else 0.0
        topics.append(TopicSummary(ch.topic, ch.schema_name, ch.count, rate, first, last))
    with_messages = [t for t in topics if t.count]
    events = []
    for m in scan.collected:
        entry = Log.FromString(m.data)
        events.append(
            EventSummary(
                (m.log_time_ns - epoch_ns) / 1e9,
                _level_name(entry.level),
                entry.name,
                entry.message,
            )
        )
    outcome_record = meta.get("sna.outcome")
    outcome = outcome_record.get("outcome") if outcome_record else None
    if outcome is None:
        outcome_events = [e for e in events if e.source == "outcome"]
        if outcome_events:
            outcome = outcome_events[-1].text.removeprefix("outcome: ").split(" (")[0]
    details = tuple(
        (k, v) for k, v in sorted((outcome_record or {}).items()) if k not in ("outcome",)
    )
    return LogSummary(
        path=scan.path,
        size_bytes=scan.file_bytes,
        library=scan.library,
        scenario_name=run.get("scenario_name", ""),
        seed=run.get("seed", ""),
        epoch_ns=epoch_ns,
        topics=tuple(topics),
        message_count=sum(t.count for t in topics),
        start_t_s=min((t.first_t_s for t in with_messages), default=0.0),
        end_t_s=max((t.last_t_s for t in with_messages), default=0.0),
        events=tuple(events),
        outcome=outcome,
        outcome_details=details,
        metadata_names=tuple(name for name, _ in scan.metadata),
        attachments=tuple(a.name for a in scan.attachments),
    )


def summarize(path: str | os.PathLike[str]) -> LogSummary:
    """Summarize the whole log at ``path``.

    Raises :class:`LogFileError` (one line) for a missing, empty, non-MCAP or truncated file;
    for a truncated one the message says what is readable and how to recover it.
    """
    scan = scan_log(path, collect=("foxglove.Log",))
    try:
        whole = _summary_from_scan(scan)
    except _READ_ERRORS as exc:  # a sound record whose payload does not decode
        raise LogFileError(f"{path}: unreadable MCAP log ({type(exc).__name__}: {exc})") from None
    if not scan.complete:
        partial = whole
        raise LogFileError(
            f"{path}: truncated MCAP log (no footer; {scan.stop_reason}): "
            f"{partial.message_count} messages on "
            f"{sum(1 for t in partial.topics if t.count)} topics readable by streaming, "
            f"sim time {partial.start_t_s:.2f}–{partial.end_t_s:.2f} s, "
            f"{scan.readable_bytes} of {scan.file_bytes} bytes; "
            f"rebuild it with `sna inspect --recover {path} FIXED.mcap`"
        )
    return whole


def recover(
    broken: str | os.PathLike[str], fixed: str | os.PathLike[str], *, force: bool = False
) -> LogSummary:
    """Rebuild the truncated log ``broken`` as the whole log ``fixed`` (an existing ``fixed``
    only with ``force``); its summary."""
    recover_log(broken, fixed, force=force)
    return summarize(fixed)


def format_summary(summary: LogSummary, *, max_events: int = 50) -> str:
    """Human-readable text of a :class:`LogSummary`."""
    lines = [
        f"log       {summary.path} ({summary.size_bytes / 1e6:.3f} MB, writer {summary.library})",
        f"scenario  {summary.scenario_name or '?'}  seed {summary.seed or '?'}",
        f"time      {summary.start_t_s:.3f} – {summary.end_t_s:.3f} s sim "
        f"({summary.duration_s:.3f} s), {summary.message_count} messages",
        f"outcome   {summary.outcome or '(none recorded)'}"
        + (
            "  " + ", ".join(f"{k}={v}" for k, v in summary.outcome_details)
            if summary.outcome_details
            else ""
        ),
        "",
        f"{'topic':<26} {'schema':<26} {'count':>7} {'rate Hz':>8} {'first s':>9} {'last s':>9}",
    ]
    for t in summary.topics:
        lines.append(
            f"{t.topic:<26} {t.schema_name:<26} {t.count:>7d} {t.rate_hz:>8.2f} "
            f"{t.first_t_s:>9.3f} {t.last_t_s:>9.3f}"
        )
    lines.append("")
    lines.append(f"metadata  {', '.join(summary.metadata_names) or '(none)'}")
    lines.append(f"attached  {', '.join(summary.attachments) or '(none)'}")
    lines.append(f"events    {len(summary.events)}")
    for e in summary.events[:max_events]:
        lines.append(f"  {e.t_s:9.3f} s  {e.level:<7} {e.source:<10} {e.text}")
    if len(summary.events) > max_events:
        lines.append(f"  ... {len(summary.events) - max_events} more")
    return "\n".join(lines)


def main_inspect(args: Any, out: TextIO | None = None) -> int:
    """``sna inspect LOG`` / ``sna inspect --recover BROKEN FIXED``.

    ``args.log``: the log to summarize (ignored with ``--recover``); ``args.recover``: ``None``
    or a pair (broken, fixed). Writes the text to ``out`` (stdout), returns 0; bad input raises
    :class:`LogFileError` (the CLI prints its one line and exits with 2).
    """
    stream = out if out is not None else sys.stdout
    pair: Sequence[str] | None = getattr(args, "recover", None)
    if pair:
        broken, fixed = pair
        summary = recover(broken, fixed, force=bool(getattr(args, "force", False)))
        stream.write(
            f"recovered {summary.message_count} messages "
            f"({summary.start_t_s:.2f}–{summary.end_t_s:.2f} s) from {broken} into {fixed}\n\n"
        )
    else:
        log = getattr(args, "log", None)
        if not log:
            raise LogFileError("sna inspect: no log file given")
        check_same_run(Path(log))
        summary = summarize(Path(log))
    stream.write(format_summary(summary) + "\n")
    return 0
