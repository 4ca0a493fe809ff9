r"""Tasks: blocks of rows a task-space law drives to their references, as objects.

A task has ``dim`` rows with ``labels``. From one kinematics pass over a
:class:`~wmm.dynamics.state.State` it gives its :class:`TaskTerms`: its value and target, its error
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

from wmm.tasks.orientation import FrameOrientation, OrientationReference
from wmm.tasks.position import FramePosition, PlanarPoint
from wmm.tasks.posture import JointPosture
from wmm.tasks.stack import TaskStack
from wmm.tasks.task import Task, TaskTerms

__all__ = ["FrameOrientation", "FramePosition", "JointPosture", "OrientationReference",
           "PlanarPoint", "Task", "TaskStack", "TaskTerms"]
