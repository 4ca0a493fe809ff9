r"""Task-space inverse dynamics as a cascade of QPs: strict priorities under the robot's limits.

Every reduced coordinate is actuated, so the law chooses the acceleration ``x = nudot`` and
sends ``tau = Hbar x + Cbar nu + Gbar``. Each task asks ``J x + b = a*`` with
``a* = -K_d edot - K_p e`` (the drift ``b`` holds the reference's acceleration); the tasks of
one priority level are one weighted least-squares problem, and each level's optimum is held
while the next is solved. The motor torque bounds are hard; the joint position and velocity
limits are soft, given up (least violation first) only where the torque bounds leave no
room. See :mod:`controllers.qp_cascade` for the formulation, :mod:`controllers.qp_bounds`
for the joint limits as acceleration bounds and :mod:`controllers.qp_solver` for the exact
solve (ProxQP with an active-set polish and an independent KKT check).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import ClassVar

import numpy as np

from controllers.base import TaskSpaceController
from controllers.qp_bounds import acceleration_bounds, joint_columns
from controllers.qp_cascade import Bounds, ContactRows, Outcome, TaskLevel, solve_cascade
from wmm._validation import as_positive_gains, as_vector, check_positive
from wmm.dynamics import terms
from wmm.dynamics.contacts import LATERAL, LONGITUDINAL, NORMAL, contact_force_map
from wmm.dynamics.state import State
from wmm.exceptions import InvalidArgumentError, RobotDescriptionError
from wmm.model.contacts import GroundContacts, ground_contacts
from wmm.model.limits import effort_limits
from wmm.model.robot import MobileManipulator
from wmm.specs import LawSpec
from wmm.tasks import TaskStack
from wmm.tasks.task import check_priority, check_weight
from wmm.trajectories import Trajectory

#: A URDF limit at or beyond this magnitude means "none" (Pinocchio's default is DBL_MAX).
_NO_LIMIT = 1e300


def _finite_or_inf(values: np.ndarray, sign: float) -> np.ndarray:
    """Pinocchio's "no limit" values (``+-DBL_MAX``, NaN) as ``sign * inf``."""
    return np.where(np.isfinite(values) & (np.abs(values) < _NO_LIMIT), values, sign * np.inf)


def urdf_position_limits(robot: MobileManipulator) -> tuple[np.ndarray, np.ndarray]:
    """The URDF's position limits of the arm joints (``joint_names`` order), ``+-inf`` if none.

    Continuous joints (``nq = 2``) have none.
    """
    model = robot.model
    lower, upper = [], []
    for j in robot.arm_joint_ids:
        joint = model.joints[j]
        if joint.nq != 1:
            lower.append(-np.inf)
            upper.append(np.inf)
            continue
        lower.append(float(_finite_or_inf(model.lowerPositionLimit[joint.idx_q:][:1], -1)[0]))
        upper.append(float(_finite_or_inf(model.upperPositionLimit[joint.idx_q:][:1], 1)[0]))
    return np.array(lower), np.array(upper)


def _position_limits(robot: MobileManipulator, limits: object) -> tuple[np.ndarray, np.ndarray]:
    """Check ``position_limits`` (``"urdf"``, None or ``(lower, upper)`` per arm joint)."""
    names = robot.joint_names
    size = len(names)
    if limits is None:
        return np.full(size, -np.inf), np.full(size, np.inf)
    if isinstance(limits, str):
        if limits != "urdf":
            raise InvalidArgumentError(f"position_limits: expected 'urdf', None or (lower, "
                                       f"upper) of {size} joints, got {limits!r}")
        return urdf_position_limits(robot)
    expected = f"position_limits: expected (lower, upper) of {size} joints {names}"
    if not isinstance(limits, (tuple, list)) or len(limits) != 2:
        raise InvalidArgumentError(f"{expected}, got {limits!r}")
    try:
        lower, upper = (np.asarray(side, dtype=float) for side in limits)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{expected}, got {limits!r}") from exc
    for side, values in (("lower", lower), ("upper", upper)):
        if values.shape != (size,) or np.isnan(values).any():
            raise InvalidArgumentError(f"position_limits: expected {side} as {size} numbers "
                                       f"(joints {names}; +-inf for none), got {values}")
    crossed = [names[i] for i in np.flatnonzero(lower > upper)]
    if crossed:
        raise InvalidArgumentError(f"position_limits: lower > upper for joint(s) {crossed}")
    continuous = [names[i] for i, j in enumerate(robot.arm_joint_ids)
                  if robot.model.joints[j].nq != 1 and (np.isfinite(lower[i])
                                                        or np.isfinite(upper[i]))]
    if continuous:
        raise InvalidArgumentError(f"position_limits: joint(s) {continuous} are continuous "
                                   "and take no position limit (give +-inf)")
    return lower, upper


def _velocity_limits(robot: MobileManipulator, limits: object) -> np.ndarray:
    """Check ``velocity_limits`` (``"urdf"``, None, a number or ``nu_size`` numbers)."""
    n = robot.nu_size
    if limits is None:
        return np.full(n, np.inf)
    if isinstance(limits, str):
        if limits != "urdf":
            raise InvalidArgumentError(f"velocity_limits: expected 'urdf', None, a number or "
                                       f"{n} numbers, got {limits!r}")
        values = robot.model.velocityLimit[np.asarray(robot.independent_v)]
        return np.where(np.isfinite(values) & (values > 0) & (values < _NO_LIMIT), values,
                        np.inf)
    return _positive_or_inf("velocity_limits", limits, n)


def _positive_or_inf(name: str, value: object, size: int) -> np.ndarray:
    """A positive number or ``size`` of them, ``inf`` allowed (no limit)."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name}: expected a positive number or {size} positive "
                                   f"numbers (inf for none), got {value!r}") from exc
    if array.ndim == 0:
        array = np.full(size, float(array))
    if array.shape != (size,):
        raise InvalidArgumentError(f"{name}: expected a scalar or shape ({size},), got shape "
                                   f"{array.shape}")
    if np.isnan(array).any() or np.any(array <= 0):
        raise InvalidArgumentError(f"{name}: expected positive values (inf for none), got "
                                   f"{array}")
    return array


def _names(task: object, key: object, ee_frame: str) -> bool:
    """Whether ``key`` names ``task``.

    Its name, or (any case) its title or frame, or ``ee`` for a task on the end effector.
    """
    if not isinstance(key, str):
        return False
    if key == getattr(task, "name", None):
        return True
    folded, frame = key.casefold(), getattr(task, "frame", None)
    if folded == "ee" and frame == ee_frame:
        return True
    return any(isinstance(v, str) and v.casefold() == folded
               for v in (getattr(task, "title", None), frame))


def _task_levels(stack: TaskStack, priorities: Mapping | None, weights: Mapping | None,
                 ee_frame: str) -> None:
    """Apply the overrides by task name to the (bound) stack's tasks, and check the levels."""
    names = {task.name for task in stack}
    for argument, overrides, check in (("priorities", priorities, check_priority),
                                       ("weights", weights, check_weight)):
        if overrides is None:
            continue
        if not isinstance(overrides, Mapping):
            raise InvalidArgumentError(f"{argument}: expected a mapping of task names to "
                                       f"values, got {overrides!r}")
        named_by: dict[int, object] = {}  # a task's id: the key that named it
        for name, value in overrides.items():
            chosen = [task for task in stack if _names(task, name, ee_frame)]
            if not chosen:
                raise InvalidArgumentError(f"{argument}: no task named {name!r} in the stack "
                                           f"(its tasks: {', '.join(sorted(names))})")
            checked = check(f"{argument}[{name!r}]", value)
            for task in chosen:
                if id(task) in named_by:  # one would silently win over the other
                    raise InvalidArgumentError(
                        f"{argument}: {named_by[id(task)]!r} and {name!r} both name the task "
                        f"{task.name!r}; give it once")
                named_by[id(task)] = name
                setattr(task, "weight" if argument == "weights" else "priority", checked)
    used = sorted({task.priority for task in stack})
    missing = [level for level in range(used[-1] + 1) if level not in used]
    if missing:
        where = ", ".join(f"{task.name} {task.priority}" for task in stack)
        raise InvalidArgumentError(f"priorities: no task holds level {missing[0]} (the levels "
                                   f"run 0, 1, ... without a gap; the tasks' levels: {where})")


def null_space_acceleration(nu: np.ndarray, theta: np.ndarray | None,
                            posture: np.ndarray | None,
                            damping: float, gain: float) -> np.ndarray:
    """``a_0 = -K_null nu``, less ``K_posture (theta - theta_ref)`` on the joints (not wheels).

    Computed torque's null-space acceleration (``tau_0 = Hbar a_0``).
    """
    a0 = -damping * nu
    if posture is not None and theta is not None:
        a0[2:] -= gain * (theta - posture)
    return a0


def _contact_parameters(robot: MobileManipulator, traction_mu: object,
                        min_normal: object, contact_stiffness: object = None
                        ) -> tuple[float | None, float | None, GroundContacts | None]:
    """Check the contact parameters; the robot's contacts when traction_mu or min_normal is on."""
    mu = _optional_number("traction_mu", traction_mu, "a positive finite friction "
                          "coefficient (None: no traction bound)")
    if mu is not None and not mu > 0.0:
        raise InvalidArgumentError(f"traction_mu: expected a positive finite friction "
                                   f"coefficient (None: no traction bound), got {traction_mu!r}")
    floor = _optional_number("min_normal", min_normal, "a finite force >= 0 [N] (None: no "
                             "normal-force bound)")
    if floor is not None and not floor >= 0.0:
        raise InvalidArgumentError(f"min_normal: expected a finite force >= 0 [N] (None: no "
                                   f"normal-force bound), got {min_normal!r}")
    if mu is None and floor is None:
        if contact_stiffness is not None:
            raise InvalidArgumentError("contact_stiffness: the contacts' stiffnesses are for "
                                       "the contact rows; give traction_mu or min_normal too")
        return None, None, None
    try:
        contacts = ground_contacts(robot)
        if contact_stiffness is not None:
            try:
                contacts = contacts.with_stiffness(contact_stiffness)
            except InvalidArgumentError as exc:
                raise InvalidArgumentError(f"contact_{exc}") from exc
    except RobotDescriptionError as exc:
        which = " and ".join(name for name, value in (("traction_mu", mu), ("min_normal", floor))
                             if value is not None)
        raise InvalidArgumentError(f"{which}: the law needs the robot's ground contacts, "
                                   f"which cannot be found: {exc}") from exc
    if floor is not None:
        import pinocchio as pin

        weight = pin.computeTotalMass(robot.model) * float(np.linalg.norm(
            robot.model.gravity.linear))
        if floor * contacts.size > weight:  # the normals sum to the weight at rest
            raise InvalidArgumentError(
                f"min_normal: {floor:g} N on each of the {contacts.size} contacts is more than "
                f"the robot's weight ({weight:.1f} N) can carry; expected at most "
                f"{weight / contacts.size:.1f} N")
    return mu, floor, contacts


def _optional_number(name: str, value: object, expected: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            value):
        raise InvalidArgumentError(f"{name}: expected {expected}, got {value!r}")
    return float(value)


def contact_rows(F0: np.ndarray, F1: np.ndarray, traction_mu: float | None,
                 min_normal: float | None) -> ContactRows:
    r"""The contact rows in ``x = nudot`` from the contact forces ``F0 + F1 x``.

    Per drive wheel (right, left), the four-sided friction pyramid inscribed in the cone of
    ``traction_mu`` with its faces across the wheel's axes: ``|f_long| <= mu N / sqrt(2)``
    and ``|f_lat| <= mu N / sqrt(2)`` (four one-sided rows; they imply ``|f_t| <= mu N``
    and ``N >= 0``). Per contact (wheels, then casters), ``N >= min_normal``.

    Args:
        F0: The forces at ``x = 0`` ``(4 + c,)`` [N] (:func:`contact_force_map`'s rows).
        F1: Their map ``(4 + c, n)`` [N per rad/s^2 or m/s^2].
        traction_mu: The cone's coefficient, or None for no traction rows.
        min_normal: The least normal force [N], or None for no normal rows.

    Returns:
        The rows: the traction rows first (wheel by wheel: ``f_long <=``, ``-f_long <=``,
        ``f_lat <=``, ``-f_lat <=``), then the normal rows.
    """
    matrices, lower, upper = [], [], []
    if traction_mu is not None:
        rows = np.arange(F0.size)
        longitudinal, lateral, normal = rows[LONGITUDINAL], rows[LATERAL], rows[NORMAL][:2]
        face = traction_mu / math.sqrt(2.0)
        for wheel in range(2):
            k = normal[wheel]
            for i in (longitudinal[wheel], lateral[wheel]):
                for sign in (1.0, -1.0):
                    matrices.append(sign * F1[i] - face * F1[k])
                    upper.append(face * F0[k] - sign * F0[i])
                    lower.append(-np.inf)
    if min_normal is not None:
        for k in np.arange(F0.size)[NORMAL]:
            matrices.append(F1[k])
            lower.append(min_normal - F0[k])
            upper.append(np.inf)
    return ContactRows(np.array(matrices).reshape(len(lower), F1.shape[1]), np.array(lower),
                       np.array(upper))


class TaskSpaceQP(TaskSpaceController):
    r"""Task-space inverse dynamics QP: strict priorities, torque bounds, joint limits.

    Per control step, on the reduced model (see :mod:`controllers.qp_cascade`): the torque
    bounds are hard; the joint limits (as acceleration bounds over the horizon ``dt``, Del
    Prete's viable form: :mod:`controllers.qp_bounds`) hold unless the torque bounds forbid
    it, and then give way by the least amount; the tasks follow by priority level (0 first),
    each level a weighted least-squares problem whose optimum the next ones keep; the
    directions no task sets follow computed torque's null space (damping ``K_null``, posture).
    With no bound active it **is** computed torque: on a square stack ``tau = Hbar J^-1 a +
    h``, on a redundant one the dynamically consistent inverse with the same null-space torque.

    Each task's ``priority`` and ``weight`` come from the task (``FramePosition(...,
    priority=1)``), or from ``priorities`` and ``weights`` by task name here. A conflict
    never raises: the law records it (:meth:`observe`). A solver failure raises
    :class:`wmm.QPSolverError` (the loop ends the run as ``controller-error`` with it).

    The law is not stateful in the loop's sense: it keeps each QP's last active set only to
    start the next solve from it, and every answer is checked against the KKT conditions, so
    the torques do not depend on it (beyond rounding).

    Args:
        robot: The robot (its model is the controller's model).
        trajectory: Desired ``traj(t) -> (xd, xd_dot, xd_ddot)`` of the stack's position rows.
        kp: Proportional gains [1/s^2], a scalar or one per task row.
        kd: Derivative gains [1/s], a scalar or one per task row.
        tasks: The task stack; the paper's ``[FramePosition(E), PlanarPoint(C)]`` when None.
        dt: The control period [s]: the horizon of the joint limits' acceleration bounds.
        effort_limit: Motor torque bounds [N m, N]: ``"urdf"`` (default), a number, one per
            ``nu`` entry, or None for none.
        position_limits: ``"urdf"`` (default), None, or ``(lower, upper)`` with one entry per
            arm joint (``robot.joint_names``) [rad, m], ``+-inf`` for none.
        velocity_limits: ``"urdf"`` (default), None, a number or one per ``nu`` entry
            [rad/s, m/s], ``inf`` for none.
        max_acceleration: The deceleration the viability bounds assume a joint can brake with
            [rad/s^2, m/s^2], a number or one per ``nu`` entry (default 10; ``inf``: position
            bounds over one period only).
        priorities: Priority levels by task (e.g. ``{"E": 0, "C": 1}``), overriding the
            tasks' own; a task is named by its name, or (any case) its title or frame, or
            ``ee`` for the end effector's (``"ee"``, ``"platform"``).
        weights: Weights by task name, overriding the tasks' own.
        null_damping: K_null [1/s] of the directions no task sets (default 2).
        posture: Joint positions ``theta_ref`` (paper coordinates after ``phi``) the null space
            pulls towards [rad, m]; None for damping only.
        posture_gain: K_posture [1/s^2] (default 1).
        limit_margin: The fraction of each limit the law keeps in reserve, in [0, 1)
            (default 0.02): it plans with the velocity limits times ``1 - limit_margin`` and
            the position ranges shrunk by ``limit_margin / 2`` of their width at each end.
            The bounds are exact for an acceleration held over the period; the plant's
            acceleration drifts inside it (the torque is held, ``Hbar`` and ``h`` are not),
            and the margin absorbs that (about 0.3 % of the velocity limit on
            ``tiago-limits``).
        traction_mu: The law's own friction coefficient (below the floor's) [-], or None
            (default) for no traction bound: each drive wheel's in-plane ground force stays
            in the pyramid ``|f_long|, |f_lat| <= traction_mu N / sqrt(2)`` (inscribed in
            the cone ``|f_t| <= traction_mu N``).
        min_normal: The least normal force of every contact (wheels and casters) [N], or
            None (default): 0 with ``traction_mu`` (no contact lifts: the model's forces
            hold only while all are closed, :attr:`normal_floor`), else none. With a floor
            above 0 no wheel or caster lifts and the base does not tip.
            The contact rows (both) are soft, after the torque bounds and before the joint
            bounds: given up by the least amount when the torque bounds leave no room.
        contact_stiffness: The vertical stiffness of each contact (right wheel, left wheel,
            then the casters in :func:`wmm.model.contacts.ground_contacts`' order) [N/m],
            only their ratios matter; None (default): uniform. With more than three
            contacts (TIAGo) the loads split by these springs; give the floor's (identified,
            or a MuJoCo plant's :attr:`~wmm.sim.plants.mujoco.MuJoCoPlant.contacts`).

    Raises:
        InvalidArgumentError: A bad gain or limit (wrong length, ``lower > upper``, not
            positive), a weight or priority that is not positive / an integer >= 0, an unknown
            task name, or priority levels with a gap, naming the argument and the task;
            a ``traction_mu`` not positive and finite, a negative ``min_normal``, or (with
            either) a robot whose ground contacts cannot be found.
    """

    name = "qp"
    parameter_names = ("kp", "kd", "dt", "torque_limits", "position_lower", "position_upper",
                       "velocity_limits", "max_acceleration", "limit_margin", "task_priorities",
                       "task_weights",
                       "null_damping", "posture", "posture_gain", "traction_mu",
                       "min_normal")
    parameter_units: ClassVar[dict[str, str]] = {"traction_mu": "-", "min_normal": "N"}
    parameter_ranges: ClassVar[dict[str, str]] = {"traction_mu": "(0, 100]",
                                                  "min_normal": "[0, 1e6]"}

    def __init__(self, robot: MobileManipulator, trajectory: Trajectory,
                 kp: float | np.ndarray = 4.0, kd: float | np.ndarray = 4.0,
                 tasks: TaskStack | None = None, dt: float = 1e-3,
                 effort_limit: object = "urdf", position_limits: object = "urdf",
                 velocity_limits: object = "urdf", max_acceleration: object = 10.0,
                 priorities: Mapping[str, int] | None = None,
                 weights: Mapping[str, float] | None = None, null_damping: float = 2.0,
                 posture: np.ndarray | None = None, posture_gain: float = 1.0,
                 limit_margin: float = 0.02, traction_mu: float | None = None,
                 min_normal: float | None = None,
                 contact_stiffness: object = None) -> None:
        super().__init__(robot, trajectory, tasks)
        self.kp = as_positive_gains("kp", kp, self.dim)
        self.kd = as_positive_gains("kd", kd, self.dim)
        self.dt = check_positive("dt", dt)
        self.null_damping = check_positive("null_damping", null_damping)
        self.posture_gain = check_positive("posture_gain", posture_gain)
        self.posture = (None if posture is None
                        else as_vector("posture", posture, robot.paper_size - 3).copy())
        self.torque_limits = None if effort_limit is None else effort_limits(robot,
                                                                            effort_limit)
        margin = float(limit_margin) if isinstance(limit_margin, (int, float)) else math.nan
        if not 0.0 <= margin < 1.0:
            raise InvalidArgumentError(f"limit_margin: expected a number in [0, 1), got "
                                       f"{limit_margin!r}")
        self.limit_margin = margin
        lower, upper = _position_limits(robot, position_limits)
        shrink = np.where(np.isfinite(upper - lower), 0.5 * margin * (upper - lower), 0.0)
        self.position_lower, self.position_upper = lower + shrink, upper - shrink
        self.velocity_limits = (1.0 - margin) * _velocity_limits(robot, velocity_limits)
        self.max_acceleration = _positive_or_inf("max_acceleration", max_acceleration,
                                                 robot.nu_size)
        _task_levels(self.tasks, priorities, weights, robot.ee_frame)
        self.task_priorities = [task.priority for task in self.tasks]
        self.task_weights = [task.weight for task in self.tasks]
        self.traction_mu, self.min_normal, self._contacts = _contact_parameters(
            robot, traction_mu, min_normal, contact_stiffness)
        self._levels = self._level_rows()
        self._limits = self._per_column()
        self.reset()

    @property
    def contacts(self) -> GroundContacts | None:
        """The ground contacts the contact rows are on, or None without contact rows."""
        return self._contacts

    @property
    def normal_floor(self) -> float | None:
        """The least normal force the rows hold at every contact [N], or None for none.

        ``min_normal`` when given; else 0 with ``traction_mu``: the traction rows hold the
        model's forces, which are the floor's only while every contact is closed. Without
        the casters' ``N >= 0`` the law may load its wheels by asking a caster to pull
        the floor (the arm swung back); the caster lifts instead, the platform pitches onto
        its wheels and their loads are no longer the model's (on ``paper-line`` at friction
        0.3 the wheels then slipped at 0.21 m/s).
        """
        if self.min_normal is not None:
            return self.min_normal
        return None if self.traction_mu is None else 0.0

    def _level_rows(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Each level's task rows and their weights, highest priority first."""
        starts = np.cumsum([0] + [task.dim for task in self.tasks])
        levels = []
        for level in sorted(set(self.task_priorities)):
            parts = [(np.arange(starts[i], starts[i] + task.dim), np.full(task.dim, task.weight))
                     for i, task in enumerate(self.tasks) if task.priority == level]
            levels.append((np.concatenate([p[0] for p in parts]),
                           np.concatenate([p[1] for p in parts])))
        return levels

    def _per_column(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(idx_q, q_min, q_max)`` per ``nu`` entry (``+-inf`` where no position limit)."""
        n = self.robot.nu_size
        index, lower, upper = np.zeros(n, dtype=int), np.full(n, -np.inf), np.full(n, np.inf)
        arm = {self.robot.model.names[j]: i for i, j in enumerate(self.robot.arm_joint_ids)}
        for name, column, idx_q, nq in joint_columns(self.robot):
            if name in arm and nq == 1:
                index[column] = idx_q
                lower[column] = self.position_lower[arm[name]]
                upper[column] = self.position_upper[arm[name]]
        return index, lower, upper

    def reset(self) -> None:
        """Reset the tasks and forget the active sets and the last outcome (a run starts)."""
        super().reset()
        self._guesses: dict = {}
        self._hint = np.zeros(self.robot.nu_size)
        self._outcome: Outcome | None = None

    def bounds(self, state: State, h: np.ndarray) -> Bounds:
        """The torque bounds and the joint limits' acceleration bounds at ``state``."""
        index, q_min, q_max = self._limits
        lower, upper = acceleration_bounds(state.q[index], state.nu, q_min, q_max,
                                           self.velocity_limits, self.max_acceleration,
                                           self.dt)
        limits = self.torque_limits
        contact = None
        if self._contacts is not None:
            F0, F1 = contact_force_map(state, self._contacts)
            contact = contact_rows(F0, F1, self.traction_mu, self.normal_floor)
        if limits is None:
            n = self.robot.nu_size
            return Bounds(np.full(n, -np.inf), np.full(n, np.inf), lower, upper, contact)
        return Bounds(-limits, limits, lower, upper, contact)

    def task_levels(self, t: float, state: State) -> list[TaskLevel]:
        """Each level's ``(J, a* - b, weights)``, highest priority first."""
        task = self.tasks.compute(state, t)
        target = -self.kd * task.error_rate - self.kp * task.error - task.drift
        return [TaskLevel(task.jacobian[rows], target[rows], w) for rows, w in self._levels]

    def compute(self, t: float, state: State) -> np.ndarray:
        """Return ``tau`` [N m] at time ``t`` and ``state``.

        Raises:
            QPSolverError: A QP of the cascade was not solved.
        """
        if self._contacts is not None:  # its CRBA and RNEA passes give Hbar and h too
            contact_force_map(state, self._contacts)
        H, h = terms.mass_matrix(state), terms.bias(state)
        theta = (None if self.posture is None else
                 self.robot.coordinates.paper_from_configurations(state.q[None])[0, 3:])
        a0 = null_space_acceleration(state.nu, theta, self.posture, self.null_damping,
                                     self.posture_gain)
        outcome = solve_cascade(H, h, self.bounds(state, h), self.task_levels(t, state), a0,
                                self._guesses, self._hint)
        self._guesses, self._hint, self._outcome = outcome.guesses, outcome.nudot, outcome
        return outcome.tau

    def native_spec(self) -> LawSpec | None:
        """The native core's description of this law as it is now, or None.

        None for a subclass. See :mod:`controllers.qp_native`.
        """
        if type(self) is not TaskSpaceQP:
            return None
        from controllers.qp_native import law_spec

        return law_spec(self)

    def native_series(self, series: np.ndarray) -> dict[str, np.ndarray]:
        """The native loop's record of this law, as the series :meth:`observe` names."""
        from controllers.qp_native import observed

        normals = 0 if self.normal_floor is None or self._contacts is None else (
            self._contacts.size)
        return observed(series, self.robot.nu_size, len(self._levels),
                        self.traction_mu is not None, normals)

    def observe(self) -> dict[str, np.ndarray]:
        """The last step's record (zeros before the first).

        * ``qp_active_bounds``: ``[torque bounds reached, joint bounds reached or given up]``
          (counts);
        * ``qp_torque_bound``, ``qp_joint_bound``: per ``nu`` entry, 1 where that bound is
          reached (the joint's: reached or given up), else 0;
        * ``qp_slack``: ``[|v*|, |r_0|, |r_1|, ...]``: the joint bounds' violation [rad/s^2]
          and each task level's weighted residual ``|W^1/2 (J x - r)|`` (0 when the level is
          met);
        * ``qp_iterations``: ProxQP iterations (0 when every level's last active set held);
        * ``qp_solves``: QPs solved (a task level's proximal steps each count);
        * ``qp_status``: the worst solver path over the QPs, in the order they are tried:
          0 every QP solved from its guessed active set, 1 the primal active-set method from
          the level's feasible start, 2 ProxQP warm (polished, or the primal method ranked by
          its multipliers), 3 ProxQP cold (polished), 4 ProxQP's answer at the loose
          tolerance (1e-7), 5 a level left unsolved (the previous level's point kept: bounds
          and higher levels hold);
        * ``qp_torque_clip``: the rounding clipped off the torque [N m];
        * with ``traction_mu``: ``qp_traction_bound`` per drive wheel ``(right, left)``, 1
          where a face of its pyramid is reached or given up;
        * with ``min_normal`` or ``traction_mu``: ``qp_normal_bound`` per contact (wheels,
          then casters), 1 where its normal force is at :attr:`normal_floor` or given up;
        * with either: ``qp_contact_slack``: ``|w*|`` [N], how far the contact rows had to
          give (0 when the torque bounds let them hold).
        """
        outcome, n = self._outcome, self.robot.nu_size
        record = self._observe_bounds(outcome, n)
        if self._contacts is not None:
            record.update(self._observe_contacts(outcome))
        return record

    def _observe_contacts(self, outcome: Outcome | None) -> dict[str, np.ndarray]:
        """The contact rows' part of the record (see :meth:`observe`)."""
        traction = 0 if self.traction_mu is None else 8
        contacts = self._contacts
        normals = 0 if self.normal_floor is None or contacts is None else contacts.size
        if outcome is None or outcome.active_contact.size != traction + normals:
            active, slack = np.zeros(traction + normals, dtype=bool), 0.0
        else:
            active = outcome.active_contact
            slack = float(np.linalg.norm(outcome.contact_slack))
        out = {"qp_contact_slack": np.array(slack)}
        if traction:
            out["qp_traction_bound"] = active[:8].reshape(2, 4).any(axis=1).astype(float)
        if normals:
            out["qp_normal_bound"] = active[traction:].astype(float)
        return out

    def _observe_bounds(self, outcome: Outcome | None, n: int) -> dict[str, np.ndarray]:
        """The torque and joint bounds' part of the record (see :meth:`observe`)."""
        if outcome is None:
            return {"qp_active_bounds": np.zeros(2), "qp_torque_bound": np.zeros(n),
                    "qp_joint_bound": np.zeros(n),
                    "qp_slack": np.zeros(1 + len(self._levels)),
                    "qp_iterations": np.array(0.0), "qp_solves": np.array(0.0),
                    "qp_status": np.array(0.0), "qp_torque_clip": np.array(0.0)}
        torque, joint = outcome.active_torque, outcome.active_joint
        return {"qp_active_bounds": np.array([np.count_nonzero(torque),
                                              np.count_nonzero(joint)], dtype=float),
                "qp_torque_bound": torque.astype(float), "qp_joint_bound": joint.astype(float),
                "qp_slack": np.concatenate(([np.linalg.norm(outcome.bound_slack)],
                                            outcome.residuals)),
                "qp_iterations": np.array(float(outcome.iterations)),
                "qp_solves": np.array(float(outcome.solves)),
                "qp_status": np.array(float(outcome.path)),
                "qp_torque_clip": np.array(outcome.clipped)}


__all__ = ["TaskSpaceQP", "joint_columns", "null_space_acceleration", "urdf_position_limits"]
