"""What sna prints to a terminal: text from files (scenario names, log events, error messages
quoting values) with its control characters escaped, so that a name holding escape codes is
shown as ``\\x1b[2J`` instead of clearing the screen.

Escaped: the C0 controls except newline and tab, DEL, the C1 controls, and the bidirectional
overrides and isolates (which reorder what the reader sees)."""

from __future__ import annotations

import re
from typing import Any, TextIO

__all__ = ["EscapingStream", "printable"]

_UNSAFE = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]")


def _escape(match: re.Match[str]) -> str:
    code = ord(match.group())
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}"


def printable(text: str) -> str:
    """``text`` with every unsafe character written as its Python escape (``\\x1b``)."""
    return _UNSAFE.sub(_escape, text)


class EscapingStream:
    """A text stream that writes :func:`printable` text to the stream it wraps."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        self._stream.write(printable(text))
        return len(text)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)
