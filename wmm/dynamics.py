r"""Terms of the nonholonomic dynamics, from Pinocchio's algorithms.

This module turns a model and a state into terms. It holds no time, no trajectory and no
gains. The full model (Pinocchio's native coordinates, ``v = S nu``) is

.. math::

    H(q) \dot v + C(q, v) v + G(q) = E \tau + A^T(q) \lambda ,

and projecting through the constant null space S (``S^T A^T = 0``, ``\dot S = 0`` in the
platform frame, ``S^T E = I``) gives the reduced model of eq. (8)

.. math::

    \bar H \dot\nu + \bar C \nu + \bar G = \tau, \quad
    \bar H = S^T H S, \; \bar C = S^T C S, \; \bar G = S^T G .

The task ``x = [x_E, y_E, z_E, x_C, y_C]`` has ``\dot x = J \nu`` with ``J = J_q S`` and
``\ddot x = J \dot\nu + \dot J \nu``. The operational-space model of eq. (9), with the
correction of MODEL.md (``J^{-1} \dot J``, not ``\dot J^{-1} J``), is

.. math::

    \tilde H = J^{-T} \bar H J^{-1}, \;
    \tilde C = J^{-T} (\bar C - \bar H J^{-1} \dot J) J^{-1}, \;
    \tilde G = J^{-T} \bar G .
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from wmm.exceptions import SingularJacobianError

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Rows of the task: end-effector position (3) and the planar position of C (2).
TASK_ROWS = 5


class FullDynamics(NamedTuple):
    """Terms of the unconstrained model in Pinocchio's coordinates.

    Attributes:
        H: Joint-space inertia matrix ``(nv, nv)`` [kg, kg m, kg m^2].
        C: Coriolis matrix ``(nv, nv)``, with ``C v`` the velocity term.
        G: Generalized gravity ``(nv,)`` [N, N m].
    """

    H: np.ndarray
    C: np.ndarray
    G: np.ndarray


class ReducedDynamics(NamedTuple):
    """Terms of the reduced model of eq. (8), in the independent velocities ``nu``.

    Attributes:
        H: ``Hbar = S^T H S`` ``(nu_size, nu_size)``.
        C: ``Cbar = S^T C S`` ``(nu_size, nu_size)``; ``Cbar @ nu`` is the velocity term.
        G: ``Gbar = S^T G`` ``(nu_size,)`` [N m].
    """

    H: np.ndarray
    C: np.ndarray
    G: np.ndarray


class Task(NamedTuple):
    """Task coordinates and their first-order kinematics.

    Attributes:
        x: Task vector ``[x_E, y_E, z_E, x_C, y_C]`` in the world frame [m].
        J: Task Jacobian ``J = J_q S`` ``(task_dim, nu_size)``: ``xdot = J nu``.
        Jdot_nu: Drift ``Jdot nu`` ``(task_dim,)`` [m/s^2]: ``xddot = J nudot + Jdot nu``.
    """

    x: np.ndarray
    J: np.ndarray
    Jdot_nu: np.ndarray


class OperationalSpace(NamedTuple):
    """Terms of the operational-space model of eq. (9).

    Attributes:
        H: ``H~ = J^-T Hbar J^-1`` ``(task_dim, task_dim)`` [kg].
        C: ``C~ = J^-T (Cbar - Hbar J^-1 Jdot) J^-1``; ``C~ @ xdot`` is the velocity term.
        G: ``G~ = J^-T Gbar`` ``(task_dim,)`` [N].
    """

    H: np.ndarray
    C: np.ndarray
    G: np.ndarray


def full_dynamics(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray) -> FullDynamics:
    """Return H (CRBA), C (computeCoriolisMatrix) and G (computeGeneralizedGravity).

    Args:
        model: Pinocchio model.
        data: Its data (overwritten).
        q: Configuration ``(nq,)``.
        v: Velocity ``(nv,)``.

    Returns:
        The full-model terms, as copies.
    """
    H = pin.crba(model, data, q).copy()
    H = np.triu(H) + np.triu(H, 1).T
    C = pin.computeCoriolisMatrix(model, data, q, v).copy()
    G = pin.computeGeneralizedGravity(model, data, q).copy()
    return FullDynamics(H, C, G)


def reduced_dynamics(model: pin.Model, data: pin.Data, S: np.ndarray, q: np.ndarray,
                     nu: np.ndarray) -> ReducedDynamics:
    """Return Hbar, Cbar and Gbar of eq. (8) at ``(q, nu)``."""
    full = full_dynamics(model, data, q, S @ nu)
    return ReducedDynamics(S.T @ full.H @ S, S.T @ full.C @ S, S.T @ full.G)


def task_position(model: pin.Model, data: pin.Data, frame_ids: tuple[int, int],
                  out: np.ndarray | None = None) -> np.ndarray:
    """Return ``x = [p_E, p_C[:2]]`` from the joint placements already in ``data``.

    Writes into ``out`` when given (a buffer of shape ``(5,)``).
    """
    ee, c = frame_ids
    x = np.empty(TASK_ROWS) if out is None else out
    x[:3] = pin.updateFramePlacement(model, data, ee).translation
    x[3:] = pin.updateFramePlacement(model, data, c).translation[:2]
    return x


def task_jacobian_q(model: pin.Model, data: pin.Data, q: np.ndarray,
                    frame_ids: tuple[int, int]) -> np.ndarray:
    """Return the full-model task Jacobian ``J_q`` ``(5, nv)``, world-aligned.

    Calls ``computeJointJacobians`` (which also updates the placements in ``data``).
    """
    pin.computeJointJacobians(model, data, q)
    ee, c = frame_ids
    return np.vstack((pin.getFrameJacobian(model, data, ee, LWA)[:3],
                      pin.getFrameJacobian(model, data, c, LWA)[:2]))


def task_drift(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray,
               frame_ids: tuple[int, int]) -> np.ndarray:
    """Return the drift ``Jdot nu`` [m/s^2].

    It equals ``Jdot_q v`` since ``Sdot = 0``: the classical acceleration of E and C with zero
    joint acceleration, world-aligned.
    """
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    ee, c = frame_ids
    return np.concatenate((pin.getFrameClassicalAcceleration(model, data, ee, LWA).linear,
                           pin.getFrameClassicalAcceleration(model, data, c, LWA).linear[:2]))


def task(model: pin.Model, data: pin.Data, S: np.ndarray, q: np.ndarray, nu: np.ndarray,
         frame_ids: tuple[int, int]) -> Task:
    """Return the task vector, its Jacobian ``J = J_q S`` and the drift ``Jdot nu``."""
    J = task_jacobian_q(model, data, q, frame_ids) @ S
    x = task_position(model, data, frame_ids)
    drift = task_drift(model, data, q, S @ nu, frame_ids)
    return Task(x, J, drift)


def task_jacobian_derivative(model: pin.Model, data: pin.Data, S: np.ndarray, q: np.ndarray,
                             nu: np.ndarray, frame_ids: tuple[int, int]) -> np.ndarray:
    """Return ``Jdot = Jdot_q S`` ``(5, nu_size)`` (computeJointJacobiansTimeVariation)."""
    pin.computeJointJacobiansTimeVariation(model, data, q, S @ nu)
    pin.updateFramePlacements(model, data)
    ee, c = frame_ids
    dJ = np.vstack((pin.getFrameJacobianTimeVariation(model, data, ee, LWA)[:3],
                    pin.getFrameJacobianTimeVariation(model, data, c, LWA)[:2]))
    return dJ @ S


class TaskJacobianInverse(NamedTuple):
    """The inverse of a square task Jacobian, checked for conditioning.

    Attributes:
        inverse: ``J^-1`` (LAPACK ``getrf`` then ``getri``).
        condition_number: The 1-norm condition number ``|J|_1 |J^-1|_1`` (exact).
    """

    inverse: np.ndarray
    condition_number: float

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """Return ``J^-1 rhs``."""
        return self.inverse.dot(rhs)


def factor_task_jacobian(J: np.ndarray, max_condition: float) -> TaskJacobianInverse:
    """Invert a square task Jacobian, refusing a singular or ill-conditioned one.

    Args:
        J: Square matrix ``(n, n)``.
        max_condition: Largest accepted 1-norm condition number.

    Returns:
        The inverse and its condition number.

    Raises:
        SingularJacobianError: If J is singular or its condition number exceeds
            ``max_condition``.
    """
    lu, piv, info = lapack.dgetrf(J)
    if info > 0:
        raise SingularJacobianError(np.inf, max_condition)
    inverse, _ = lapack.dgetri(lu, piv)
    condition = lapack.dlange("1", J) * lapack.dlange("1", inverse)
    if not condition <= max_condition:  # also refuses NaN
        raise SingularJacobianError(condition, max_condition)
    return TaskJacobianInverse(inverse, condition)


def operational_space(reduced: ReducedDynamics, J: np.ndarray, Jdot: np.ndarray,
                      max_condition: float) -> OperationalSpace:
    """Return H~, C~ and G~ of eq. (9) from the reduced terms and J, Jdot.

    Raises:
        SingularJacobianError: If J cannot be inverted (see :func:`factor_task_jacobian`).
    """
    J_inv = factor_task_jacobian(J, max_condition).inverse
    H_tilde = J_inv.T @ reduced.H @ J_inv
    C_tilde = J_inv.T @ (reduced.C - reduced.H @ J_inv @ Jdot) @ J_inv
    G_tilde = J_inv.T @ reduced.G
    return OperationalSpace(0.5 * (H_tilde + H_tilde.T), C_tilde, G_tilde)


class ControlTerms(NamedTuple):
    """What a task-space control law needs at one state, from one kinematics pass.

    Attributes:
        H: ``Hbar`` ``(nu_size, nu_size)``.
        h: ``Cbar nu + Gbar`` ``(nu_size,)`` [N m].
        x: Task vector ``(5,)`` [m].
        J: Task Jacobian ``(5, nu_size)``.
        Jdot_nu: Drift ``Jdot nu`` ``(5,)`` [m/s^2].
    """

    H: np.ndarray
    h: np.ndarray
    x: np.ndarray
    J: np.ndarray
    Jdot_nu: np.ndarray


class Workspace:
    r"""Evaluates the terms of one robot in its hot loops, with few Python operations.

    One ``forwardKinematics(q, S nu, 0)`` pass serves the placements, the Jacobians and the
    drift; the projections use the constant S of Pinocchio's local frame; products use
    ``ndarray.dot`` (half the cost of ``@`` on small arrays); solves go straight to LAPACK.
    Inputs are not validated here (the robot's public methods do that).

    The arrays returned by :meth:`control_terms` are buffers of the workspace: they hold until
    its next call.

    Args:
        model: Pinocchio model.
        data: Its data (overwritten by every call).
        S: Constant null space ``(nv, nu_size)``.
        frame_ids: Frames of the end effector E and of the point C.
    """

    def __init__(self, model: pin.Model, data: pin.Data, S: np.ndarray,
                 frame_ids: tuple[int, int]) -> None:
        self.model, self.data = model, data
        self.S = np.ascontiguousarray(S)
        self.ST = np.ascontiguousarray(S.T)
        self.n = S.shape[1]
        self.ee, self.c = frame_ids
        self.zero_v = np.zeros(model.nv)
        self.Jq = np.zeros((TASK_ROWS, model.nv))
        self.x = np.zeros(TASK_ROWS)
        self.drift = np.zeros(TASK_ROWS)

    def control_terms(self, q: np.ndarray, nu: np.ndarray) -> ControlTerms:
        """Return ``Hbar``, ``Cbar nu + Gbar``, ``x``, ``J`` and ``Jdot nu`` at ``(q, nu)``.

        ``Cbar nu + Gbar = S^T nle(q, S nu)`` (RNEA with zero acceleration).
        """
        model, data, ee, c = self.model, self.data, self.ee, self.c
        v = self.S.dot(nu)
        pin.forwardKinematics(model, data, q, v, self.zero_v)
        drift, x, Jq = self.drift, self.x, self.Jq
        drift[:3] = pin.getFrameClassicalAcceleration(model, data, ee, LWA).linear
        drift[3:] = pin.getFrameClassicalAcceleration(model, data, c, LWA).linear[:2]
        task_position(model, data, (ee, c), x)
        pin.computeJointJacobians(model, data)
        Jq[:3] = pin.getFrameJacobian(model, data, ee, LWA)[:3]
        Jq[3:] = pin.getFrameJacobian(model, data, c, LWA)[:2]
        H = self.ST.dot(pin.crba(model, data, q).dot(self.S))
        h = self.ST.dot(pin.nonLinearEffects(model, data, q, v))
        return ControlTerms(H, h, x, Jq.dot(self.S), drift)

    def forward_dynamics(self, q: np.ndarray, nu: np.ndarray, tau: np.ndarray,
                         v: np.ndarray | None = None) -> np.ndarray:
        """Return ``nudot = Hbar^-1 (tau - Cbar nu - Gbar)`` (Cholesky, LAPACK ``posv``).

        ``v = S nu`` may be passed when the caller has it.

        Raises:
            numpy.linalg.LinAlgError: If Hbar is not positive definite.
        """
        model, data = self.model, self.data
        if v is None:
            v = self.S.dot(nu)
        H = self.ST.dot(pin.crba(model, data, q).dot(self.S))
        rhs = tau - self.ST.dot(pin.nonLinearEffects(model, data, q, v))
        _, nudot, info = lapack.dposv(H, rhs)
        if info != 0:
            raise np.linalg.LinAlgError(f"Hbar is not positive definite (LAPACK posv info {info})")
        return nudot

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Return ``Gbar = S^T G(q)`` [N m]."""
        return self.ST.dot(pin.computeGeneralizedGravity(self.model, self.data, q))

    def task_position(self, q: np.ndarray) -> np.ndarray:
        """Return the task vector ``x`` at ``q`` (a new array) [m]."""
        pin.forwardKinematics(self.model, self.data, q)
        return task_position(self.model, self.data, (self.ee, self.c))

    def task(self, q: np.ndarray, nu: np.ndarray) -> Task:
        """Return ``x``, ``J = J_q S`` and ``Jdot nu`` at ``(q, nu)`` (see :func:`task`)."""
        return task(self.model, self.data, self.S, q, nu, (self.ee, self.c))
