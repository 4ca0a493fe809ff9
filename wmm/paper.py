r"""The paper's own coordinates, task and terms, as functions of ``(robot, q, nu)``.

Section 2 of the paper writes the robot in ``qp = [x_C, y_C, phi, theta_1 ... theta_n]``
with the task ``x = [x_E, y_E, z_E, x_C, y_C]`` (eq. 4, C a distance d ahead of the axle;
``docs/model.md``). Any :class:`~wmm.model.MobileManipulator` has these coordinates; this
module gives them, the paper's constraint and null space in them, its task with
``J = J_q S`` and ``Jdot nu``, and the operational-space model (9) of that task:

.. math::

    \dot q_p = S_p(q_p)\, \nu, \qquad A(q_p)\, \dot q_p = 0, \qquad
    \dot x = J \nu, \qquad \ddot x = J \dot\nu + \dot J \nu .
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from wmm._validation import as_vector
from wmm.dynamics import terms
from wmm.dynamics.state import State
from wmm.exceptions import InvalidArgumentError
from wmm.tasks import FramePosition, PlanarPoint, TaskStack

if TYPE_CHECKING:
    from wmm.model.robot import MobileManipulator

#: The paper's initial state (section 4): C at (0, -1), phi = pi/2, arm (pi/4, pi/4, pi/3).
PAPER_QP0 = (0.0, -1.0, np.pi / 2, np.pi / 4, np.pi / 4, np.pi / 3)
#: The paper's reported error bounds after the transient, by task name [m].
PAPER_BOUNDS = MappingProxyType({"E": 0.02, "C": 0.001})


# --------------------------------------------------------------------------- coordinates
def q_from_paper(robot: MobileManipulator, qp: np.ndarray,
                 wheel_angles: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """Return Pinocchio's ``q`` for ``qp = [x_C, y_C, phi, joints]`` [m, rad]."""
    return robot.coordinates.q_from_paper(qp, wheel_angles)


def paper_from_q(robot: MobileManipulator, q: np.ndarray) -> np.ndarray:
    """Return the paper's coordinates ``[x_C, y_C, phi, joint positions]`` of ``q``."""
    return robot.coordinates.paper_from_configurations(robot.check_q(q)[None])[0]


def S_paper(robot: MobileManipulator, qp: np.ndarray) -> np.ndarray:
    """Return S in the paper's coordinates ``(paper_size, nu_size)``: ``qpdot = S_p nu``."""
    coordinates = robot.coordinates
    V = coordinates.velocity_from_paper(qp)
    return np.linalg.solve(V, robot.S_matrix[coordinates.nowheel_v()])


def A_paper(robot: MobileManipulator, qp: np.ndarray) -> np.ndarray:
    """Return the paper's constraint ``A(qp)`` ``(1, paper_size)``: ``A qpdot = 0``.

    Minus the platform's lateral velocity at P in the paper's coordinates: the native
    no-sideslip row mapped through ``V(qp)``; ``[sin phi, -cos phi, d, 0, ...]``.
    """
    coordinates = robot.coordinates
    V = coordinates.velocity_from_paper(qp)
    drive = robot.drive
    return -drive.A[drive.lateral_rows][:, coordinates.nowheel_v()] @ V


# --------------------------------------------------------------------------- the task
def paper_stack(robot: MobileManipulator) -> TaskStack:
    """Return the paper's task stack: the end-effector position and the platform point C.

    ``x = [x_E, y_E, z_E, x_C, y_C]`` (eq. 4, with C a distance d ahead of the axle).
    """
    return TaskStack([FramePosition(robot.ee_frame, name="E", title="end effector"),
                      PlanarPoint(robot.c_frame, name="C", title="platform")])


def task(robot: MobileManipulator, q: np.ndarray, nu: np.ndarray) -> terms.TaskKinematics:
    """Return the paper task ``x = [x_E, y_E, z_E, x_C, y_C]``, ``J = J_q S``, ``Jdot nu``."""
    state = State(robot, q, nu)
    ee, c = robot.frame_ids
    J = np.vstack((state.frame_jacobian(ee)[:3], state.frame_jacobian(c)[:2]))
    x = np.concatenate((state.frame_position(ee), state.frame_position(c)[:2]))
    drift = np.concatenate((state.frame_drift(ee)[:3], state.frame_drift(c)[:2]))
    return terms.TaskKinematics(x, J, drift)


def task_position(robot: MobileManipulator, q: np.ndarray) -> np.ndarray:
    """Return the paper task vector ``x = [x_E, y_E, z_E, x_C, y_C]`` [m] at ``q``."""
    return task(robot, q, np.zeros(robot.nu_size)).x


def task_jacobian_derivative(robot: MobileManipulator, q: np.ndarray,
                             nu: np.ndarray) -> np.ndarray:
    """Return ``Jdot`` ``(5, nu_size)`` of the paper task along ``nu``."""
    ee, c = terms.frame_jacobian_derivatives(State(robot, q, nu), robot.frame_ids)
    return np.vstack((ee[:3], c[:2]))


def operational_space(robot: MobileManipulator, q: np.ndarray,
                      nu: np.ndarray) -> terms.OperationalSpace:
    """Return ``H~, C~, G~`` of eq. (9) for the paper task.

    Raises:
        InvalidArgumentError: If the paper task is not square on this robot.
        SingularJacobianError: If J is singular or too ill-conditioned.
    """
    state = State(robot, q, nu)
    reduced = terms.reduced_dynamics(state)
    J = task(robot, q, nu).J
    if J.shape[0] != J.shape[1]:
        raise InvalidArgumentError(f"operational_space: the paper task has {J.shape[0]} "
                                   f"rows and {J.shape[1]} independent velocities; eq. (9) "
                                   "needs a square J")
    return terms.operational_space(reduced, J, task_jacobian_derivative(robot, q, nu),
                                   robot.max_condition)


# --------------------------------------------------------------------------- the terms
def reduced_dynamics(robot: MobileManipulator, q: np.ndarray,
                     nu: np.ndarray) -> terms.ReducedDynamics:
    """Return ``Hbar, Cbar, Gbar`` of eq. (8) at ``(q, nu)``."""
    return terms.reduced_dynamics(State(robot, q, nu))


def forward_dynamics(robot: MobileManipulator, q: np.ndarray, nu: np.ndarray,
                     tau: np.ndarray) -> np.ndarray:
    """Return ``nudot = Hbar^-1 (tau - Cbar nu - Gbar)`` [rad/s^2] at ``(q, nu)``."""
    return terms.forward_dynamics(State(robot, q, nu), as_vector("tau", tau, robot.nu_size))


__all__ = ["PAPER_BOUNDS", "PAPER_QP0", "A_paper", "S_paper", "forward_dynamics",
           "operational_space", "paper_from_q", "paper_stack", "q_from_paper",
           "reduced_dynamics", "task", "task_jacobian_derivative", "task_position"]
