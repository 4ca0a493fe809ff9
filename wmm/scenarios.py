"""Named scenarios: robot, initial state, trajectory, task stack, gains and duration.

``wmm.scenarios.get(name)`` returns one; the command line, the tests, the benchmarks and
the examples take them from here, so the paper's initial pose is written once.

=================== =================================================================
``paper-line``      section 4 of the paper: eq. (16) for 40 s from the paper's pose
``paper-circle``    the paper's robot: C on a circle, E on a concentric one
``paper-figure-eight`` the paper's robot: both points on figure-eights
``tiago-line``      TIAGo: E 0.5 m ahead of C at table height while the base drives
``tiago-circle``    TIAGo: the same on a circle of 1.5 m
``tiago-level``     TIAGo's line with 8 rows: gripper position, gripper level, and C
=================== =================================================================
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from wmm import trajectories as tr
from wmm.exceptions import InvalidArgumentError
from wmm.perturbations import Perturbations
from wmm.tasks import FrameOrientation, FramePosition, PlanarPoint, TaskStack, paper_stack

if TYPE_CHECKING:
    from wmm.controller import Controller
    from wmm.result import Result
    from wmm.robot import MobileManipulator
    from wmm.trajectories import Trajectory

#: The paper's initial state (section 4): C at (0, -1), phi = pi/2, arm (pi/4, pi/4, pi/3).
PAPER_QP0 = (0.0, -1.0, np.pi / 2, np.pi / 4, np.pi / 4, np.pi / 3)
#: The paper's reported error bounds after the transient, by task name [m].
PAPER_BOUNDS = MappingProxyType({"E": 0.02, "C": 0.001})


#: Laws that use the actuators' effort limits when a run has them.
LIMIT_AWARE = ("integral", "observer", "adaptive")


class Setup(NamedTuple):
    """A scenario made concrete: what ``wmm.simulate`` and a controller need.

    Attributes:
        robot: The robot.
        q0: Initial configuration ``(nq,)``.
        nu0: Initial independent velocities ``(nu_size,)``.
        trajectory: The reference of the stack's position rows.
        tasks: The task stack (unbound).
    """

    robot: MobileManipulator
    q0: np.ndarray
    nu0: np.ndarray
    trajectory: Trajectory
    tasks: TaskStack


@dataclass(frozen=True)
class Scenario:
    """A named experiment.

    Attributes:
        name: Its name, e.g. ``paper-line``.
        description: One line on what it shows.
        robot: Builds the robot.
        initial: The initial paper coordinates ``qp0`` of a robot (velocities are zero).
        trajectory: Builds the reference.
        tasks: Builds the task stack of a robot.
        controller_options: Extra keyword arguments per controller name (e.g. a posture).
        duration: Length of the run [s].
        dt: Control period [s].
        transient: Start of the after-transient window of the summary [s].
        bounds: Error bounds after the transient by task name [task units], where a source
            gives them (the paper).
    """

    name: str
    description: str
    robot: Callable[[], MobileManipulator]
    initial: Callable[[MobileManipulator], np.ndarray]
    trajectory: Callable[[], Trajectory]
    tasks: Callable[[MobileManipulator], TaskStack] = paper_stack
    controller_options: Callable[[MobileManipulator], Mapping[str, dict]] = (
        lambda robot: {})
    duration: float = 40.0
    dt: float = 1e-3
    transient: float = 10.0
    bounds: Mapping[str, float] = field(default_factory=dict)

    def setup(self, robot: MobileManipulator | None = None) -> Setup:
        """Return the robot (built, or the one given), initial state, trajectory and tasks."""
        robot = robot if robot is not None else self.robot()
        q0 = robot.q_from_paper(self.initial(robot))
        return Setup(robot, q0, np.zeros(robot.nu_size), self.trajectory(), self.tasks(robot))

    def controller(self, name: str = "computed-torque", setup: Setup | None = None,
                   model: MobileManipulator | None = None, **overrides: object) -> Controller:
        """Return controller ``name`` of this scenario (its options, then ``overrides``).

        Args:
            name: A name of ``controllers.CONTROLLERS``.
            setup: The scenario's setup (built when None).
            model: The controller's own robot model, when it differs from the truth.
            overrides: Gains and options passed to the controller.
        """
        from controllers import CONTROLLERS

        if name not in CONTROLLERS:
            raise InvalidArgumentError(f"controller: expected one of {sorted(CONTROLLERS)}, "
                                       f"got {name!r}")
        setup = setup if setup is not None else self.setup()
        robot = model if model is not None else setup.robot
        options = {**self.controller_options(robot).get(name, {}), **overrides}
        return CONTROLLERS[name](robot, setup.trajectory, tasks=setup.tasks, **options)

    def meta(self) -> dict:
        """The scenario's entries for a result's metadata (name, bounds)."""
        return {"scenario": self.name, "bounds": dict(self.bounds)}

    def run(self, controller: str = "computed-torque", perturbations: Perturbations | None = None,
            plant: str = "model", plant_options: dict | None = None,
            duration: float | None = None, dt: float | None = None,
            gains: dict | None = None, setup: Setup | None = None, plants: dict | None = None,
            **simulate_options: object) -> Result:
        """Run this scenario with a controller on a perturbed plant; return the result.

        The controller keeps the scenario's nominal robot; the plant simulates the true one
        (``perturbations.mismatch``). The laws with internal state (integral, observer,
        adaptive) are told the actuators' effort limits: anti-windup, and the torque the
        motors really give. The run's status says how it ended (no exception for a run
        that stops early, unless ``raise_on_failure=True`` is passed).

        Args:
            controller: A name of ``controllers.CONTROLLERS``.
            perturbations: What departs from the ideal run (nothing when None).
            plant: ``"model"`` or ``"mujoco"``.
            plant_options: Options of the MuJoCo plant (``friction``, ``wheel_mass``...).
            duration: Length [s]; the scenario's when None.
            dt: Control period [s]; the scenario's when None.
            gains: Keyword arguments of the controller (its gains).
            setup: The scenario's setup, when already built (its robot is reused).
            plants: A cache of plants to reuse across runs (see ``Perturbations.parts``).
            **simulate_options: Further arguments of ``wmm.simulate``.
        """
        from wmm.loop import simulate

        perturbations = perturbations if perturbations is not None else Perturbations()
        setup = setup if setup is not None else self.setup()
        options = dict(gains or {})
        if controller in LIMIT_AWARE and perturbations.effort_limit is not None:
            options.setdefault("effort_limit", perturbations.effort_limit)
        law = self.controller(controller, setup, **options)
        parts = perturbations.parts(setup.robot, plant, plant_options, plants)
        simulate_options.setdefault("raise_on_failure", False)
        meta = {**self.meta(), "perturbations": perturbations.describe(),
                **simulate_options.pop("meta", {})}
        return simulate(parts.truth, law, setup.q0, setup.nu0,
                        self.duration if duration is None else duration,
                        self.dt if dt is None else dt, plant=parts.plant, sensor=parts.sensor,
                        actuator=parts.actuator, meta=meta, **simulate_options)


# --------------------------------------------------------------------------- TIAGo
def _tiago():
    from wmm.robots import tiago

    return tiago()


def _tiago_posture(robot: MobileManipulator) -> np.ndarray:
    from wmm.robots import TIAGO_POSTURE

    return np.array([TIAGO_POSTURE[name] for name in robot.joint_names])


def _tiago_initial(robot: MobileManipulator) -> np.ndarray:
    return np.concatenate(([0.0, 0.0, 0.0], _tiago_posture(robot)))


def _tiago_options(robot: MobileManipulator) -> dict[str, dict]:
    """The null space pulls TIAGo's arm to a comfortable posture, away from its limits."""
    return {"computed-torque": {"posture": _tiago_posture(robot), "null_damping": 10.0,
                                "posture_gain": 25.0}}


#: TIAGo's gripper starts 0.5 m ahead of C at table height (0.8 m); both move from rest with
#: a smooth 4 s speed ramp (a step start would spin the light wrist joints past their
#: velocity limits).
_TIAGO_LEAD, _TIAGO_RADIUS = 0.5, 1.5


def _tiago_line() -> tr.PaperLine:
    return tr.PaperLine(speed=0.2, ee_x=_TIAGO_LEAD, ee_y=0.0, ee_z=0.8, platform_y=0.0,
                        ramp=4.0)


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
    state = robot.state(robot.q_from_paper(_tiago_initial(robot)), np.zeros(robot.nu_size))
    start = state.frame_placement(robot.model.getFrameId(robot.ee_frame))[0]
    return TaskStack([FramePosition(robot.ee_frame, name="E", title="gripper position"),
                      FrameOrientation(robot.ee_frame, level(start), name="E",
                                       title="gripper orientation"),
                      PlanarPoint(robot.c_frame, name="C", title="platform")])


def _paper_robot():
    from wmm.robots import paper_robot

    return paper_robot()


def _paper(name: str, description: str, trajectory: Callable[[], Trajectory]) -> Scenario:
    return Scenario(name, description, _paper_robot, lambda robot: np.array(PAPER_QP0),
                    trajectory, bounds=PAPER_BOUNDS)


SCENARIOS: dict[str, Scenario] = {s.name: s for s in (
    _paper("paper-line", "the paper's section 4: eq. (16) for 40 s", tr.paper_line),
    _paper("paper-circle", "the paper's robot: C on a circle, E on a concentric one",
           tr.circle),
    _paper("paper-figure-eight", "the paper's robot: both points on figure-eights",
           tr.figure_eight),
    Scenario("tiago-line", "TIAGo: the gripper 0.5 m ahead of C at table height on a line",
             _tiago, _tiago_initial, _tiago_line, controller_options=_tiago_options,
             duration=20.0),
    Scenario("tiago-circle", "TIAGo: the gripper 0.5 m ahead of C on a circle of 1.5 m",
             _tiago, _tiago_initial, _tiago_circle, controller_options=_tiago_options,
             duration=20.0),
    Scenario("tiago-level", "TIAGo's line with 8 rows: gripper position, gripper level, C",
             _tiago, _tiago_initial, _tiago_line, tasks=_tiago_level_stack,
             controller_options=_tiago_options, duration=20.0),
)}


def get(name: str) -> Scenario:
    """Return the scenario called ``name``.

    Raises:
        InvalidArgumentError: For an unknown name, listing the known ones.
    """
    try:
        return SCENARIOS[name]
    except (KeyError, TypeError):
        raise InvalidArgumentError(f"scenario: unknown {name!r}; expected one of "
                                   f"{', '.join(SCENARIOS)}") from None


def names() -> list[str]:
    """The scenarios' names."""
    return list(SCENARIOS)
