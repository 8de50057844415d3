"""The progress bar: drawn on a terminal only, with running outcome counts."""

from __future__ import annotations

import io

from sna.campaign.progress import Progress


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_bar_shows_counts_on_a_terminal() -> None:
    terminal = FakeTerminal()
    with Progress(4, initial=1, stream=terminal) as bar:
        bar.update("collision")
        bar.update("reached_goal")
        bar.update("collision")
    text = terminal.getvalue()
    assert bar.shown and "4/4" in text and "collision=2" in text and "reached_goal=1" in text


def test_no_bar_in_a_pipe_or_when_disabled() -> None:
    pipe = io.StringIO()
    with Progress(2, stream=pipe) as bar:
        bar.update("error")
    assert not bar.shown and pipe.getvalue() == "" and bar.counts["error"] == 1
    terminal = FakeTerminal()
    with Progress(2, enabled=False, stream=terminal) as bar:
        bar.update("error")
    assert terminal.getvalue() == ""
