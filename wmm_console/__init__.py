"""The ``wmm`` console script: :func:`wmm.cli.main`, its imports included.

Importing :mod:`wmm.cli` takes a second or two (Pinocchio, SciPy, the native core): Ctrl-C
then would end in a traceback, and a signal whose handler raises inside a C extension's
initialisation can abort the interpreter. This package imports only the standard library
(``wmm`` is a package whose import is that second): it holds SIGINT, SIGTERM and SIGHUP while
:mod:`wmm.cli` loads, and ends the command in one line if one came.
"""

from __future__ import annotations

import signal
import sys

#: The signals held while the command line loads.
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def main() -> None:
    """Run the ``wmm`` command line; an interrupt while it loads ends it in one line."""
    held: list[int] = []
    previous: dict[int, object] = {}
    try:
        try:
            for sig in SIGNALS:
                if signal.getsignal(sig) not in (signal.SIG_IGN, None):
                    previous[sig] = signal.signal(sig, lambda signum, _: held.append(signum))
            from wmm import cli
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        cli._install_signal_handlers()
        if held:
            raise KeyboardInterrupt("Ctrl-C" if held[0] == signal.SIGINT
                                    else signal.Signals(held[0]).name)
    except KeyboardInterrupt as exc:
        sys.stderr.write(f"error: interrupted by {str(exc) or 'Ctrl-C'} while wmm was "
                         "starting; nothing was run\n")
        raise SystemExit(1) from None
    cli.main()
