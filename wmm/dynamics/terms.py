r"""Terms of the nonholonomic dynamics, from Pinocchio's algorithms, read from a State.

This module turns a state into numbers. It holds no time, no trajectory and no gains. The
full model (Pinocchio's coordinates, ``v = S nu``) is

.. math::

    H(q) \dot v + C(q, v) v + G(q) = E \tau + A^T(q) \lambda ,

and projecting through the constant null space S (``S^T A^T = 0``, ``\dot S = 0`` in the
platform frame, ``S^T E = I``) gives the reduced model of eq. (8)

.. math::

    \bar H \dot\nu + \bar C \nu + \bar G = \tau, \quad
    \bar H = S^T H S, \; \bar C = S^T C S, \; \bar G = S^T G .

With a task ``\dot x = J \nu``, the operational-space model of eq. (9), with the correction
of ``docs/model.md`` (``J^{-1} \dot J``, not the printed ``\dot J^{-1} J``), is

.. math::

    \tilde H = J^{-T} \bar H J^{-1}, \;
    \tilde C = J^{-T} (\bar C - \bar H J^{-1} \dot J) J^{-1}, \;
    \tilde G = J^{-T} \bar G .

The functions taking a :class:`~wmm.dynamics.state.State` cache what they compute in it
(``Hbar`` and ``Cbar nu + Gbar`` are computed once per state) and run on the state's own
dynamics data, so its kinematics pass stays intact and the robot is never written.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from wmm.exceptions import SingularJacobianError

if TYPE_CHECKING:
    from wmm.dynamics.state import State

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Keys of the terms a state caches.
HBAR, BIAS, GRAVITY, CORIOLIS = "Hbar", "Cbar nu + Gbar", "Gbar", "Cbar"


class FullDynamics(NamedTuple):
    """Terms of the unconstrained model in Pinocchio's coordinates.

    Attributes:
        H: Joint-space inertia matrix ``(nv, nv)`` [kg, kg m, kg m^2].
        C: Coriolis matrix ``(nv, nv)``, with ``C v`` the velocity term.
        G: Generalized gravity ``(nv,)`` [N, N m].
    """

    H: np.ndarray
    C: np.ndarray
    G: np.ndarray


class ReducedDynamics(NamedTuple):
    """Terms of the reduced model of eq. (8), in the independent velocities ``nu``.

    Attributes:
        H: ``Hbar = S^T H S`` ``(nu_size, nu_size)``.
        C: ``Cbar = S^T C S`` ``(nu_size, nu_size)``; ``Cbar @ nu`` is the velocity term.
        G: ``Gbar = S^T G`` ``(nu_size,)`` [N m].
    """

    H: np.ndarray
    C: np.ndarray
    G: np.ndarray


class TaskKinematics(NamedTuple):
    """Task coordinates and their first-order kinematics.

    Attributes:
        x: Task vector, e.g. ``[x_E, y_E, z_E, x_C, y_C]`` in the world frame [m].
        J: Task Jacobian ``J = J_q S`` ``(rows, nu_size)``: ``xdot = J nu``.
        Jdot_nu: Drift ``Jdot nu`` ``(rows,)`` [m/s^2]: ``xddot = J nudot + Jdot nu``.
    """

    x: np.ndarray
    J: np.ndarray
    Jdot_nu: np.ndarray


class OperationalSpace(NamedTuple):
    """Terms of the operational-space model of eq. (9).

    Attributes:
        H: ``H~ = J^-T Hbar J^-1`` ``(rows, rows)`` [kg].
        C: ``C~ = J^-T (Cbar - Hbar J^-1 Jdot) J^-1``; ``C~ @ xdot`` is the velocity term.
        G: ``G~ = J^-T Gbar`` ``(rows,)`` [N].
    """

    H: np.ndarray
    C: np.ndarray
    G: np.ndarray


# --------------------------------------------------------------------------- full model
def full_dynamics(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray) -> FullDynamics:
    """Return H (CRBA), C (computeCoriolisMatrix) and G (computeGeneralizedGravity), copies."""
    H = pin.crba(model, data, q).copy()
    H = np.triu(H) + np.triu(H, 1).T
    C = pin.computeCoriolisMatrix(model, data, q, v).copy()
    G = pin.computeGeneralizedGravity(model, data, q).copy()
    return FullDynamics(H, C, G)


def reduced_forward_dynamics(model: pin.Model, data: pin.Data, S: np.ndarray, ST: np.ndarray,
                             q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Return ``nudot = Hbar^-1 (tau - S^T nle(q, v))`` by Cholesky (LAPACK ``posv``).

    The plant's hot path: no validation, no state. ``v = S nu``.

    Raises:
        numpy.linalg.LinAlgError: If Hbar is not positive definite.
    """
    H = ST.dot(pin.crba(model, data, q).dot(S))
    rhs = tau - ST.dot(pin.nonLinearEffects(model, data, q, v))
    _, nudot, info = lapack.dposv(H, rhs)
    if info != 0:
        raise np.linalg.LinAlgError(f"Hbar is not positive definite (LAPACK posv info {info})")
    return nudot


# --------------------------------------------------------------------------- from a state
def _cached(state: State, key: str, compute) -> np.ndarray:
    value = state.cache.get(key)
    if value is None:
        value = state.cache[key] = compute()
        value.flags.writeable = False
    return value


def mass_matrix(state: State) -> np.ndarray:
    """Return ``Hbar = S^T H S`` ``(nu_size, nu_size)`` at the state (CRBA)."""
    value = state.cache.get(HBAR)  # computed already: no closure built
    if value is not None:
        return value
    robot = state.robot
    return _cached(state, HBAR, lambda: robot.ST_matrix.dot(
        pin.crba(robot.model, state.dynamics_data, state.q).dot(robot.S_matrix)))


def bias(state: State) -> np.ndarray:
    """Return ``Cbar nu + Gbar = S^T nle(q, S nu)`` [N m] at the state (RNEA, zero nudot)."""
    value = state.cache.get(BIAS)  # computed already: no closure built
    if value is not None:
        return value
    robot = state.robot
    return _cached(state, BIAS, lambda: robot.ST_matrix.dot(
        pin.nonLinearEffects(robot.model, state.dynamics_data, state.q, state.v)))


def gravity(state: State) -> np.ndarray:
    """Return ``Gbar = S^T G(q)`` [N m] at the state."""
    value = state.cache.get(GRAVITY)  # computed already: no closure built
    if value is not None:
        return value
    robot = state.robot
    return _cached(state, GRAVITY, lambda: robot.ST_matrix.dot(
        pin.computeGeneralizedGravity(robot.model, state.dynamics_data, state.q)))


def coriolis(state: State) -> np.ndarray:
    """Return ``Cbar = S^T C(q, S nu) S`` (``computeCoriolisMatrix``) at the state.

    It is the factorization with ``d/dt Hbar - 2 Cbar`` skew-symmetric, so that
    ``d/dt (Hbar nu) = tau + Cbar^T nu - Gbar`` (what momentum observers use).
    """
    value = state.cache.get(CORIOLIS)  # computed already: no closure built
    if value is not None:
        return value
    robot = state.robot
    return _cached(state, CORIOLIS, lambda: robot.ST_matrix.dot(pin.computeCoriolisMatrix(
        robot.model, state.dynamics_data, state.q, state.v).dot(robot.S_matrix)))


def reduced_dynamics(state: State) -> ReducedDynamics:
    """Return ``Hbar``, ``Cbar`` (from the Coriolis matrix) and ``Gbar`` of eq. (8)."""
    robot = state.robot
    S, ST = robot.S_matrix, robot.ST_matrix
    full = full_dynamics(robot.model, state.dynamics_data, state.q, state.v)
    return ReducedDynamics(ST @ full.H @ S, ST @ full.C @ S, ST @ full.G)


def forward_dynamics(state: State, tau: np.ndarray) -> np.ndarray:
    """Return ``nudot = Hbar^-1 (tau - Cbar nu - Gbar)`` [rad/s^2] (Cholesky).

    Raises:
        numpy.linalg.LinAlgError: If Hbar is not positive definite.
    """
    _, nudot, info = lapack.dposv(mass_matrix(state), tau - bias(state))
    if info != 0:
        raise np.linalg.LinAlgError(f"Hbar is not positive definite (LAPACK posv info {info})")
    return nudot


def frame_jacobian_derivatives(state: State, frame_ids: tuple[int, ...]) -> list[np.ndarray]:
    """Return ``Jdot`` of each frame ``(6, nu_size)``, world-aligned, along ``v = S nu``.

    From one ``computeJointJacobiansTimeVariation`` pass, on the dynamics data.
    """
    robot = state.robot
    model, data = robot.model, state.dynamics_data
    pin.computeJointJacobiansTimeVariation(model, data, state.q, state.v)
    out = []
    for frame_id in frame_ids:
        pin.updateFramePlacement(model, data, frame_id)
        out.append(pin.getFrameJacobianTimeVariation(model, data, frame_id, LWA)
                   .dot(robot.S_matrix))
    return out


# --------------------------------------------------------------------------- task space
class TaskJacobianInverse(NamedTuple):
    """The inverse of a square task matrix, checked for conditioning.

    Attributes:
        inverse: The inverse (LAPACK ``getrf`` then ``getri``).
        condition_number: The 1-norm condition number ``|J|_1 |J^-1|_1`` (exact).
    """

    inverse: np.ndarray
    condition_number: float

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """Return ``J^-1 rhs``."""
        return self.inverse.dot(rhs)


#: Factorizations of read-only matrices handed out with them, by ``id``: ``(J, J^-1,
#: condition)``. The native loop enters its stack's square J (factored in C++) for the
#: length of one call of a law written in Python (:func:`wmm.sim.law.native_callback`) and
#: removes it after; :func:`factor_task_jacobian` takes an entry only for that very array.
FACTORED: dict[int, tuple[np.ndarray, np.ndarray, float]] = {}


def factor_task_jacobian(J: np.ndarray, max_condition: float,
                         what: str = "task Jacobian J") -> TaskJacobianInverse:
    """Invert a square task matrix, refusing a singular or ill-conditioned one.

    Args:
        J: Square matrix ``(n, n)``.
        max_condition: Largest accepted 1-norm condition number.
        what: The matrix's name for the error message.

    Returns:
        The inverse and its condition number.

    Raises:
        SingularJacobianError: If J is singular or its condition number exceeds
            ``max_condition``.
    """
    known = FACTORED.get(id(J))
    if known is not None and known[0] is J:  # factored in C++ with J (the native loop's)
        condition = known[2]
        if not condition <= max_condition:  # also refuses NaN; +inf: singular
            raise SingularJacobianError(condition, max_condition, what)
        return TaskJacobianInverse(known[1].copy(), condition)
    lu, piv, info = lapack.dgetrf(J)
    if info > 0:
        raise SingularJacobianError(np.inf, max_condition, what)
    inverse, _ = lapack.dgetri(lu, piv)
    condition = lapack.dlange("1", J) * lapack.dlange("1", inverse)
    if not condition <= max_condition:  # also refuses NaN
        raise SingularJacobianError(condition, max_condition, what)
    return TaskJacobianInverse(inverse, condition)


def operational_space(reduced: ReducedDynamics, J: np.ndarray, Jdot: np.ndarray,
                      max_condition: float) -> OperationalSpace:
    """Return H~, C~ and G~ of eq. (9) from the reduced terms and a square J, Jdot.

    Raises:
        SingularJacobianError: If J cannot be inverted (see :func:`factor_task_jacobian`).
    """
    J_inv = factor_task_jacobian(J, max_condition).inverse
    H_tilde = J_inv.T @ reduced.H @ J_inv
    C_tilde = J_inv.T @ (reduced.C - reduced.H @ J_inv @ Jdot) @ J_inv
    G_tilde = J_inv.T @ reduced.G
    return OperationalSpace(0.5 * (H_tilde + H_tilde.T), C_tilde, G_tilde)
