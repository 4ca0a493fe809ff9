"""The ``qp`` law's description for the native core, and its record read back.

The native core (``src/native/qp.cpp``) runs the same cascade as :mod:`controllers.qp_cascade`
from the description :func:`law_spec` gives (the law's public parameters, one entry per
``nu`` coordinate), and records per sample the numbers of
:meth:`controllers.qp.TaskSpaceQP.observe` in one row, which :func:`observed` splits into the
same named series. It solves each QP from the previous step's active set and, where that
fails, by ProxQP's dense solver (from the proxsuite wheel's headers, found at build time)
and the primal active-set method, in the Python law's order; built without the headers it
has the active-set paths alone. Its ``qp_iterations`` and ``qp_status`` follow the C++
solver's own paths and can differ from the Python law's on single steps.

With ``traction_mu`` or ``min_normal`` the description carries the robot's contact map
(:attr:`wmm.model.contacts.GroundContacts.wrench_to_forces`); the core builds the contact
forces' map in ``nudot`` from the same CRBA and RNEA passes that give ``Hbar`` and ``h``
(``data.Fcrb[1] S`` and ``data.f[1]``, as :func:`wmm.dynamics.contacts.ground_wrench_map`),
the rows of :func:`controllers.qp.contact_rows`, and the contact level of the cascade.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from controllers.qp_bounds import joint_columns
from wmm.specs import LawSpec, gains


def law_spec(law: Any) -> LawSpec:
    """The native core's description of ``law`` as it is now.

    ``law`` is a :class:`controllers.qp.TaskSpaceQP` (not imported: the law imports this).
    """
    robot, n, dim = law.robot, law.robot.nu_size, law.tasks.dim
    index, lower, upper = np.zeros(n, dtype=int), np.full(n, -np.inf), np.full(n, np.inf)
    arm = {robot.model.names[j]: i for i, j in enumerate(robot.arm_joint_ids)}
    for name, column, idx_q, nq in joint_columns(robot):
        if name in arm and nq == 1:
            index[column] = idx_q
            lower[column] = law.position_lower[arm[name]]
            upper[column] = law.position_upper[arm[name]]
    limits = law.torque_limits
    levels = np.concatenate([np.full(task.dim, task.priority) for task in law.tasks])
    weights = np.concatenate([np.full(task.dim, float(task.weight)) for task in law.tasks])
    return LawSpec("qp", kp=gains(law.kp, dim), kd=gains(law.kd, dim),
                   max_condition=float(robot.max_condition),
                   null_damping=float(law.null_damping), posture_gain=float(law.posture_gain),
                   posture=None if law.posture is None else np.array(law.posture),
                   dt=float(law.dt),
                   torque_lower=np.full(n, -np.inf) if limits is None else -np.array(limits),
                   torque_upper=np.full(n, np.inf) if limits is None else np.array(limits),
                   position_index=tuple(int(i) for i in index), position_lower=lower,
                   position_upper=upper, velocity_limits=np.array(law.velocity_limits),
                   max_acceleration=np.array(law.max_acceleration),
                   row_levels=tuple(int(v) for v in levels), row_weights=weights,
                   traction_mu=law.traction_mu, min_normal=law.normal_floor,
                   contact_map=(None if law.contacts is None
                                else np.array(law.contacts.wrench_to_forces)))


def observed(series: np.ndarray, n: int, levels: int, traction: bool = False,
             normals: int = 0) -> dict[str, np.ndarray]:
    """The native record's rows as the named series of :meth:`~controllers.qp.TaskSpaceQP.observe`.

    ``series`` is ``(samples, 2 n + levels + 7)``, ``n`` the ``nu`` size; with contact rows
    (``traction``, or ``normals`` contacts with a normal-force floor) it has
    ``1 + 2 traction + normals`` columns more: the contact slack, the traction bound per
    wheel, the normal bound per contact.
    """
    at = np.cumsum([0, 2, n, n, 1 + levels, 1, 1, 1, 1])
    names = ("qp_active_bounds", "qp_torque_bound", "qp_joint_bound", "qp_slack",
             "qp_iterations", "qp_solves", "qp_status", "qp_torque_clip")
    out = {}
    for i, name in enumerate(names):
        block = series[:, at[i]:at[i + 1]]
        out[name] = block[:, 0].copy() if at[i + 1] - at[i] == 1 and i >= 4 else block.copy()
    if not traction and not normals:
        return out
    start = int(at[-1])
    out["qp_contact_slack"] = series[:, start].copy()
    start += 1
    if traction:
        out["qp_traction_bound"] = series[:, start:start + 2].copy()
        start += 2
    if normals:
        out["qp_normal_bound"] = series[:, start:start + normals].copy()
    return out


__all__ = ["law_spec", "observed"]
