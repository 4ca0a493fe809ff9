"""TIAGo carries its gripper level while the base drives: a 7-row task stack.

The stack is the gripper's position (3 rows), two rows of its orientation and the platform
point C (2 rows). The orientation's error is ``log3(R_d^T R)`` against a target whose
approach axis (the tool's x) is horizontal; ``FrameOrientation(..., axes="yz")`` keeps its y
and z rows, which are zero exactly when ``R_d^T R`` is a rotation about x: the approach axis
held level and pointing ahead, the roll about it left free. TIAGo has 10 independent
velocities, so 3 are left to the null space, which pulls the arm towards a comfortable
posture without disturbing the task. Every row's error follows ``eddot + 4 edot + 4 e = 0``.

    python examples/tiago_level_gripper.py [--duration 20]
"""

from __future__ import annotations

import argparse

import numpy as np

import wmm
from controllers import TaskSpaceComputedTorque
from wmm.tasks import FrameOrientation, FramePosition, PlanarPoint, TaskStack


def main(argv: list[str] | None = None) -> wmm.Result:
    """Run the example; ``argv`` as on the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0)
    args = parser.parse_args(argv)

    scenario = wmm.scenarios.get("tiago-level")
    setup = scenario.setup()
    robot = setup.robot
    target = setup.tasks.tasks[1].target  # the levelled initial orientation
    stack = TaskStack([FramePosition("arm_tool_link"),
                       FrameOrientation("arm_tool_link", target, axes="yz"),
                       PlanarPoint(robot.c_frame)])
    posture = scenario.options_for("computed-torque", robot)
    controller = TaskSpaceComputedTorque(robot, setup.trajectory, kp=4.0, kd=4.0, tasks=stack,
                                         **posture)
    result = wmm.simulate(robot, controller, setup.q0, setup.nu0, duration=args.duration)
    late = result.t >= min(10.0, result.t[-1])
    print("rows:", ", ".join(result.meta["labels"]))
    print("initial |e|:", np.array2string(np.abs(result.error[0]), precision=3))
    print("max |e| from 10 s:", np.array2string(np.abs(result.error[late]).max(axis=0),
                                                precision=3))
    ee = robot.model.getFrameId("arm_tool_link")
    approach = wmm.State(robot, result.q_pin[-1], result.nu[-1]).frame_placement(ee)[0][:, 0]
    print(f"approach axis's height component at the end: {approach[2]:.2e}")
    return result


if __name__ == "__main__":
    main()
