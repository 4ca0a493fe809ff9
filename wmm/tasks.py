r"""Tasks: blocks of rows a task-space law drives to their references, as objects.

A task has ``dim`` rows with ``labels``. From one kinematics pass over a
:class:`~wmm.state.State` it gives its :class:`TaskTerms`: its value and target, its error
``e``, the error rate ``edot`` and the error's Jacobian in the independent velocities and
drift, so that

.. math::

    \dot e = J \nu - r(t), \qquad \ddot e = J \dot\nu + b ,

with ``r`` the reference's rate and ``b`` (the *drift*) everything the torques do not set. For
a position task ``e = x - x_d``, ``J = J_q S`` and ``b = \dot J \nu - \ddot x_d``. A
task-space law chooses ``\dot\nu`` so that ``J \dot\nu = -K_d \dot e - K_p e - b``.

Tasks are given by names (frames, joints) and bound to a robot, which resolves and checks
the names: ``TaskStack([...]).bind(robot, trajectory)``. The trajectory feeds the rows of the
tasks whose ``reference_dim`` is not zero (positions), in stack order; the others hold their
own targets (orientation, posture). The paper's stack is :func:`paper_stack`.
"""

from __future__ import annotations

import abc
import copy
import math
import re
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from wmm._validation import as_vector
from wmm.exceptions import InvalidArgumentError, RobotDescriptionError
from wmm.trajectories import Reference, Trajectory, evaluate

if TYPE_CHECKING:
    from wmm.robot import MobileManipulator
    from wmm.state import State

#: ``t -> (R_d, omega_d, omegadot_d)``: a desired orientation, world angular velocity and
#: angular acceleration [rad/s, rad/s^2].
OrientationReference = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


class TaskTerms(NamedTuple):
    r"""What a task (or a stack) gives at one state and time.

    Attributes:
        value: Task coordinates ``(dim,)``: positions [m], a world rotation vector
            ``log3(R)`` [rad], joint positions [rad or m].
        target: The reference value ``(dim,)``, in the same coordinates.
        error: ``e`` ``(dim,)``; ``x - x_d`` for positions, ``log3(R_d^T R)`` for an
            orientation.
        error_rate: ``edot`` ``(dim,)``.
        jacobian: ``J`` ``(dim, nu_size)`` with ``edot = J nu - r(t)``.
        drift: ``b`` ``(dim,)`` with ``eddot = J nudot + b``.
    """

    value: np.ndarray
    target: np.ndarray
    error: np.ndarray
    error_rate: np.ndarray
    jacobian: np.ndarray
    drift: np.ndarray


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_") or "task"


class Task(abc.ABC):
    """A block of task rows.

    Subclasses set ``dim`` and ``labels`` and implement :meth:`compute`.

    Attributes:
        name: Short name used in the row labels (e.g. ``E`` for ``x_E``).
        title: Longer name for figures and tables (defaults to ``name``).
        dim: Number of rows.
        labels: One label per row.
        units: Unit of the rows' values, e.g. ``m`` or ``rad``.
        reference_dim: Rows taken from the trajectory (0: the task holds its own target).
    """

    name: str
    title: str
    dim: int
    labels: tuple[str, ...]
    units: str = "m"
    reference_dim: int = 0

    def __init__(self, name: str, title: str | None = None) -> None:
        if not isinstance(name, str) or not name:
            raise InvalidArgumentError(f"{type(self).__name__}.name: expected a non-empty "
                                       f"string, got {name!r}")
        self.name = name
        self.title = title if title is not None else name

    def bind(self, robot: MobileManipulator) -> Task:
        """Return a copy of the task resolved on ``robot``.

        Raises:
            RobotDescriptionError: If a frame or joint the task names is not in the robot,
                naming the task.
        """
        bound = copy.copy(self)
        bound._resolve(robot)
        bound.reset()
        return bound

    def _resolve(self, robot: MobileManipulator) -> None:  # noqa: B027 - optional hook
        """Resolve names on ``robot`` (override when the task names frames or joints)."""

    @abc.abstractmethod
    def compute(self, state: State, t: float, reference: Reference | None) -> TaskTerms:
        """Return the task's terms at ``state`` and time ``t`` [s].

        Args:
            state: The state (of the robot the task is bound to).
            t: Time [s].
            reference: The task's rows of the trajectory ``(xd, xd_dot, xd_ddot)``, or None
                when ``reference_dim`` is 0.
        """

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Forget what the task held from earlier calls (a run starts)."""

    def describe(self) -> dict:
        """Return a JSON-ready description (kind, names, labels, units)."""
        return {"kind": type(self).__name__, "name": self.name, "title": self.title,
                "labels": list(self.labels), "units": self.units}

    def _error(self, what: str) -> RobotDescriptionError:
        return RobotDescriptionError(f"{self!r}: {what}")

    def _frame_id(self, robot: MobileManipulator, frame: str) -> int:
        model = robot.model
        if not isinstance(frame, str) or not model.existFrame(frame):
            known = [f.name for f in model.frames][:40]
            raise self._error(f"no frame named {frame!r} in {robot.name or 'the model'}; "
                              f"frames include {known}")
        return model.getFrameId(frame)


# --------------------------------------------------------------------------- positions
_AXES = {"x": 0, "y": 1, "z": 2}


class FramePosition(Task):
    r"""A frame's world position, or some of its axes.

    .. math::

        e = p(q) - p_d(t), \quad J = J_{q,lin} S, \quad b = \dot J \nu - \ddot p_d

    with ``p`` the frame origin's world position [m] and the reference from the trajectory.

    Args:
        frame: Frame name.
        axes: World axes to track, in order, e.g. ``"xyz"`` or ``"xz"``.
        name: Label suffix (labels ``x_<name>``...); the frame name by default.
        title: Name for figures and tables.
    """

    units = "m"
    _frame_index: int  # set when bound

    def __init__(self, frame: str, axes: str = "xyz", name: str | None = None,
                 title: str | None = None) -> None:
        super().__init__(name if name is not None else str(frame), title)
        if (not isinstance(axes, str) or not axes or any(a not in _AXES for a in axes)
                or len(set(axes)) != len(axes)):
            raise InvalidArgumentError(f"{type(self).__name__}.axes: expected distinct letters "
                                       f"of 'xyz', got {axes!r}")
        self.frame, self.axes = frame, axes
        rows = [_AXES[a] for a in axes]
        contiguous = rows == list(range(rows[0], rows[0] + len(rows)))
        #: The axes' indices: a slice when contiguous (a view, not a copy).
        self.rows = slice(rows[0], rows[0] + len(rows)) if contiguous else np.array(rows)
        self.dim = self.reference_dim = len(axes)
        self.labels = tuple(f"{a}_{self.name}" for a in axes)

    def _resolve(self, robot: MobileManipulator) -> None:
        self._frame_index = self._frame_id(robot, self.frame)

    def compute(self, state: State, t: float, reference: Reference | None) -> TaskTerms:
        """Return the terms of the frame position against ``reference`` (see the class)."""
        rows, frame_id = self.rows, self._frame_index
        x = state.frame_position(frame_id)[rows]
        J = state.frame_jacobian(frame_id)[rows]
        xd, xd_dot, xd_ddot = reference
        return TaskTerms(x, xd, x - xd, J.dot(state.nu) - xd_dot, J,
                         state.frame_drift(frame_id)[rows] - xd_ddot)

    def describe(self) -> dict:
        """Return a JSON-ready description, with the frame and axes."""
        return {**super().describe(), "frame": self.frame, "axes": self.axes}

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.frame!r}, axes={self.axes!r})"


class PlanarPoint(FramePosition):
    """A frame's world ``x, y``: the paper's platform point C.

    Args:
        frame: Frame name.
        name: Label suffix; the frame name by default.
        title: Name for figures and tables.
    """

    def __init__(self, frame: str, name: str | None = None, title: str | None = None) -> None:
        super().__init__(frame, "xy", name, title)

    def __repr__(self) -> str:
        return f"PlanarPoint({self.frame!r})"


# --------------------------------------------------------------------------- orientation
def _beta_gamma(theta: float) -> tuple[float, float]:
    r"""``beta(theta)`` of ``Jlog3 = I + [e]/2 + beta [e]^2`` and ``gamma = beta' / theta``."""
    if theta < 0.5:  # series: the closed forms cancel badly near zero
        t2 = theta * theta
        beta = 1 / 12 + t2 * (1 / 720 + t2 * (1 / 30240 + t2 * (1 / 1209600 + t2 * (
            1 / 47900160 + t2 * 691 / 1307674368000))))
        gamma = 1 / 360 + t2 * (1 / 7560 + t2 * (1 / 201600 + t2 * (1 / 5987520 + t2 * (
            691 / 130767436800 + t2 / 6227020800))))
        return beta, gamma
    half_cot = 1.0 / math.tan(0.5 * theta)
    beta = 1.0 / theta ** 2 - half_cot / (2.0 * theta)
    beta_prime = (-2.0 / theta ** 3
                  + (theta / math.sin(0.5 * theta) ** 2 + 2.0 * half_cot) / (4.0 * theta ** 2))
    return beta, beta_prime / theta


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]))


class FrameOrientation(Task):
    r"""A frame's world orientation, against a held, fixed or moving target.

    With ``R_e = R_d^T R`` and the world angular velocity ``omega = J_{q,ang} S nu``:

    .. math::

        e = \log_3(R_d^T R), \quad
        \dot e = A(e)\, R^T (\omega - \omega_d), \quad A = J_{\log_3}(R_e),

    so ``J = A R^T J_{q,ang} S`` (world-aligned angular rows mapped into the error) and

    .. math::

        b = \dot A\, R^T (\omega - \omega_d)
            + A R^T (\omega \times \omega_d + \dot J_{ang} \nu - \dot\omega_d).

    Args:
        frame: Frame name.
        target: None holds the orientation of the first call after a reset; a rotation
            matrix ``(3, 3)`` holds that one; a callable ``t -> (R_d, omega_d, omegadot_d)``
            tracks a moving reference (world angular velocity and acceleration).
        name: Label suffix (labels ``rx_<name>``...); the frame name by default.
        title: Name for figures and tables.
    """

    units = "rad"
    _frame_index: int  # set when bound
    _held: np.ndarray | None  # the held orientation; None until the first call after reset

    def __init__(self, frame: str, target: np.ndarray | OrientationReference | None = None,
                 name: str | None = None, title: str | None = None) -> None:
        super().__init__(name if name is not None else str(frame), title)
        self.frame = frame
        self.dim = 3
        self.labels = tuple(f"r{a}_{self.name}" for a in "xyz")
        if target is not None and not callable(target):
            target = _rotation("FrameOrientation.target", target)
        self.target = target

    def _resolve(self, robot: MobileManipulator) -> None:
        self._frame_index = self._frame_id(robot, self.frame)

    def reset(self) -> None:
        """Forget the held orientation: the next call holds its own."""
        self._held = None

    def _reference(self, t: float, R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        target = self.target
        if target is None:
            if self._held is None:
                self._held = R
            return self._held, _ZERO3, _ZERO3
        if not callable(target):
            return target, _ZERO3, _ZERO3
        try:
            R_d, omega_d, omegadot_d = target(t)
        except (TypeError, ValueError) as exc:
            raise InvalidArgumentError(f"{self!r}.target: expected t -> (R_d, omega_d, "
                                       f"omegadot_d), got an error at t = {t}: {exc}") from exc
        return (_rotation(f"{self!r}.target(t={t})", R_d),
                as_vector(f"{self!r}.target omega_d", omega_d, 3),
                as_vector(f"{self!r}.target omegadot_d", omegadot_d, 3))

    def compute(self, state: State, t: float, reference: Reference | None) -> TaskTerms:
        """Return the orientation error terms (see the class)."""
        frame_id = self._frame_index
        R = state.frame_placement(frame_id)[0]
        R_d, omega_d, omegadot_d = self._reference(t, R)
        J_ang = state.frame_jacobian(frame_id)[3:]
        R_e = R_d.T.dot(R)
        e = pin.log3(R_e)
        A = pin.Jlog3(R_e)
        omega = J_ang.dot(state.nu)
        w = R.T.dot(omega - omega_d)
        e_dot = A.dot(w)
        theta = math.sqrt(e.dot(e))
        beta, gamma = _beta_gamma(theta)
        # (d/dt A) w along e_dot, from A = I + [e]/2 + beta(theta) [e]^2.
        ew = _cross(e, w)
        A_dot_w = (0.5 * _cross(e_dot, w) + gamma * e.dot(e_dot) * _cross(e, ew)
                   + beta * (_cross(e_dot, ew) + _cross(e, _cross(e_dot, w))))
        rest = R.T.dot(_cross(omega, omega_d) + state.frame_drift(frame_id)[3:] - omegadot_d)
        return TaskTerms(pin.log3(R), pin.log3(R_d), e, e_dot, A.dot(R.T).dot(J_ang),
                         A_dot_w + A.dot(rest))

    def describe(self) -> dict:
        """Return a JSON-ready description, with the frame."""
        return {**super().describe(), "frame": self.frame}

    def __repr__(self) -> str:
        return f"FrameOrientation({self.frame!r})"


_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False


def _rotation(name: str, value: object) -> np.ndarray:
    try:
        R = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name}: expected a rotation matrix, got {value!r}") from exc
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise InvalidArgumentError(f"{name}: expected a finite (3, 3) rotation matrix, got "
                                   f"shape {R.shape}")
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0:
        raise InvalidArgumentError(f"{name}: expected a rotation matrix (R^T R = I, det 1)")
    return R


# --------------------------------------------------------------------------- posture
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
    """

    units = "rad"
    _ids: list[int]  # set when bound, with the two below
    _columns: np.ndarray
    _wrap: np.ndarray

    def __init__(self, joints: Sequence[str], target: object, name: str = "posture",
                 title: str | None = None) -> None:
        super().__init__(name, title)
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

    def describe(self) -> dict:
        """Return a JSON-ready description, with the joints."""
        return {**super().describe(), "joints": list(self.joints)}

    def __repr__(self) -> str:
        return f"JointPosture({list(self.joints)!r})"


# --------------------------------------------------------------------------- the stack
class TaskStack:
    """Tasks concatenated into one task vector, rows in list order.

    Bind it to a robot and a trajectory with :meth:`bind` before computing; controllers do
    this. The trajectory's dimension must equal :attr:`reference_dim`, the sum of the tasks'
    trajectory rows (their order in the stack).

    Args:
        tasks: The tasks.

    Attributes:
        tasks: The tasks, in order.
        dim: Total number of rows.
        labels: Row labels, in order.
        reference_dim: Rows taken from the trajectory.
        robot: The robot it is bound to (None when unbound).
        trajectory: The trajectory it is bound to.
    """

    def __init__(self, tasks: Sequence[Task]) -> None:
        tasks = list(tasks) if not isinstance(tasks, Task) else [tasks]
        if not tasks:
            raise InvalidArgumentError("TaskStack.tasks: expected at least one task")
        for task in tasks:
            if not isinstance(task, Task):
                raise InvalidArgumentError(f"TaskStack.tasks: expected Task objects, got "
                                           f"{task!r}")
        self.tasks = tuple(tasks)
        self.dim = sum(task.dim for task in tasks)
        self.labels = tuple(label for task in tasks for label in task.labels)
        if len(set(self.labels)) != len(self.labels):
            raise InvalidArgumentError(f"TaskStack: row labels repeat ({list(self.labels)}); "
                                       "give the tasks distinct names")
        self.reference_dim = sum(task.reference_dim for task in tasks)
        self.robot: MobileManipulator | None = None
        self.trajectory: Trajectory | None = None
        offsets = np.cumsum([0] + [task.reference_dim for task in tasks])
        #: Each task with its rows of the trajectory (None: it holds its own target).
        self._parts = [(task, slice(int(a), int(b)) if task.reference_dim else None)
                       for task, a, b in zip(tasks, offsets[:-1], offsets[1:], strict=True)]

    def bind(self, robot: MobileManipulator, trajectory: Trajectory | None = None) -> TaskStack:
        """Return a copy of the stack resolved on ``robot`` and fed by ``trajectory``.

        Raises:
            RobotDescriptionError: A task names a frame or joint that the robot lacks.
            InvalidArgumentError: More rows than the robot's independent velocities, or a
                trajectory whose dimension differs from :attr:`reference_dim` (or a missing
                one).
        """
        if self.dim > robot.nu_size:
            raise InvalidArgumentError(
                f"tasks: {self.dim} task rows ({', '.join(map(repr, self.tasks))}) exceed the "
                f"{robot.nu_size} independent velocities of {robot.name or 'the robot'}")
        if self.reference_dim and trajectory is None:
            raise InvalidArgumentError(f"trajectory: the stack takes {self.reference_dim} rows "
                                       "from a trajectory, and none was given")
        if trajectory is not None:
            if self.reference_dim == 0:
                raise InvalidArgumentError("trajectory: the stack holds its own targets and "
                                           "takes no trajectory rows; pass trajectory=None")
            try:
                evaluate(trajectory, 0.0, self.reference_dim)
            except InvalidArgumentError as exc:
                raise InvalidArgumentError(
                    f"{exc} (the stack's position rows "
                    f"{[t for t in self.labels_from_trajectory()]} take "
                    f"{self.reference_dim} rows from the trajectory)") from exc
        bound = TaskStack([task.bind(robot) for task in self.tasks])
        bound.robot, bound.trajectory = robot, trajectory
        return bound

    def labels_from_trajectory(self) -> list[str]:
        """Labels of the rows that the trajectory feeds, in order."""
        return [label for task in self.tasks if task.reference_dim for label in task.labels]

    def reset(self) -> None:
        """Reset every task (a run starts)."""
        for task in self.tasks:
            task.reset()

    def compute(self, state: State, t: float) -> TaskTerms:
        """Return the stacked terms at ``state`` and time ``t``, computed once per state.

        Raises:
            InvalidArgumentError: If the stack is not bound, or the trajectory returns a
                malformed reference.
        """
        key = (id(self), t)
        terms = state.cache.get(key)
        if terms is not None:
            return terms
        if self.robot is None:
            raise InvalidArgumentError("TaskStack: bind it to a robot first, "
                                       "stack.bind(robot, trajectory)")
        if self.trajectory is not None:
            xd, xd_dot, xd_ddot = evaluate(self.trajectory, t, self.reference_dim)
        parts = []
        for task, rows in self._parts:
            parts.append(task.compute(state, t, None if rows is None else
                                      (xd[rows], xd_dot[rows], xd_ddot[rows])))
        if len(parts) == 1:
            terms = parts[0]
        else:
            terms = TaskTerms(*map(np.concatenate, zip(*parts, strict=True)))
        state.cache[key] = terms
        return terms

    def describe(self) -> list[dict]:
        """Return each task's description with its rows in the stack."""
        out, start = [], 0
        for task in self.tasks:
            out.append({**task.describe(), "rows": list(range(start, start + task.dim)),
                        "slug": _slug(task.title)})
            start += task.dim
        return out

    def __iter__(self):
        return iter(self.tasks)

    def __len__(self) -> int:
        return len(self.tasks)

    def __repr__(self) -> str:
        return f"TaskStack([{', '.join(map(repr, self.tasks))}])"


def paper_stack(robot: MobileManipulator) -> TaskStack:
    """Return the paper's task stack: the end-effector position and the platform point C.

    ``x = [x_E, y_E, z_E, x_C, y_C]`` (eq. 4, with C a distance d ahead of the axle).
    """
    return TaskStack([FramePosition(robot.ee_frame, name="E", title="end effector"),
                      PlanarPoint(robot.c_frame, name="C", title="platform")])


__all__ = ["FrameOrientation", "FramePosition", "JointPosture", "PlanarPoint", "Task",
           "TaskStack", "TaskTerms", "paper_stack"]
