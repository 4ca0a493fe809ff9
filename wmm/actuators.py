"""The actuator seam: how commanded torques become the torques the plant receives.

:class:`ExactActuator`, the default, applies the command as it is.
"""

from __future__ import annotations

import abc

import numpy as np


class Actuator(abc.ABC):
    """Turns the controller's commanded torques into applied ones, once per period."""

    def reset(self, steps: int, dt: float) -> None:  # noqa: B027 - optional hook
        """Prepare for a run of ``steps`` control periods of ``dt`` [s]."""

    @abc.abstractmethod
    def apply(self, k: int, tau: np.ndarray) -> np.ndarray:
        """Return the torques applied over period ``k`` for the command ``tau`` [N m]."""

    @property
    def exact(self) -> bool:
        """Whether the applied torque is the command."""
        return False


class ExactActuator(Actuator):
    """The command, applied unchanged."""

    def apply(self, k: int, tau: np.ndarray) -> np.ndarray:
        """Return ``tau``."""
        return tau

    @property
    def exact(self) -> bool:
        """True: the applied torque is the command."""
        return True
