r"""Rolling constraints of a wheeled platform and the null space S that they leave.

This module knows wheels and their ground contacts, nothing of arms or of control. Each
drive wheel rolls without slipping at its contact point: the material point of the wheel
that touches the ground has zero horizontal velocity,

.. math::

    v_{contact} = v_{centre} + \omega_{wheel} \times (-r\, e_z) = 0
    \quad \text{(two horizontal components per wheel)}.

Stacked for every wheel and written with Pinocchio's velocity ``v`` (the planar root's
velocity in the platform frame, then the joint rates), this is ``A(q) v = 0``. Expressed in
the platform frame the rows do not depend on ``q``, so the independent velocities ``nu`` (the
wheel rates, then the other joint rates) give the base velocity through a constant matrix:
``v = S nu`` with ``A S = 0``. For two coaxial wheels of radius r at half-track b this gives
``v_x = r (omega_R + omega_L) / 2``, ``v_y = 0``, ``omega = r (omega_R - omega_L) / (2 b)``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from wmm.exceptions import RobotDescriptionError

#: Velocity indices of the planar root joint (platform v_x, v_y, yaw rate) in Pinocchio.
BASE_V = (0, 1, 2)


class Wheel(NamedTuple):
    """A drive wheel: its joint and its rolling radius.

    Attributes:
        joint_id: Index of the wheel's joint in the Pinocchio model.
        radius: Rolling radius [m].
    """

    joint_id: int
    radius: float


class Drive(NamedTuple):
    """The no-slip kinematics of a wheeled platform.

    Attributes:
        A: Independent constraint rows ``(3, nv)`` in the platform frame, ``A v = 0``.
        rows: Indices of those rows among the stacked contact rows of
            :func:`contact_jacobians`.
        S: Null-space basis ``(nv, nu_size)``: ``v = S nu``.
        independent_v: Velocity index in ``v`` of each entry of ``nu``.
        lateral_rows: Indices of the rows of ``A`` that involve no wheel rate (the
            platform's no-sideslip constraints).
    """

    A: np.ndarray
    rows: np.ndarray
    S: np.ndarray
    independent_v: np.ndarray
    lateral_rows: np.ndarray


def contact_jacobians(model: pin.Model, data: pin.Data, q: np.ndarray,
                      wheels: tuple[Wheel, ...]) -> np.ndarray:
    """Return the horizontal contact-point velocity Jacobians in the platform frame.

    Args:
        model: Pinocchio model whose joint 1 is the planar root.
        data: Its data (overwritten).
        q: Configuration ``(nq,)``.
        wheels: The drive wheels.

    Returns:
        Array ``(2 * len(wheels), nv)``: for each wheel, the rows of the contact point's
        longitudinal (platform x) and lateral (platform y) velocity [m/s per unit of v].
    """
    pin.computeJointJacobians(model, data, q)
    rotation_world_to_platform = data.oMi[1].rotation.T
    rows = []
    for wheel in wheels:
        jacobian = pin.getJointJacobian(model, data, wheel.joint_id,
                                        pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        # The wheel's material point at the contact, r below the centre (world axes):
        # v + w x (-r e_z) = v + r (-w_y, w_x, 0).
        horizontal = jacobian[:2] + wheel.radius * np.vstack((-jacobian[4], jacobian[3]))
        rows.append(rotation_world_to_platform[:2, :2] @ horizontal)
    return np.vstack(rows)


def derive_drive(model: pin.Model, data: pin.Data, q: np.ndarray, wheels: tuple[Wheel, Wheel],
                 tolerance: float = 1e-10) -> Drive:
    """Derive A and S of a differential drive from its rolling constraints.

    The independent velocities are ordered ``[omega_R, omega_L, other joint rates in model
    order]``, as in the paper; ``wheels`` is given as ``(left, right)``.

    Args:
        model: Pinocchio model whose joint 1 is the planar root.
        data: Its data (overwritten).
        q: A configuration at which to evaluate the constraints.
        wheels: The left and right drive wheels.
        tolerance: Rank tolerance on the constraint rows.

    Returns:
        The drive's constraint rows and null space.

    Raises:
        RobotDescriptionError: If the constraints do not determine the platform's motion
            from the wheel rates, or over-determine it (wheels not on a common axle).
    """
    left, right = wheels
    stacked = contact_jacobians(model, data, q, wheels)
    # Keep the rows that add to the rank, in order: the independent constraints.
    kept: list[int] = []
    for index in range(stacked.shape[0]):
        candidate = stacked[[*kept, index]]
        if np.linalg.matrix_rank(candidate, tol=tolerance) == len(kept) + 1:
            kept.append(index)
    constraint = stacked[kept]

    wheel_v = [model.joints[w.joint_id].idx_v for w in (right, left)]
    base_v = list(BASE_V)
    other_v = [i for i in range(model.nv) if i not in base_v and i not in wheel_v]
    independent_v = np.array(wheel_v + other_v)

    a_base = constraint[:, base_v]
    if constraint.shape[0] != len(base_v) or np.linalg.matrix_rank(a_base, tol=tolerance) < 3:
        raise RobotDescriptionError(
            "drive wheels: the rolling constraints of the two wheels do not fix the platform's "
            f"velocity from the wheel rates ({constraint.shape[0]} independent constraints, "
            f"{np.linalg.matrix_rank(a_base, tol=tolerance)} on the platform; a differential "
            "drive needs 3 and 3): are both wheels on one horizontal axle?"
        )
    S = np.zeros((model.nv, independent_v.size))
    S[independent_v, np.arange(independent_v.size)] = 1.0
    S[base_v] = -np.linalg.solve(a_base, constraint[:, independent_v])
    wheel_columns = constraint[:, wheel_v]
    lateral_rows = np.flatnonzero(np.all(np.abs(wheel_columns) < tolerance, axis=1))
    return Drive(A=constraint, rows=np.array(kept), S=S, independent_v=independent_v,
                 lateral_rows=lateral_rows)
