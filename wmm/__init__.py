"""wmm: computed-torque control of wheeled mobile manipulators, on Pinocchio.

The data flows one way: description -> model -> state -> terms -> tasks -> law -> actuator
-> plant -> sensor -> record -> views and studies. See ``docs/model.md`` for the model.
"""

from wmm import scenarios, tasks, trajectories
from wmm.exceptions import (
    InvalidArgumentError,
    RobotDescriptionError,
    SimulationError,
    SimulationInterrupted,
    SingularJacobianError,
    WmmError,
)
from wmm.loop import DivergenceLimits, simulate
from wmm.params import PaperParameters
from wmm.result import Result
from wmm.robot import MobileManipulator
from wmm.robots import paper_robot, tiago
from wmm.state import State
from wmm.terms import FullDynamics, OperationalSpace, ReducedDynamics, TaskKinematics

#: The paper task's kinematics ``(x, J, Jdot_nu)`` under its former name.
Task = TaskKinematics

__all__ = [
    "DivergenceLimits",
    "FullDynamics",
    "InvalidArgumentError",
    "MobileManipulator",
    "OperationalSpace",
    "PaperParameters",
    "ReducedDynamics",
    "Result",
    "RobotDescriptionError",
    "SimulationError",
    "SimulationInterrupted",
    "SingularJacobianError",
    "State",
    "Task",
    "TaskKinematics",
    "WmmError",
    "paper_robot",
    "scenarios",
    "simulate",
    "tasks",
    "tiago",
    "trajectories",
]
__version__ = "0.2.0"
