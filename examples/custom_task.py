r"""A task of one's own: the end effector kept at a reach from the platform point C.

``FrameDistance(E, C, r)`` is one row, ``e = |p_E - p_C| - r``: with ``d = p_E - p_C``,
``n = d / |d|`` and the relative velocity ``v = (J_E - J_C) nu``,

    edot = n . v,   J = n^T (J_E - J_C),   b = n^T (a_E - a_C) + (|v|^2 - (n . v)^2) / |d|

(``a = Jdot nu``, the frames' accelerations at ``nudot = 0``). The example checks the task
with :func:`wmm.testing.check_task` (finite differences on the manifold), then drives the
paper's robot: C along the paper's line, E at a height of 0.5 m and a reach of 0.7 m from C.
With continuous control every row's error follows ``eddot + 4 edot + 4 e = 0``.

    python examples/custom_task.py [--duration 10]
"""

from __future__ import annotations

import argparse

import numpy as np

import wmm
from controllers import TaskSpaceComputedTorque
from wmm.dynamics.state import State
from wmm.model.robot import MobileManipulator
from wmm.tasks import FramePosition, PlanarPoint, Task, TaskStack, TaskTerms
from wmm.testing import check_task
from wmm.trajectories import Reference


class FrameDistance(Task):
    r"""The distance between two frames' origins held at a reach ``r`` [m].

    .. math::

        e = \lVert d \rVert - r, \quad d = p_a - p_b, \quad n = d / \lVert d \rVert, \quad
        J = n^\top (J_a - J_b), \quad
        b = n^\top (\dot J_a - \dot J_b)\nu + \frac{\lVert v \rVert^2 - (n^\top v)^2}
        {\lVert d \rVert}

    with ``v = (J_a - J_b) nu`` the relative velocity [m/s] and ``J`` the frames'
    world-aligned linear Jacobians in ``nu``. Undefined where the origins meet.

    Args:
        frame: The first frame's name.
        other: The second frame's name.
        reach: The distance to hold ``r`` [m].
        name: The row's label.
    """

    units = "m"
    dim = 1
    reference_dim = 0  # holds its own target: takes no trajectory rows
    _ids: tuple[int, int]  # set when bound

    def __init__(self, frame: str, other: str, reach: float, name: str = "reach") -> None:
        super().__init__(name, title=f"reach {frame} - {other}")
        self.frame, self.other, self.reach = frame, other, float(reach)
        self.labels = (name,)

    def _resolve(self, robot: MobileManipulator) -> None:
        self._ids = (self._frame_id(robot, self.frame), self._frame_id(robot, self.other))

    def compute(self, state: State, t: float, reference: Reference | None) -> TaskTerms:
        """Return the distance's terms (see the class)."""
        a, b = self._ids
        d = state.frame_position(a) - state.frame_position(b)
        distance = float(np.sqrt(d.dot(d)))
        n = d / distance
        J_rel = state.frame_jacobian(a)[:3] - state.frame_jacobian(b)[:3]
        v = J_rel.dot(state.nu)
        along = n.dot(v)
        acceleration = state.frame_drift(a)[:3] - state.frame_drift(b)[:3]
        drift = n.dot(acceleration) + (v.dot(v) - along * along) / distance
        return TaskTerms(np.array([distance]), np.array([self.reach]),
                         np.array([distance - self.reach]), np.array([along]),
                         n[None, :].dot(J_rel), np.array([drift]))

    def describe(self) -> dict:
        """Return a JSON-ready description, with both frames and the reach."""
        return {**super().describe(), "frames": [self.frame, self.other], "reach": self.reach}

    def __repr__(self) -> str:
        return f"FrameDistance({self.frame!r}, {self.other!r}, {self.reach!r})"


def reference(t: float) -> Reference:
    """The rows the trajectory feeds, in stack order: z_E, then x_C and y_C (the paper's line)."""
    xd, xd_dot, xd_ddot = wmm.trajectories.paper_line()(t)
    rows = [2, 3, 4]
    return xd[rows], xd_dot[rows], xd_ddot[rows]


def main(argv: list[str] | None = None) -> wmm.Result:
    """Run the example; ``argv`` as on the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0)
    args = parser.parse_args(argv)

    robot = wmm.paper_robot()
    reach = FrameDistance(robot.ee_frame, robot.c_frame, 0.7)
    report = check_task(reach, robot)
    print("check_task: worst discrepancy",
          ", ".join(f"{name} {value:.1e}" for name, value in report.worst.items()))

    stack = TaskStack([FramePosition(robot.ee_frame, "z", name="E"), reach,
                       PlanarPoint(robot.c_frame, name="C")])
    controller = TaskSpaceComputedTorque(robot, reference, kp=4.0, kd=4.0, tasks=stack)
    setup = wmm.scenarios.get("paper-line").setup(robot)
    result = wmm.simulate(robot, controller, setup.q0, setup.nu0, duration=args.duration,
                          mode="continuous")
    print("rows:", ", ".join(result.meta["labels"]))
    print("initial |e|:", np.array2string(np.abs(result.error[0]), precision=3))
    print("final |e|:", np.array2string(np.abs(result.error[-1]), precision=3))
    return result


if __name__ == "__main__":
    main()
