"""The paper's task-space computed-torque law, eq. (10), through the reduced model."""

from __future__ import annotations

import numpy as np

from controllers.base import TaskSpaceController
from wmm._validation import as_positive_gains
from wmm.dynamics import factor_task_jacobian
from wmm.robot import MobileManipulator
from wmm.trajectories import Trajectory


class TaskSpaceComputedTorque(TaskSpaceController):
    r"""Task-space computed torque (eq. 10 with the corrections of MODEL.md).

    .. math::

        \tau = \bar H J^{-1} (\ddot x_d - K_d \dot e - K_p e - \dot J \nu)
               + \bar C \nu + \bar G, \qquad e = x - x_d,

    so that with an exact model the task error obeys
    :math:`\ddot e + K_d \dot e + K_p e = 0`.

    Args:
        robot: The robot (its model is the controller's model).
        trajectory: Desired ``traj(t) -> (xd, xd_dot, xd_ddot)``.
        kp: Proportional gains [1/s^2], a scalar or one per task coordinate.
        kd: Derivative gains [1/s], a scalar or one per task coordinate.

    Raises:
        InvalidArgumentError: If a gain is not positive and finite or has the wrong size.
    """

    name = "computed-torque"

    def __init__(self, robot: MobileManipulator, trajectory: Trajectory,
                 kp: float | np.ndarray = 4.0, kd: float | np.ndarray = 4.0) -> None:
        super().__init__(robot, trajectory)
        self.kp = as_positive_gains("kp", kp, robot.task_dim)
        self.kd = as_positive_gains("kd", kd, robot.task_dim)

    def __call__(self, t: float, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """Return ``tau`` [N m] at time ``t`` and state ``(q, nu)``.

        Raises:
            SingularJacobianError: If J is singular or too ill-conditioned.
        """
        terms = self.robot.control_terms(q, nu)
        xd, xd_dot, xd_ddot = self.reference(t)
        e = terms.x - xd
        e_dot = terms.J @ nu - xd_dot
        task_acceleration = xd_ddot - self.kd * e_dot - self.kp * e - terms.Jdot_nu
        factors = factor_task_jacobian(terms.J, self.robot.max_condition)
        return terms.H @ factors.solve(task_acceleration) + terms.h
