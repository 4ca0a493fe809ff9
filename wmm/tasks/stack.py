"""The task stack: tasks concatenated into one task vector, computed once per state."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from wmm.exceptions import InvalidArgumentError
from wmm.trajectories import Trajectory, evaluate

if TYPE_CHECKING:
    from wmm.dynamics.state import State
    from wmm.model.robot import MobileManipulator
from wmm.tasks.task import Task, TaskTerms, _slug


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
