"""The posture task: joint positions held at targets."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from wmm._validation import as_vector
from wmm.exceptions import InvalidArgumentError
from wmm.trajectories import Reference, evaluate

if TYPE_CHECKING:
    from wmm.dynamics.state import State
    from wmm.model.robot import MobileManipulator
from wmm.specs import TaskSpec
from wmm.tasks.task import Task, TaskTerms


class JointPosture(Task):
    r"""Joint positions held at (or tracking) a target.

    .. math::

        e = \theta - \theta_d(t), \quad J = [\text{rows of } I], \quad b = -\ddot\theta_d

    (the difference of a continuous joint's angles wrapped to ``(-pi, pi]``).

    Args:
        joints: Joint names (the arm's joints, not the wheels).
        target: Positions ``(len(joints),)`` [rad or m], or a callable
            ``t -> (theta_d, thetadot_d, thetaddot_d)``.
        name: Label suffix; ``posture`` by default (labels ``<joint>``).
        title: Name for figures and tables.
        weight: Weight inside its priority level (positive; default 1).
        priority: Priority level, an integer >= 0 (0, the default, is the highest).
    """

    units = "rad"
    _ids: list[int]  # set when bound, with the two below
    _columns: np.ndarray
    _wrap: np.ndarray
    _coordinates: tuple[tuple[int, int], ...]  # (idx_q, nq) of each joint

    def __init__(self, joints: Sequence[str], target: object, name: str = "posture",
                 title: str | None = None, *, weight: float = 1.0, priority: int = 0) -> None:
        super().__init__(name, title, weight=weight, priority=priority)
        if isinstance(joints, str) or not joints:
            raise InvalidArgumentError(f"JointPosture.joints: expected a list of joint names, "
                                       f"got {joints!r}")
        self.joints = tuple(joints)
        self.dim = len(self.joints)
        self.labels = tuple(self.joints)
        self.target = target if callable(target) else as_vector(  # a copy, not the caller's
            "JointPosture.target", target, self.dim).copy()

    def _resolve(self, robot: MobileManipulator) -> None:
        model = robot.model
        arm = robot.arm_joint_ids
        ids = []
        for name in self.joints:
            if not model.existJointName(name):
                raise self._error(f"no joint named {name!r}; the arm's joints are "
                                  f"{robot.joint_names}")
            joint_id = model.getJointId(name)
            if joint_id not in arm:
                raise self._error(f"joint {name!r} is not an arm joint (the wheels and the "
                                  f"root cannot be held in posture); arm joints are "
                                  f"{robot.joint_names}")
            ids.append(joint_id)
        self._ids = ids
        column_of = {int(v): i for i, v in enumerate(robot.independent_v)}
        self._columns = np.array([column_of[model.joints[j].idx_v] for j in ids])
        self._wrap = np.array([model.joints[j].nq == 2 for j in ids])
        self._coordinates = tuple((model.joints[j].idx_q, model.joints[j].nq) for j in ids)

    def compute(self, state: State, t: float, reference: Reference | None) -> TaskTerms:
        """Return the posture error terms (see the class)."""
        coordinates = state.robot.coordinates
        theta = np.array([coordinates.joint_position(state.q, j) for j in self._ids])
        if callable(self.target):
            theta_d, theta_d_dot, theta_d_ddot = evaluate(self.target, t, self.dim)
        else:
            theta_d, theta_d_dot, theta_d_ddot = self.target, np.zeros(self.dim), np.zeros(self.dim)
        e = theta - theta_d
        e[self._wrap] = np.angle(np.exp(1j * e[self._wrap]))
        J = np.zeros((self.dim, state.robot.nu_size))
        J[np.arange(self.dim), self._columns] = 1.0
        return TaskTerms(theta, np.array(theta_d), e, state.nu[self._columns] - theta_d_dot, J,
                         -np.asarray(theta_d_ddot))

    def native_spec(self) -> TaskSpec | None:
        """The native core's posture rows: fixed targets (None for a function of time)."""
        if callable(self.target):
            return None
        return TaskSpec("posture", columns=tuple(int(c) for c in self._columns),
                        idx_q=tuple(i for i, _ in self._coordinates),
                        nq=tuple(n for _, n in self._coordinates),
                        wrap=tuple(bool(w) for w in self._wrap),
                        posture=np.array(self.target, dtype=float))

    def describe(self) -> dict:
        """Return a JSON-ready description, with the joints."""
        return {**super().describe(), "joints": list(self.joints)}

    def __repr__(self) -> str:
        return f"JointPosture({list(self.joints)!r})"
