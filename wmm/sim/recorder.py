"""The record of a run: preallocated arrays, filled sample by sample, each sample whole.

A partial run keeps the samples recorded so far; :meth:`Recorder.result` gives them as a
:class:`~wmm.io.result.Result`.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable

import numpy as np

from wmm import paper
from wmm.dynamics.state import State
from wmm.exceptions import InvalidArgumentError
from wmm.io.result import Result
from wmm.model.robot import MobileManipulator
from wmm.tasks import TaskStack
from wmm.trajectories import Trajectory


class ZeroReference:
    """A stand-in trajectory for recording task values when no reference exists."""

    def __init__(self, dim: int) -> None:
        self.zero = np.zeros(dim)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return zeros for every time."""
        return self.zero, self.zero, self.zero


def recording_stack(robot: MobileManipulator, controller: object,
                     trajectory: Trajectory | None) -> tuple[TaskStack, bool]:
    """Return the stack whose value, target and error the run records, and if it has a target.

    The controller's own when it has one (shared, so its terms are computed once per state),
    else the paper stack on ``trajectory``.
    """
    tasks = getattr(controller, "tasks", None)
    own = getattr(controller, "trajectory", None)
    if isinstance(tasks, TaskStack) and (trajectory is None or trajectory is own):
        if tasks.robot is robot:
            return tasks, True
        return TaskStack(tasks.tasks).bind(robot, tasks.trajectory), True
    stack = paper.paper_stack(robot)
    if trajectory is None:
        return stack.bind(robot, ZeroReference(stack.reference_dim)), False
    return stack.bind(robot, trajectory), True


def available_memory() -> float:
    """Bytes of memory available to a new allocation (MemAvailable), inf if unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    return math.inf


class Recorder:
    """Preallocated arrays of a run; a partial result keeps the samples recorded so far.

    A sample counts once it is whole (its state, task values and torques): :attr:`count`
    moves in :meth:`record_torques`. A run that stops inside a sample completes it with
    :meth:`complete`. ``allocate=False`` leaves the arrays to :meth:`adopt` (the native
    loop's own).

    Attributes:
        count: Whole samples recorded.
        recorded: Samples whose true state is recorded (``count`` or ``count + 1``).
        time: Time of the last recorded state [s] (where a run that stops stopped).
    """

    def __init__(self, robot: MobileManipulator, stack: TaskStack, n: int,
                 measured: bool, allocate: bool = True) -> None:
        self.robot, self.stack = robot, stack
        columns = 1 + robot.nq + 3 * robot.nu_size + 3 * stack.dim
        if measured:
            columns += robot.nq + robot.nu_size
        needed = 8.0 * columns * n
        available = available_memory()
        if needed > 0.8 * available:
            raise InvalidArgumentError(
                f"duration: recording {n} samples needs {needed / 2 ** 30:.2f} GiB, more than "
                f"the {available / 2 ** 30:.2f} GiB of memory available; shorten the run or "
                "lengthen dt")
        self.observed: dict[str, np.ndarray] = {}
        self.n = n
        self.count = self.recorded = 0
        self.time = 0.0
        self.measured = measured
        self._allocate(n if allocate else 0)

    def _allocate(self, rows: int) -> None:
        robot, stack, measured = self.robot, self.stack, self.measured
        self.t = np.full(rows, np.nan)
        self.q_pin = np.full((rows, robot.nq), np.nan)
        self.nu = np.full((rows, robot.nu_size), np.nan)
        self.tau = np.full((rows, robot.nu_size), np.nan)
        self.tau_commanded = np.full((rows, robot.nu_size), np.nan)
        self.x = np.full((rows, stack.dim), np.nan)
        self.xd = np.full((rows, stack.dim), np.nan)
        self.error = np.full((rows, stack.dim), np.nan)
        self.q_measured: np.ndarray | None = (np.full((rows, robot.nq), np.nan) if measured
                                              else None)
        self.nu_measured: np.ndarray | None = (np.full((rows, robot.nu_size), np.nan)
                                               if measured else None)

    def adopt(self, arrays: dict[str, np.ndarray | None], count: int) -> None:
        """Take ``arrays`` (``n`` rows each, NaN after ``count``) as the record."""
        for name in ("t", "q_pin", "nu", "tau", "tau_commanded", "x", "xd", "error",
                     "q_measured", "nu_measured"):
            setattr(self, name, arrays[name])
        self.count = self.recorded = count
        self.time = float(self.t[count - 1]) if count else 0.0

    def record(self, k: int, t: float, state, observed: dict) -> None:
        """Record sample ``k``'s true state (its task terms and torques follow)."""
        self.t[k] = t
        self.q_pin[k], self.nu[k] = state.q, state.nu
        self.record_series(k, observed)
        self.recorded, self.time = k + 1, t

    def record_torques(self, k: int, commanded: np.ndarray, applied: np.ndarray) -> None:
        """Record sample ``k``'s commanded and applied torques: the sample is whole."""
        self.tau_commanded[k], self.tau[k] = commanded, applied
        self.count = k + 1

    def complete(self, robot: MobileManipulator, q0: np.ndarray, nu0: np.ndarray,
                 estimates: Callable[[], dict] | None) -> None:
        """Make the sample a stopped run stopped in whole, or record the initial state.

        The sample keeps its true state and gets its task values there; its torques are the
        ones the plant was receiving, held from the sample before (zero at the start: the
        plant at rest before the first command), and the law's estimates are those it holds.
        A sample whose task values cannot be evaluated is left out, unless it is the initial
        one: a run always keeps at least its initial state.
        """
        if self.recorded == self.count == 0:  # stopped before its first state was recorded
            if len(self.t) == 0:
                self._allocate(1)
            self.record(0, 0.0, State(robot, q0, nu0), {})
        if self.recorded == self.count:
            return
        k = self.count
        try:
            self.record_tasks(k, self.time, State(robot, self.q_pin[k], self.nu[k]))
        except Exception:
            if k > 0:
                return
        with contextlib.suppress(Exception):
            if estimates is not None:
                self.record_series(k, estimates())
        if self.q_measured is not None and k > 0 and np.isnan(self.q_measured[k]).any():
            # the sensor stopped the run: the controller's last measurement stands
            assert self.nu_measured is not None  # set with q_measured
            self.q_measured[k] = self.q_measured[k - 1]
            self.nu_measured[k] = self.nu_measured[k - 1]
        held = k - 1 if k > 0 else None
        zero = np.zeros(self.tau.shape[1])
        self.record_torques(k, zero if held is None else self.tau_commanded[held],
                            zero if held is None else self.tau[held])

    def record_series(self, k: int, values: dict) -> None:
        """Record named values (a plant's truth, a law's estimates) at sample ``k``."""
        for name, value in values.items():
            array = self.observed.get(name)
            if array is None:
                value = np.asarray(value, dtype=float)
                array = self.observed[name] = np.full((self.n, *value.shape), np.nan)
            array[k] = value

    def record_tasks(self, k: int, t: float, state) -> None:
        """Record the stack's value, target and error at sample ``k``'s true state."""
        terms = self.stack.compute(state, t)
        self.x[k], self.xd[k], self.error[k] = terms.value, terms.target, terms.error

    def result(self, meta: dict, has_reference: bool) -> Result:
        """Return the samples recorded so far as a Result."""
        n = self.count

        def samples(array: np.ndarray) -> np.ndarray:  # the recorder's own: no copy if full
            return array if n == len(array) else array[:n].copy()

        q_pin = samples(self.q_pin)
        xd, error = samples(self.xd), samples(self.error)
        if not has_reference:
            xd[:] = np.nan
            error[:] = np.nan
        series = {"error": error, "tau_commanded": samples(self.tau_commanded)}
        if self.q_measured is not None:
            assert self.nu_measured is not None  # set with q_measured
            series["q_measured"] = samples(self.q_measured)
            series["nu_measured"] = samples(self.nu_measured)
        series.update({name: samples(array) for name, array in self.observed.items()})
        meta = {**meta, "samples": n, "labels": list(self.stack.labels),
                "effort_units": self.robot.effort_units,
                "tasks": self.stack.describe(),
                "units": [task.units for task in self.stack.tasks for _ in range(task.dim)]}
        return Result(samples(self.t), self.robot.coordinates.paper_from_configurations(q_pin),
                      samples(self.nu), samples(self.tau), samples(self.x), xd, q_pin, meta,
                      series)


__all__ = ["Recorder", "ZeroReference", "available_memory", "recording_stack"]
