"""A generalized-momentum disturbance observer on the reduced model, and the law using it."""

from __future__ import annotations

from typing import Any

import numpy as np

from controllers.computed_torque import TaskSpaceComputedTorque
from wmm._validation import check_positive
from wmm.dynamics import terms
from wmm.dynamics.state import State
from wmm.model.limits import effort_limits
from wmm.model.robot import MobileManipulator
from wmm.tasks import TaskStack
from wmm.trajectories import Trajectory


class MomentumIntegrator:
    r"""The discrete filter a momentum observer runs, for any 'momentum' and 'force'.

    For a momentum ``p(t)`` with ``dp/dt = u + beta + d`` (``u`` held over each period,
    ``beta`` known, ``d`` unknown), it returns ``r`` with ``dr/dt = K (d - r)``:

    .. math::

        r = K \Big(p - p_0 - \int_0^t (u + \beta + r)\, ds\Big),

    the integral by the trapezoid rule on ``beta`` and the held ``u`` and ``r`` of the period.
    Arrays of any shape work (a regressor: one column per parameter).
    """

    def __init__(self, gain: float) -> None:
        self.gain = gain
        self.reset()

    def reset(self) -> None:
        """Start again at the next update."""
        self._last: tuple | None = None
        self.r: np.ndarray | None = None

    def update(self, t: float, p: np.ndarray, beta: np.ndarray,
               u: np.ndarray | float = 0.0) -> np.ndarray:
        """Advance to time ``t`` and return ``r(t)``.

        Takes ``p(t)``, ``beta(t)`` and the ``u`` held since the last update; a second update
        at the same ``t`` returns the same ``r``.
        """
        if self._last is None:
            self._last = (t, p, beta, np.zeros_like(p))
            self.r = np.zeros_like(p)
            return self.r
        assert self.r is not None  # set with self._last
        t_last, p0, beta_last, integral = self._last
        if t == t_last:
            return self.r
        integral = integral + (t - t_last) * (u + 0.5 * (beta + beta_last) + self.r)
        self.r = self.gain * (p - p0 - integral)
        self._last = (t, p0, beta, integral)
        return self.r


class DisturbanceObserver(TaskSpaceComputedTorque):
    r"""Computed torque with a generalized-momentum disturbance observer (``docs/laws.md``).

    The controller's model is ``Hbar nudot + Cbar nu + Gbar = tau + tau_d`` with ``tau_d``
    the lumped torque error (payload, mass errors, disturbances). With ``p = Hbar nu`` and
    ``d/dt Hbar = Cbar + Cbar^T``,

    .. math::

        \dot p = \tau + \bar C^T \nu - \bar G + \tau_d, \qquad
        \hat\tau_d = K_O \Big(p - p_0 - \int_0^t (\tau + \bar C^T \nu - \bar G
                     + \hat\tau_d)\Big),

    so ``d/dt tau_d_hat = K_O (tau_d - tau_d_hat)``: a first-order estimate with bandwidth
    ``K_O``, with no acceleration measured. The law subtracts it from computed torque:
    ``tau = tau_CT - tau_d_hat``. With an exact model the estimate stays at zero.

    Args:
        robot: The robot (the controller's model).
        trajectory: Desired ``traj(t) -> (xd, xd_dot, xd_ddot)``.
        kp: Proportional gains [1/s^2].
        kd: Derivative gains [1/s].
        observer_gain: K_O [1/s] (default 20: 10 x the task bandwidth, 50 x below the 1 kHz
            sample rate).
        tasks: The task stack; the paper's when None.
        effort_limit: The actuators' limits (``"urdf"``, numbers) or None: the observer then
            integrates the torque the motors can give, not the one asked for.
        **options: Further computed-torque options (null space, posture).
    """

    name = "observer"
    _native_kind = "observer"
    stateful = True
    parameter_names = ("kp", "kd", "observer_gain", "null_damping", "posture", "posture_gain")

    def __init__(self, robot: MobileManipulator, trajectory: Trajectory,
                 kp: float | np.ndarray = 4.0, kd: float | np.ndarray = 4.0,
                 observer_gain: float = 20.0, tasks: TaskStack | None = None,
                 effort_limit: object = None, **options: Any) -> None:
        super().__init__(robot, trajectory, kp, kd, tasks, **options)
        self.observer_gain = check_positive("observer_gain", observer_gain)
        self.limits = None if effort_limit is None else effort_limits(robot, effort_limit)
        self.observer = MomentumIntegrator(self.observer_gain)
        self.reset()

    def _native_extras(self) -> dict:
        return {"observer_gain": float(self.observer_gain),
                "limits": None if self.limits is None else np.array(self.limits, dtype=float)}

    def reset(self) -> None:
        """Forget the estimate (a run starts)."""
        super().reset()
        self.observer.reset()
        self._tau = np.zeros(self.robot.nu_size)
        self.estimate = np.zeros(self.robot.nu_size)

    def compute(self, t: float, state: State) -> np.ndarray:
        """Return ``tau = tau_CT - tau_d_hat`` [N m]."""
        H = terms.mass_matrix(state)
        beta = terms.coriolis(state).T.dot(state.nu) - terms.gravity(state)
        self.estimate = self.observer.update(t, H.dot(state.nu), beta, self._tau)
        J, command = self.acceleration_command(t, state)
        tau = self.torque(state, J, command, H, terms.bias(state)) - self.estimate
        self._tau = tau if self.limits is None else np.clip(tau, -self.limits, self.limits)
        return tau

    def observe(self) -> dict[str, np.ndarray]:
        """The disturbance estimate ``tau_d_hat`` [N m]."""
        return {"disturbance_estimate": np.array(self.estimate)}
