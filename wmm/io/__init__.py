"""Records and their views: results written whole or not at all, figures, meshcat, limits.

The simulation writes a :class:`Result`; everything here reads one and never recomputes the
dynamics.
"""

from wmm.io.result import Result

__all__ = ["Result"]
