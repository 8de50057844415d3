"""Reading the user's input files safely: only regular files, never more than a stated size.

Every file sna reads on the user's behalf (scenario TOML, autopilot gains JSON, ``.npy``
terrain and obstacle matrices) goes through here, so that ``/dev/zero``, a FIFO, a folder or a
file larger than its bound is refused with one line naming the file and the bound, before any
byte is read into memory (a FIFO is opened non-blocking, so it cannot hang the open either).
``.npy`` files have their header checked with :mod:`numpy.lib.format` (shape, dtype, and that
the file really holds that many bytes) before the array is allocated.

Links to input files are followed (a scenario may be a link); what the link points to must be a
regular file. Output folders are another matter: see :mod:`sna.outputs`.
"""

from __future__ import annotations

import math
import os
import stat
from pathlib import Path

import numpy as np
import numpy.lib.format as npy_format

from sna.errors import InputError

__all__ = ["read_bytes", "read_npy", "read_text"]


def _open_regular(path: Path, error: type[InputError], what: str, max_bytes: int) -> int:
    """A read-only descriptor of the regular file ``path`` no larger than ``max_bytes``."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except OSError as exc:
        raise error(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file"
            raise error(f"{path}: {what} must be a regular file, this is {kind}")
        if info.st_size > max_bytes:
            raise error(
                f"{path}: {what} too large: {info.st_size} bytes, the bound is {max_bytes} bytes"
            )
    except BaseException:
        os.close(fd)
        raise
    return fd


def read_bytes(
    path: str | os.PathLike[str], *, max_bytes: int, error: type[InputError], what: str
) -> bytes:
    """The content of the regular file ``path`` (at most ``max_bytes``), or ``error`` (one line
    naming the file) for a missing, special, unreadable or too large file."""
    p = Path(path)
    fd = _open_regular(p, error, what, max_bytes)
    try:
        with os.fdopen(fd, "rb") as handle:
            data = handle.read(max_bytes + 1)  # a file that grows after the check stays bounded
    except OSError as exc:
        raise error(f"{p}: cannot read {what}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise error(f"{p}: {what} too large: more than {max_bytes} bytes, the bound")
    return data


def read_text(
    path: str | os.PathLike[str], *, max_bytes: int, error: type[InputError], what: str
) -> str:
    """:func:`read_bytes` decoded as UTF-8 (a decoding error is ``error`` too)."""
    data = read_bytes(path, max_bytes=max_bytes, error=error, what=what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(
            f"{path}: {what} is not UTF-8 text ({exc.reason} at byte {exc.start})"
        ) from None


def read_npy(
    path: str | os.PathLike[str], *, max_elements: int, error: type[InputError], what: str
) -> np.ndarray:
    """One array from the ``.npy`` file ``path``, no pickles, at most ``max_elements`` values.

    The header (version, shape, dtype) is read and checked first: a shape beyond the bound, an
    object dtype, or a file shorter or longer than the header claims is ``error`` before the
    array's memory is allocated.
    """
    p = Path(path)
    max_bytes = 16384 + max_elements * 16  # the largest header and the widest numeric dtype
    fd = _open_regular(p, error, what, max_bytes)
    with os.fdopen(fd, "rb") as handle:
        try:
            version = npy_format.read_magic(handle)
            if version == (1, 0):
                shape, _, dtype = npy_format.read_array_header_1_0(handle)
            elif version in ((2, 0), (3, 0)):
                shape, _, dtype = npy_format.read_array_header_2_0(handle)
            else:
                raise ValueError(f"unsupported .npy version {version}")
        except (ValueError, OSError, EOFError, SyntaxError) as exc:
            raise error(f"{p}: {what} is not a readable .npy array ({exc})") from None
        if dtype.hasobject:
            raise error(f"{p}: {what} is not a readable .npy array (dtype {dtype}: pickles)")
        count = math.prod(shape)
        if count > max_elements:
            raise error(
                f"{p}: {what} has shape {tuple(shape)} ({count} values), the bound is "
                f"{max_elements} values"
            )
        expected = handle.tell() + count * dtype.itemsize
        actual = os.fstat(handle.fileno()).st_size
        if actual != expected:
            raise error(
                f"{p}: {what} is {actual} bytes but its header (shape {tuple(shape)}, dtype "
                f"{dtype}) needs {expected}"
            )
        try:
            handle.seek(0)
            array = npy_format.read_array(handle, allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
            raise error(f"{p}: {what} is not a readable .npy array ({exc})") from None
    return array
