"""Output folders: one run at a time, files that belong together, never a link followed.

A run folder (``sna run --out DIR``) holds one run: ``result.json`` and ``run.mcap`` (and the
``plot.png`` drawn from them). While a run writes, the folder is locked (``DIR/.sna-run.lock``,
holding the writer's pid); a second run into it is refused, naming that pid. Outputs already in
the folder are kept when they are this very run's (same run identity) and are otherwise refused,
or, with ``force``, moved aside to ``DIR/previous/``. A run that fails leaves the folder as it
found it: its temporary files removed, what it moved aside moved back, a folder it created
removed again.

Every file is written as ``NAME.part``, created exclusively and without following a link
(``O_CREAT | O_EXCL | O_NOFOLLOW``; a stale entry of that name, link or file, is unlinked, never
written through), then renamed over ``NAME`` (a rename replaces a link, never its target).

The run identity (:func:`run_identity`) is a SHA-256 of what decides a run's bytes: the
scenario text and overrides, the seed, the dynamics, the duration and the versions. It is
recorded in ``result.json`` (``run_id``) and in the log's ``sna.run`` metadata, and ``sna plot``
and ``sna inspect`` refuse a log and a result of different runs.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import shutil
import stat
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

from sna.errors import InputError, LogFileError, OutputError

__all__ = [
    "LOCK_NAME",
    "LOG_NAME",
    "PART_SUFFIX",
    "PREVIOUS_NAME",
    "RESULT_NAME",
    "RunFolder",
    "check_same_run",
    "create_exclusive",
    "result_run_id",
    "run_identity",
    "write_atomic",
]

RESULT_NAME = "result.json"
LOG_NAME = "run.mcap"
PLOT_NAME = "plot.png"
PART_SUFFIX = ".part"
LOCK_NAME = ".sna-run.lock"
PREVIOUS_NAME = "previous"
RUN_OUTPUTS = (
    RESULT_NAME,
    LOG_NAME,
    PLOT_NAME,
    RESULT_NAME + PART_SUFFIX,
    LOG_NAME + PART_SUFFIX,
)
"""What a run leaves in its folder; anything else there is the user's and is never touched."""

_MAX_RESULT_BYTES = 256 * 2**20


def run_identity(
    scenario_text: str,
    overrides: Sequence[tuple[str, Any]],
    seed: int,
    dynamics: str,
    duration_s: float,
    versions: Mapping[str, str],
    inputs_sha256: str,
) -> str:
    """SHA-256 (hex) of everything that decides a run's bytes: deterministic (no time, no
    random id), so the same run always has the same identity and any other run another.
    ``inputs_sha256``: the digest of the files besides the scenario that the run reads (its
    aircraft's folder, the data files the scenario names)."""
    record = {
        "format": "sna.run-identity/2",
        "inputs_sha256": inputs_sha256,
        "scenario_sha256": hashlib.sha256(scenario_text.encode("utf-8")).hexdigest(),
        "overrides": [[k, v] for k, v in sorted(overrides)],
        "seed": int(seed),
        "dynamics": dynamics,
        "duration_s": float(duration_s),
        "versions": dict(sorted(versions.items())),
    }
    text = json.dumps(record, sort_keys=True, separators=(",", ":"), default=repr)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _os_error(path: Path, what: str, exc: OSError) -> OutputError:
    reason = exc.strerror or str(exc)
    if exc.errno == errno.EROFS:
        reason = "read-only file system"
    return OutputError(f"{path}: cannot {what}: {reason}")


def create_exclusive(path: Path) -> int:
    """A new file ``path`` opened for writing (fd): created exclusively, never through a link.
    An entry already there (a stale ``.part`` of a killed run, or a planted link) is unlinked
    first, which removes a link and never touches its target; a race that re-creates it in
    between fails instead of writing through it."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
    flags |= getattr(os, "O_CLOEXEC", 0)
    try:
        if os.path.lexists(path):
            if stat.S_ISDIR(os.lstat(path).st_mode):
                raise OutputError(f"{path}: a folder is in the way of a temporary file")
            os.unlink(path)
        return os.open(path, flags, 0o644)
    except OSError as exc:
        raise _os_error(path, "create the file", exc) from None


def write_atomic(path: str | os.PathLike[str], data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through ``path.part`` (exclusive, no link followed, synced)
    and one rename. Raises :class:`OutputError` (one line) when the folder cannot be written."""
    final = Path(path)
    tmp = final.with_name(final.name + PART_SUFFIX)
    raw = data.encode("utf-8") if isinstance(data, str) else data
    fd = create_exclusive(tmp)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(raw)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, final)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise _os_error(final, "write", exc) from None
    return final


def result_run_id(path: Path) -> str | None:
    """The ``run_id`` of the result file ``path`` (a regular file), or None if it has none or is
    not a readable result."""
    from sna.files import read_bytes

    try:
        if not stat.S_ISREG(os.lstat(path).st_mode):
            return None
        data = json.loads(read_bytes(path, max_bytes=_MAX_RESULT_BYTES, error=InputError, what=""))
    except (OSError, InputError, ValueError):
        return None
    run_id = data.get("run_id") if isinstance(data, dict) else None
    return run_id if isinstance(run_id, str) else None


def _log_run_id(path: Path) -> str | None:
    from sna.telemetry.mcap_log import read_run_metadata

    try:
        if not stat.S_ISREG(os.lstat(path).st_mode):
            return None
        return read_run_metadata(path).get("run_id")
    except (OSError, LogFileError):
        return None


def check_same_run(log_path: Path) -> None:
    """Refuse (LogFileError) a run folder's ``run.mcap`` whose ``result.json`` beside it comes
    from another run (their run identities differ, or one of them has none)."""
    result = log_path.with_name(RESULT_NAME)
    if log_path.name != LOG_NAME or not os.path.lexists(result):
        return
    in_result, in_log = result_run_id(result), _log_run_id(log_path)
    if in_result != in_log:
        raise LogFileError(
            f"{log_path}: comes from another run than {result} (run_id {in_log or 'none'} in "
            f"the log, {in_result or 'none'} in the result); run the scenario again"
        )


class RunFolder:
    """The folder of one run, as a context manager: created if missing, locked, cleared of
    earlier runs' outputs (see the module docstring), restored if the run fails.

    ``identity`` is the run's :func:`run_identity`; ``force`` moves another run's outputs aside
    instead of refusing. ``moved`` lists what was moved to ``previous/``.
    """

    def __init__(self, path: str | os.PathLike[str], identity: str, *, force: bool = False):
        self.path = Path(path)
        self.identity = identity
        self.force = force
        self.created: tuple[Path, ...] = ()  # the folders this run made, deepest first
        self.moved: tuple[str, ...] = ()
        self._lock_fd: int | None = None
        self._existing: frozenset[str] = frozenset()
        self._owns = False  # locked and cleared: what is written from now on is this run's

    def __enter__(self) -> RunFolder:
        self._create()
        try:
            self._lock()
            self.moved = self._clear_earlier()
            self._owns = True
        except BaseException:
            self._release(failed=True)
            raise
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._release(failed=kind is not None, interrupted=kind is KeyboardInterrupt)

    def file(self, name: str) -> Path:
        return self.path / name

    # --- steps --------------------------------------------------------------------------------

    def _create(self) -> None:
        if os.path.lexists(self.path) and not self.path.is_dir():
            raise OutputError(f"{self.path}: --out must be a folder, and this is a file")
        missing = [self.path, *self.path.parents]
        missing = missing[: next(i for i, p in enumerate(missing) if os.path.lexists(p))]
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise _os_error(self.path, "create the output folder", exc) from None
        self.created = tuple(missing)

    def _lock(self) -> None:
        lock = self.path / LOCK_NAME
        flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
        for _ in range(3):
            try:
                fd = os.open(lock, flags, 0o644)
            except OSError as exc:
                raise _os_error(self.path, "lock the output folder", exc) from None
            try:
                import fcntl

                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except ImportError:  # not POSIX: no lock
                pass
            except OSError:
                holder = os.read(fd, 64).decode("ascii", "replace").strip() or "unknown"
                os.close(fd)
                raise OutputError(
                    f"{self.path}: in use by another sna run (pid {holder}, lock {lock}); "
                    "wait for it or choose another --out"
                ) from None
            try:  # the holder removes the file when it ends: be sure we hold the one there now
                same = os.fstat(fd).st_ino == os.lstat(lock).st_ino
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode("ascii"))
                self._lock_fd = fd
                return
            os.close(fd)
        raise OutputError(f"{self.path}: in use by other sna runs (lock {lock})")

    def _present(self) -> list[str]:
        return [name for name in RUN_OUTPUTS if os.path.lexists(self.path / name)]

    def _why_foreign(self, present: list[str]) -> str | None:
        """None when the present outputs are this run's own; else why they are not."""
        parts = [n for n in present if n.endswith(PART_SUFFIX)]
        if parts:
            return f"{', '.join(parts)} of an interrupted run (`sna inspect --recover` a log)"
        ids = {}
        if RESULT_NAME in present:
            ids[RESULT_NAME] = result_run_id(self.path / RESULT_NAME)
        if LOG_NAME in present:
            ids[LOG_NAME] = _log_run_id(self.path / LOG_NAME)
        if not ids:
            return f"{', '.join(present)} without the run's result or log"
        other = [name for name, run_id in ids.items() if run_id != self.identity]
        if other:
            return f"{' and '.join(other)} of another run (other run_id)"
        return None

    def _clear_earlier(self) -> tuple[str, ...]:
        present = self._present()
        self._existing = frozenset(present)
        if not present:
            return ()
        why = self._why_foreign(present)
        if why is None:
            return ()  # this very run's outputs: replaced file by file, atomically
        previous = self.path / PREVIOUS_NAME
        if not self.force:
            raise OutputError(
                f"{self.path}: holds {why}; pass --force to move {', '.join(present)} to "
                f"{previous}/ (replacing what is there), or choose another --out"
            )
        try:
            if os.path.lexists(previous):
                if not stat.S_ISDIR(os.lstat(previous).st_mode):
                    raise OutputError(f"{previous}: is in the way and not a folder; remove it")
                shutil.rmtree(previous)  # what an earlier --force moved there; links unlinked
            previous.mkdir()
            for name in present:
                os.rename(self.path / name, previous / name)  # a link is moved, not followed
        except OSError as exc:
            raise _os_error(previous, "move earlier outputs aside", exc) from None
        return tuple(present)

    def _release(self, *, failed: bool, interrupted: bool = False) -> None:
        if failed and self._owns and not interrupted:  # interrupted: keep .part for --recover
            for name in RUN_OUTPUTS:  # what this run wrote (not what it found and kept)
                if name in self.moved or name not in self._existing:
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(self.path / name)
        if failed and self.moved:
            self._restore()
        if self._lock_fd is not None:
            with contextlib.suppress(OSError):
                os.unlink(self.path / LOCK_NAME)
            os.close(self._lock_fd)
            self._lock_fd = None
        if failed:
            with contextlib.suppress(OSError):
                for folder in self.created:
                    folder.rmdir()  # only if empty: nothing of the user's is removed

    def _restore(self) -> None:
        previous = self.path / PREVIOUS_NAME
        with contextlib.suppress(OSError):
            for name in self.moved:
                if not os.path.lexists(self.path / name):
                    os.rename(previous / name, self.path / name)
            previous.rmdir()
