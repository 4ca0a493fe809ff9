r"""Checks for code written against wmm's contracts: a task's derivatives by finite differences.

:func:`check_task` is the checker the project's own tasks pass (``tests/test_tasks.py``).
Run it on a task of one's own before simulating with it: a wrong Jacobian or drift does not
make a run fail, it makes the error dynamics depart from the law's linear ODE.

The differences are taken on the configuration manifold: a state moves along its
velocity as ``q(s) = q \oplus S (s \nu + s^2 \dot\nu / 2)`` (``pin.integrate``), to
``O(s^3)`` the motion with ``\dot\nu`` constant, and central differences of step ``h``
compare the task's terms with their rates. With ``h = 1e-5`` the truncation is about
``h^2 = 1e-10`` times a third derivative and the rounding about ``1e-16 / h = 1e-11``, so a
correct task passes ``atol = 1e-7`` with margin and a missing term of size ``1e-6`` fails.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from wmm.dynamics.state import State
from wmm.exceptions import InvalidArgumentError, WmmError
from wmm.tasks import Task, TaskStack, TaskTerms

if TYPE_CHECKING:
    from wmm.model.robot import MobileManipulator
    from wmm.trajectories import Trajectory

#: What :func:`check_task` compares, in the order it checks them.
CHECKS = ("shape", "edot", "J", "drift")


class TaskCheckError(WmmError, AssertionError):
    """A task's terms disagree with their finite differences (the message names the row).

    An :class:`AssertionError` too, so that a test that calls :func:`check_task` fails as
    any assertion does.
    """


class TaskCheck(NamedTuple):
    """What :func:`check_task` measured (it raises when a check fails).

    Attributes:
        worst: Largest discrepancy of each check of :data:`CHECKS` but ``shape``, over
            every state and row [row units, per s or per s^2].
        states: How many states were checked.
    """

    worst: dict[str, float]
    states: int


def random_states(robot: MobileManipulator, count: int = 6,
                  rng: np.random.Generator | int | None = 0,
                  spread: float = 1.0) -> list[tuple[np.ndarray, np.ndarray]]:
    """Random states ``(q, nu)``: joints within ``±spread`` (cos/sin pairs normalised).

    Args:
        robot: The robot.
        count: How many states.
        rng: A generator, or a seed.
        spread: Half-width of the joint coordinates [rad, m] and the velocities [rad/s, m/s].
    """
    rng = np.random.default_rng(rng)
    model = robot.model
    out = []
    for _ in range(count):
        q = pin.integrate(model, pin.neutral(model), rng.uniform(-spread, spread, model.nv))
        out.append((q, rng.uniform(-spread, spread, robot.nu_size)))
    return out


def _flow(robot: MobileManipulator, q: np.ndarray, nu: np.ndarray, nudot: np.ndarray,
          s: float) -> tuple[np.ndarray, np.ndarray]:
    """The state at time ``s`` along ``nu(t) = nu + t nudot``, to ``O(s^3)`` on the manifold."""
    S = robot.S_matrix
    return pin.integrate(robot.model, q, S.dot(s * nu + 0.5 * s * s * nudot)), nu + s * nudot


class _Checker:
    def __init__(self, stack: TaskStack, atol: float, rtol: float) -> None:
        self.stack, self.atol, self.rtol = stack, atol, rtol
        self.owner = [task for task in stack.tasks for _ in range(task.dim)]
        self.worst = {name: 0.0 for name in CHECKS[1:]}

    def row(self, index: int) -> str:
        task = self.owner[index]
        return f"row {index} ({self.stack.labels[index]!r} of {task!r})"

    def compare(self, check: str, what: str, analytic: np.ndarray, numeric: np.ndarray,
                where: str, reference: str = "finite differences give") -> None:
        off = np.abs(analytic - numeric)
        self.worst[check] = max(self.worst[check], float(off.max(initial=0.0)))
        allowed = self.atol + self.rtol * np.abs(numeric)
        bad = np.flatnonzero(~(off <= allowed))
        if bad.size:
            i = int(bad[np.argmax(off[bad])])
            raise TaskCheckError(
                f"check_task: {check}: {self.row(i)}: {what} is {analytic[i]:.10g}, "
                f"{reference} {numeric[i]:.10g}, off by {off[i]:.3g} (allowed {allowed[i]:.3g}) "
                f"{where}")

    def shapes(self, terms: TaskTerms, nu_size: int, where: str) -> None:
        dim = self.stack.dim
        for name, value in zip(TaskTerms._fields, terms, strict=True):
            shape = (dim, nu_size) if name == "jacobian" else (dim,)
            array = np.asarray(value)
            if array.shape != shape:
                raise TaskCheckError(f"check_task: {name} has shape {array.shape}, expected "
                                     f"{shape} ({dim} rows: {list(self.stack.labels)}) {where}")
            bad = np.flatnonzero(~np.isfinite(array).reshape(dim, -1).all(axis=1))
            if bad.size:
                raise TaskCheckError(f"check_task: {self.row(int(bad[0]))}: {name} is not "
                                     f"finite {where}")


def check_task(task: Task | TaskStack | Sequence[Task], robot: MobileManipulator,
               trajectory: Trajectory | None = None, *,
               states: Iterable[tuple[np.ndarray, np.ndarray]] | None = None,
               rng: np.random.Generator | int | None = 0, t_range: tuple[float, float] = (
                   0.0, 20.0), h: float = 1e-5, atol: float = 1e-7,
               rtol: float = 0.0) -> TaskCheck:
    r"""Check a task's terms against finite differences on the manifold; raise on a mismatch.

    At each state ``(q, nu)``, a random time ``t`` in ``t_range`` and a random ``\dot\nu``,
    with ``e(s)`` the error along the motion ``q(s) = q \oplus S (s\nu + s^2\dot\nu/2)`` at
    time ``t + s`` (the derivatives central differences of step ``h``):

    - ``shape``: every term has its shape (``(dim,)``, ``J`` ``(dim, nu_size)``) and is
      finite;
    - ``edot``: ``d e / d s = \dot e``, the state and the time flowing;
    - ``J``: column ``k`` of ``J`` is ``d e / d s`` along ``q \oplus s S u_k`` at frozen time
      (``u_k`` the ``k``-th unit velocity): ``J = (\partial e / \partial q) S``;
    - ``drift``: ``d \dot e / d s = J \dot\nu + b``: with ``\dot e = J \nu - r``, the
      drift is ``b = \dot J \nu - \dot r``, the rate of ``J \nu`` along the motion at
      ``\dot\nu = 0`` less the reference's acceleration.

    Together ``edot`` and ``J`` say that ``\dot e = J \nu - r(t)``, with ``r`` the error's
    partial rate in time, independent of the velocity.

    A task that holds a target from its first call (a held orientation) is reset before each
    state, so the state it holds is the one the differences start from.

    Args:
        task: A task, tasks, or a stack (bound or not: it is bound to ``robot`` here).
        robot: The robot.
        trajectory: The reference of the rows that take one (None when none does).
        states: The states ``(q, nu)`` to check at; :func:`random_states` of ``robot`` when
            None.
        rng: A generator or a seed, for the times, ``\dot\nu`` and the default states.
        t_range: Range of the times [s].
        h: Step of the differences [s].
        atol: Largest discrepancy allowed [row units, per s or s^2].
        rtol: Further discrepancy allowed, relative to the finite difference's size.

    Returns:
        The largest discrepancy of each check.

    Raises:
        TaskCheckError: A check fails: the message names the check, the row (index, label
            and task), the task's value, the finite difference, the state and the time.
        InvalidArgumentError: Bad arguments, or a task that does not fit the robot or the
            trajectory (from binding).
    """
    if isinstance(task, TaskStack):
        stack = TaskStack(task.tasks)
    elif isinstance(task, Task):
        stack = TaskStack([task])
    else:
        stack = TaskStack(list(task))
    if not (np.isfinite(h) and h > 0 and atol >= 0 and rtol >= 0):
        raise InvalidArgumentError(f"check_task: expected h > 0 and finite, atol >= 0 and "
                                   f"rtol >= 0, got h={h!r}, atol={atol!r}, rtol={rtol!r}")
    low, high = _time_range(t_range)
    if not (rng is None or isinstance(rng, np.random.Generator) or (
            isinstance(rng, (int, np.integer)) and not isinstance(rng, bool) and rng >= 0)):
        raise InvalidArgumentError(f"check_task: rng: expected a numpy Generator, a seed (an "
                                   f"integer >= 0) or None, got {rng!r}")
    rng = np.random.default_rng(rng)
    bound = stack.bind(robot, trajectory)
    checker = _Checker(bound, atol, rtol)
    chosen = list(states) if states is not None else random_states(robot, rng=rng)
    if not chosen:  # nothing checked would pass
        raise InvalidArgumentError("check_task: states: expected at least one state (q, nu), "
                                   "got none")
    n = robot.nu_size
    for index, (q0, nu0) in enumerate(chosen):
        q, nu = robot.check_state(q0, nu0)
        t = float(rng.uniform(low, high))
        nudot = rng.uniform(-2.0, 2.0, n)
        where = f"at state {index} (t = {t:.6g} s)"
        bound.reset()
        terms = bound.compute(State(robot, q, nu), t)
        checker.shapes(terms, n, where)
        J = np.asarray(terms.jacobian)

        plus = bound.compute(State(robot, *_flow(robot, q, nu, nudot, h)), t + h)
        minus = bound.compute(State(robot, *_flow(robot, q, nu, nudot, -h)), t - h)
        checker.compare("edot", "edot", np.asarray(terms.error_rate),
                        (plus.error - minus.error) / (2 * h), where)

        for column in range(n):
            unit = np.zeros(n)
            unit[column] = 1.0
            fp = bound.compute(State(robot, *_flow(robot, q, unit, 0 * unit, h)), t)
            fm = bound.compute(State(robot, *_flow(robot, q, unit, 0 * unit, -h)), t)
            checker.compare("J", f"J[:, {column}]", J[:, column], (fp.error - fm.error) / (2 * h),
                            where)

        checker.compare("drift", "J nudot + drift", J.dot(nudot) + terms.drift,
                        (plus.error_rate - minus.error_rate) / (2 * h), where)
    return TaskCheck(checker.worst, len(chosen))


def _time_range(t_range: object) -> tuple[float, float]:
    try:
        low, high = (float(v) for v in t_range)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        low = high = float("nan")
    if not (np.isfinite(low) and np.isfinite(high) and low <= high):
        raise InvalidArgumentError(f"check_task: t_range: expected (start, end) [s], finite, "
                                   f"start <= end, got {t_range!r}")
    return low, high


__all__ = ["CHECKS", "TaskCheck", "TaskCheckError", "check_task", "random_states"]
