"""The controller interface the loop calls: joint torques from time and a state.

A controller reads a :class:`~wmm.dynamics.state.State`, the terms and its tasks, and returns
torques. It never integrates and never sees the plant's truth. The loop builds one validated
state per control step and calls :meth:`Controller.compute`; anyone else calls it as
``tau = controller(t, q, nu)``. The laws themselves live in the ``controllers`` package.
"""

from __future__ import annotations

import abc
from typing import TYPE_CHECKING

import numpy as np

from wmm.dynamics.state import State
from wmm.specs import LawSpec

if TYPE_CHECKING:
    from wmm.model.robot import MobileManipulator


class Controller(abc.ABC):
    """A feedback law ``tau = controller(t, q, nu)``.

    ``q`` is Pinocchio's configuration ``(nq,)``, ``nu`` the independent velocities
    ``(nu_size,)``; the result is ``tau = [tau_R, tau_L, joint torques]`` [N m] (or [N] for
    prismatic joints).

    Attributes:
        name: Short name used by the command line and in reports.
        robot: The model the law reads (it may differ from the plant's truth).
        stateful: Whether the law keeps state between calls (an integrator, an observer):
            it then runs once per control period only, never inside integrator stages.
    """

    name: str = "controller"
    robot: MobileManipulator | None = None
    stateful: bool = False

    @abc.abstractmethod
    def compute(self, t: float, state: State) -> np.ndarray:
        """Return the torques at time ``t`` [s] and a validated state of :attr:`robot`."""

    #: Names of the attributes :meth:`parameters` reports (gains).
    parameter_names: tuple[str, ...] = ()

    def parameters(self) -> dict:
        """Return the law's parameters (its gains) as JSON-ready values, for the record."""
        out = {}
        for name in self.parameter_names:
            value = getattr(self, name, None)
            out[name] = value.tolist() if isinstance(value, np.ndarray) else value
        return out

    def native_spec(self) -> LawSpec | None:
        """The native core's description of this law as it is now, or None if it has none.

        A law the core does not implement returns None (the default): its runs keep to the
        Python loop.
        """
        return None

    def observe(self) -> dict[str, np.ndarray]:
        """Return the law's internal estimates now (recorded as series once per sample)."""
        return {}

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Forget what earlier calls left (a run starts); the loop calls it first."""

    def __call__(self, t: float, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """Return the torques at time ``t`` [s] and state ``(q, nu)``, validated first.

        Raises:
            InvalidArgumentError: If ``q`` or ``nu`` has a wrong shape, a non-finite value,
                or a cos/sin pair that is not unit length.
        """
        assert self.robot is not None  # a law is called on its robot
        return self.compute(float(t), State(self.robot, q, nu))
