"""The controller interface: joint torques from time and state."""

from __future__ import annotations

import abc

import numpy as np

from wmm.robot import MobileManipulator
from wmm.trajectories import Reference, Trajectory, evaluate


class Controller(abc.ABC):
    """A feedback law ``tau = controller(t, q, nu)``.

    ``q`` is Pinocchio's configuration ``(nq,)``, ``nu`` the independent velocities
    ``(nu_size,)``; the result is ``tau = [tau_R, tau_L, joint torques]`` [N m] (or [N] for
    prismatic joints). A controller reads terms and a trajectory; it never integrates.
    """

    #: Short name used by the command line and in reports.
    name: str = "controller"

    @abc.abstractmethod
    def compute(self, t: float, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """Return the torques at time ``t`` [s] and a state the caller has validated.

        The simulator calls this directly in its loop; use :meth:`__call__` otherwise.
        """

    def __call__(self, t: float, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """Return the torques at time ``t`` [s] and state ``(q, nu)``, checked first.

        Raises:
            InvalidArgumentError: If ``q`` or ``nu`` has a wrong shape, a non-finite value,
                or a cos/sin pair that is not unit length.
        """
        robot = getattr(self, "robot", None)
        if robot is not None:
            q, nu = robot.check_state(q, nu)
        return self.compute(float(t), q, nu)


class TaskSpaceController(Controller):
    """A controller that tracks a task trajectory ``x_d(t)`` on a given robot.

    Attributes:
        robot: The robot whose terms the law reads.
        trajectory: The desired ``traj(t) -> (xd, xd_dot, xd_ddot)``.
    """

    def __init__(self, robot: MobileManipulator, trajectory: Trajectory) -> None:
        self.robot = robot
        self.trajectory = trajectory
        evaluate(trajectory, 0.0, robot.task_dim)  # fail early on a malformed trajectory

    def reference(self, t: float) -> Reference:
        """Return the checked ``(xd, xd_dot, xd_ddot)`` at time ``t``."""
        return evaluate(self.trajectory, t, self.robot.task_dim)
