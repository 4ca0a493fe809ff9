r"""One validated, read-only state of a robot and the kinematics pass over it.

A :class:`State` holds ``q`` (Pinocchio's configuration), ``nu`` (the independent velocities)
and ``v = S nu``. It is validated once, when built, and its arrays cannot be written. It owns
its workspace: two ``pin.Data`` of its robot's model, taken from a small per-robot pool and
given back when the state is gone, so reading a state never writes to the robot and states of
one robot can live side by side (in threads too). The first frame query runs one kinematics
pass (``forwardKinematics(q, v, 0)`` and ``computeJointJacobians``) on the first data; tasks
read frame placements, Jacobians and drifts from it, and the terms (``wmm.dynamics.terms``)
compute the dynamics on the second. Everything a state hands out is computed once and
read-only:

.. math::

    J_{frame} = J_{q, frame}\, S, \qquad
    \dot J_{frame} \nu = a_{frame}(q, v, \dot v = 0) \quad \text{(classical, world-aligned)}.
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from wmm.model.robot import MobileManipulator

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

#: Idle ``pin.Data`` of each robot's model (a ``createData`` costs tens of microseconds).
_POOLS: weakref.WeakKeyDictionary[MobileManipulator, list[pin.Data]] = (
    weakref.WeakKeyDictionary())
#: The most idle data kept per robot.
_POOL_SIZE = 16


def _acquire(robot: MobileManipulator) -> pin.Data:
    pool = _POOLS.get(robot)
    if pool:
        try:
            return pool.pop()
        except IndexError:  # another thread took the last one
            pass
    return robot.model.createData()


def _release(robot: MobileManipulator, data: pin.Data) -> None:
    pool = _POOLS.get(robot)
    if pool is None:
        pool = _POOLS.setdefault(robot, [])
    if len(pool) < _POOL_SIZE:
        pool.append(data)


class State:
    """A state ``(q, nu)`` of one robot, validated once, with its own kinematics pass.

    Build it as ``State(robot, q, nu)``. The arrays are read-only copies: a state never
    aliases the caller's arrays or the robot's buffers, and never writes to the robot.

    Attributes:
        robot: The robot the state belongs to.
        q: Configuration ``(nq,)``.
        nu: Independent velocities ``(nu_size,)`` [rad/s, m/s].
        v: Pinocchio's velocity ``S nu`` ``(nv,)``.
    """

    __slots__ = ("_cache", "_dynamics", "_kinematics", "nu", "q", "robot", "v")

    def __init__(self, robot: MobileManipulator, q: object, nu: object) -> None:
        """Validate ``(q, nu)``.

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
        self._kinematics: pin.Data | None = None
        self._dynamics: pin.Data | None = None

    @classmethod
    def trusted(cls, robot: MobileManipulator, q: np.ndarray, nu: np.ndarray,
                v: np.ndarray, cache: dict[Any, Any] | None = None) -> State:
        """A state from arrays its caller vouches for: read-only, checked, ``v = S nu``.

        For the native loop, which hands a law the state it measured and checked, in fresh
        read-only arrays, with what it computed of it (``cache``, owned by the state from
        then on): nothing is validated or copied again.
        """
        state = cls.__new__(cls)
        state.robot, state.q, state.nu, state.v = robot, q, nu, v
        state._cache = {} if cache is None else cache
        state._kinematics = state._dynamics = None
        return state

    def refill(self, q: np.ndarray, nu: np.ndarray, v: np.ndarray,
               cache: dict[Any, Any]) -> None:
        """Make this state another one of its robot, as :meth:`trusted` builds it.

        For the native loop, which reuses the state of a call whose law kept no reference to
        it. What the state computed of its former arrays goes (its cache, its kinematics
        pass: the data go back to the pool).
        """
        self.q, self.nu, self.v, self._cache = q, nu, v, cache
        for data in (self._kinematics, self._dynamics):
            if data is not None:
                _release(self.robot, data)
        self._kinematics = self._dynamics = None

    def __del__(self) -> None:
        try:
            for data in (self._kinematics, self._dynamics):
                if data is not None:
                    _release(self.robot, data)
        except (AttributeError, TypeError):  # a half-built state, or interpreter shutdown
            pass

    @property
    def kinematics_data(self) -> pin.Data:
        """The state's data holding its kinematics pass (run on first use)."""
        data = self._kinematics
        if data is None:
            robot = self.robot
            data = self._kinematics = _acquire(robot)
            pin.forwardKinematics(robot.model, data, self.q, self.v, robot.zero_v)
            pin.computeJointJacobians(robot.model, data)
        return data

    @property
    def dynamics_data(self) -> pin.Data:
        """The state's data for the dynamics terms (CRBA, RNEA), apart from its kinematics."""
        data = self._dynamics
        if data is None:
            data = self._dynamics = _acquire(self.robot)
        return data

    @property
    def cache(self) -> dict[Any, Any]:
        """Values computed once from this state (terms, task terms), by key."""
        return self._cache

    def frame_placement(self, frame_id: int) -> tuple[np.ndarray, np.ndarray]:
        """Return the world rotation ``(3, 3)`` and position ``(3,)`` [m] of a frame."""
        key = ("placement", frame_id)
        placement = self._cache.get(key)
        if placement is None:
            M = pin.updateFramePlacement(self.robot.model, self.kinematics_data, frame_id)
            rotation, translation = np.array(M.rotation), np.array(M.translation)
            rotation.flags.writeable = translation.flags.writeable = False
            placement = self._cache[key] = (rotation, translation)
        return placement

    def frame_position(self, frame_id: int) -> np.ndarray:
        """Return the world position ``(3,)`` [m] of a frame's origin."""
        key = ("position", frame_id)
        position = self._cache.get(key)
        if position is None:
            position = self._cache[key] = np.array(pin.updateFramePlacement(
                self.robot.model, self.kinematics_data, frame_id).translation)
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
            jacobian = self._cache[key] = pin.getFrameJacobian(
                robot.model, self.kinematics_data, frame_id, LWA).dot(robot.S_matrix)
            jacobian.flags.writeable = False
        return jacobian

    def frame_drift(self, frame_id: int) -> np.ndarray:
        """Return ``Jdot nu`` of a frame ``(6,)``: its classical acceleration at ``nudot = 0``.

        World-aligned: linear [m/s^2] then angular [rad/s^2].
        """
        key = ("drift", frame_id)
        drift = self._cache.get(key)
        if drift is None:
            drift = self._cache[key] = np.array(pin.getFrameClassicalAcceleration(
                self.robot.model, self.kinematics_data, frame_id, LWA).vector)
            drift.flags.writeable = False
        return drift

    def __repr__(self) -> str:
        return f"State({self.robot.name}, q={np.array2string(self.q, precision=4)}, " \
               f"nu={np.array2string(self.nu, precision=4)})"
