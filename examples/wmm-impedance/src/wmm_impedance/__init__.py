"""A task-space impedance law, packaged as a researcher packages their own for ``wmm``.

``pip install -e examples/wmm-impedance`` registers it under the name ``impedance`` (its
``pyproject.toml`` declares the entry point), and ``wmm`` finds it by that name: on the
command line, in a scenario file's ``[gains.impedance]`` and in a study's ``controllers``.
Its constructor's keyword parameters (``stiffness``, ``damping``, ``mass``) are then the
axes a study can vary, with the units and ranges declared below.

The law shapes the task-space inertia to a diagonal apparent mass M:

    tau = Hbar J^-1 (xdd_d - Jdot nu + M^-1 (-K e - D edot)) + Cbar nu + Gbar

With ``K / M = kp`` and ``D / M = kd`` it is the paper's computed torque.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from controllers import TaskSpaceController
from wmm.dynamics import terms
from wmm.dynamics.state import State
from wmm.exceptions import InvalidArgumentError
from wmm.scenarios import Scenario
from wmm.scenarios.builtin import PAPER_CIRCLE


class Impedance(TaskSpaceController):
    """Task-space impedance: stiffness K [N/m], damping D [N s/m], apparent mass M [kg].

    Args:
        robot: The model the law reads.
        trajectory: The reference of the stack's position rows.
        stiffness: K [N/m].
        damping: D [N s/m].
        mass: M [kg].
        tasks: The task stack (the paper's when None).
    """

    name = "impedance"
    parameter_names = ("stiffness", "damping", "mass")
    #: What a study shows beside each parameter, and the values it admits.
    parameter_units: ClassVar[dict[str, str]] = {"stiffness": "N/m", "damping": "N s/m",
                                                 "mass": "kg"}
    parameter_ranges: ClassVar[dict[str, str]] = {"stiffness": "(0, 1e9]",
                                                  "damping": "[0, 1e9]", "mass": "(0, 1e6]"}

    def __init__(self, robot, trajectory, stiffness: float = 40.0, damping: float = 40.0,
                 mass: float = 10.0, tasks=None) -> None:
        for key, value in (("stiffness", stiffness), ("mass", mass)):
            if not value > 0:
                raise InvalidArgumentError(f"{key}: expected > 0, got {value!r}")
        super().__init__(robot, trajectory, tasks)
        self.stiffness, self.damping, self.mass = stiffness, damping, mass

    def compute(self, t: float, state: State) -> np.ndarray:
        """Return the torques at time ``t`` [s] and ``state``."""
        task = self.tasks.compute(state, t)  # e, edot, J, drift at this state and time
        force = -self.stiffness * task.error - self.damping * task.error_rate
        acceleration = force / self.mass - task.drift  # the J nudot the law asks for
        J_inverse = terms.factor_task_jacobian(task.jacobian, self.robot.max_condition)
        return terms.mass_matrix(state) @ J_inverse.solve(acceleration) + terms.bias(state)


#: The paper's circle, registered as the scenario ``impedance-circle``.
CIRCLE: Scenario = Scenario("impedance-circle", "the paper's circle, for the impedance law",
                            PAPER_CIRCLE.robot, PAPER_CIRCLE.initial, PAPER_CIRCLE.trajectory,
                            duration=20.0)

__all__ = ["CIRCLE", "Impedance"]
