"""The sensor seam: what the controller sees of the true state.

A sensor turns the plant's true ``(q, nu)`` at time ``t`` into the measured ``(q, nu)`` the
controller receives. :class:`ExactSensor`, the default, passes the truth through.
"""

from __future__ import annotations

import abc

import numpy as np


class Sensor(abc.ABC):
    """Turns the true state into the measured one, once per control period."""

    def reset(self, steps: int, dt: float) -> None:  # noqa: B027 - optional hook
        """Prepare for a run of ``steps`` control periods of ``dt`` [s]."""

    @abc.abstractmethod
    def measure(self, k: int, q: np.ndarray, nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the measured ``(q, nu)`` at sample ``k`` from the true ones."""

    @property
    def exact(self) -> bool:
        """Whether the measurement is the true state (the loop then records it once)."""
        return False


class ExactSensor(Sensor):
    """The true state, unchanged."""

    def measure(self, k: int, q: np.ndarray, nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(q, nu)`` as they are."""
        return q, nu

    @property
    def exact(self) -> bool:
        """True: the measurement is the truth."""
        return True
