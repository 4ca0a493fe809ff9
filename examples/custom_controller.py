"""Write your own control law against the public API: a task-space impedance controller.

A controller subclasses ``controllers.Controller`` (or ``TaskSpaceController`` for a task
stack and a trajectory) and implements ``compute(t, state) -> tau``. The state is validated
once by the loop; ``state.q``, ``state.nu`` and the frame quantities are read-only, and the
terms come from ``wmm.dynamics.terms``. This one shapes the task-space inertia to a diagonal mass M:

    tau = Hbar J^-1 (xdd_d - Jdot nu + M^-1 (-K e - D edot)) + Cbar nu + Gbar

(with M = K / Kp it is the paper's computed torque). It is compared with the built-in law.

    python examples/custom_controller.py [--duration 20]
"""

from __future__ import annotations

import argparse

import numpy as np

import wmm
from controllers import TaskSpaceController
from wmm.dynamics import terms
from wmm.dynamics.state import State


class TaskImpedance(TaskSpaceController):
    """Task-space impedance: stiffness K [N/m], damping D [N s/m], apparent mass M [kg].

    On a redundant robot (more velocities than task rows) the law asks for the least-norm
    acceleration and damps the null-space velocity at ``null_damping`` [1/s].
    """

    name = "impedance"

    def __init__(self, robot, trajectory, stiffness=40.0, damping=40.0, mass=10.0, tasks=None,
                 null_damping=10.0):
        super().__init__(robot, trajectory, tasks)
        self.stiffness, self.damping, self.mass = stiffness, damping, mass
        self.null_damping = null_damping

    def compute(self, t: float, state: State) -> np.ndarray:
        """Return the torques at time ``t`` and ``state``."""
        task = self.tasks.compute(state, t)  # e, edot, J, drift at this state and time
        force = -self.stiffness * task.error - self.damping * task.error_rate
        acceleration = force / self.mass - task.drift  # the J nudot the law asks for
        J = task.jacobian
        if J.shape[0] == J.shape[1]:
            nudot = terms.factor_task_jacobian(J, self.robot.max_condition).solve(acceleration)
        else:  # more velocities than rows: the least-norm nudot, the null space damped
            JJt = terms.factor_task_jacobian(J @ J.T, self.robot.max_condition ** 2, "J J^T")
            null_velocity = state.nu - J.T @ JJt.solve(J @ state.nu)
            nudot = J.T @ JJt.solve(acceleration) - self.null_damping * null_velocity
        return terms.mass_matrix(state) @ nudot + terms.bias(state)


def main(argv: list[str] | None = None) -> dict[str, wmm.Result]:
    """Run the example; ``argv`` as on the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0)
    args = parser.parse_args(argv)

    scenario = wmm.scenarios.get("paper-line")
    setup = scenario.setup()
    laws = {"impedance": TaskImpedance(setup.robot, setup.trajectory),
            "computed-torque": scenario.controller(setup=setup)}
    results = {}
    for name, law in laws.items():
        results[name] = wmm.simulate(setup.robot, law, setup.q0, setup.nu0, args.duration)
        print(f"{name:>16}: final |e| = {np.abs(results[name].error[-1]).max():.2e} m")
    # K = 40, M = 10 is Kp = 4, and D = 40 is Kd = 4: the two laws are the same law.
    difference = np.abs(results["impedance"].tau - results["computed-torque"].tau).max()
    print(f"largest torque difference: {difference:.1e} N m")
    return results


if __name__ == "__main__":
    main()
