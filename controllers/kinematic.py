"""Kinematic resolved-rate control tracked by a joint velocity loop."""

from __future__ import annotations

import numpy as np

from controllers.base import TaskSpaceController
from wmm._validation import as_positive_gains
from wmm.dynamics import factor_task_jacobian
from wmm.robot import MobileManipulator
from wmm.trajectories import Trajectory


class ResolvedRate(TaskSpaceController):
    r"""Resolved-rate control: a velocity reference from the kinematics, a velocity loop.

    .. math::

        \nu_{ref} = J^{-1} (\dot x_d - K e), \qquad
        \tau = K_v (\nu_{ref} - \nu) + \bar G .

    The classical kinematic scheme: the dynamics enter only through gravity compensation.
    For a redundant robot ``J^{-1}`` is the least-norm right inverse ``J^T (J J^T)^{-1}``.

    Args:
        robot: The robot.
        trajectory: Desired ``traj(t) -> (xd, xd_dot, xd_ddot)``.
        kp: Task position gain K [1/s], a scalar or one per task coordinate.
        kd: Velocity-loop gain K_v [N m s/rad], a scalar or one per independent velocity.
    """

    name = "kinematic"

    def __init__(self, robot: MobileManipulator, trajectory: Trajectory,
                 kp: float | np.ndarray = 2.0, kd: float | np.ndarray = 20.0) -> None:
        super().__init__(robot, trajectory)
        self.kp = as_positive_gains("kp", kp, robot.task_dim)
        self.kd = as_positive_gains("kd", kd, robot.nu_size)

    def compute(self, t: float, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """Return ``tau`` [N m] at time ``t`` and state ``(q, nu)``.

        Raises:
            SingularJacobianError: If J is singular or too ill-conditioned.
        """
        task = self.robot.workspace.task(q, nu)
        xd, xd_dot, _ = self.reference(t)
        rate = xd_dot - self.kp * (task.x - xd)
        J = task.J
        if J.shape[0] == J.shape[1]:
            nu_ref = factor_task_jacobian(J, self.robot.max_condition).solve(rate)
        else:  # redundant: the least-norm rates J^T (J J^T)^-1 rate
            factors = factor_task_jacobian(J.dot(J.T), self.robot.max_condition ** 2)
            nu_ref = J.T.dot(factors.solve(rate))
        return self.kd * (nu_ref - nu) + self.robot.workspace.gravity(q)
