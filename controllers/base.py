"""The base of the task-space laws, which drive a task stack along a trajectory.

The interface itself, :class:`wmm.control.controller.Controller`, is re-exported here.
"""

from __future__ import annotations

from wmm import paper
from wmm.control.controller import Controller
from wmm.model.robot import MobileManipulator
from wmm.tasks import TaskStack
from wmm.trajectories import Reference, Trajectory, evaluate

__all__ = ["Controller", "TaskSpaceController"]


class TaskSpaceController(Controller):
    """A controller that drives a task stack along a trajectory on a given robot.

    Args:
        robot: The robot whose terms the law reads.
        trajectory: The desired ``traj(t) -> (xd, xd_dot, xd_ddot)`` of the stack's
            trajectory rows (positions).
        tasks: The task stack; the paper's (:func:`wmm.tasks.paper_stack`) when None.

    Attributes:
        tasks: The stack, bound to the robot and the trajectory.
        trajectory: The trajectory.

    Raises:
        RobotDescriptionError: A task names a frame or joint the robot lacks.
        InvalidArgumentError: The trajectory does not match the stack's trajectory rows, or
            the stack has more rows than the robot has independent velocities.
    """

    robot: MobileManipulator

    def __init__(self, robot: MobileManipulator, trajectory: Trajectory,
                 tasks: TaskStack | None = None) -> None:
        self.robot = robot
        self.trajectory = trajectory
        stack = paper.paper_stack(robot) if tasks is None else tasks
        if not isinstance(stack, TaskStack):
            stack = TaskStack(stack)
        self.tasks = stack.bind(robot, trajectory)

    @property
    def dim(self) -> int:
        """Number of task rows."""
        return self.tasks.dim

    def reference(self, t: float) -> Reference:
        """Return the checked ``(xd, xd_dot, xd_ddot)`` of the trajectory at ``t``."""
        return evaluate(self.trajectory, t, self.tasks.reference_dim)

    def reset(self) -> None:
        """Reset the tasks (an orientation held from the first call is taken again)."""
        self.tasks.reset()
