"""Task-space PD with gravity compensation: the model-light classical alternative."""

from __future__ import annotations

import numpy as np

from controllers.base import TaskSpaceController
from wmm._validation import as_positive_gains
from wmm.dynamics import terms
from wmm.dynamics.state import State
from wmm.model.robot import MobileManipulator
from wmm.tasks import TaskStack
from wmm.trajectories import Trajectory


class TaskSpacePDGravity(TaskSpaceController):
    r"""Task-space PD plus gravity compensation.

    .. math::

        \tau = J^T (-K_p e - K_d \dot e) + \bar G .

    Only ``J`` and ``Gbar`` of the model are used; the inertial and velocity terms are not
    compensated, so the error does not follow a linear ODE.

    Args:
        robot: The robot.
        trajectory: Desired ``traj(t) -> (xd, xd_dot, xd_ddot)``.
        kp: Stiffness [N/m] (N m/rad on orientation rows), a scalar or one per task row.
        kd: Damping [N s/m], a scalar or one per task row.
        tasks: The task stack; the paper's when None.
    """

    name = "pd-gravity"
    parameter_names = ("kp", "kd")

    def __init__(self, robot: MobileManipulator, trajectory: Trajectory,
                 kp: float | np.ndarray = 400.0, kd: float | np.ndarray = 200.0,
                 tasks: TaskStack | None = None) -> None:
        super().__init__(robot, trajectory, tasks)
        self.kp = as_positive_gains("kp", kp, self.dim)
        self.kd = as_positive_gains("kd", kd, self.dim)

    def compute(self, t: float, state: State) -> np.ndarray:
        """Return ``tau`` [N m] at time ``t`` and ``state``."""
        task = self.tasks.compute(state, t)
        force = -self.kp * task.error - self.kd * task.error_rate
        return task.jacobian.T.dot(force) + terms.gravity(state)
