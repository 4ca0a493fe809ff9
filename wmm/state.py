r"""One validated, read-only state of a robot and the kinematics pass over it.

A :class:`State` holds ``q`` (Pinocchio's configuration), ``nu`` (the independent velocities)
and ``v = S nu``. It is validated once, when built, and its arrays cannot be written. Building
it runs one kinematics pass (``forwardKinematics(q, v, 0)`` and ``computeJointJacobians``) on
the robot's kinematics data; tasks read frame placements, Jacobians and drifts from it, and
the terms (``wmm.terms``) compute the dynamics on a separate data. Everything a state hands
out is computed once and read-only:

.. math::

    J_{frame} = J_{q, frame}\, S, \qquad
    \dot J_{frame} \nu = a_{frame}(q, v, \dot v = 0) \quad \text{(classical, world-aligned)}.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from wmm.robot import MobileManipulator

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class State:
    """A state ``(q, nu)`` of one robot, validated once, with its kinematics pass.

    Build it with :meth:`wmm.MobileManipulator.state`. The arrays are read-only copies: a
    state never aliases the caller's arrays or the robot's buffers. If another state runs its
    pass on the same robot in between, the frame quantities are recomputed on demand.

    Attributes:
        robot: The robot the state belongs to.
        q: Configuration ``(nq,)``.
        nu: Independent velocities ``(nu_size,)`` [rad/s, m/s].
        v: Pinocchio's velocity ``S nu`` ``(nv,)``.
    """

    __slots__ = ("_cache", "nu", "q", "robot", "v")

    def __init__(self, robot: MobileManipulator, q: np.ndarray, nu: np.ndarray) -> None:
        """Validate ``(q, nu)`` and run the kinematics pass.

        Raises:
            InvalidArgumentError: On a wrong shape, a non-finite value, or a cos/sin pair that
                is not unit length, naming the argument.
        """
        q, nu = robot.check_state(q, nu)
        self.robot = robot
        self.q = q = np.array(q)
        self.nu = nu = np.array(nu)
        self.v = v = robot.S_matrix.dot(nu)
        q.flags.writeable = nu.flags.writeable = v.flags.writeable = False
        self._cache: dict[Any, Any] = {}
        model, data = robot.model, robot.data
        pin.forwardKinematics(model, data, q, v, robot.zero_v)
        pin.computeJointJacobians(model, data)
        robot.kinematics_owner = self

    def _pass(self) -> None:
        robot = self.robot
        pin.forwardKinematics(robot.model, robot.data, self.q, self.v, robot.zero_v)
        pin.computeJointJacobians(robot.model, robot.data)
        robot.kinematics_owner = self

    @property
    def cache(self) -> dict[Any, Any]:
        """Values computed once from this state (terms, task terms), by key."""
        return self._cache

    def frame_placement(self, frame_id: int) -> tuple[np.ndarray, np.ndarray]:
        """Return the world rotation ``(3, 3)`` and position ``(3,)`` [m] of a frame."""
        key = ("placement", frame_id)
        placement = self._cache.get(key)
        if placement is None:
            if self.robot.kinematics_owner is not self:
                self._pass()
            M = pin.updateFramePlacement(self.robot.model, self.robot.data, frame_id)
            rotation, translation = np.array(M.rotation), np.array(M.translation)
            rotation.flags.writeable = translation.flags.writeable = False
            placement = self._cache[key] = (rotation, translation)
        return placement

    def frame_position(self, frame_id: int) -> np.ndarray:
        """Return the world position ``(3,)`` [m] of a frame's origin."""
        key = ("position", frame_id)
        position = self._cache.get(key)
        if position is None:
            if self.robot.kinematics_owner is not self:
                self._pass()
            position = self._cache[key] = np.array(pin.updateFramePlacement(
                self.robot.model, self.robot.data, frame_id).translation)
            position.flags.writeable = False
        return position

    def frame_jacobian(self, frame_id: int) -> np.ndarray:
        """Return the frame's world-aligned Jacobian in ``nu`` ``(6, nu_size)``: ``J_q S``.

        Rows: linear velocity [m/s] then angular velocity [rad/s], both in world axes.
        """
        key = ("jacobian", frame_id)
        jacobian = self._cache.get(key)
        if jacobian is None:
            robot = self.robot
            if robot.kinematics_owner is not self:
                self._pass()
            jacobian = self._cache[key] = pin.getFrameJacobian(
                robot.model, robot.data, frame_id, LWA).dot(robot.S_matrix)
            jacobian.flags.writeable = False
        return jacobian

    def frame_drift(self, frame_id: int) -> np.ndarray:
        """Return ``Jdot nu`` of a frame ``(6,)``: its classical acceleration at ``nudot = 0``.

        World-aligned: linear [m/s^2] then angular [rad/s^2].
        """
        key = ("drift", frame_id)
        drift = self._cache.get(key)
        if drift is None:
            robot = self.robot
            if robot.kinematics_owner is not self:
                self._pass()
            drift = self._cache[key] = np.array(pin.getFrameClassicalAcceleration(
                robot.model, robot.data, frame_id, LWA).vector)
            drift.flags.writeable = False
        return drift

    def __repr__(self) -> str:
        return f"State({self.robot.name}, q={np.array2string(self.q, precision=4)}, " \
               f"nu={np.array2string(self.nu, precision=4)})"
