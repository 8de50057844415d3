"""The campaign progress bar: tqdm on stderr, with ETA and running outcome counts.

Shown only when asked for and stderr is a terminal (never in logs or pipes).
"""

from __future__ import annotations

import sys
from collections import Counter
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """Counts finished rows; draws a tqdm bar when ``enabled`` and ``stream`` is a TTY."""

    def __init__(
        self, total: int, initial: int = 0, *, enabled: bool = True, stream: TextIO | None = None
    ) -> None:
        self.counts: Counter[str] = Counter()
        stream = sys.stderr if stream is None else stream
        self.shown = bool(enabled and getattr(stream, "isatty", lambda: False)())
        self._bar = None
        if self.shown:
            from tqdm import tqdm

            self._bar = tqdm(
                total=total,
                initial=initial,
                file=stream,
                unit="run",
                dynamic_ncols=True,
                smoothing=0.1,
            )

    def update(self, outcome: str) -> None:
        """One more row finished with ``outcome``."""
        self.counts[outcome] += 1
        if self._bar is not None:
            self._bar.set_postfix_str(
                " ".join(f"{name}={n}" for name, n in sorted(self.counts.items())), refresh=False
            )
            self._bar.update(1)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
