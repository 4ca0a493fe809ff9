"""wmm: computed-torque control of wheeled mobile manipulators, on Pinocchio."""

from wmm.dynamics import FullDynamics, OperationalSpace, ReducedDynamics, Task
from wmm.exceptions import (
    InvalidArgumentError,
    RobotDescriptionError,
    SimulationError,
    SingularJacobianError,
    WmmError,
)
from wmm.params import PaperParameters
from wmm.robot import MobileManipulator, paper_robot

__all__ = [
    "FullDynamics",
    "InvalidArgumentError",
    "MobileManipulator",
    "OperationalSpace",
    "PaperParameters",
    "ReducedDynamics",
    "RobotDescriptionError",
    "SimulationError",
    "SingularJacobianError",
    "Task",
    "WmmError",
    "paper_robot",
]
__version__ = "0.1.0"
