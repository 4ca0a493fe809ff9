"""The ``wmm`` command line: simulate, animate, view, info, scenarios, sweep, sweep-report.

This module imports only the standard library: :func:`run` (the console script, and
``python -m wmm``) holds SIGINT, SIGTERM and SIGHUP while the commands load (Pinocchio,
SciPy, the native core take a second or two, and a signal raised inside a C extension's
initialisation can abort the interpreter), and ends in one line if one came. The click group
itself is :data:`main`, imported on first use.
"""

from __future__ import annotations

import importlib
import signal
import sys
from typing import Any

#: The signals held while the command line loads.
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def run() -> None:
    """Run the ``wmm`` command line; an interrupt while it loads ends it in one line."""
    held: list[int] = []
    previous: dict[int, Any] = {}
    sig: int
    try:
        try:
            for sig in SIGNALS:
                if signal.getsignal(sig) not in (signal.SIG_IGN, None):
                    previous[sig] = signal.signal(sig, lambda signum, _: held.append(signum))
            commands = importlib.import_module("wmm.cli.commands")
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        commands.install_signal_handlers()
        if held:
            raise KeyboardInterrupt("Ctrl-C" if held[0] == signal.SIGINT
                                    else signal.Signals(held[0]).name)
    except KeyboardInterrupt as exc:
        sys.stderr.write(f"error: interrupted by {str(exc) or 'Ctrl-C'} while wmm was "
                         "starting; nothing was run\n")
        raise SystemExit(1) from None
    with_working_directory()
    commands.main()


def with_working_directory() -> None:
    """Put the working directory at the end of ``sys.path``.

    ``--controller mylab:Impedance`` (and a study's ``controllers``, a scenario's
    ``module:attr``) then import ``mylab.py`` of the folder the command runs in, as
    ``python -m wmm`` would; last, so it never shadows an installed package. The local Dask
    cluster's workers start with this ``sys.path``.
    """
    import os

    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.append(cwd)


def __getattr__(name: str) -> Any:
    if name.startswith("__"):
        raise AttributeError(name)
    commands = importlib.import_module("wmm.cli.commands")
    try:
        return getattr(commands, name)
    except AttributeError:
        raise AttributeError(f"module 'wmm.cli' has no attribute {name!r}") from None
