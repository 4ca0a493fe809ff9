"""A run's progress reports: a bar, or a callback, about every 1 % of the steps."""

from __future__ import annotations

import contextlib
from collections.abc import Callable


class Progress:
    """``report(step)`` about every 1 % of the steps (``report.close()`` at the end).

    A report that raises an Exception (a callback's bug) does not stop the run, which owes
    nothing to it: reports stop, and :attr:`error` keeps the exception for the run's status.
    Ctrl-C and SIGTERM (BaseExceptions) stop the run as anywhere else.
    """

    def __init__(self, progress: bool | Callable[[int, int], None], steps: int) -> None:
        self.steps, self.every = steps, max(1, steps // 100)
        self.error: Exception | None = None
        self._bar = None
        self._callback: Callable[[int, int], None] | None = None
        if callable(progress):
            self._callback = progress
        elif progress is not False:
            from tqdm import tqdm

            self._bar = tqdm(total=steps, unit="step", desc="simulating", leave=False,
                             disable=None)
        self.silent = self._bar is None and self._callback is None

    def __call__(self, step: int) -> None:
        """Report ``step`` if it is one of the reported ones."""
        if self.silent or not (step % self.every == 0 or step == self.steps):
            return
        try:
            if self._callback is not None:
                self._callback(step, self.steps)
            else:
                assert self._bar is not None  # not silent, no callback: the bar
                self._bar.n = step
                self._bar.refresh()
        except Exception as exc:
            self.error, self.silent = exc, True

    def close(self) -> None:
        """Close the bar."""
        if self._bar is not None:
            with contextlib.suppress(Exception):
                self._bar.close()

    def describe(self, message: str, failed: bool) -> str:
        """``message`` with what the report raised, if it did."""
        if self.error is None:
            return message
        what = "progress callback" if self._callback is not None else "progress bar"
        note = f"the {what} raised {type(self.error).__name__}: {self.error}"
        return f"{message}; {note} earlier" if failed else (
            f"{note}; the run went on to its end without progress reports")


__all__ = ["Progress"]
