"""The paper's task-space computed-torque law, eq. (10), through the reduced model."""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from controllers.base import TaskSpaceController
from wmm._validation import as_positive_gains, as_vector, check_positive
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

    For a redundant robot (more independent velocities than task rows) ``J^{-1}`` becomes the
    dynamically consistent generalized inverse :math:`J^\# = \bar H^{-1} J^T \Lambda`,
    :math:`\Lambda = (J \bar H^{-1} J^T)^{-1}`, and a null-space torque damps the self-motion:

    .. math::

        \tau = J^T \Lambda (a - J \bar H^{-1} \tau_0) + \bar C \nu + \bar G + \tau_0,
        \qquad \tau_0 = -\bar H K_{null} \nu,

    with ``a`` the task acceleration command above; ``tau_0`` does not reach the task. With a
    ``posture`` (joint positions ``theta_ref``), the null space also pulls the joints there:
    :math:`\tau_0 = -\bar H (K_{null} \nu + K_{posture} (\theta - \theta_{ref}))`, the wheel
    entries left out. A posture midway in the joint ranges keeps the arm from its limits.

    Args:
        robot: The robot (its model is the controller's model).
        trajectory: Desired ``traj(t) -> (xd, xd_dot, xd_ddot)``.
        kp: Proportional gains [1/s^2], a scalar or one per task coordinate.
        kd: Derivative gains [1/s], a scalar or one per task coordinate.
        null_damping: Null-space damping K_null [1/s] of a redundant robot.
        posture: Joint positions ``theta_ref`` (the paper coordinates after ``phi``) the
            null space pulls towards [rad, m]; None for damping only.
        posture_gain: K_posture [1/s^2].

    Raises:
        InvalidArgumentError: If a gain is not positive and finite or has the wrong size.
    """

    name = "computed-torque"

    def __init__(self, robot: MobileManipulator, trajectory: Trajectory,
                 kp: float | np.ndarray = 4.0, kd: float | np.ndarray = 4.0,
                 null_damping: float = 2.0, posture: np.ndarray | None = None,
                 posture_gain: float = 1.0) -> None:
        super().__init__(robot, trajectory)
        self.kp = as_positive_gains("kp", kp, robot.task_dim)
        self.kd = as_positive_gains("kd", kd, robot.task_dim)
        self.null_damping = check_positive("null_damping", null_damping)
        self.redundant = robot.nu_size > robot.task_dim
        self.posture = (None if posture is None
                        else as_vector("posture", posture, robot.paper_size - 3))
        self.posture_gain = check_positive("posture_gain", posture_gain)

    def compute(self, t: float, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """Return ``tau`` [N m] at time ``t`` and state ``(q, nu)``.

        Raises:
            SingularJacobianError: If J is singular or too ill-conditioned.
        """
        H, h, x, J, drift = self.robot.workspace.control_terms(q, nu)
        xd, xd_dot, xd_ddot = self.reference(t)
        command = xd_ddot - self.kd * (J.dot(nu) - xd_dot) - self.kp * (x - xd) - drift
        if not self.redundant:
            factors = factor_task_jacobian(J, self.robot.max_condition)
            return H.dot(factors.solve(command)) + h
        acceleration0 = nu * -self.null_damping
        if self.posture is not None:
            theta = self.robot.paper_from_configurations(q[None])[0, 3:]
            acceleration0[2:] -= self.posture_gain * (theta - self.posture)
        tau0 = H.dot(acceleration0)
        chol, info = lapack.dpotrf(H)
        if info != 0:
            raise np.linalg.LinAlgError(f"Hbar is not positive definite (LAPACK potrf {info})")
        H_inv_JT, _ = lapack.dpotrs(chol, J.T)  # Hbar^-1 J^T
        inverse_lambda = J.dot(H_inv_JT)
        factors = factor_task_jacobian(inverse_lambda, self.robot.max_condition ** 2)
        return J.T.dot(factors.solve(command - H_inv_JT.T.dot(tau0))) + h + tau0
