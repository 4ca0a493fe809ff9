"""States and the terms of the nonholonomic dynamics: a state in, numbers out.

No time, no gains, no plant: :class:`State` holds ``(q, nu)`` and its own kinematics pass,
:mod:`wmm.dynamics.terms` the reduced model (8), forward dynamics and the operational space.
"""

from wmm.dynamics import terms
from wmm.dynamics.state import State

__all__ = ["State", "terms"]
