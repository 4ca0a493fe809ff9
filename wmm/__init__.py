"""wmm: computed-torque control of wheeled mobile manipulators, on Pinocchio.

The folders are the data flow, each importing only those before it::

    model -> dynamics -> tasks, trajectories, paper -> control -> io -> sim -> scenarios
          -> studies -> cli

The names below are imported when first used, so ``import wmm`` itself is instant (the
command line starts its signal handling before Pinocchio loads).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from wmm._version import __version__

#: Public name -> the module that defines it.
_EXPORTS = {
    "WmmError": "wmm.exceptions",
    "InvalidArgumentError": "wmm.exceptions",
    "RobotDescriptionError": "wmm.exceptions",
    "SimulationError": "wmm.exceptions",
    "SimulationInterrupted": "wmm.exceptions",
    "SingularJacobianError": "wmm.exceptions",
    "QPSolverError": "wmm.exceptions",
    "PaperParameters": "wmm.model.params",
    "MobileManipulator": "wmm.model.robot",
    "paper_robot": "wmm.model.robots",
    "tiago": "wmm.model.robots",
    "State": "wmm.dynamics.state",
    "FullDynamics": "wmm.dynamics.terms",
    "OperationalSpace": "wmm.dynamics.terms",
    "ReducedDynamics": "wmm.dynamics.terms",
    "TaskKinematics": "wmm.dynamics.terms",
    "Result": "wmm.io.result",
    "DivergenceLimits": "wmm.sim.loop",
    "simulate": "wmm.sim.loop",
}
#: Sub-packages reachable as attributes (``wmm.tasks.FramePosition``).
_SUBMODULES = ("control", "dynamics", "io", "model", "paper", "registry", "scenarios", "sim",
               "studies", "tasks", "trajectories")

__all__ = [
    "DivergenceLimits",
    "FullDynamics",
    "InvalidArgumentError",
    "MobileManipulator",
    "OperationalSpace",
    "PaperParameters",
    "QPSolverError",
    "ReducedDynamics",
    "Result",
    "RobotDescriptionError",
    "SimulationError",
    "SimulationInterrupted",
    "SingularJacobianError",
    "State",
    "TaskKinematics",
    "WmmError",
    "__version__",
    "control",
    "dynamics",
    "io",
    "model",
    "paper",
    "paper_robot",
    "registry",
    "scenarios",
    "sim",
    "simulate",
    "studies",
    "tasks",
    "tiago",
    "trajectories",
]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f"wmm.{name}")
    else:
        raise AttributeError(f"module 'wmm' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:
    from wmm import (
        control,
        dynamics,
        io,
        model,
        paper,
        registry,
        scenarios,
        sim,
        studies,
        tasks,
        trajectories,
    )
    from wmm.dynamics.state import State
    from wmm.dynamics.terms import FullDynamics, OperationalSpace, ReducedDynamics, TaskKinematics
    from wmm.exceptions import (
        InvalidArgumentError,
        QPSolverError,
        RobotDescriptionError,
        SimulationError,
        SimulationInterrupted,
        SingularJacobianError,
        WmmError,
    )
    from wmm.io.result import Result
    from wmm.model.params import PaperParameters
    from wmm.model.robot import MobileManipulator
    from wmm.model.robots import paper_robot, tiago
    from wmm.sim.loop import DivergenceLimits, simulate
