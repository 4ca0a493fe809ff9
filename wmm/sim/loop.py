r"""The closed loop: controller, actuator, plant and sensor, in that order, once per period.

.. code-block:: text

    for each sample k at t = k dt:
        q, nu      = plant.q, plant.nu                   the truth
        q_m, nu_m  = sensor.measure(k, q, nu)            what the controller sees
        tau_cmd    = controller.compute(t, State(q_m, nu_m))
        tau        = actuator.apply(k, tau_cmd)          what the plant receives
        record t, q, nu, tau, tau_cmd, the stack's value, target and error at the truth
        plant.step(tau, dt)                              held over [t, t + dt)

Modes: ``"zoh"`` (default) is the digital controller above. ``"continuous"`` evaluates the
controller inside every RK4 stage of the model plant (continuous-time control, as in the
paper's MATLAB setting). ``"solve_ivp"`` integrates continuous-time control on the model
adaptively (DOP853), for reference accuracy.

A run that stops early keeps every sample recorded until then, each whole. Its status says
why: ``interrupted`` (Ctrl-C, SIGTERM in the CLI), ``controller-error`` (an exception in the
controller or its reference, or torques that are not ``nu_size`` real numbers), ``diverged``
(a non-finite or exploding state or torque, a torque over the ceiling, a failing plant),
``singular`` (a task matrix too ill-conditioned to invert), ``error`` (a failing sensor,
actuator or plant of one's own, or a progress callback that raised), with the time and the
cause. Divergence is checked before the controller runs, so it is never reported as a
singularity. The sample a run stops in keeps its true state and its task values there, and
the torques the plant was receiving (held from the sample before; zero at the start); when
its task values cannot be evaluated (a broken reference) it is left out, except the initial
one: a run that starts keeps at least its initial state. Both loops stop a run at the same
sample with the same status. Ranges a run cannot take (a delay longer than the run, noise
whose draws overflow, more steps than a run can count) are refused before either loop.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from wmm import paper
from wmm._validation import check_positive
from wmm.control.controller import Controller
from wmm.dynamics.state import State
from wmm.exceptions import (
    InvalidArgumentError,
    SimulationError,
    SimulationInterrupted,
    SingularJacobianError,
)
from wmm.io.result import Result
from wmm.model.robot import MobileManipulator
from wmm.sim.actuators import Actuator, ExactActuator
from wmm.sim.plants import ModelPlant, Plant
from wmm.sim.plants.model import solve_ivp_run
from wmm.sim.sensors import ExactSensor, Sensor
from wmm.tasks import TaskStack
from wmm.trajectories import Trajectory

Mode = Literal["zoh", "continuous", "solve_ivp"]
MODES: tuple[str, ...] = ("zoh", "continuous", "solve_ivp")
Backend = Literal["auto", "python", "native"]
BACKENDS: tuple[str, ...] = ("auto", "python", "native")
TorqueFunction = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class DivergenceLimits:
    """Where a run is declared diverged, checked at every sample.

    Attributes:
        max_torque: Largest commanded torque magnitude [N m, N] accepted.
        max_rate: Largest independent velocity magnitude [rad/s, m/s].
        max_distance: Largest distance of P from the origin along x or y [m].
    """

    max_torque: float = 1e6
    max_rate: float = 1e4
    max_distance: float = 1e4

    def __post_init__(self) -> None:
        for name in ("max_torque", "max_rate", "max_distance"):
            check_positive(f"DivergenceLimits.{name}", getattr(self, name))


#: Set once the absence of the native core has been announced (once per process).
_NOTICE_GIVEN: list[bool] = []


class _Diverged(Exception):
    """The state or the torque left the envelope (internal)."""


class _ControllerFailed(Exception):
    """An exception raised by the controller (internal; the cause is chained)."""


#: The most steps a run takes (its samples, one more, fit the native loop's 32-bit counts).
MAX_STEPS = 2 ** 31 - 2


def _step_count(duration: float, dt: float) -> int:
    duration = check_positive("duration", duration)
    dt = check_positive("dt", dt)
    steps = duration / dt
    if not steps <= MAX_STEPS:  # also an overflow to inf
        raise InvalidArgumentError(
            f"dt: {dt!r} s makes {steps:.3g} steps of duration {duration!r} s, more than the "
            f"{MAX_STEPS} a run can take")
    n = round(steps)
    if n < 1 or abs(steps - n) > 1e-9 * max(1.0, steps):
        raise InvalidArgumentError(
            f"dt: {dt!r} s does not divide duration {duration!r} s ({steps:.6g} steps); "
            "choose dt = duration / N")
    return n


class _ZeroReference:
    """A stand-in trajectory for recording task values when no reference exists."""

    def __init__(self, dim: int) -> None:
        self.zero = np.zeros(dim)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.zero, self.zero, self.zero


def _recording_stack(robot: MobileManipulator, controller: object,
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
        return stack.bind(robot, _ZeroReference(stack.reference_dim)), False
    return stack.bind(robot, trajectory), True


def _available_memory() -> float:
    """Bytes of memory available to a new allocation (MemAvailable), inf if unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    return math.inf


class _Recorder:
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
        available = _available_memory()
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
        self.q_measured = np.full((rows, robot.nq), np.nan) if measured else None
        self.nu_measured = np.full((rows, robot.nu_size), np.nan) if measured else None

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
            series["q_measured"] = samples(self.q_measured)
            series["nu_measured"] = samples(self.nu_measured)
        series.update({name: samples(array) for name, array in self.observed.items()})
        meta = {**meta, "samples": n, "labels": list(self.stack.labels),
                "tasks": self.stack.describe(),
                "units": [task.units for task in self.stack.tasks for _ in range(task.dim)]}
        return Result(samples(self.t), self.robot.coordinates.paper_from_configurations(q_pin),
                      samples(self.nu), samples(self.tau), samples(self.x), xd, q_pin, meta,
                      series)


def simulate(
    robot: MobileManipulator,
    controller: Controller | TorqueFunction,
    q0: np.ndarray,
    nu0: np.ndarray,
    duration: float = 40.0,
    dt: float = 1e-3,
    mode: Mode = "zoh",
    trajectory: Trajectory | None = None,
    plant: Plant | None = None,
    sensor: Sensor | None = None,
    actuator: Actuator | None = None,
    progress: bool | Callable[[int, int], None] = False,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    divergence: DivergenceLimits | None = None,
    raise_on_failure: bool = True,
    meta: dict | None = None,
    backend: Backend = "auto",
) -> Result:
    """Simulate ``robot`` in closed loop with ``controller`` from ``(q0, nu0)``.

    Args:
        robot: The true robot: the plant's model and the coordinates of the record.
        controller: A :class:`controllers.Controller` (its ``robot`` may differ from the
            truth), or any ``tau = f(t, q, nu)``.
        q0: Initial Pinocchio configuration ``(nq,)``.
        nu0: Initial independent velocities ``(nu_size,)``.
        duration: Length of the run [s].
        dt: Control (and, for the model plant, integration) period [s]; must divide
            duration.
        mode: ``"zoh"``, ``"continuous"`` or ``"solve_ivp"`` (see the module docstring).
        trajectory: Desired trajectory recorded as ``xd``; the controller's own when None.
        plant: The physics; a :class:`~wmm.sim.plants.ModelPlant` of ``robot`` when None.
        sensor: What the controller sees; exact when None.
        actuator: What the plant receives; exact when None.
        progress: Show a progress bar (True), or a callback ``progress(step, steps)``: about
            every 1 % on the Python loop, at the end only on the native one (a whole run
            there takes well under a second). A callback that raises an Exception is not
            called again and does not stop the run, which ends as ``error`` with that
            exception as its cause (on either loop, at its last sample); Ctrl-C stops it.
        rtol: Relative tolerance of ``solve_ivp``.
        atol: Absolute tolerance of ``solve_ivp``.
        divergence: Where the run is declared diverged (defaults of
            :class:`DivergenceLimits` when None).
        raise_on_failure: Raise :class:`~wmm.SimulationError` when the run stops early (its
            ``result`` holds the partial run); False returns the partial result instead.
        meta: Entries added to the result's metadata (a scenario's name and bounds).
        backend: ``"native"`` runs the loop in C++ (:mod:`wmm.sim.native`; a combination it
            lacks falls back to Python with a warning), ``"python"`` the Python loop,
            ``"auto"`` (default) the native one whenever it implements the plant,
            controller, sensor and actuator. ``meta["backend"]`` says which ran.

    Returns:
        The recorded run; ``result.status`` says how it ended.

    Raises:
        InvalidArgumentError: On a bad argument, before the run starts.
        SimulationError: If the run stops early and ``raise_on_failure`` (a
            :class:`~wmm.SimulationInterrupted`, also a KeyboardInterrupt, on Ctrl-C).
    """
    q, nu = robot.check_state(q0, nu0)
    steps = _step_count(duration, dt)
    if mode not in MODES:
        raise InvalidArgumentError(f"mode: expected one of {MODES}, got {mode!r}")
    limits = divergence if divergence is not None else DivergenceLimits()
    plant = plant if plant is not None else ModelPlant(robot)
    sensor = sensor if sensor is not None else ExactSensor()
    actuator = actuator if actuator is not None else ExactActuator()
    if not isinstance(plant, Plant):
        raise InvalidArgumentError(f"plant: expected a wmm.sim.plants.Plant, got {plant!r}")
    if not isinstance(sensor, Sensor):
        raise InvalidArgumentError(f"sensor: expected a wmm.sim.sensors.Sensor, got {sensor!r}")
    if not isinstance(actuator, Actuator):
        raise InvalidArgumentError(f"actuator: expected a wmm.sim.actuators.Actuator, got "
                                   f"{actuator!r}")
    if plant.robot.nq != robot.nq or plant.robot.nu_size != robot.nu_size:
        raise InvalidArgumentError(f"plant: its robot {plant.robot.name!r} does not have the "
                                   f"coordinates of {robot.name!r}")
    law = _law(controller, robot)
    if mode != "zoh":
        if not (isinstance(plant, ModelPlant) and sensor.exact and actuator.exact):
            raise InvalidArgumentError(f"mode: {mode!r} runs the model plant with an exact "
                                       "sensor and actuator; use mode='zoh'")
        if getattr(controller, "stateful", False):
            raise InvalidArgumentError(f"mode: {mode!r} evaluates the controller inside the "
                                       f"integrator; {getattr(controller, 'name', controller)} "
                                       "keeps state between calls and needs mode='zoh'")
    stack, has_reference = _recording_stack(robot, controller, trajectory)
    _check_initial_rank(controller, q, nu)
    _check_start(q, nu, limits)
    sensor.validate(steps, dt)  # every range, once, before either loop
    actuator.validate(steps, dt)
    run_meta = {"robot": robot.name, "mode": mode, "dt": dt, "duration": duration,
                "controller": getattr(controller, "name", type(controller).__name__),
                "plant": type(plant).__name__, "sensor": type(sensor).__name__,
                "actuator": type(actuator).__name__, **(meta or {})}
    if isinstance(controller, Controller):
        run_meta["controller_parameters"] = controller.parameters()
    if isinstance(controller, Controller):
        controller.reset()
    stack.reset()
    if backend not in BACKENDS:
        raise InvalidArgumentError(f"backend: expected one of {BACKENDS}, got {backend!r}")
    chosen = "python"
    if backend != "python":
        from wmm.sim import native

        why = native.unsupported(controller, robot, plant, sensor, actuator, mode)
        if why is None:
            chosen = "native"
        else:
            notice = run_meta["backend_notice"] = f"the native loop {why}"
            if backend == "native" or (not native.AVAILABLE and not _NOTICE_GIVEN):
                _NOTICE_GIVEN.append(True)
                warnings.warn(f"wmm: {notice}; running the Python loop", stacklevel=2)
    run_meta["backend"] = chosen
    recorder = _Recorder(robot, stack, steps + 1, measured=not sensor.exact,
                         allocate=chosen == "python")
    report = _Progress(progress, steps)
    status, cause = "completed", None
    try:
        if chosen == "native":
            status, cause = _run_native(robot, controller, plant, sensor, actuator, q, nu,
                                        steps, dt, recorder, limits, report)
        elif mode == "solve_ivp":
            _run_solve_ivp(robot, law, q, nu, steps, dt, recorder, rtol, atol, limits)
        else:
            _run_steps(robot, controller, law, plant, sensor, actuator, q, nu, steps, dt,
                       recorder, limits, continuous=mode == "continuous", report=report)
    except KeyboardInterrupt as exc:
        status, cause = "interrupted", exc
    except SingularJacobianError as exc:
        status, cause = "singular", exc
    except _ControllerFailed as exc:
        inner = exc.__cause__
        status = "singular" if isinstance(inner, SingularJacobianError) else "controller-error"
        cause = inner
    except (_Diverged, FloatingPointError, np.linalg.LinAlgError, OverflowError) as exc:
        status, cause = "diverged", exc
    except Exception as exc:  # a failing plant, sensor or actuator: keep the record
        status, cause = "error", exc
    finally:
        report.close()
    failed = status != "completed"
    if not failed and report.error is not None:
        status, cause = "error", report.error
    recorder.complete(robot, q, nu, controller.observe if chosen == "python" and isinstance(
        controller, Controller) else None)
    run_meta.update(plant.checks())
    for part in (sensor, actuator):
        checks = part.checks()
        if checks:
            run_meta[type(part).__name__.lower()] = checks
    if status == "completed":
        return recorder.result({**run_meta, "status": status}, has_reference)
    message = _describe(status, cause, recorder) if failed else ""
    if status == "diverged":
        message += _conditioning(controller, recorder)
    message = report.describe(message, failed)
    result = recorder.result({**run_meta, "status": status, "cause": message,
                              "failed_at": recorder.time}, has_reference)
    if not raise_on_failure:
        return result
    error_type = SimulationInterrupted if status == "interrupted" else SimulationError
    raise error_type(recorder.time, cause, result, status, message) from cause


def _check_initial_rank(controller: object, q: np.ndarray, nu: np.ndarray) -> None:
    """Refuse a task stack whose Jacobian cannot reach every row at the initial state."""
    tasks = getattr(controller, "tasks", None)
    if not isinstance(tasks, TaskStack) or tasks.robot is None:
        return
    terms = tasks.compute(State(tasks.robot, q, nu), 0.0)
    rank = int(np.linalg.matrix_rank(terms.jacobian))
    if rank < tasks.dim:
        raise InvalidArgumentError(
            f"q0: the task Jacobian has rank {rank} < {tasks.dim} rows "
            f"({', '.join(tasks.labels)}) at the initial state; no law reaches every row from "
            "here (for a differential drive, C must be ahead of the axle: d > 0; and the arm "
            "away from its singularities)")


def _check_start(q: np.ndarray, nu: np.ndarray, limits: DivergenceLimits) -> None:
    """Refuse an initial state outside the divergence envelope: that run would keep nothing."""
    distance, rate = max(abs(q[0]), abs(q[1])), float(abs(nu).max())
    if not distance <= limits.max_distance:
        raise InvalidArgumentError(
            f"q0: P starts {distance:.3g} m from the origin along x or y, outside the "
            f"divergence envelope (max_distance {limits.max_distance:.3g} m)")
    if not rate <= limits.max_rate:
        raise InvalidArgumentError(
            f"nu0: |nu| starts at {rate:.3g}, outside the divergence envelope (max_rate "
            f"{limits.max_rate:.3g})")


def _conditioning(controller: object, recorder: _Recorder) -> str:
    """`` (J's condition number ...)`` at the last sample, when the controller has tasks."""
    tasks = getattr(controller, "tasks", None)
    if not isinstance(tasks, TaskStack) or tasks.robot is None or not recorder.count:
        return ""
    k = recorder.count - 1
    try:
        J = tasks.compute(State(tasks.robot, recorder.q_pin[k], recorder.nu[k]),
                          recorder.t[k]).jacobian
        condition = float(np.linalg.cond(J))
    except Exception:  # the state itself is broken: nothing more to say
        return ""
    return (f"; the task Jacobian's condition number there is {condition:.3g}"
            + (" (near a singularity)" if condition > 1e4 else ""))


def _describe(status: str, cause: BaseException | None, recorder: _Recorder) -> str:
    text = str(cause) if cause is not None and str(cause) else type(cause).__name__
    if status == "interrupted":
        return f"interrupted by {cause}" if str(cause) else "interrupted (Ctrl-C)"
    if status == "singular" and recorder.count:
        qp = recorder.robot.coordinates.paper_from_configurations(recorder.q_pin[recorder.count - 1:
                                                                     recorder.count])[0]
        return f"{text} at qp = {np.array2string(qp, precision=5)}"
    if status in ("controller-error", "error"):
        return f"{type(cause).__name__}: {text}"
    return text


def _law(controller: object, robot: MobileManipulator) -> Callable:
    """Return ``law(t, q, nu, state) -> tau`` for a controller or a plain function.

    A controller's compute runs on a state of its own robot (built when ``state`` is None or
    belongs to another robot); a plain function gets ``(t, q, nu)``.
    """
    if isinstance(controller, Controller):
        model = controller.robot if controller.robot is not None else robot
        if model.nq != robot.nq or model.nu_size != robot.nu_size:
            raise InvalidArgumentError(f"controller: its robot {model.name!r} does not have "
                                       f"the coordinates of the plant's {robot.name!r}")
        compute = controller.compute

        def law(t: float, q: np.ndarray, nu: np.ndarray, state=None) -> np.ndarray:
            if state is None or state.robot is not model:
                state = State(model, q, nu)
            return compute(t, state)
        return law
    if not callable(controller):
        raise InvalidArgumentError(f"controller: expected a Controller or tau = f(t, q, nu), "
                                   f"got {controller!r}")
    return lambda t, q, nu, state=None: controller(t, q, nu)


def _checked(law: Callable, size: int, limits: DivergenceLimits) -> Callable:
    """Wrap the law: tag its exceptions and check the torques it returns."""
    max_torque = limits.max_torque

    def torque(t: float, q: np.ndarray, nu: np.ndarray, state=None) -> np.ndarray:
        try:
            tau = law(t, q, nu, state)
        except (KeyboardInterrupt, SingularJacobianError):
            raise
        except Exception as exc:
            raise _ControllerFailed(str(exc)) from exc
        if tau.__class__ is not np.ndarray or tau.dtype != np.float64 or tau.shape != (size,):
            tau = _as_torques(tau, size, t)
        peak = abs(tau).max()
        if not peak <= max_torque:  # also NaN
            what = "non-finite torques" if not math.isfinite(peak) else (
                f"a torque of {peak:.3g} N m, over the ceiling max_torque = {max_torque:.3g}")
            raise _Diverged(f"the controller returned {what} at t = {t:.6g} s")
        return tau
    return torque


def _as_torques(tau: object, size: int, t: float) -> np.ndarray:
    """Return a law's output as ``size`` real torques, or raise naming what it returned."""
    what = None
    if np.iscomplexobj(tau):  # refused, not truncated to its real part
        what, expected = f"complex torques (dtype {np.asarray(tau).dtype})", "real numbers"
    else:
        try:
            array = np.asarray(tau, dtype=float)
        except (TypeError, ValueError):
            text = repr(tau)
            text = text if len(text) <= 40 else text[:37] + "..."
            what, expected = f"{text} (a {type(tau).__name__})", f"{size} real torques"
        else:
            if array.shape != (size,):
                what, expected = f"torques of shape {array.shape}", f"({size},)"
    if what is None:
        return array
    message = f"controller: returned {what} at t = {t:.6g} s, expected {expected}"
    raise _ControllerFailed(message) from InvalidArgumentError(message)


def _check_envelope(q: np.ndarray, nu: np.ndarray, limits: DivergenceLimits, t: float) -> None:
    distance, rate = max(abs(q[0]), abs(q[1])), abs(nu).max()
    if not (distance <= limits.max_distance and rate <= limits.max_rate):
        raise _Diverged(
            f"the state left its envelope at t = {t:.6g} s: |x_P|, |y_P| up to {distance:.3g} m "
            f"(max_distance {limits.max_distance:.3g}), |nu| up to {rate:.3g} (max_rate "
            f"{limits.max_rate:.3g})")


def _run_steps(robot: MobileManipulator, controller: object, law: Callable, plant: Plant,
               sensor: Sensor, actuator: Actuator, q: np.ndarray, nu: np.ndarray, steps: int,
               dt: float, recorder: _Recorder, limits: DivergenceLimits, continuous: bool,
               report: _Progress) -> None:
    torque = _checked(law, robot.nu_size, limits)
    plant.reset(q, nu)
    sensor.reset(steps, dt)
    actuator.reset(steps, dt)
    exact_sensor = sensor.exact
    model = getattr(controller, "robot", None) or robot
    estimates = controller.observe if isinstance(controller, Controller) else None
    shared = exact_sensor and model is robot  # one state serves the record and the law
    for k in range(steps + 1):
        t = k * dt
        q_true, nu_true = plant.q, plant.nu
        _check_envelope(q_true, nu_true, limits, t)
        truth = State(robot, q_true, nu_true)
        recorder.record(k, t, truth, plant.observe())
        if exact_sensor:
            q_m, nu_m = q_true, nu_true
        else:
            q_m, nu_m = sensor.measure(k, q_true, nu_true)
            recorder.q_measured[k], recorder.nu_measured[k] = q_m, nu_m
        tau_commanded = torque(t, q_m, nu_m, truth if shared else None)
        try:  # after the law: its reference is evaluated, and its terms reused, there first
            recorder.record_tasks(k, t, truth)
            if estimates is not None:
                recorder.record_series(k, estimates())
        except Exception as exc:
            raise _ControllerFailed(str(exc)) from exc
        tau = actuator.apply(k, tau_commanded)
        recorder.record_torques(k, tau_commanded, tau)
        if k == steps:
            break
        if continuous:
            plant.step(lambda s, qs, nus: torque(s, qs, nus), dt)
        else:
            plant.step(tau, dt)
        report(k + 1)


def _run_native(robot: MobileManipulator, controller, plant, sensor: Sensor,
                actuator: Actuator, q: np.ndarray, nu: np.ndarray, steps: int, dt: float,
                recorder: _Recorder, limits: DivergenceLimits,
                report: _Progress) -> tuple[str, BaseException | None]:
    """Run the loop in C++ and put its record into ``recorder``.

    Returns the status and cause: the exceptions the Python loop would have raised.
    """
    from wmm.exceptions import Terminated
    from wmm.sim import native

    plant.reset(q, nu)
    shared = sensor.exact and controller.robot is robot
    out = native.run(robot, controller, plant, sensor, actuator, q, nu, steps, dt, limits,
                     shared)
    n = out["count"]
    measured = not sensor.exact
    recorder.adopt({"q_pin": out["q"], "q_measured": out["q_measured"] if measured else None,
                    "nu_measured": out["nu_measured"] if measured else None,
                    **{name: out[name] for name in ("t", "nu", "tau", "tau_commanded", "x",
                                                    "xd", "error")}}, n)
    series = {"integral": "integral_state", "observer": "disturbance_estimate"}.get(
        controller.native_spec().kind)
    if series is not None and n:
        recorder.observed[series] = out["law_series"]
    if out["status"] == "completed":
        report(steps)
    status, message = out["status"], out["message"]
    if status == "completed":
        return status, None
    if status == "interrupted":
        kind = Terminated if out["interrupt_type"] == "Terminated" else KeyboardInterrupt
        return status, kind(message)
    if status == "singular":
        return status, SingularJacobianError(out["condition"], out["limit"], out["what"])
    if status == "controller-error":
        return status, np.linalg.LinAlgError(message)
    return status, _Diverged(message)


def _run_solve_ivp(robot: MobileManipulator, law: Callable, q: np.ndarray, nu: np.ndarray,
                   steps: int, dt: float, recorder: _Recorder, rtol: float, atol: float,
                   limits: DivergenceLimits) -> None:
    """Continuous-time control integrated adaptively; the samples at ``k dt`` recorded."""
    torque = _checked(law, robot.nu_size, limits)
    t_eval = np.arange(steps + 1) * dt
    times, configurations, velocities, failure = solve_ivp_run(
        robot, lambda t, qs, nus: torque(t, qs, nus), q, nu, t_eval, rtol, atol)
    for k, (t, qk, nuk) in enumerate(zip(times, configurations, velocities, strict=True)):
        state = State(robot, qk, nuk)
        recorder.record(k, float(t), state, {})
        tau = torque(float(t), qk, nuk, state)
        recorder.record_tasks(k, float(t), state)
        recorder.record_torques(k, tau, tau)
    if failure is not None:
        raise _Diverged(failure)


class _Progress:
    """``report(step)`` about every 1 % of the steps (``report.close()`` at the end).

    A report that raises an Exception (a callback's bug) does not stop the run, which owes
    nothing to it: reports stop, and :attr:`error` keeps the exception for the run's status.
    Ctrl-C and SIGTERM (BaseExceptions) stop the run as anywhere else.
    """

    def __init__(self, progress: bool | Callable[[int, int], None], steps: int) -> None:
        self.steps, self.every = steps, max(1, steps // 100)
        self.error: Exception | None = None
        self._bar = None
        self._callback: Callable[[int, int], None] | None = None
        if callable(progress):
            self._callback = progress
        elif progress is not False:
            from tqdm import tqdm

            self._bar = tqdm(total=steps, unit="step", desc="simulating", leave=False,
                             disable=None)
        self.silent = self._bar is None and self._callback is None

    def __call__(self, step: int) -> None:
        if self.silent or not (step % self.every == 0 or step == self.steps):
            return
        try:
            if self._callback is not None:
                self._callback(step, self.steps)
            else:
                self._bar.n = step
                self._bar.refresh()
        except Exception as exc:
            self.error, self.silent = exc, True

    def close(self) -> None:
        """Close the bar."""
        if self._bar is not None:
            with contextlib.suppress(Exception):
                self._bar.close()

    def describe(self, message: str, failed: bool) -> str:
        """``message`` with what the report raised, if it did."""
        if self.error is None:
            return message
        what = "progress callback" if self._callback is not None else "progress bar"
        note = f"the {what} raised {type(self.error).__name__}: {self.error}"
        return f"{message}; {note} earlier" if failed else (
            f"{note}; the run went on to its end without progress reports")


__all__ = ["BACKENDS", "MODES", "DivergenceLimits", "simulate"]
