"""Kinematic resolved-rate control tracked by a joint velocity loop."""

from __future__ import annotations

import numpy as np

from controllers.base import TaskSpaceController
from wmm._validation import as_positive_gains
from wmm.dynamics import terms
from wmm.dynamics.state import State
from wmm.model.robot import MobileManipulator
from wmm.tasks import TaskStack
from wmm.trajectories import Trajectory


class ResolvedRate(TaskSpaceController):
    r"""Resolved-rate control: a velocity reference from the kinematics, a velocity loop.

    With ``\dot e = J \nu - r`` (``r = \dot x_d`` for positions):

    .. math::

        \nu_{ref} = J^{-1} (r - K e), \qquad
        \tau = \bar H K_v (\nu_{ref} - \nu) + \bar G .

    The classical kinematic scheme, its velocity loop weighted by the model's inertia: each
    joint's loop has the bandwidth ``K_v`` [1/s] whatever its inertia (a wrist's 1e-6 kg m^2
    or a platform's), and stays stable at the control period on a plant whose joints carry
    more inertia than the model (MuJoCo's wheels, whose own spin inertia alone turns a wheel
    that slips: ``K_v dt Hbar_jj / I_wheel < 2``, 1.4 for the paper's robot at the default
    20 /s, 1 ms and 1 kg wheels). For a redundant robot ``J^{-1}`` is the least-norm right
    inverse ``J^T (J J^T)^{-1}``.

    Args:
        robot: The robot.
        trajectory: Desired ``traj(t) -> (xd, xd_dot, xd_ddot)``.
        kp: Task position gain K [1/s], a scalar or one per task row.
        kd: Velocity-loop bandwidth K_v [1/s], a scalar or one per independent velocity.
        tasks: The task stack; the paper's when None.
    """

    name = "resolved-rate"
    parameter_names = ("kp", "kd")

    def __init__(self, robot: MobileManipulator, trajectory: Trajectory,
                 kp: float | np.ndarray = 2.0, kd: float | np.ndarray = 20.0,
                 tasks: TaskStack | None = None) -> None:
        super().__init__(robot, trajectory, tasks)
        self.kp = as_positive_gains("kp", kp, self.dim)
        self.kd = as_positive_gains("kd", kd, robot.nu_size)

    def compute(self, t: float, state: State) -> np.ndarray:
        """Return ``tau`` [N m] at time ``t`` and ``state``.

        Raises:
            SingularJacobianError: If J (or ``J J^T``) is singular or too ill-conditioned.
        """
        task = self.tasks.compute(state, t)
        J = task.jacobian
        rate = (J.dot(state.nu) - task.error_rate) - self.kp * task.error
        if J.shape[0] == J.shape[1]:
            nu_ref = terms.factor_task_jacobian(J, self.robot.max_condition).solve(rate)
        else:  # redundant: the least-norm rates J^T (J J^T)^-1 rate
            factors = terms.factor_task_jacobian(J.dot(J.T), self.robot.max_condition ** 2,
                                                 "J J^T")
            nu_ref = J.T.dot(factors.solve(rate))
        return terms.mass_matrix(state).dot(self.kd * (nu_ref - state.nu)) + terms.gravity(state)
