"""Result directories written whole or not at all, under a writer's lock.

Everything goes into a temporary directory beside the target, which then takes the target's
place in one rename (an atomic exchange where the filesystem offers it). A lock beside the
target keeps two writers from mixing; :func:`check_writable` finds a target that can never be
written before a run starts.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import json
import math
import os
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from wmm._files import umask
from wmm._signals import deferred_signals, stage
from wmm.exceptions import InvalidArgumentError, WmmError


class ResultExistsError(WmmError, RuntimeError):
    """Another process is writing the same result directory."""


def _json_scalar(item: object, clean: Callable[[object], object]) -> object:
    """A value that is not a container, as JSON holds it (``clean`` for NumPy's arrays)."""
    if item is None or isinstance(item, (bool, int, str)):
        return item
    if isinstance(item, float):
        return item if math.isfinite(item) else None
    if isinstance(item, np.generic):
        return clean(item.item())
    if isinstance(item, np.ndarray):
        return clean(item.tolist())
    if isinstance(item, os.PathLike):
        return os.fspath(item)
    return repr(item)


def strict_json(value: object, what: str = "value") -> str:
    """Return ``value`` as strict JSON.

    NaN and infinities become null, NumPy scalars and arrays numbers and lists, paths
    strings, and any other value JSON has no type for its ``repr``.

    Args:
        value: What to write.
        what: Its name for the message (``meta``).

    Raises:
        InvalidArgumentError: If ``value`` contains itself, or is nested too deeply.
    """
    inside: set[int] = set()

    def clean(item: object) -> object:
        if isinstance(item, (dict, list, tuple)):
            return container(item)
        return _json_scalar(item, clean)

    def container(item: dict | list | tuple) -> object:
        if id(item) in inside:
            raise InvalidArgumentError(f"{what}: contains itself (a {type(item).__name__} "
                                       "inside itself), which JSON cannot hold")
        inside.add(id(item))
        try:
            if isinstance(item, dict):
                return {str(k): clean(v) for k, v in item.items()}
            return [clean(v) for v in item]
        finally:
            inside.discard(id(item))

    try:
        return json.dumps(clean(value), indent=2, allow_nan=False)
    except RecursionError as exc:
        raise InvalidArgumentError(f"{what}: is nested too deeply to write as JSON") from exc


_HELD: dict[Path, int] = {}


@contextlib.contextmanager
def result_lock(out: str | Path) -> Iterator[None]:
    """Hold the writer's lock of result directory ``out`` (a ``.<name>.lock`` beside it).

    Re-entrant within a process: a command that holds it for a whole run can save inside.

    Raises:
        ResultExistsError: At once, if another process holds it.
    """
    out = Path(out).absolute()
    if out in _HELD:
        _HELD[out] += 1
        try:
            yield
        finally:
            _HELD[out] -= 1
        return
    out.parent.mkdir(parents=True, exist_ok=True)
    lock_path = out.parent / f".{out.name}.lock"
    fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                raise
            raise ResultExistsError(f"--out {str(out)!r}: another wmm process is writing this "
                                    "result directory; wait for it or choose another") from exc
        _HELD[out] = 1
        try:
            yield
        finally:
            del _HELD[out]
    finally:
        os.close(fd)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux ``renameat2``); False where unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_uint]
    return renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b),
                     _RENAME_EXCHANGE) == 0


@contextlib.contextmanager
def staging(out: Path, on_written: Callable[[Path], object] | None = None) -> Iterator[Path]:
    """Yield a temporary directory beside ``out`` that replaces ``out`` on success.

    On any exception (KeyboardInterrupt included) before the rename the temporary directory
    is removed and ``out`` is left as it was. The rename, ``on_written`` and the removal of
    the old result run with signals held (:func:`~wmm._signals.deferred_signals`), so an
    interrupt lands before the new result takes its place or after it has been announced.
    The files get the modes the umask gives normal files.

    Raises:
        InvalidArgumentError: If ``out`` is a symbolic link or something else than a
            directory (it is never followed or replaced).
    """
    _refuse_non_directory(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    stage_dir = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp"))
    try:
        yield stage_dir
        mask = umask()
        os.chmod(stage_dir, 0o777 & ~mask)
        for item in stage_dir.rglob("*"):
            os.chmod(item, (0o777 if item.is_dir() else 0o666) & ~mask)
        with deferred_signals():
            _refuse_non_directory(out)
            old = None
            if out.is_dir():
                if _exchange(stage_dir, out):
                    old = stage_dir  # the old result, now at the temporary name
                else:
                    old = out.with_name(f".{out.name}.{os.getpid()}.old")
                    os.replace(out, old)
                    try:
                        os.replace(stage_dir, out)
                    except BaseException:
                        os.replace(old, out)
                        raise
            else:
                os.replace(stage_dir, out)
            stage("renamed")
            try:
                if on_written is not None:
                    on_written(out)
            finally:
                if old is not None:
                    shutil.rmtree(old, ignore_errors=True)
    finally:
        if stage_dir.exists():
            shutil.rmtree(stage_dir, ignore_errors=True)


def _refuse_non_directory(out: Path) -> None:
    try:
        mode = os.lstat(out).st_mode
    except FileNotFoundError:
        return
    except OSError as exc:
        raise InvalidArgumentError(f"--out {str(out)!r}: cannot write there: "
                                   f"{exc.strerror or exc}") from exc
    if stat.S_ISLNK(mode):
        raise InvalidArgumentError(
            f"--out {str(out)!r}: is a symbolic link (to {os.readlink(out)!r}); a result "
            "directory is replaced whole, which would replace the link: give the directory "
            "itself, or remove the link")
    if not stat.S_ISDIR(mode):
        raise InvalidArgumentError(f"--out {str(out)!r}: exists and is not a directory")


#: What wmm's temporary names beside a result directory add to its name (``.<name>.`` and
#: ``XXXXXXXX.tmp``) [bytes].
_NAME_OVERHEAD = 14


def check_writable(out: str | Path) -> None:
    """Check, before a run starts, that result directory ``out`` can be written.

    Refused: a path that names no directory of its own (``.``, ``/``, ``x/..``), a symbolic
    link (never followed), a non-directory, an existing directory whose old result could
    not be replaced (not writable, immutable), a name too long for the temporary names
    beside it, and a parent that cannot be created or written.

    Raises:
        InvalidArgumentError: Naming the path and the reason.
    """
    out = Path(out)
    if out.name in ("", ".", ".."):
        raise InvalidArgumentError(
            f"--out {str(out)!r}: names no directory of its own (it is the current, a parent "
            "or the root directory), which a result would replace whole; give a new or a "
            "result directory, e.g. runs/paper")
    length, limit = len(os.fsencode(out.name)), _name_limit(out.parent)
    if length + _NAME_OVERHEAD > limit:
        raise InvalidArgumentError(
            f"--out {str(out)!r}: its name is {length} bytes long; at most "
            f"{limit - _NAME_OVERHEAD} (the filesystem's {limit}, less {_NAME_OVERHEAD} for "
            "the temporary names beside it)")
    _refuse_non_directory(out)
    if out.is_dir() and not os.access(out, os.W_OK | os.X_OK):
        raise InvalidArgumentError(
            f"--out {str(out)!r}: holds files that cannot be replaced (the directory is not "
            "writable, or immutable); give another directory")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        probe = tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
        os.rmdir(probe)
    except OSError as exc:
        raise InvalidArgumentError(f"--out {str(out)!r}: cannot write there: "
                                   f"{exc.strerror or exc}") from exc


def _name_limit(directory: Path) -> int:
    """The longest file name [bytes] on the filesystem of ``directory``.

    Asked of its nearest existing parent while it does not exist; 255 where none says.
    """
    for place in (directory, *directory.absolute().parents):
        try:
            return os.pathconf(place, "PC_NAME_MAX")
        except (OSError, ValueError):
            continue
    return 255
