r"""Coordinates of a mobile manipulator: Pinocchio's q, the paper's qp, and the chart z.

Pinocchio's configuration ``q`` starts with the planar root ``[x_P, y_P, cos phi, sin phi]``
(velocity ``[v_x, v_y, omega]`` in the platform frame), then the wheel and arm joints in model
order, continuous joints as cos/sin pairs. The paper's coordinates are
``qp = [x_C, y_C, phi, arm joint positions]`` with ``C = P + d (cos phi, sin phi)`` (the
wheel angles left out; see ``docs/model.md``). The chart ``z = [x_P, y_P, phi, joint
positions]`` gives minimal coordinates for the ``solve_ivp`` reference, and
:func:`planar_dexp_inv` the chart velocity of the planar joint used by the manifold RK4.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from wmm._validation import as_vector
from wmm.exceptions import InvalidArgumentError

_UNIT_TOLERANCE = 1e-9


class Coordinates:
    """Conversions between ``q``, ``qp`` and ``z`` for one model.

    Args:
        model: Pinocchio model whose joint 1 is the planar root at P.
        d: Distance from P forward to C [m].
        wheel_ids: ``(left, right)`` wheel joint ids.
        arm_ids: The other joints after the root, in model order (the paper's theta_i).
    """

    def __init__(self, model: pin.Model, d: float, wheel_ids: tuple[int, int],
                 arm_ids: list[int]) -> None:
        self.model, self.d = model, d
        self.wheel_ids, self.arm_ids = wheel_ids, arm_ids
        self.nq, self.nv = model.nq, model.nv
        self.paper_size = 3 + len(arm_ids)
        # Joints whose configuration holds a cos/sin pair: planar (nq 4, nv 3), continuous.
        self._unit_joints = [j.id for j in model.joints[1:] if j.nq - j.nv == 1]
        self._pair_starts = [model.joints[j].idx_q + model.joints[j].nq - 2
                             for j in self._unit_joints]

    # ----------------------------------------------------------------- validation
    def check_q(self, q: object) -> np.ndarray:
        """Return ``q`` as a float array after checking its shape, finiteness and pairs.

        Raises:
            InvalidArgumentError: On a wrong shape, a non-finite value, or a cos/sin pair
                that is not unit length (naming the joint).
        """
        q = as_vector("q", q, self.nq)
        values = q.tolist()  # scalar arithmetic: a few Python operations per pair
        for pair, start in enumerate(self._pair_starts):
            c, s = values[start], values[start + 1]
            if abs(c * c + s * s - 1.0) > 2 * _UNIT_TOLERANCE:
                raise InvalidArgumentError(
                    f"q: the cos/sin pair q[{start}:{start + 2}] of joint "
                    f"{self.model.names[self._unit_joints[pair]]!r} must have unit length, "
                    f"got {math.sqrt(c * c + s * s)!r}")
        return q

    # ----------------------------------------------------------------- joints
    def set_joint(self, q: np.ndarray, joint_id: int, value: float) -> None:
        """Write one joint's position (angle or length) into ``q``."""
        joint = self.model.joints[joint_id]
        if joint.nq == 1:
            q[joint.idx_q] = value
        else:
            q[joint.idx_q:joint.idx_q + 2] = np.cos(value), np.sin(value)

    def joint_position(self, q: np.ndarray, joint_id: int) -> float:
        """Read one joint's position (angle or length) from ``q``."""
        joint = self.model.joints[joint_id]
        if joint.nq == 1:
            return float(q[joint.idx_q])
        return float(np.arctan2(q[joint.idx_q + 1], q[joint.idx_q]))

    # ----------------------------------------------------------------- paper coordinates
    def q_from_paper(self, qp: object, wheel_angles: object = (0.0, 0.0)) -> np.ndarray:
        """Return ``q`` for ``qp = [x_C, y_C, phi, joints]`` and ``(left, right)`` wheel angles."""
        qp = as_vector("qp", qp, self.paper_size)
        wheel_angles = as_vector("wheel_angles", wheel_angles, 2)
        q = pin.neutral(self.model)
        c, s = np.cos(qp[2]), np.sin(qp[2])
        q[:4] = qp[0] - self.d * c, qp[1] - self.d * s, c, s
        for joint_id, angle in zip(self.wheel_ids, wheel_angles, strict=True):
            self.set_joint(q, joint_id, angle)
        for joint_id, value in zip(self.arm_ids, qp[3:], strict=True):
            self.set_joint(q, joint_id, value)
        return q

    def paper_from_configurations(self, Q: np.ndarray) -> np.ndarray:
        """Return the paper coordinates of each row of ``Q`` ``(N, nq)`` (rows not validated)."""
        Q = np.asarray(Q, dtype=float)
        if Q.ndim != 2 or Q.shape[1] != self.nq:
            raise InvalidArgumentError(f"Q: expected shape (N, {self.nq}), got {Q.shape}")
        phi = np.arctan2(Q[:, 3], Q[:, 2])
        out = np.empty((Q.shape[0], self.paper_size))
        out[:, 0] = Q[:, 0] + self.d * np.cos(phi)
        out[:, 1] = Q[:, 1] + self.d * np.sin(phi)
        out[:, 2] = phi
        for i, j in enumerate(self.arm_ids):
            joint = self.model.joints[j]
            column = Q[:, joint.idx_q]
            if joint.nq == 2:
                column = np.arctan2(Q[:, joint.idx_q + 1], column)
            out[:, 3 + i] = column
        return out

    def velocity_from_paper(self, qp: object) -> np.ndarray:
        r"""Return ``V(qp)`` with ``v_nowheel = V qpdot`` (Pinocchio's v without the wheels).

        With ``C = P + d (cos phi, sin phi)``:
        ``[v_x, v_y] = R(phi)^T (Cdot - d phidot (-sin phi, cos phi))``.
        """
        qp = as_vector("qp", qp, self.paper_size)
        c, s = np.cos(qp[2]), np.sin(qp[2])
        V = np.eye(self.paper_size)
        V[:2, :2] = [[c, s], [-s, c]]
        V[1, 2] = -self.d
        return V

    def nowheel_v(self) -> np.ndarray:
        """Indices in Pinocchio's ``v`` of the platform and arm velocities (no wheels)."""
        return np.concatenate((np.arange(3), [self.model.joints[j].idx_v for j in self.arm_ids]
                               )).astype(int)

    # ----------------------------------------------------------------- the chart
    def chart_from_q(self, q: object) -> np.ndarray:
        """Return ``z = [x_P, y_P, phi, joint positions]`` ``(nv,)``, wheels included."""
        q = self.check_q(q)
        z = np.empty(self.nv)
        z[:3] = q[0], q[1], np.arctan2(q[3], q[2])
        for j in range(2, self.model.njoints):
            z[self.model.joints[j].idx_v] = self.joint_position(q, j)
        return z

    def q_from_chart(self, z: np.ndarray) -> np.ndarray:
        """Return ``q`` for chart coordinates ``z`` (see :meth:`chart_from_q`)."""
        q = np.empty(self.nq)
        q[:4] = z[0], z[1], np.cos(z[2]), np.sin(z[2])
        for j in range(2, self.model.njoints):
            self.set_joint(q, j, z[self.model.joints[j].idx_v])
        return q

    @staticmethod
    def chart_rate(z: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Return ``zdot`` for Pinocchio's velocity ``v``: the platform velocity in the world."""
        zdot = v.copy()
        c, s = np.cos(z[2]), np.sin(z[2])
        zdot[0] = c * v[0] - s * v[1]
        zdot[1] = s * v[0] + c * v[1]
        return zdot


def planar_dexp_inv(u: np.ndarray, w: np.ndarray) -> tuple[float, float, float]:
    r"""Return :math:`J_r(u)^{-1} w` for the planar joint, the chart velocity of SE(2).

    ``u = (rho_x, rho_y, theta)`` is a tangent vector at ``q0`` with ``q = q0 \oplus u``, and
    ``w`` the body velocity at ``q``; :math:`J_r` is Pinocchio's ``dIntegrate`` with respect
    to its second argument.

    Args:
        u: Chart coordinates ``(3,)``.
        w: Body velocity ``(3,)`` ``[v_x, v_y, omega]``.

    Returns:
        ``udot`` as three floats (the last is ``omega``).

    Raises:
        FloatingPointError: If ``u`` or ``w`` is not finite (a diverged state).
    """
    r1, r2, th = u.tolist()  # Python floats: scalar arithmetic without numpy overhead
    w1, w2, w3 = w.tolist()
    if not math.isfinite(r1 + r2 + th + w1 + w2 + w3):
        raise FloatingPointError(f"the chart velocity of a non-finite state: u = {u}, w = {w}")
    if abs(th) < 1e-4:
        th2 = th * th
        s = 1.0 - th2 / 6.0
        f1 = th / 6.0 - th * th2 / 120.0  # (th - sin th) / th^2
        f2 = 0.5 - th2 / 24.0  # (1 - cos th) / th^2
    else:
        sin, cos = math.sin(th), math.cos(th)
        s = sin / th
        f1 = (th - sin) / (th * th)
        f2 = (1.0 - cos) / (th * th)
    cp = th * f2
    y1 = w1 - (r1 * f1 - r2 * f2) * w3
    y2 = w2 - (r1 * f2 + r2 * f1) * w3
    det = s * s + cp * cp  # 2 (1 - cos th) / th^2: zero only at whole turns within one step
    if not det > 1e-12:
        raise FloatingPointError(f"the platform turned {th:.3g} rad within one step: diverged")
    return (s * y1 - cp * y2) / det, (cp * y1 + s * y2) / det, w3
