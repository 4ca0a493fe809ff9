"""The plant seam: physics that owns the true state and advances it under torques."""

from __future__ import annotations

import abc
from typing import TYPE_CHECKING, ClassVar

import numpy as np

if TYPE_CHECKING:
    from wmm.model.robot import MobileManipulator


class Plant(abc.ABC):
    """Physics that owns the true state of one robot.

    The loop resets it to the initial state, then alternates :meth:`step` (torques held over
    a control period) and reading the true state, in the robot's coordinates: ``q`` and the
    independent velocities ``nu``. A plant never sees the controller; the actuator is the
    only way torques reach it and the sensor the only way the controller sees it.

    Attributes:
        robot: The robot whose coordinates the plant reports in (the truth).
        continuous: Whether :meth:`step` also accepts a torque function
            ``tau(t, q, nu)`` evaluated inside the step (continuous-time control).
    """

    robot: MobileManipulator
    continuous: ClassVar[bool] = False

    @abc.abstractmethod
    def reset(self, q0: np.ndarray, nu0: np.ndarray) -> None:
        """Start at ``(q0, nu0)`` and time 0."""

    @abc.abstractmethod
    def step(self, tau: np.ndarray, dt: float) -> None:
        """Advance the true state by ``dt`` [s] under the torques ``tau`` [N m], held.

        Raises:
            FloatingPointError: If the state stops being finite (the run diverged).
        """

    @property
    @abc.abstractmethod
    def q(self) -> np.ndarray:
        """The true configuration (a read-only array)."""

    @property
    @abc.abstractmethod
    def nu(self) -> np.ndarray:
        """The true independent velocities (a read-only array)."""

    def native_spec(self) -> dict | None:
        """The native loop's fields of this plant (``RunSpec``), or None if it has none."""
        return None

    def checks(self) -> dict:
        """Return the plant's run checks for the result's metadata (e.g. slip)."""
        return {}

    def observe(self) -> dict[str, np.ndarray]:
        """Return what the plant knows beyond ``(q, nu)`` now: slip, contact forces...

        The loop records each entry as a series, once per sample.
        """
        return {}
