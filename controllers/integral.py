"""Computed torque with integral action on the task error, and anti-windup."""

from __future__ import annotations

from typing import Any

import numpy as np

from controllers.computed_torque import TaskSpaceComputedTorque
from wmm._validation import as_positive_gains
from wmm.dynamics import terms
from wmm.dynamics.state import State
from wmm.model.limits import effort_limits
from wmm.model.robot import MobileManipulator
from wmm.specs import gains
from wmm.tasks import TaskStack
from wmm.trajectories import Trajectory


class ComputedTorqueIntegral(TaskSpaceComputedTorque):
    r"""Computed torque plus integral action on the task error (``docs/laws.md``).

    The integrator integrates the residual of the computed-torque error equation,

    .. math::

        \varepsilon = \ddot e + K_d \dot e + K_p e, \qquad
        \xi(t) = \int_0^t \varepsilon = \dot e - \dot e_0 + K_d (e - e_0) + K_p \int_0^t e ,

    which needs no acceleration, and the law asks ``J nudot = -K_d edot - K_p e - b - K_i xi``.
    With an exact model ``epsilon = 0``, so ``xi`` stays at zero and the law is the paper's. A
    disturbance ``d`` (a task acceleration the model misses) gives ``xi -> d / K_i`` with time
    constant ``1 / K_i`` and then ``epsilon = 0`` again: the error returns to
    ``eddot + Kd edot + Kp e = 0`` and to zero, whatever the constant ``d``. Expanded, it is a
    PID on the task error with the closed-loop poles of computed torque plus one at ``-K_i``.

    Anti-windup: when the command would exceed the effort limits, the integrator holds its
    value for that period (conditional integration), so it does not wind up under saturation.

    Args:
        robot: The robot (the controller's model).
        trajectory: Desired ``traj(t) -> (xd, xd_dot, xd_ddot)``.
        kp: Proportional gains [1/s^2] (as computed torque).
        kd: Derivative gains [1/s].
        ki: Integral gain K_i [1/s]: the disturbance-rejection bandwidth (default 5 rad/s,
            2.5 x the task bandwidth of 2 rad/s).
        tasks: The task stack; the paper's when None.
        effort_limit: The actuators' limits the anti-windup knows (``"urdf"``, numbers), or
            None for no limits.
        **options: Further computed-torque options (null space, posture).
    """

    name = "integral"
    _native_kind = "integral"
    stateful = True
    parameter_names = ("kp", "kd", "ki", "null_damping", "posture", "posture_gain")

    def __init__(self, robot: MobileManipulator, trajectory: Trajectory,
                 kp: float | np.ndarray = 4.0, kd: float | np.ndarray = 4.0,
                 ki: float | np.ndarray = 5.0, tasks: TaskStack | None = None,
                 effort_limit: object = None, **options: Any) -> None:
        super().__init__(robot, trajectory, kp, kd, tasks, **options)
        self.ki = as_positive_gains("ki", ki, self.dim)
        self.limits = None if effort_limit is None else effort_limits(robot, effort_limit)
        self.reset()

    def _native_extras(self) -> dict:
        return {"ki": gains(self.ki, self.dim),
                "limits": None if self.limits is None else np.array(self.limits, dtype=float)}

    def reset(self) -> None:
        """Empty the integrator (a run starts)."""
        super().reset()
        self.xi = np.zeros(self.dim)
        self.held_steps = 0
        self._sample: tuple[float, np.ndarray, np.ndarray, np.ndarray] | None = None

    def compute(self, t: float, state: State) -> np.ndarray:
        """Return ``tau`` [N m]; the integrator advances once per new time ``t``."""
        task = self.tasks.compute(state, t)
        e, e_dot = task.error, task.error_rate
        held = xi = np.zeros(self.dim)
        if self._sample is not None:
            t_last, e_last, e_dot_last, held = self._sample  # the state at the last sample
            xi = held if t == t_last else (
                held + (e_dot - e_dot_last) + self.kd * (e - e_last)
                + self.kp * (0.5 * (t - t_last)) * (e + e_last))
        H, h = terms.mass_matrix(state), terms.bias(state)
        base = -self.kd * e_dot - self.kp * e - task.drift
        tau = self.torque(state, task.jacobian, base - self.ki * xi, H, h)
        if (self.limits is not None and np.any(np.abs(tau) > self.limits)
                and xi is not held):
            xi = held  # the actuators saturate: hold the integrator for this period
            self.held_steps += 1
            tau = self.torque(state, task.jacobian, base - self.ki * xi, H, h)
        self._sample, self.xi = (t, e, e_dot, xi), xi
        return tau

    def observe(self) -> dict[str, np.ndarray]:
        """The integrator's state ``xi`` [task units / s]."""
        return {"integral_state": self.xi.copy()}
