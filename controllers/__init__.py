"""Controllers for wheeled mobile manipulators, on one interface: ``tau = ctrl(t, q, nu)``."""

from controllers.adaptive import AdaptivePayload
from controllers.base import Controller, TaskSpaceController
from controllers.computed_torque import TaskSpaceComputedTorque
from controllers.integral import ComputedTorqueIntegral
from controllers.kinematic import ResolvedRate
from controllers.observer import DisturbanceObserver
from controllers.pd_gravity import TaskSpacePDGravity
from controllers.replay import TorqueReplay

#: Task-space controllers by their command-line name.
CONTROLLERS: dict[str, type[TaskSpaceController]] = {
    cls.name: cls for cls in (TaskSpaceComputedTorque, TaskSpacePDGravity, ResolvedRate,
                              ComputedTorqueIntegral, DisturbanceObserver, AdaptivePayload)
}

__all__ = [
    "CONTROLLERS",
    "AdaptivePayload",
    "ComputedTorqueIntegral",
    "Controller",
    "DisturbanceObserver",
    "ResolvedRate",
    "TaskSpaceComputedTorque",
    "TaskSpaceController",
    "TaskSpacePDGravity",
    "TorqueReplay",
]
