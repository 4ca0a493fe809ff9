"""The built-in scenarios: the paper's robot on five references, TIAGo on five.

The paper's robot on its line, circle and figure-eight, on its line with limited motors and
on its line with aggressive gains (for the MuJoCo plant's contacts);
TIAGo on its line, circle and level line, on a line faster than its wrist allows, and
with a payload on a low line at aggressive gains (for the MuJoCo plant's contacts).

They are registered in ``wmm``'s own ``pyproject.toml`` under the ``wmm.scenarios`` entry
points, as a researcher's package registers its own.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from wmm import trajectories as tr
from wmm.dynamics.state import State
from wmm.paper import PAPER_BOUNDS, PAPER_QP0
from wmm.scenarios.scenario import Scenario
from wmm.tasks import FrameOrientation, FramePosition, JointPosture, PlanarPoint, TaskStack

if TYPE_CHECKING:
    from wmm.model.robot import MobileManipulator
    from wmm.trajectories import Trajectory


def _tiago():
    from wmm.model.robots import tiago

    return tiago()


def _tiago_posture(robot: MobileManipulator) -> np.ndarray:
    from wmm.model.robots import TIAGO_POSTURE

    return np.array([TIAGO_POSTURE[name] for name in robot.joint_names])


def _tiago_initial(robot: MobileManipulator) -> np.ndarray:
    return np.concatenate(([0.0, 0.0, 0.0], _tiago_posture(robot)))


def _tiago_options(robot: MobileManipulator) -> dict[str, dict]:
    """The null space pulls TIAGo's arm to a comfortable posture, away from its limits.

    For every law with a null space (computed torque and the laws built on it).
    """
    return {"*": {"posture": _tiago_posture(robot), "null_damping": 10.0,
                  "posture_gain": 25.0}}


#: TIAGo's gripper starts 0.5 m ahead of C at table height (0.8 m); both move from rest with
#: a smooth 4 s speed ramp (a step start would spin the light wrist joints past their
#: velocity limits).
_TIAGO_LEAD, _TIAGO_RADIUS = 0.5, 1.5


def _tiago_line() -> tr.PaperLine:
    return tr.PaperLine(speed=0.2, ee_x=_TIAGO_LEAD, ee_y=0.0, ee_z=0.8, platform_y=0.0,
                        ramp=4.0)


def _tiago_fast_line() -> tr.PaperLine:
    """TIAGo's line at 0.5 m/s, reached in 2 s."""
    return tr.PaperLine(speed=0.5, ee_x=_TIAGO_LEAD, ee_y=0.0, ee_z=0.8, platform_y=0.0,
                        ramp=2.0)


def _tiago_limits_stack(robot: MobileManipulator) -> TaskStack:
    """The gripper and C (priority 0), and arm_4 asked to 2.6 rad (priority 1).

    2.6 rad is 0.24 rad past arm_4's upper limit. Computed torque, which takes the stack as
    one block, drives the wrist past its position and velocity limits; the qp law keeps
    every joint inside them.
    """
    return TaskStack([FramePosition(robot.ee_frame, name="E", title="gripper position"),
                      PlanarPoint(robot.c_frame, name="C", title="platform"),
                      JointPosture(["arm_4_joint"], [2.6], name="elbow",
                                   title="elbow past its limit", priority=1)])


def _tiago_circle() -> tr.Circle:
    radius, lead = _TIAGO_RADIUS, _TIAGO_LEAD
    return tr.Circle(radius=radius, offset=radius - np.hypot(radius, lead),
                     lead=np.arctan2(lead, radius), height=0.8, start=(0.0, 0.0), ramp=4.0)


def level(R: np.ndarray) -> np.ndarray:
    """Return ``R`` turned by the smallest rotation that makes its x axis horizontal."""
    x = R[:, 0]
    horizontal = np.array([x[0], x[1], 0.0]) / np.hypot(x[0], x[1])
    axis = np.cross(x, horizontal)
    angle = np.arctan2(np.linalg.norm(axis), x.dot(horizontal))
    if np.linalg.norm(axis) < 1e-15:
        return R.copy()
    return pin.exp3(axis / np.linalg.norm(axis) * angle) @ R


def _tiago_level_stack(robot: MobileManipulator) -> TaskStack:
    """Gripper position, gripper orientation levelled, and C: 8 rows.

    The orientation target is the initial one turned so that the tool's x axis (its approach
    direction) is horizontal: a gripper carried level.
    """
    q0 = robot.coordinates.q_from_paper(_tiago_initial(robot))
    state = State(robot, q0, np.zeros(robot.nu_size))
    start = state.frame_placement(robot.model.getFrameId(robot.ee_frame))[0]
    return TaskStack([FramePosition(robot.ee_frame, name="E", title="gripper position"),
                      FrameOrientation(robot.ee_frame, level(start), name="E",
                                       title="gripper orientation"),
                      PlanarPoint(robot.c_frame, name="C", title="platform")])


#: ``tiago-tip``'s known payload: 3 kg (TIAGo's rated arm payload) held at the tool frame's
#: origin as a solid sphere of 5 cm radius, part of the model the laws use.
TIAGO_PAYLOAD, TIAGO_PAYLOAD_RADIUS = 3.0, 0.05
#: ``tiago-tip``'s gains: kp 256 [1/s^2], kd 32 [1/s] (critically damped at 16 rad/s).
TIAGO_TIP_GAINS = {"kp": 256.0, "kd": 32.0}
#: The vertical stiffness ratios of TIAGo's contacts on the MuJoCo plant's floor (right
#: wheel, left wheel, the four casters), read from
#: :attr:`wmm.sim.plants.mujoco.MuJoCoPlant.contacts`: the wheels are half as stiff as the
#: casters. With uniform ones the law's loads are off MuJoCo's by up to 48 N.
TIAGO_CONTACT_STIFFNESS = (0.496, 0.494, 1.0, 1.0, 1.0, 1.0)
#: ``tiago-tip``'s contact rows for qp: every normal at 20 N or more, traction_mu 0.8.
TIAGO_TIP_CONTACTS = {"min_normal": 20.0, "traction_mu": 0.8,
                      "contact_stiffness": TIAGO_CONTACT_STIFFNESS}


def _tiago_payload() -> MobileManipulator:
    """TIAGo holding a known 3 kg payload in its gripper (the laws' model carries it)."""
    robot = _tiago()
    model = robot.source_model()
    joint = robot.model.frames[robot.model.getFrameId(robot.ee_frame)].parentJoint
    placement = robot.model.frames[robot.model.getFrameId(robot.ee_frame)].placement
    mass, radius = TIAGO_PAYLOAD, TIAGO_PAYLOAD_RADIUS
    model.inertias[joint] = model.inertias[joint] + pin.Inertia(
        mass, placement.translation, np.eye(3) * 0.4 * mass * radius ** 2)
    return robot.derive(model=model)


def _tiago_low_line() -> tr.PaperLine:
    """TIAGo's line with the gripper low and to the left, 0.48 m from where the arm starts.

    0.4 m ahead of C, 0.25 m to its left, 0.35 m high (a low shelf).
    """
    return tr.PaperLine(speed=0.2, ee_x=0.4, ee_y=0.25, ee_z=0.35, platform_y=0.0, ramp=4.0)


def _tiago_tip_options(robot: MobileManipulator) -> dict[str, dict]:
    """TIAGo's null-space posture, the aggressive gains; qp's contact rows."""
    base = _tiago_options(robot)["*"]
    laws = ("computed-torque", "integral", "observer", "adaptive")
    return {"*": base, **{law: {**base, **TIAGO_TIP_GAINS} for law in laws},
            "qp": {**base, **TIAGO_TIP_GAINS, **TIAGO_TIP_CONTACTS}}


def _paper_robot():
    from wmm.model.robots import paper_robot

    return paper_robot()


def _paper(name: str, description: str, trajectory: Callable[[], Trajectory]) -> Scenario:
    return Scenario(name, description, _paper_robot, lambda robot: np.array(PAPER_QP0),
                    trajectory, bounds=PAPER_BOUNDS)


PAPER_LINE = _paper("paper-line", "the paper's section 4: eq. (16) for 40 s", tr.paper_line)
#: The motor torque limits of ``paper-line-limited`` [N m]: 3 on the wheels (about a fifth
#: of what computed torque asks at the start), 8, 17.5 and 8 on the joints (17.5 just above
#: the 17.2 that holds the arm up against gravity). The motors slow the approach: the
#: transient is 12 s (the errors are below 1e-6 m from there, with either law).
PAPER_LIMITS = (3.0, 3.0, 8.0, 17.5, 8.0)
PAPER_LINE_LIMITED = Scenario(
    "paper-line-limited", "the paper's line with motors limited to 3 N m (wheels) and "
    "8, 17.5, 8 N m (joints)", _paper_robot, lambda robot: np.array(PAPER_QP0), tr.paper_line,
    bounds=PAPER_BOUNDS, effort_limit=PAPER_LIMITS, transient=12.0)
#: ``paper-line-tip``'s gains, four times the paper's bandwidth (kp 81 [1/s^2], kd 18 [1/s])
#: from the paper's pose (E 1.98 m off): on MuJoCo computed torque lifts the robot off its
#: contacts; the qp law's contact rows (``min_normal`` 30 N, ``traction_mu`` 0.8) hold it.
TIP_GAINS = {"kp": 81.0, "kd": 18.0}
TIP_CONTACTS = {"min_normal": 30.0, "traction_mu": 0.8}


def _tip_options(robot: MobileManipulator) -> dict[str, dict]:
    """The aggressive gains for the computed-torque family and qp; qp's contact rows."""
    laws = ("computed-torque", "integral", "observer", "adaptive")
    return {**{law: dict(TIP_GAINS) for law in laws}, "qp": {**TIP_GAINS, **TIP_CONTACTS}}


PAPER_LINE_TIP = Scenario(
    "paper-line-tip", "the paper's line at kp 81, kd 18: on MuJoCo computed torque lifts the "
    "robot; qp with min_normal 30 N and traction_mu 0.8 keeps it down",
    _paper_robot, lambda robot: np.array(PAPER_QP0), tr.paper_line, bounds=PAPER_BOUNDS,
    controller_options=_tip_options, duration=10.0, transient=5.0)
PAPER_CIRCLE = _paper("paper-circle", "the paper's robot: C on a circle, E on a concentric one",
                      tr.circle)
PAPER_FIGURE_EIGHT = _paper("paper-figure-eight",
                            "the paper's robot: both points on figure-eights", tr.figure_eight)
TIAGO_LINE = Scenario("tiago-line",
                      "TIAGo: the gripper 0.5 m ahead of C at table height on a line",
                      _tiago, _tiago_initial, _tiago_line, controller_options=_tiago_options,
                      duration=20.0)
TIAGO_CIRCLE = Scenario("tiago-circle", "TIAGo: the gripper 0.5 m ahead of C on a circle of 1.5 m",
                        _tiago, _tiago_initial, _tiago_circle,
                        controller_options=_tiago_options, duration=20.0)
TIAGO_LEVEL = Scenario("tiago-level",
                       "TIAGo's line with 8 rows: gripper position, gripper level, C",
                       _tiago, _tiago_initial, _tiago_line, tasks=_tiago_level_stack,
                       controller_options=_tiago_options, duration=20.0)
TIAGO_LIMITS = Scenario("tiago-limits",
                        "TIAGo's line at 0.5 m/s, arm_4 asked past its limit: computed torque "
                        "leaves the arm's limits", _tiago, _tiago_initial,
                        _tiago_fast_line, tasks=_tiago_limits_stack,
                        controller_options=_tiago_options, duration=10.0,
                        effort_limit="urdf")
TIAGO_TIP = Scenario(
    "tiago-tip", "TIAGo with a known 3 kg payload, the gripper asked 0.5 m down and left at "
    "kp 256, kd 32: on MuJoCo computed torque tips the robot; qp with min_normal 20 N, "
    "traction_mu 0.8 and the floor's contact stiffness keeps it down",
    _tiago_payload, _tiago_initial, _tiago_low_line, controller_options=_tiago_tip_options,
    duration=5.0, transient=3.0)
