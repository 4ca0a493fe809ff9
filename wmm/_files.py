"""File output that never leaves a file half-written, and never follows a link."""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from wmm.exceptions import InvalidArgumentError


def umask() -> int:
    """The process's umask (read by setting it and setting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _kind(mode: int) -> str:
    kinds = ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISDIR, "a directory"),
             (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
             (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))
    return next((name for test, name in kinds if test(mode)), "not a regular file")


def check_file_target(path: str | Path, what: str = "path") -> Path:
    """Check that :func:`atomic_write` may write ``path``: a new name or a regular file.

    The target itself is never followed: a symbolic link (dangling or not), a FIFO, a device
    or a directory there is refused, not replaced.

    Args:
        path: The file to be written.
        what: The argument's name for the message (``--html``).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        InvalidArgumentError: If something other than a regular file is there, or the
            directory it would go in does not exist.
    """
    path = Path(path)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise InvalidArgumentError(f"{what} {str(path)!r}: cannot be written: "
                                   f"{exc.strerror or exc}") from exc
    if mode is not None and not stat.S_ISREG(mode):
        link = f" to {os.readlink(path)!r}" if stat.S_ISLNK(mode) else ""
        raise InvalidArgumentError(
            f"{what} {str(path)!r}: is {_kind(mode)}{link}, not a regular file; wmm writes a "
            "new file or replaces a regular one, never what is there: give another path")
    parent = path.parent
    if not parent.is_dir():
        raise InvalidArgumentError(f"{what} {str(path)!r}: the directory {str(parent)!r} does "
                                   "not exist; create it first")
    return path


def atomic_write(path: str | Path, write: Callable[[BinaryIO], object]) -> Path:
    """Write ``path`` through a temporary file in the same directory, then rename it.

    An existing regular file is replaced whole or not at all; on an error the temporary file
    is removed and the old file stays. Anything else at ``path`` (a symbolic link, a FIFO, a
    device, a directory) is refused, before and again just before the rename. The file is
    synced before the rename and gets the mode the umask gives a normal file (not the
    temporary file's 0600).

    Args:
        path: Destination.
        write: Called with the open binary temporary file.

    Returns:
        The destination path.

    Raises:
        InvalidArgumentError: If ``path`` is there and is not a regular file, or its directory
            does not exist.
    """
    path = check_file_target(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name[:64]}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~umask())
        check_file_target(path)  # nothing else took its place meanwhile
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
