"""Signals that wait for safe points, and the named points where tests stop a process."""

from __future__ import annotations

import contextlib
import os
import select
import signal
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

#: The signals :func:`deferred_signals` holds: Ctrl-C, and the two the CLI ends a run on.
HELD_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: The environment variable naming the :func:`stage` a test stops a child process at.
STAGE_VARIABLE = "WMM_TEST_STAGE"

_held: list[int] = []
_holding: list[bool] = []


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
    previous: dict[int, Any] = {}  # what signal.signal returned: a handler, SIG_DFL, SIG_IGN
    sig: int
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
