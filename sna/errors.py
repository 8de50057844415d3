"""The one exception tree of sna.

Every error the library raises on purpose derives from :class:`SnaError`. Errors caused by the
user's input (a scenario file, an aircraft file, a log file, a command-line value) derive from
:class:`InputError`; the command line reports them as one line and exits with code 2. Anything
else that escapes is an internal error (exit code 1).
"""

from __future__ import annotations

__all__ = [
    "AircraftFileError",
    "CampaignError",
    "InputError",
    "LiveStreamError",
    "LogFileError",
    "OutputError",
    "ScenarioError",
    "SimulationDiverged",
    "SnaError",
    "TrimError",
]


class SnaError(Exception):
    """Root of every error sna raises on purpose."""


class InputError(SnaError, ValueError):
    """Bad user input. ``str(error)`` is one line that names the file and the field."""


class ScenarioError(InputError):
    """A scenario file that is missing, unreadable or invalid.

    ``problems`` holds one line per problem, each ``FILE: dotted.path: message``.
    """

    def __init__(self, problems: list[str] | str) -> None:
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__(self.problems[0] if len(self.problems) == 1 else "\n".join(self.problems))


class AircraftFileError(InputError):
    """An aircraft model file (JSBSim XML, gains file) that is missing or corrupt."""


class LogFileError(InputError):
    """A run log that is missing, empty, not MCAP, or truncated."""


class LiveStreamError(InputError):
    """A live-stream address that cannot be served (bad host, port in use)."""


class OutputError(InputError):
    """An output folder or file sna cannot write: a file in the way, a read-only file system,
    a folder in use by another run, or earlier outputs of another run (see :mod:`sna.outputs`).
    The user's environment, not a bug: exit code 2."""


class CampaignError(InputError):
    """An impossible campaign definition or command (bad distribution, foreign resume folder)."""


class TrimError(SnaError, RuntimeError):
    """The flight model could not be trimmed at the requested condition."""


class SimulationDiverged(SnaError, ArithmeticError):
    """The flight model produced a non-finite state or failed inside JSBSim."""
