"""Composite adaptive computed torque for an unknown payload (Slotine and Li's filtered form)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from controllers.computed_torque import TaskSpaceComputedTorque
from controllers.observer import MomentumIntegrator
from wmm._validation import check_positive
from wmm.dynamics import terms
from wmm.dynamics.state import State
from wmm.exceptions import RobotDescriptionError
from wmm.model.limits import effort_limits
from wmm.model.robot import MobileManipulator
from wmm.tasks import TaskStack
from wmm.trajectories import Trajectory

#: The payload parameters, in the frame of the joint that carries it.
PARAMETERS = ("mass", "first_moment_x", "first_moment_y", "first_moment_z")


class PayloadRegressor:
    r"""The payload's terms, linear in ``theta = [m, m c_x, m c_y, m c_z]``.

    A body with mass ``m`` and first moment ``m c`` (in the frame of the joint carrying it),
    and no rotational inertia about that joint's origin, adds to the reduced model

    .. math::

        \Delta\bar H = \sum_i \theta_i \bar H_i, \quad
        \Delta\bar C = \sum_i \theta_i \bar C_i, \quad
        \Delta\bar G = \sum_i \theta_i \bar G_i ,

    with ``H_i, C_i, G_i`` those of the robot with every inertia removed but the payload
    body's, set to the ``i``-th unit parameter (Pinocchio's algorithms are linear in the
    inertias, so a difference of two such models gives a first-moment column).

    Args:
        robot: The robot.
        joint: The joint carrying the payload (its id).
    """

    def __init__(self, robot: MobileManipulator, joint: int) -> None:
        self.robot, self.joint = robot, joint
        self.models, self.datas = [], []
        for k in range(4):
            model = robot.model.copy()
            for j in range(model.njoints):
                model.inertias[j] = pin.Inertia.Zero()
            lever = np.zeros(3) if k == 0 else np.eye(3)[k - 1]
            # Unit mass at `lever` with no rotational inertia about the joint's origin: an
            # unphysical inertia about the centre of mass, which the constructor refuses and
            # the (linear) algorithms do not mind.
            inertia = pin.Inertia.Zero()
            inertia.mass, inertia.lever = 1.0, lever
            inertia.inertia = -(lever.dot(lever) * np.eye(3) - np.outer(lever, lever))
            model.inertias[joint] = inertia
            self.models.append(model)
            self.datas.append(model.createData())

    def terms(self, state: State) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``H_i`` ``(4, n, n)``, ``C_i`` ``(4, n, n)`` and ``G_i`` ``(4, n)``."""
        S, ST = self.robot.S_matrix, self.robot.ST_matrix
        Hs: list[np.ndarray] = []
        Cs: list[np.ndarray] = []
        Gs: list[np.ndarray] = []
        for model, data in zip(self.models, self.datas, strict=True):
            Hs.append(ST.dot(pin.crba(model, data, state.q).dot(S)))
            Cs.append(ST.dot(pin.computeCoriolisMatrix(model, data, state.q, state.v).dot(S)))
            Gs.append(ST.dot(pin.computeGeneralizedGravity(model, data, state.q)))
        H, C, G = np.array(Hs), np.array(Cs), np.array(Gs)
        H[1:] -= H[0]
        C[1:] -= C[0]
        G[1:] -= G[0]
        return H, C, G


def physical_payload(theta: np.ndarray, max_offset: float) -> np.ndarray:
    """The physical payload nearest ``theta = [m, m c]`` (Euclidean): ``|m c| <= r m``.

    The projection onto the second-order cone of the payloads whose mass is not negative
    and whose centre lies within ``r = max_offset`` [m] of the carrying joint.
    """
    m, moment = float(theta[0]), theta[1:]
    norm, r = float(np.linalg.norm(moment)), max_offset
    if norm <= r * m:
        return theta
    if r * norm <= -m:  # in the polar cone: the nearest physical payload is none
        return np.zeros_like(theta)
    mass = (m + r * norm) / (1.0 + r * r)
    return np.concatenate(([mass], (r * mass / norm) * moment))


class AdaptivePayload(TaskSpaceComputedTorque):
    r"""Computed torque that learns an unknown payload's mass and first moment.

    Composite adaptation in Slotine and Li's filtered form (``docs/laws.md``). The momentum
    observer of :class:`~controllers.observer.DisturbanceObserver` filters the lumped torque
    error into ``r``; the same filter, applied to each payload parameter's own momentum
    ``H_i nu`` and forces ``C_i^T nu - G_i``, gives the filtered regressor ``W`` with
    ``r = W theta`` for a payload ``theta``, and no acceleration measured. Recursive least
    squares with exponential forgetting fits it, once per sample ``k``:

    .. math::

        K = P W^T (\lambda I + W P W^T)^{-1}, \quad
        \hat\theta \leftarrow \hat\theta + K (r - W \hat\theta), \quad
        P \leftarrow (P - K W P) / \lambda, \quad \lambda = e^{-dt / T_f},

    with the trace of ``P`` capped at its initial value (no blow-up where ``W`` does not
    excite a direction, which then keeps its estimate), and each estimate projected onto the
    physical payloads, ``|m c| <= m r_max`` (a mass >= 0 whose centre lies within
    ``max_offset`` of the carrying joint): the nearest one in the Euclidean sense, the
    projection onto a second-order cone. Where the plant differs from the model in a way
    no payload explains (MuJoCo's wheels carry inertia and slip), the projection keeps the
    estimate physical instead of fitting a negative mass that turns the adapted model
    singular,

    and computed torque runs on the adapted model ``Hbar + sum theta_i H_i``,
    ``h + sum theta_i (C_i nu + G_i)``. With an exact model ``r = 0`` and the estimates stay
    at zero: the law is the paper's. The payload's own rotational inertia is outside this
    parameterization; it matters only while the carrying link turns.

    Args:
        robot: The robot (the controller's model).
        trajectory: Desired ``traj(t) -> (xd, xd_dot, xd_ddot)``.
        kp: Proportional gains [1/s^2].
        kd: Derivative gains [1/s].
        forgetting_time: T_f [s] (default 5): older samples weigh less, so what the transient
            taught (when the payload's rotational inertia, outside the model, acts) fades.
        initial_covariance: ``P_0 = p_0 I`` [kg^2] (default 1: a payload of the order of a
            kilogram).
        observer_gain: The filter's K_O [1/s] (default 20).
        payload_frame: The frame carrying the payload; the end effector when None.
        max_offset: The farthest the payload's centre may lie from the carrying joint,
            ``r_max`` [m] (default 0.5).
        tasks: The task stack; the paper's when None.
        effort_limit: The actuators' limits (``"urdf"``, numbers) or None: the filter then
            sees the torque the motors can give, so saturation is not taken for a payload.
        **options: Further computed-torque options (null space, posture).

    Attributes:
        theta: The estimates ``[m, m c_x, m c_y, m c_z]`` [kg, kg m] in the carrying joint's
            frame.
    """

    name = "adaptive"
    _native_kind = "adaptive"
    stateful = True
    parameter_names = ("kp", "kd", "forgetting_time", "initial_covariance", "observer_gain",
                       "max_offset", "null_damping", "posture", "posture_gain")

    def __init__(self, robot: MobileManipulator, trajectory: Trajectory,
                 kp: float | np.ndarray = 4.0, kd: float | np.ndarray = 4.0,
                 forgetting_time: float = 5.0, initial_covariance: float = 1.0,
                 observer_gain: float = 20.0,
                 payload_frame: str | None = None, tasks: TaskStack | None = None,
                 max_offset: float = 0.5,
                 effort_limit: object = None, **options: Any) -> None:
        super().__init__(robot, trajectory, kp, kd, tasks, **options)
        self.limits = None if effort_limit is None else effort_limits(robot, effort_limit)
        self.forgetting_time = check_positive("forgetting_time", forgetting_time)
        self.initial_covariance = check_positive("initial_covariance", initial_covariance)
        self.observer_gain = check_positive("observer_gain", observer_gain)
        self.max_offset = check_positive("max_offset", max_offset)
        frame = payload_frame if payload_frame is not None else robot.ee_frame
        if not robot.model.existFrame(frame):
            raise RobotDescriptionError(f"payload_frame: no frame named {frame!r}")
        self.payload_frame = frame
        self.regressor = PayloadRegressor(robot, robot.model.frames[
            robot.model.getFrameId(frame)].parentJoint)
        self.observer = MomentumIntegrator(self.observer_gain)
        self.filter = MomentumIntegrator(self.observer_gain)
        self.reset()

    def _native_extras(self) -> dict:
        return {"observer_gain": float(self.observer_gain),
                "payload_joint": int(self.regressor.joint),
                "forgetting_time": float(self.forgetting_time),
                "initial_covariance": float(self.initial_covariance),
                "max_offset": float(self.max_offset),
                "limits": None if self.limits is None else np.array(self.limits, dtype=float)}

    def reset(self) -> None:
        """Forget the estimates (a run starts)."""
        super().reset()
        self.observer.reset()
        self.filter.reset()
        self.theta = np.zeros(4)
        self.covariance = self.initial_covariance * np.eye(4)
        self._tau = np.zeros(self.robot.nu_size)
        self._t: float | None = None

    def compute(self, t: float, state: State) -> np.ndarray:
        """Return computed torque on the adapted model [N m].

        The estimates advance once per new ``t``.
        """
        H, nu = terms.mass_matrix(state), state.nu
        beta = terms.coriolis(state).T.dot(nu) - terms.gravity(state)
        r = self.observer.update(t, H.dot(nu), beta, self._tau)
        H_i, C_i, G_i = self.regressor.terms(state)
        # Columns: each parameter's filtered torque, from -(H_i nu) and -(C_i^T nu - G_i).
        W = self.filter.update(t, -(H_i.dot(nu)).T,
                               -(np.einsum("kji,j->ik", C_i, nu) - G_i.T))
        if self._t is not None and t > self._t:
            self._least_squares(W, r, np.exp(-(t - self._t) / self.forgetting_time))
            self.theta = physical_payload(self.theta, self.max_offset)
        self._t = t
        H_hat = H + np.tensordot(self.theta, H_i, 1)
        h_hat = terms.bias(state) + np.tensordot(self.theta, np.einsum("kij,j->ki", C_i, nu)
                                                 + G_i, 1)
        J, command = self.acceleration_command(t, state)
        tau = self.torque(state, J, command, H_hat, h_hat)
        self._tau = tau if self.limits is None else np.clip(tau, -self.limits, self.limits)
        return tau

    def _least_squares(self, W: np.ndarray, r: np.ndarray, forgetting: float) -> None:
        P = self.covariance
        PWT = P.dot(W.T)
        gain = np.linalg.solve(forgetting * np.eye(W.shape[0]) + W.dot(PWT), PWT.T).T
        self.theta = self.theta + gain.dot(r - W.dot(self.theta))
        P = (P - gain.dot(W).dot(P)) / forgetting
        P = 0.5 * (P + P.T)
        trace, cap = np.trace(P), 4.0 * self.initial_covariance
        self.covariance = P * (cap / trace) if trace > cap else P

    def observe(self) -> dict[str, np.ndarray]:
        """The payload estimates ``[m, m c_x, m c_y, m c_z]`` [kg, kg m]."""
        return {"payload_estimate": self.theta.copy()}
