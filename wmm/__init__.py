"""wmm: computed-torque control of wheeled mobile manipulators, on Pinocchio."""

from wmm import trajectories
from wmm.dynamics import FullDynamics, OperationalSpace, ReducedDynamics, Task
from wmm.exceptions import (
    InvalidArgumentError,
    RobotDescriptionError,
    SimulationError,
    SingularJacobianError,
    WmmError,
)
from wmm.params import PaperParameters
from wmm.robot import MobileManipulator, paper_robot, tiago
from wmm.simulation import Result, simulate

__all__ = [
    "FullDynamics",
    "InvalidArgumentError",
    "MobileManipulator",
    "OperationalSpace",
    "PaperParameters",
    "ReducedDynamics",
    "Result",
    "RobotDescriptionError",
    "SimulationError",
    "SingularJacobianError",
    "Task",
    "WmmError",
    "paper_robot",
    "simulate",
    "tiago",
    "trajectories",
]
__version__ = "0.1.0"
