"""Task-space PD with gravity compensation: the model-light classical alternative."""

from __future__ import annotations

import numpy as np

from controllers.base import TaskSpaceController
from wmm._validation import as_positive_gains
from wmm.robot import MobileManipulator
from wmm.trajectories import Trajectory


class TaskSpacePDGravity(TaskSpaceController):
    r"""Task-space PD plus gravity compensation.

    .. math::

        \tau = J^T (-K_p e - K_d \dot e) + \bar G, \qquad e = x - x_d .

    Only ``J`` and ``Gbar`` of the model are used; the inertial and velocity terms are not
    compensated, so the error does not follow a linear ODE.

    Args:
        robot: The robot.
        trajectory: Desired ``traj(t) -> (xd, xd_dot, xd_ddot)``.
        kp: Stiffness [N/m], a scalar or one per task coordinate.
        kd: Damping [N s/m], a scalar or one per task coordinate.
    """

    name = "pd-gravity"

    def __init__(self, robot: MobileManipulator, trajectory: Trajectory,
                 kp: float | np.ndarray = 400.0, kd: float | np.ndarray = 200.0) -> None:
        super().__init__(robot, trajectory)
        self.kp = as_positive_gains("kp", kp, robot.task_dim)
        self.kd = as_positive_gains("kd", kd, robot.task_dim)

    def compute(self, t: float, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """Return ``tau`` [N m] at time ``t`` and state ``(q, nu)``."""
        task = self.robot.workspace.task(q, nu)
        xd, xd_dot, _ = self.reference(t)
        force = -self.kp * (task.x - xd) - self.kd * (task.J @ nu - xd_dot)
        return task.J.T @ force + self.robot.workspace.gravity(q)
