r"""The reduced model as a plant: the physics the computed-torque law was derived from.

.. math::

    \dot q = q \oplus S \nu, \qquad \dot\nu = \bar H^{-1}(q) (\tau - \bar C \nu - \bar G),

so the no-slip constraints hold by construction. One step is classical RK4 in the exponential
chart ``q = q_k \oplus u`` centred at the step's start (Runge-Kutta-Munthe-Kaas), with the
chart velocity ``\dot u = J_r(u)^{-1} S \nu`` and every stage configuration from
``pin.integrate``: fourth order on the manifold. :func:`solve_ivp_run` integrates the same
model adaptively in minimal coordinates, as a reference.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin

from wmm.dynamics.terms import reduced_forward_dynamics
from wmm.model.coordinates import planar_dexp_inv
from wmm.model.robot import MobileManipulator
from wmm.sim.disturbances import Wrench
from wmm.sim.plants.base import Plant

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
TorqueFunction = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
#: RK4 weights of the four stages.
_WEIGHTS = np.array([1.0, 2.0, 2.0, 1.0]) / 6.0


class ModelPlant(Plant):
    """The robot's own reduced model, integrated by RK4 on the configuration manifold.

    Args:
        robot: The robot (the plant's truth); the plant keeps its own Pinocchio data.
        disturbances: Wrenches on its frames over time windows (:mod:`wmm.sim.disturbances`).

    Attributes:
        max_lateral_velocity: Largest lateral velocity of P over a step since the reset
            [m/s]: a check, zero by construction up to integration error.
    """

    continuous = True

    def __init__(self, robot: MobileManipulator, disturbances: Sequence[Wrench] = ()) -> None:
        self.robot = robot
        self.disturbances = [(w, w.frame_id(robot)) for w in disturbances]
        self.model = robot.model
        self.data = robot.model.createData()
        self.S, self.ST = robot.S_matrix, robot.ST_matrix
        self.nv = robot.nv
        self._slopes = np.zeros((4, robot.nv + robot.nu_size))
        self._q = self._nu = np.zeros(0)
        self.t, self.steps = 0.0, 0
        self.max_lateral_velocity = 0.0

    def reset(self, q0: np.ndarray, nu0: np.ndarray) -> None:
        """Start at ``(q0, nu0)`` (validated) and time 0."""
        q, nu = self.robot.check_state(q0, nu0)
        self._set(np.array(q), np.array(nu))
        self.t, self.steps = 0.0, 0
        self.max_lateral_velocity = 0.0

    def _set(self, q: np.ndarray, nu: np.ndarray) -> None:
        q.flags.writeable = nu.flags.writeable = False
        self._q, self._nu = q, nu

    @property
    def q(self) -> np.ndarray:
        """The true configuration."""
        return self._q

    @property
    def nu(self) -> np.ndarray:
        """The true independent velocities."""
        return self._nu

    def acceleration(self, q: np.ndarray, nu: np.ndarray, tau: np.ndarray,
                     v: np.ndarray, t: float = 0.0) -> np.ndarray:
        """Return ``nudot`` of the reduced model (``v = S nu`` given) at time ``t``."""
        for wrench, frame in self.disturbances:
            if wrench.active(t):
                J = pin.computeFrameJacobian(self.model, self.data, q, frame, LWA)
                tau = tau + self.ST.dot(J.T.dot(wrench.wrench))
        return reduced_forward_dynamics(self.model, self.data, self.S, self.ST, q, v, tau)

    def step(self, tau: np.ndarray | TorqueFunction, dt: float) -> None:
        """One RK4 step of ``dt`` under held torques, or a torque function of the stages.

        Raises:
            FloatingPointError: If the new state is not finite.
            numpy.linalg.LinAlgError: If Hbar stops being positive definite.
        """
        q, nu, t = self._q, self._nu, self.t
        torque = tau if callable(tau) else (lambda t, q, nu: tau)
        nv, model, integrate, slopes = self.nv, self.model, pin.integrate, self._slopes
        S, acceleration = self.S, self.acceleration
        y0 = np.concatenate((np.zeros(nv), nu))
        slopes[0, :nv] = v = S.dot(nu)  # Jr(0) = I
        slopes[0, nv:] = acceleration(q, nu, torque(t, q, nu), v, t)
        for stage, fraction in ((1, 0.5), (2, 0.5), (3, 1.0)):
            y = y0 + slopes[stage - 1] * (fraction * dt)
            u, nu_stage = y[:nv], y[nv:]
            q_stage = integrate(model, q, u)
            row = slopes[stage]
            row[:nv] = v = S.dot(nu_stage)
            row[0], row[1], _ = planar_dexp_inv(u[:3], v[:3])
            row[nv:] = acceleration(q_stage, nu_stage,
                                    torque(t + fraction * dt, q_stage, nu_stage), v,
                                    t + fraction * dt)
        y = y0 + _WEIGHTS.dot(slopes) * dt
        q_next, nu_next = integrate(model, q, y[:nv]), y[nv:]
        if not math.isfinite(q_next.sum() + nu_next.sum()):  # NaN or inf anywhere
            raise FloatingPointError("the state is no longer finite")
        lateral = abs(pin.difference(model, q, q_next)[1]) / dt
        if lateral > self.max_lateral_velocity:
            self.max_lateral_velocity = lateral
        self._set(q_next, nu_next)
        self.steps += 1
        self.t = self.steps * dt  # not a running sum: the same times as the loop's k dt

    def native_spec(self) -> dict | None:
        """The native loop's model plant: its wrenches, each on its frame of the robot."""
        if type(self) is not ModelPlant:
            return None
        return {"disturbances": [w.native_spec(self.robot) for w, _ in self.disturbances]}

    def checks(self) -> dict:
        """The largest lateral velocity of P over a step [m/s]."""
        return {"max_lateral_velocity": self.max_lateral_velocity}


def solve_ivp_run(robot: MobileManipulator, torque: TorqueFunction, q0: np.ndarray,
                  nu0: np.ndarray, t_eval: np.ndarray, rtol: float, atol: float
                  ) -> tuple[np.ndarray, list[np.ndarray], np.ndarray, str | None]:
    """Integrate the reduced model adaptively (DOP853) in the chart, control continuous.

    Returns:
        ``(t, configurations, nu, failure)``: the samples reached, and the solver's message
        when it stopped early (None otherwise).
    """
    from scipy.integrate import solve_ivp  # here: it costs every `wmm` command 0.3 s to import

    coordinates = robot.coordinates
    data = robot.model.createData()
    S, ST, nv = robot.S_matrix, robot.ST_matrix, robot.nv

    def rhs(t: float, state: np.ndarray) -> np.ndarray:
        z, velocity = state[:nv], state[nv:]
        qz = coordinates.q_from_chart(z)
        v = S.dot(velocity)
        return np.concatenate((coordinates.chart_rate(z, v), reduced_forward_dynamics(
            robot.model, data, S, ST, qz, v, torque(t, qz, velocity))))

    state0 = np.concatenate((coordinates.chart_from_q(q0), nu0))
    solution = solve_ivp(rhs, (0.0, float(t_eval[-1])), state0, method="DOP853",
                         t_eval=t_eval, rtol=rtol, atol=atol)
    configurations = [coordinates.q_from_chart(solution.y[:nv, k])
                      for k in range(solution.t.size)]
    failure = None if solution.status == 0 else f"solve_ivp: {solution.message}"
    return solution.t, configurations, solution.y[nv:].T, failure
