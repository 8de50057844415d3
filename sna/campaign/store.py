"""The campaign folder: manifest, append-only results, resume.

``DIR/campaign.json`` (the manifest) names the campaign the folder belongs to: the SHA-256 of
the scenario text, the campaign seed, the number of runs, the strategies and the SHA-256 of the
sampled parameters. ``DIR/results.jsonl`` holds one JSON object per line, one line per (run
index, strategy), appended as runs finish; every line is flushed and ``fsync``-ed before the
next, so killing the campaign loses no finished run.

Resuming reads the lines back. A torn last line (the process died inside a write: no final
newline) is moved to ``results.jsonl.torn`` and cut from the file; every complete line must be a
valid row of this campaign, otherwise the folder is refused. A folder whose manifest names
another campaign is refused with :class:`CampaignError` before anything is written. Nothing
already in ``results.jsonl`` is ever rewritten. A lock (``DIR/.lock``, ``flock``) keeps two
campaign processes out of one folder.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from sna.errors import CampaignError
from sna.outputs import write_atomic

__all__ = [
    "FORMAT",
    "MANIFEST_NAME",
    "RESULTS_NAME",
    "CampaignIdentity",
    "ResultStore",
    "check_folder",
    "identity_for",
    "read_rows",
    "row_line",
    "sha256_text",
]

FORMAT = "sna-campaign/1"
MANIFEST_NAME = "campaign.json"
RESULTS_NAME = "results.jsonl"
TORN_NAME = "results.jsonl.torn"
LOCK_NAME = ".lock"
_OUTPUT_NAMES = (MANIFEST_NAME, RESULTS_NAME, "summary.json", "report.md")


def sha256_text(text: str) -> str:
    """Hex SHA-256 of ``text`` encoded as UTF-8."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass(frozen=True, slots=True)
class CampaignIdentity:
    """What makes two campaigns the same campaign (the manifest's compared fields)."""

    scenario_sha256: str
    seed: int
    runs: int
    strategies: tuple[str, ...]
    parameters_sha256: str
    inputs_sha256: str = ""
    """The files besides the scenario and the library versions the runs depend on
    (:func:`sna.sim.build.input_files_sha256` with the versions): a campaign resumed after an
    edited aircraft or an upgrade would mix rows of two different models."""

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["strategies"] = list(self.strategies)
        return data

    def differences(self, other: Mapping[str, Any]) -> list[str]:
        """Human-readable differences between this identity and a manifest's fields."""
        problems = []
        names = {
            "scenario_sha256": "scenario text",
            "seed": "campaign seed",
            "runs": "number of runs",
            "strategies": "strategies",
            "parameters_sha256": "campaign parameters",
            "inputs_sha256": "aircraft files, data files or library versions",
        }
        for key, label in names.items():
            mine = getattr(self, key)
            theirs = other.get(key)
            if key == "strategies":
                mine = sorted(mine)
                theirs = sorted(theirs) if isinstance(theirs, list) else theirs
            if mine != theirs:
                if key.endswith("sha256"):
                    problems.append(f"{label} differs")
                else:
                    problems.append(f"{label} {_show(theirs)} there, {_show(mine)} here")
        return problems


def _show(value: Any) -> str:
    return ",".join(value) if isinstance(value, list) else str(value)


def row_line(row: Mapping[str, Any]) -> str:
    """One row as its ``results.jsonl`` line (sorted keys, no NaN, newline-terminated)."""
    try:
        return json.dumps(row, sort_keys=True, separators=(",", ":"), allow_nan=False) + "\n"
    except (TypeError, ValueError) as error:
        raise CampaignError(f"result row is not JSON-able: {error}") from None


def _read_manifest(folder: Path) -> dict[str, Any]:
    path = folder / MANIFEST_NAME
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise CampaignError(f"{path}: unreadable campaign manifest: {error}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CampaignError(f"{path}: not an sna campaign manifest ({FORMAT})")
    return data


def check_folder(folder: Path, identity: CampaignIdentity, *, resume: bool) -> bool:
    """Decide, without writing anything, whether the campaign may use ``folder``.

    Returns True when the folder already holds this campaign (a resume), False when it is new
    or empty. Raises :class:`CampaignError` when it holds another campaign, holds campaign
    output without a manifest, or holds this campaign but ``resume`` is False.
    """
    if folder.exists() and not folder.is_dir():
        raise CampaignError(f"{folder}: exists and is not a folder")
    present = [name for name in _OUTPUT_NAMES if (folder / name).exists()]
    if resume and MANIFEST_NAME not in present:
        raise CampaignError(
            f"{folder}: --resume: not a campaign folder (no {MANIFEST_NAME}); nothing to "
            "finish, run without --resume to start the campaign"
        )
    if not present:
        return False
    if MANIFEST_NAME not in present:
        raise CampaignError(
            f"{folder}: holds {', '.join(present)} but no {MANIFEST_NAME}: "
            "not a campaign folder sna can resume; choose another --out"
        )
    manifest = _read_manifest(folder)
    problems = identity.differences(manifest)
    if problems:
        raise CampaignError(
            f"{folder}: belongs to another campaign ({'; '.join(problems)}); "
            "nothing was changed, choose another --out"
        )
    if not resume:
        raise CampaignError(
            f"{folder}: already holds this campaign; pass --resume to finish it "
            "or choose another --out"
        )
    return True


def read_rows(
    path: Path, identity: CampaignIdentity | None = None
) -> tuple[dict[tuple[int, str], dict[str, Any]], bytes]:
    """Parse ``results.jsonl``: ``(rows by (index, strategy), torn tail bytes)``.

    The torn tail is whatever follows the last newline (empty when the file is whole). Rows are
    checked against ``identity`` when given (index in range, known strategy, no duplicates).
    """
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return {}, b""
    end = data.rfind(b"\n") + 1
    torn = data[end:]
    rows: dict[tuple[int, str], dict[str, Any]] = {}
    for number, raw in enumerate(data[:end].splitlines(), start=1):
        try:
            row = json.loads(raw)
            key = (row["index"], row["strategy"])
        except (ValueError, KeyError, TypeError) as error:
            raise CampaignError(f"{path}:{number}: corrupt result line: {error}") from None
        if not isinstance(key[0], int) or not isinstance(key[1], str):
            raise CampaignError(f"{path}:{number}: corrupt result line: bad index or strategy")
        if identity is not None:
            if not 0 <= key[0] < identity.runs or key[1] not in identity.strategies:
                raise CampaignError(f"{path}:{number}: run {key} is not part of this campaign")
        if key in rows:
            raise CampaignError(f"{path}:{number}: run {key} appears twice")
        rows[key] = row
    return rows, torn


class ResultStore:
    """An open campaign folder: the lock, the manifest, the rows so far, the append handle.

    Use as a context manager. ``rows`` maps (index, strategy) to the row dict (those read back
    on resume plus those appended).
    """

    def __init__(self, folder: Path | str, identity: CampaignIdentity, *, resume: bool) -> None:
        self.folder = Path(folder)
        self.identity = identity
        resuming = check_folder(self.folder, identity, resume=resume)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._lock = self._acquire_lock()
        try:
            if not resuming:
                self._write_manifest()
            self.rows, torn = read_rows(self.results_path, identity)
            if torn:
                self._cut_torn_tail(torn)
            self.resumed = len(self.rows)
            self._file = os.fdopen(_open_append(self.results_path), "a", encoding="utf-8")
        except BaseException:
            self._release_lock()
            raise

    @property
    def results_path(self) -> Path:
        return self.folder / RESULTS_NAME

    def _acquire_lock(self) -> int:
        flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
        try:
            fd = os.open(self.folder / LOCK_NAME, flags, 0o644)
        except OSError as exc:
            raise CampaignError(f"{self.folder / LOCK_NAME}: cannot lock: {exc.strerror}") from None
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock
            return fd
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise CampaignError(f"{self.folder}: in use by another campaign process") from None
        return fd

    def _release_lock(self) -> None:
        with contextlib.suppress(OSError):
            os.close(self._lock)

    def _write_manifest(self) -> None:
        manifest = {"format": FORMAT, **self.identity.to_json()}
        text = json.dumps(manifest, indent=2, sort_keys=True) + "\n"
        write_atomic(self.folder / MANIFEST_NAME, text)  # exclusive, synced, no link followed

    def _cut_torn_tail(self, torn: bytes) -> None:
        """Keep the torn fragment aside, then cut it so the next row starts on a fresh line."""
        with os.fdopen(_open_append(self.folder / TORN_NAME), "ab") as handle:
            handle.write(torn + b"\n")
            handle.flush()
            os.fsync(handle.fileno())
        size = self.results_path.stat().st_size
        with open(self.results_path, "r+b") as handle:
            handle.truncate(size - len(torn))
            os.fsync(handle.fileno())

    def append(self, row: Mapping[str, Any]) -> None:
        """Append one row durably (written, flushed and fsync-ed before returning)."""
        key = (row["index"], row["strategy"])
        if key in self.rows:
            raise CampaignError(f"run {key} is already in {self.results_path}")
        line = row_line(row)
        self._file.write(line)
        self._file.flush()
        os.fsync(self._file.fileno())
        self.rows[key] = json.loads(line)

    def sorted_rows(self) -> list[dict[str, Any]]:
        """All rows sorted by (index, strategy)."""
        return [self.rows[key] for key in sorted(self.rows)]

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self._file.close()
        self._release_lock()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _open_append(path: Path) -> int:
    """``path`` opened for appending (created if missing), never through a link."""
    flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
    try:
        return os.open(path, flags, 0o644)
    except OSError as exc:
        raise CampaignError(f"{path}: cannot open for appending: {exc.strerror}") from None


def identity_for(
    scenario_text: str,
    seed: int,
    runs: int,
    strategies: Sequence[str],
    parameters_repr: str,
    inputs_sha256: str = "",
) -> CampaignIdentity:
    """The identity of a campaign from its inputs."""
    return CampaignIdentity(
        scenario_sha256=sha256_text(scenario_text),
        seed=seed,
        runs=runs,
        strategies=tuple(strategies),
        parameters_sha256=sha256_text(parameters_repr),
        inputs_sha256=inputs_sha256,
    )
