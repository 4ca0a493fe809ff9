"""File output that never leaves a file half-written, and signals that wait for safe points."""

from __future__ import annotations

import contextlib
import os
import select
import signal
import stat
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import BinaryIO

from wmm.exceptions import InvalidArgumentError

#: The signals :func:`deferred_signals` holds: Ctrl-C, and the two the CLI ends a run on.
HELD_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: The environment variable naming the :func:`stage` a test stops a child process at.
STAGE_VARIABLE = "WMM_TEST_STAGE"

_held: list[int] = []
_holding: list[bool] = []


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


# --------------------------------------------------------------------------- signals
def _hold(signum: int, frame: object) -> None:
    _held.append(signum)


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGHUP for the block, then deliver them to their handlers.

    For what a signal must not cut in two: the import of a C extension (an exception raised
    inside its initialisation can abort the interpreter), a rename and the bookkeeping of
    what it replaced. A signal that arrives meanwhile is raised again as the block ends, to
    the handler it would have met (Ctrl-C's KeyboardInterrupt is raised there). Ignored
    signals stay ignored; nested blocks hold until the outermost one ends; outside the main
    thread (where Python runs no handlers) the block runs as it is.
    """
    if _holding or threading.current_thread() is not threading.main_thread():
        yield
        return
    previous: dict[int, object] = {}
    _holding.append(True)
    try:
        for sig in HELD_SIGNALS:
            handler = signal.getsignal(sig)
            if handler not in (signal.SIG_IGN, None):  # None: set outside Python, left alone
                previous[sig] = signal.signal(sig, _hold)
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        _holding.clear()
        held = list(dict.fromkeys(_held))
        _held.clear()
        for sig in held:
            signal.raise_signal(sig)  # its handler runs here, before the next statement


def stage(name: str) -> None:
    """A named point of saving where a test can stop this process; a no-op otherwise.

    When the environment variable :data:`STAGE_VARIABLE` names this stage, the process
    prints ``wmm-test-stage: <name>`` on stdout and waits (up to a minute) for a signal or a
    line on stdin. A signal's handler raises here, or, inside :func:`deferred_signals`, the
    signal is held and the process goes on; a line lets it go on.
    """
    if os.environ.get(STAGE_VARIABLE) != name:
        return
    print(f"wmm-test-stage: {name}", flush=True, file=sys.stdout)
    deadline = time.monotonic() + 60.0
    while not _held and time.monotonic() < deadline:
        if select.select([sys.stdin], [], [], 0.01)[0]:
            sys.stdin.readline()
            return
