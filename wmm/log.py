"""The ``wmm`` logger: notices a run or a part gives on its way (a fallback, an added mass).

Library code never prints: it logs here, and the command line shows these records as
``note: ...`` lines on stderr. A program of one's own sees them through :mod:`logging`
(``logging.basicConfig(level=logging.INFO)``), or not at all by default.
"""

from __future__ import annotations

import logging

#: The package's logger.
logger = logging.getLogger("wmm")
logger.addHandler(logging.NullHandler())


def notice(message: str) -> None:
    """Log a notice: something the user may want to know, that changes no result."""
    logger.info(message)


__all__ = ["logger", "notice"]
