"""Controllers for wheeled mobile manipulators, on one interface: ``tau = ctrl(t, q, nu)``.

Each law is registered by name under the ``wmm.controllers`` entry points (``pyproject.toml``),
which is how ``wmm`` finds them; :data:`CONTROLLERS` lists this package's own.
"""

from controllers.adaptive import AdaptivePayload
from controllers.base import Controller, TaskSpaceController
from controllers.computed_torque import TaskSpaceComputedTorque
from controllers.integral import ComputedTorqueIntegral
from controllers.observer import DisturbanceObserver
from controllers.pd_gravity import TaskSpacePDGravity
from controllers.replay import TorqueReplay
from controllers.resolved_rate import ResolvedRate

#: This package's task-space laws by their registered name.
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
