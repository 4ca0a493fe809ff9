"""The task base class: a block of rows, its terms and its contract (see the package)."""

from __future__ import annotations

import abc
import copy
import math
import numbers
import re
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from wmm.exceptions import InvalidArgumentError, RobotDescriptionError
from wmm.specs import TaskSpec
from wmm.trajectories import Reference

if TYPE_CHECKING:
    from wmm.dynamics.state import State
    from wmm.model.robot import MobileManipulator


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


def check_weight(owner: str, weight: object) -> float:
    """Return a task's weight as a float, or refuse it naming ``owner`` and ``weight``.

    Raises:
        InvalidArgumentError: Not a positive finite number.
    """
    value = float(weight) if isinstance(weight, numbers.Real) and not isinstance(
        weight, bool) else math.nan
    if not (math.isfinite(value) and value > 0.0):
        raise InvalidArgumentError(f"{owner}.weight: expected a positive finite number, got "
                                   f"{weight!r}")
    return value


def check_priority(owner: str, priority: object) -> int:
    """Return a task's priority level as an int, or refuse it naming ``owner`` and ``priority``.

    Raises:
        InvalidArgumentError: Not an integer >= 0 (a float such as 1.0 is refused too).
    """
    if not isinstance(priority, numbers.Integral) or isinstance(priority, bool) or priority < 0:
        raise InvalidArgumentError(f"{owner}.priority: expected an integer >= 0 (0 is the "
                                   f"highest level), got {priority!r}")
    return int(priority)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_") or "task"


class Task(abc.ABC):
    r"""A block of task rows: what a subclass implements (the contract).

    A subclass sets, in ``__init__`` after ``super().__init__(name, title)``, :attr:`dim`,
    :attr:`labels` (one per row, distinct within a stack), :attr:`units` and
    :attr:`reference_dim` (0, or ``dim`` when its rows follow the trajectory), and
    implements :meth:`compute`: from a state ``(q, \nu)`` and the time, the rows' value,
    target, error ``e``, its rate, its Jacobian ``J`` in the independent velocities and its
    drift ``b``, with

    .. math::

        \dot e = J \nu - r(t), \qquad \ddot e = J \dot\nu + b, \qquad
        J = \frac{\partial e}{\partial q} S, \qquad b = \dot J \nu - \dot r(t),

    ``r`` the rate of the reference (``\dot x_d`` for a position) and ``S`` the robot's
    no-slip null space (``v = S \nu``). Frames: the state's frame quantities are in the
    world frame (positions [m]) or world-aligned at the frame's origin (Jacobians and
    drifts, linear rows [m/s] then angular [rad/s]); the rows may be in any coordinates the
    task chooses, as long as ``e``, ``J`` and ``b`` are consistent (an orientation's rows are
    in the frame's own axes). Optional: :meth:`_resolve` (names to indices when bound),
    :meth:`reset` (forget what a run held), :meth:`describe` (fields for a result's
    metadata) and :meth:`native_spec` (a task the native core implements).
    :func:`wmm.testing.check_task` checks a subclass's terms by finite differences.

    Args:
        name: Short name used in the row labels (e.g. ``E`` for ``x_E``).
        title: Longer name for figures and tables (defaults to ``name``).

    Attributes:
        name: Short name used in the row labels (e.g. ``E`` for ``x_E``).
        title: Longer name for figures and tables (defaults to ``name``).
        dim: Number of rows.
        labels: One label per row.
        units: Unit of the rows' values, e.g. ``m`` or ``rad``.
        reference_dim: Rows taken from the trajectory (0: the task holds its own target).
        weight: The task's weight inside its priority level (a positive number; a law that
            weighs tasks, such as ``qp``, minimizes the weighted sum of squared residuals).
        priority: The task's priority level, an integer >= 0; 0 is the highest (a law with
            strict priorities, such as ``qp``, holds each level's optimum while it solves the
            next; the other laws take the stack as one block).

    Raises:
        InvalidArgumentError: A bad name, weight or priority, naming the task and the
            argument.
    """

    name: str
    title: str
    dim: int
    labels: tuple[str, ...]
    units: str = "m"
    reference_dim: int = 0

    weight: float = 1.0
    priority: int = 0

    def __init__(self, name: str, title: str | None = None, *, weight: float = 1.0,
                 priority: int = 0) -> None:
        if not isinstance(name, str) or not name:
            raise InvalidArgumentError(f"{type(self).__name__}.name: expected a non-empty "
                                       f"string, got {name!r}")
        self.name = name
        self.title = title if title is not None else name
        owner = f"{type(self).__name__}({name!r})"
        self.weight = check_weight(owner, weight)
        self.priority = check_priority(owner, priority)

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
            state: The state (of the robot the task is bound to); its frame quantities are
                computed once and read-only (copy an array before changing it).
            t: Time [s].
            reference: The task's rows of the trajectory ``(xd, xd_dot, xd_ddot)`` [m, m/s,
                m/s^2], already checked, or None when ``reference_dim`` is 0.

        Returns:
            The terms: ``(dim,)`` arrays and the Jacobian ``(dim, nu_size)``.
        """

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Forget what the task held from earlier calls (a run starts)."""

    def native_spec(self) -> TaskSpec | None:
        """The native core's description of this bound task, or None if it has none.

        A task the core does not implement (a subclass of one's own, a target given as a
        function of time) returns None: a run with it keeps to the Python loop.
        """
        return None

    def describe(self) -> dict:
        """Return a JSON-ready description (kind, names, labels, units, weight, priority)."""
        return {"kind": type(self).__name__, "name": self.name, "title": self.title,
                "labels": list(self.labels), "units": self.units, "weight": self.weight,
                "priority": self.priority}

    def _error(self, what: str) -> RobotDescriptionError:
        return RobotDescriptionError(f"{self!r}: {what}")

    def _frame_id(self, robot: MobileManipulator, frame: str) -> int:
        model = robot.model
        if not isinstance(frame, str) or not model.existFrame(frame):
            known = [f.name for f in model.frames][:40]
            raise self._error(f"no frame named {frame!r} in {robot.name or 'the model'}; "
                              f"frames include {known}")
        return model.getFrameId(frame)
