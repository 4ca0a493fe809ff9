"""The paper's task-space computed-torque law, eq. (10), through the reduced model."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from scipy.linalg import lapack

from controllers.base import TaskSpaceController
from wmm._validation import as_positive_gains, as_vector, check_positive
from wmm.dynamics import terms
from wmm.dynamics.state import State
from wmm.model.robot import MobileManipulator
from wmm.specs import LawKind, LawSpec, gains
from wmm.tasks import TaskStack
from wmm.trajectories import Trajectory


class TaskSpaceComputedTorque(TaskSpaceController):
    r"""Task-space computed torque (eq. 10, with the corrections of ``docs/model.md``).

    With the stack's error ``e``, ``\dot e = J \nu - r`` and ``\ddot e = J \dot\nu + b``,

    .. math::

        \tau = \bar H J^{-1} (-K_d \dot e - K_p e - b) + \bar C \nu + \bar G ,

    so that with an exact model every task row obeys :math:`\ddot e + K_d \dot e + K_p e = 0`.
    For the paper's stack, ``b = \dot J \nu - \ddot x_d`` and this is eq. (10).

    For a redundant robot (more independent velocities than task rows) ``J^{-1}`` becomes the
    dynamically consistent generalized inverse :math:`J^\# = \bar H^{-1} J^T \Lambda`,
    :math:`\Lambda = (J \bar H^{-1} J^T)^{-1}`, and a null-space torque damps the self-motion:

    .. math::

        \tau = J^T \Lambda (a - J \bar H^{-1} \tau_0) + \bar C \nu + \bar G + \tau_0,
        \qquad \tau_0 = -\bar H K_{null} \nu,

    with ``a`` the task acceleration command above; ``tau_0`` does not reach the task. With a
    ``posture`` (joint positions ``theta_ref``), the null space also pulls the joints there:
    :math:`\tau_0 = -\bar H (K_{null} \nu + K_{posture} (\theta - \theta_{ref}))`, the wheel
    entries left out.

    Args:
        robot: The robot (its model is the controller's model).
        trajectory: Desired ``traj(t) -> (xd, xd_dot, xd_ddot)`` of the stack's position rows.
        kp: Proportional gains [1/s^2], a scalar or one per task row.
        kd: Derivative gains [1/s], a scalar or one per task row.
        tasks: The task stack; the paper's ``[FramePosition(E), PlanarPoint(C)]`` when None.
        null_damping: Null-space damping K_null [1/s] of a redundant robot (default 2).
        posture: Joint positions ``theta_ref`` (the paper coordinates after ``phi``) the
            null space pulls towards [rad, m]; None for damping only.
        posture_gain: K_posture [1/s^2] (default 1).

    Raises:
        InvalidArgumentError: If a gain is not positive and finite or has the wrong size.
        SingularJacobianError: (when called) If the 1-norm condition number of J, or of
            ``J Hbar^-1 J^T`` on a redundant robot, exceeds ``robot.max_condition`` (its
            square for ``J Hbar^-1 J^T``, whose condition is about J's squared).
    """

    name = "computed-torque"
    parameter_names: tuple[str, ...] = ("kp", "kd", "null_damping", "posture", "posture_gain")
    #: The native core's name of this very class (a subclass is native only if it sets its
    #: own: one that changes the law must not inherit the core's).
    _native_kind: ClassVar[LawKind | None] = "computed_torque"

    def __init__(self, robot: MobileManipulator, trajectory: Trajectory,
                 kp: float | np.ndarray = 4.0, kd: float | np.ndarray = 4.0,
                 tasks: TaskStack | None = None, null_damping: float = 2.0,
                 posture: np.ndarray | None = None, posture_gain: float = 1.0) -> None:
        super().__init__(robot, trajectory, tasks)
        self.kp = as_positive_gains("kp", kp, self.dim)
        self.kd = as_positive_gains("kd", kd, self.dim)
        self.null_damping = check_positive("null_damping", null_damping)
        self.redundant = robot.nu_size > self.dim
        self.posture = (None if posture is None  # a copy: the caller's array stays theirs
                        else as_vector("posture", posture, robot.paper_size - 3).copy())
        self.posture_gain = check_positive("posture_gain", posture_gain)

    def native_spec(self) -> LawSpec | None:
        """The native core's description of this law as it is now (None for a subclass)."""
        kind = type(self).__dict__.get("_native_kind")
        if kind is None:
            return None
        dim = self.tasks.dim
        return LawSpec(kind, kp=gains(self.kp, dim), kd=gains(self.kd, dim),
                       max_condition=float(self.robot.max_condition),
                       null_damping=float(self.null_damping),
                       posture_gain=float(self.posture_gain),
                       posture=None if self.posture is None else np.array(self.posture),
                       **self._native_extras())

    def _native_extras(self) -> dict:
        """The fields of :class:`~wmm.specs.LawSpec` a variant of the law adds."""
        return {}

    def acceleration_command(self, t: float, state: State) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(J, a)`` with ``a = -K_d edot - K_p e - b``: the law asks ``J nudot = a``."""
        task = self.tasks.compute(state, t)
        return task.jacobian, -self.kd * task.error_rate - self.kp * task.error - task.drift

    def compute(self, t: float, state: State) -> np.ndarray:
        """Return ``tau`` [N m] at time ``t`` and ``state``.

        Raises:
            SingularJacobianError: If J (or ``J Hbar^-1 J^T``) is singular or too
                ill-conditioned.
        """
        J, command = self.acceleration_command(t, state)
        return self.torque(state, J, command, terms.mass_matrix(state), terms.bias(state))

    def torque(self, state: State, J: np.ndarray, command: np.ndarray, H: np.ndarray,
               h: np.ndarray) -> np.ndarray:
        """Return the torque that gives ``J nudot = command`` on the model ``H nudot + h``.

        The square law ``H J^-1 command + h``, or the dynamically consistent inverse with the
        null-space torque of a redundant robot (see the class).
        """
        if not self.redundant:
            factors = terms.factor_task_jacobian(J, self.robot.max_condition)
            return H.dot(factors.solve(command)) + h
        return self._redundant(state, H, h, J, command)

    def _redundant(self, state: State, H: np.ndarray, h: np.ndarray, J: np.ndarray,
                   command: np.ndarray) -> np.ndarray:
        acceleration0 = state.nu * -self.null_damping
        if self.posture is not None:
            theta = self.robot.coordinates.paper_from_configurations(state.q[None])[0, 3:]
            acceleration0[2:] -= self.posture_gain * (theta - self.posture)
        tau0 = H.dot(acceleration0)
        chol, info = lapack.dpotrf(H)
        if info != 0:
            raise np.linalg.LinAlgError(f"Hbar is not positive definite (LAPACK potrf {info})")
        H_inv_JT, _ = lapack.dpotrs(chol, J.T)  # Hbar^-1 J^T
        inverse_lambda = J.dot(H_inv_JT)
        factors = terms.factor_task_jacobian(inverse_lambda, self.robot.max_condition ** 2,
                                             "J Hbar^-1 J^T")
        return J.T.dot(factors.solve(command - H_inv_JT.T.dot(tau0))) + h + tau0
