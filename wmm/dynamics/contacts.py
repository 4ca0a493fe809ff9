r"""The forces the ground contacts carry, from the reduced model: a state and nudot in.

The reduced model hides the ground: the rolling constraints' multipliers (the wheels'
in-plane forces) are projected out by S, and the vertical force and the roll and pitch
moments are not in the planar root's equations at all. Both come back from one quantity:
the 6-D wrench ``W`` the world puts into the tree through the planar root, which RNEA
computes anyway (``data.f[1]``, at P in platform axes, gravity included):

.. math::

    W(q, \nu, \dot\nu) = [F_x, F_y, F_z, M_x, M_y, M_z]
        = W_0(q, \nu) + W_1(q)\, \dot\nu ,

with ``W_0 = data.f[1]`` after ``nonLinearEffects(q, S nu)`` and ``W_1 = data.Fcrb[1] S``
after the CRBA (the same passes that give ``Cbar nu + Gbar`` and ``Hbar``). Its planar rows
``[Fx, Fy, Mz]`` are the base rows of ``H S nudot + C v + G``, i.e. ``A^T lambda``: the
rolling constraints' multipliers are the wheels' ground forces. The constant map of
:class:`wmm.model.contacts.GroundContacts` splits ``W`` over the contacts:

- each wheel's longitudinal force ``f_long = (Fx +- Mz/b)/2`` (equivalently
  ``(tau_i - I_i omegadot_i)/r_i`` from the wheel's own row);
- the wheels' **lateral sum** ``Fy``, split **equally** between them. Rigid-body mechanics
  cannot tell the split (a squeeze along the axle has no moment about it); the equal split
  is what MuJoCo does while both wheels stick. A law that needs a safe bound whatever the
  split can constrain the sum ``lateral.sum()`` only;
- the normals: statically determinate with three contacts, with more a rigid platform on
  vertical springs (see :mod:`wmm.model.contacts` for how far that can be trusted);
- casters carry a normal force only (they swivel and roll).

Forces are **ground on robot**, in the platform frame (``x`` forward, ``y`` left, ``z`` up),
valid while every contact is closed and the wheels roll without slipping: the model's
assumption. A negative normal means the model asks the floor to pull (the contact would
open); a tangential force beyond ``mu N`` means the wheel would slide.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from wmm._validation import as_vector
from wmm.dynamics import terms
from wmm.exceptions import InvalidArgumentError
from wmm.model.contacts import LATERAL, LONGITUDINAL, NORMAL, GroundContacts, ground_contacts

if TYPE_CHECKING:
    from wmm.dynamics.state import State

__all__ = ["LATERAL", "LONGITUDINAL", "NORMAL", "ContactForces", "contact_force_map",
           "contact_forces", "ground_wrench_map"]

_WRENCH_MAP = "ground wrench W0, W1"


class ContactForces(NamedTuple):
    """The forces of the ground on the robot at its contacts, in the platform frame.

    Attributes:
        longitudinal: Each wheel's force along the platform's x axis ``(right, left)`` [N].
        lateral: Each wheel's force along the platform's y axis ``(right, left)`` [N]: the
            lateral sum split equally (the split is not determined by the dynamics).
        normal: Normal (vertical) force of each contact ``(right wheel, left wheel,
            casters...)`` [N], the MuJoCo plant's ``contact_normal`` order.
        wrench: The total ground wrench at P ``[Fx, Fy, Fz, Mx, My, Mz]`` [N, N m].
    """

    longitudinal: np.ndarray
    lateral: np.ndarray
    normal: np.ndarray
    wrench: np.ndarray

    @property
    def lateral_sum(self) -> float:
        """The wheels' total lateral force ``Fy`` [N]: the determined part of ``lateral``."""
        return float(self.wrench[1])

    def vector(self) -> np.ndarray:
        """All forces in one vector ``[longitudinal, lateral, normal]`` [N].

        The rows of :func:`contact_force_map`; slice it with :data:`LONGITUDINAL`,
        :data:`LATERAL` and :data:`NORMAL`.
        """
        return np.concatenate((self.longitudinal, self.lateral, self.normal))


def _read_only(*arrays: np.ndarray) -> None:
    for array in arrays:
        array.flags.writeable = False


def ground_wrench_map(state: State) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(W0, W1)`` with the ground wrench at P ``W = W0 + W1 @ nudot``.

    ``W0 = data.f[1]`` after ``nonLinearEffects(q, S nu)`` ``(6,)`` [N, N m] and
    ``W1 = data.Fcrb[1] @ S`` after the CRBA ``(6, nu_size)``, both at P in platform axes.
    Cached in the state; the same passes fill the state's ``Hbar`` and ``Cbar nu + Gbar``
    (:mod:`wmm.dynamics.terms`) when they are not there yet.
    """
    cache = state.cache
    cached = cache.get(_WRENCH_MAP)
    if cached is not None:
        return cached
    robot = state.robot
    model, data = robot.model, state.dynamics_data
    H = pin.crba(model, data, state.q, pin.Convention.LOCAL)
    W1 = data.Fcrb[1].dot(robot.S_matrix)
    if terms.HBAR not in cache:
        Hbar = robot.ST_matrix.dot(H.dot(robot.S_matrix))
        _read_only(Hbar)
        cache[terms.HBAR] = Hbar
    nle = pin.nonLinearEffects(model, data, state.q, state.v)
    W0 = np.array(data.f[1].vector)
    if terms.BIAS not in cache:
        bias = robot.ST_matrix.dot(nle)
        _read_only(bias)
        cache[terms.BIAS] = bias
    _read_only(W0, W1)
    cached = cache[_WRENCH_MAP] = (W0, W1)
    return cached


def _contacts(state: State, contacts: GroundContacts | None) -> GroundContacts:
    if contacts is None:
        return ground_contacts(state.robot)
    if not isinstance(contacts, GroundContacts):
        raise InvalidArgumentError(f"contacts: expected a GroundContacts "
                                   f"(wmm.model.contacts.ground_contacts), got {contacts!r}")
    return contacts


def contact_force_map(state: State, contacts: GroundContacts | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(F0, F1)``: the contact forces are ``F0 + F1 @ nudot``, affine in nudot.

    Rows as :meth:`ContactForces.vector`: ``[f_long_R, f_long_L, f_lat_R, f_lat_L, N_R,
    N_L, N_casters...]`` [N] (slices :data:`LONGITUDINAL`, :data:`LATERAL`,
    :data:`NORMAL`). ``F0`` ``(4 + n,)`` [N]; ``F1`` ``(4 + n, nu_size)`` [N per rad/s^2
    or m/s^2]. With the torque as the variable, substitute ``nudot = Hbar^-1 (tau - bias)``.
    Linear constraints for a QP follow directly, e.g. ``N >= N_min`` and, per wheel, the
    pyramid ``|f_long|, |f_lat| <= mu N / sqrt(2)`` inscribed in the friction cone.

    Args:
        state: The state.
        contacts: The contact set; the robot's default (:func:`ground_contacts`) when None.

    Returns:
        Read-only arrays, cached in the state per contact set.

    Raises:
        RobotDescriptionError: If the robot's contacts cannot be found.
    """
    contacts = _contacts(state, contacts)
    key = ("contact force map", contacts)
    cached = state.cache.get(key)
    if cached is None:
        W0, W1 = ground_wrench_map(state)
        F0, F1 = contacts.wrench_to_forces.dot(W0), contacts.wrench_to_forces.dot(W1)
        _read_only(F0, F1)
        cached = state.cache[key] = (F0, F1)
    return cached


def contact_forces(state: State, nudot: object = None, *, tau: object = None,
                   contacts: GroundContacts | None = None) -> ContactForces:
    """Return the forces the ground contacts carry at a state and an acceleration.

    Give the acceleration ``nudot`` [rad/s^2, m/s^2], or the torque ``tau`` [N m, N] and
    the acceleration comes from the forward dynamics ``Hbar^-1 (tau - Cbar nu - Gbar)``.
    One RNEA pass at ``(q, S nu, S nudot)`` gives the ground wrench ``W = data.f[1]``; the
    contact set's constant map splits it.

    Args:
        state: The state.
        nudot: The independent accelerations ``(nu_size,)``.
        tau: The torques ``(nu_size,)`` instead of ``nudot``.
        contacts: The contact set; the robot's default (:func:`ground_contacts`) when None.

    Returns:
        The forces, ground on robot, in the platform frame [N] (see :class:`ContactForces`).

    Raises:
        InvalidArgumentError: Neither or both of ``nudot`` and ``tau``, or a wrong shape.
        RobotDescriptionError: If the robot's contacts cannot be found.
        numpy.linalg.LinAlgError: If ``tau`` is given and Hbar is not positive definite.
    """
    contacts = _contacts(state, contacts)
    robot = state.robot
    if (nudot is None) == (tau is None):
        raise InvalidArgumentError("contact_forces: give the acceleration nudot or the "
                                   "torque tau (one of them)")
    if tau is not None:
        nudot = terms.forward_dynamics(state, as_vector("tau", tau, robot.nu_size))
    else:
        nudot = as_vector("nudot", nudot, robot.nu_size)
    pin.rnea(robot.model, state.dynamics_data, state.q, state.v, robot.S_matrix.dot(nudot))
    wrench = np.array(state.dynamics_data.f[1].vector)
    forces = contacts.wrench_to_forces.dot(wrench)
    return ContactForces(forces[LONGITUDINAL], forces[LATERAL], forces[NORMAL], wrench)
