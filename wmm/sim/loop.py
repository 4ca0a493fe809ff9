r"""The closed loop: controller, actuator, plant and sensor, in that order, once per period.

.. code-block:: text

    for each sample k at t = k dt:
        q, nu      = plant.q, plant.nu                   the truth
        q_m, nu_m  = sensor.measure(k, q, nu)            what the controller sees
        tau_cmd    = controller.compute(t, State(q_m, nu_m))
        tau        = actuator.apply(k, tau_cmd)          what the plant receives
        record t, q, nu, tau, tau_cmd, the stack's value, target and error at the truth
        plant.step(tau, dt)                              held over [t, t + dt)

Modes (:class:`Integration`): ``"zoh"`` (default) is the digital controller above.
``"continuous"`` evaluates the controller inside every RK4 stage of the model plant
(continuous-time control, as in the paper's MATLAB setting). ``"solve_ivp"`` integrates
continuous-time control on the model adaptively (DOP853), for reference accuracy.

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
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, NamedTuple, cast

import numpy as np

from wmm._validation import check_positive
from wmm.control.controller import Controller
from wmm.dynamics.state import State
from wmm.exceptions import (
    InvalidArgumentError,
    QPSolverError,
    SimulationError,
    SimulationInterrupted,
    SingularJacobianError,
    Terminated,
)
from wmm.io.result import Result
from wmm.log import notice
from wmm.model.robot import MobileManipulator
from wmm.sim.actuators import Actuator, ExactActuator
from wmm.sim.divergence import Diverged, DivergenceLimits, check_envelope, check_start
from wmm.sim.law import ControllerFailed, as_law, checked, native_callback
from wmm.sim.plants import ModelPlant, Plant
from wmm.sim.plants.model import solve_ivp_run
from wmm.sim.progress import Progress
from wmm.sim.recorder import Recorder, recording_stack
from wmm.sim.sensors import ExactSensor, Sensor
from wmm.tasks import TaskStack
from wmm.trajectories import Trajectory

Mode = Literal["zoh", "continuous", "solve_ivp"]
MODES: tuple[str, ...] = ("zoh", "continuous", "solve_ivp")
Backend = Literal["auto", "python", "native"]
BACKENDS: tuple[str, ...] = ("auto", "python", "native")
TorqueFunction = Callable[[float, np.ndarray, np.ndarray], np.ndarray]

#: Set once the absence of the native core has been announced (once per process).
_NOTICE_GIVEN: list[bool] = []


@dataclass(frozen=True)
class Integration:
    """How the loop integrates the plant: the mode, and the tolerances of ``solve_ivp``.

    Attributes:
        mode: ``"zoh"`` (digital control, held over each period), ``"continuous"`` (the law
            in every RK4 stage) or ``"solve_ivp"`` (continuous control, DOP853 adaptively).
        rtol: Relative tolerance of ``solve_ivp`` (its mode only).
        atol: Absolute tolerance of ``solve_ivp`` (its mode only).
    """

    mode: Mode = "zoh"
    rtol: float = 1e-10
    atol: float = 1e-12

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise InvalidArgumentError(f"mode: expected one of {MODES}, got {self.mode!r}")
        check_positive("Integration.rtol", self.rtol)
        check_positive("Integration.atol", self.atol)


#: The most steps a run takes (its samples, one more, fit the native loop's 32-bit counts).
MAX_STEPS = 2 ** 31 - 2


def step_count(duration: float, dt: float) -> int:
    """The number of periods of ``dt`` in ``duration``, or refuse (naming ``dt``).

    Raises:
        InvalidArgumentError: ``dt`` does not divide ``duration``, or the run would have
            more than :data:`MAX_STEPS` steps.
    """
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


class _Run(NamedTuple):
    """A run's parts, resolved and checked: everything a loop needs (internal)."""

    robot: MobileManipulator
    controller: object
    law: Callable
    q: np.ndarray
    nu: np.ndarray
    steps: int
    dt: float
    integration: Integration
    plant: Plant
    sensor: Sensor
    actuator: Actuator
    limits: DivergenceLimits
    stack: TaskStack
    has_reference: bool
    meta: dict


def simulate(
    robot: MobileManipulator,
    controller: Controller | TorqueFunction,
    q0: np.ndarray,
    nu0: np.ndarray,
    duration: float,
    dt: float = 1e-3,
    mode: Mode | Integration = "zoh",
    trajectory: Trajectory | None = None,
    plant: Plant | None = None,
    sensor: Sensor | None = None,
    actuator: Actuator | None = None,
    progress: bool | Callable[[int, int], None] = False,
    divergence: DivergenceLimits | None = None,
    raise_on_failure: bool = True,
    meta: dict | None = None,
    backend: Backend = "auto",
) -> Result:
    """Simulate ``robot`` in closed loop with ``controller`` from ``(q0, nu0)``.

    Four stages: resolve and check the parts, choose the loop, execute it, finish the record.

    Args:
        robot: The true robot: the plant's model and the coordinates of the record.
        controller: A :class:`controllers.Controller` (its ``robot`` may differ from the
            truth), or any ``tau = f(t, q, nu)``.
        q0: Initial Pinocchio configuration ``(nq,)``.
        nu0: Initial independent velocities ``(nu_size,)``.
        duration: Length of the run [s].
        dt: Control (and, for the model plant, integration) period [s]; must divide
            duration.
        mode: ``"zoh"``, ``"continuous"`` or ``"solve_ivp"``, or an :class:`Integration`
            (with the tolerances of ``solve_ivp``); see the module docstring.
        trajectory: Desired trajectory recorded as ``xd``; the controller's own when None.
        plant: The physics; a :class:`~wmm.sim.plants.ModelPlant` of ``robot`` when None.
        sensor: What the controller sees; exact when None.
        actuator: What the plant receives; exact when None.
        progress: Show a progress bar (True), or a callback ``progress(step, steps)``: about
            every 1 % on the Python loop, at the end only on the native one (a whole run
            there takes well under a second). A callback that raises an Exception is not
            called again and does not stop the run, which ends as ``error`` with that
            exception as its cause (on either loop, at its last sample); Ctrl-C stops it.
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
    run = _resolve(robot, controller, q0, nu0, duration, dt, mode, trajectory,
                   (plant, sensor, actuator), divergence, meta)
    chosen = _choose_backend(run, backend)
    recorder = Recorder(robot, run.stack, run.steps + 1, measured=not run.sensor.exact,
                        allocate=chosen == "python")
    report = Progress(progress, run.steps)
    try:
        status, cause = _execute(run, chosen, recorder, report)
    finally:
        report.close()
    return _finish(run, chosen, recorder, report, status, cause, raise_on_failure)


# --------------------------------------------------------------------------- resolve
def _resolve(robot: MobileManipulator, controller: object, q0: np.ndarray, nu0: np.ndarray,
             duration: float, dt: float, mode: Mode | Integration,
             trajectory: Trajectory | None, parts: tuple, divergence: DivergenceLimits | None,
             meta: dict | None) -> _Run:
    """Check every argument and build the parts of a run, before anything runs."""
    q, nu = robot.check_state(q0, nu0)
    steps = step_count(duration, dt)
    integration = mode if isinstance(mode, Integration) else Integration(mode)
    plant, sensor, actuator = _parts(robot, *parts)
    law = as_law(controller, robot)
    _check_mode(integration.mode, controller, plant, sensor, actuator)
    stack, has_reference = recording_stack(robot, controller, trajectory)
    limits = divergence if divergence is not None else DivergenceLimits()
    _check_initial_rank(controller, q, nu)
    check_start(q, nu, limits)
    sensor.validate(steps, dt)  # every range, once, before either loop
    actuator.validate(steps, dt)
    return _Run(robot, controller, law, q, nu, steps, dt, integration, plant, sensor, actuator,
                limits, stack, has_reference,
                _meta(robot, controller, integration, duration, dt,
                      (plant, sensor, actuator), meta))


def _parts(robot: MobileManipulator, plant: Plant | None, sensor: Sensor | None,
           actuator: Actuator | None) -> tuple[Plant, Sensor, Actuator]:
    """The plant, sensor and actuator (the model plant, exact ones by default), checked."""
    plant = plant if plant is not None else ModelPlant(robot)
    sensor = sensor if sensor is not None else ExactSensor()
    actuator = actuator if actuator is not None else ExactActuator()
    for part, kind, name in ((plant, Plant, "plant: expected a wmm.sim.plants.Plant"),
                             (sensor, Sensor, "sensor: expected a wmm.sim.sensors.Sensor"),
                             (actuator, Actuator,
                              "actuator: expected a wmm.sim.actuators.Actuator")):
        if not isinstance(part, kind):
            raise InvalidArgumentError(f"{name}, got {part!r}")
    if plant.robot.nq != robot.nq or plant.robot.nu_size != robot.nu_size:
        raise InvalidArgumentError(f"plant: its robot {plant.robot.name!r} does not have the "
                                   f"coordinates of {robot.name!r}")
    return plant, sensor, actuator


def _check_mode(mode: str, controller: object, plant: Plant, sensor: Sensor,
                actuator: Actuator) -> None:
    """Continuous modes run the model plant, exact parts and a law without state."""
    if mode == "zoh":
        return
    if not (isinstance(plant, ModelPlant) and sensor.exact and actuator.exact):
        raise InvalidArgumentError(f"mode: {mode!r} runs the model plant with an exact "
                                   "sensor and actuator; use mode='zoh'")
    if getattr(controller, "stateful", False):
        raise InvalidArgumentError(f"mode: {mode!r} evaluates the controller inside the "
                                   f"integrator; {getattr(controller, 'name', controller)} "
                                   "keeps state between calls and needs mode='zoh'")


def _meta(robot: MobileManipulator, controller: object, integration: Integration,
          duration: float, dt: float, parts: tuple, meta: dict | None) -> dict:
    """The run's metadata: what ran, on what, and the law's parameters."""
    plant, sensor, actuator = parts
    out = {"robot": robot.name, "mode": integration.mode, "dt": dt, "duration": duration,
           "controller": getattr(controller, "name", type(controller).__name__),
           "plant": type(plant).__name__, "sensor": type(sensor).__name__,
           "actuator": type(actuator).__name__, **(meta or {})}
    if isinstance(controller, Controller):
        out["controller_parameters"] = controller.parameters()
    return out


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


# --------------------------------------------------------------------------- the backend
def _choose_backend(run: _Run, backend: str) -> str:
    """``"native"`` when asked for (or allowed) and the core implements every part."""
    if backend not in BACKENDS:
        raise InvalidArgumentError(f"backend: expected one of {BACKENDS}, got {backend!r}")
    controller = run.controller
    if isinstance(controller, Controller):
        controller.reset()
    run.stack.reset()
    chosen = "python"
    if backend != "python":
        from wmm.sim import native

        why = native.unsupported(controller, run.robot, run.plant, run.sensor, run.actuator,
                                 run.integration.mode)
        if why is None:
            chosen = "native"
        else:
            _announce(run.meta, f"the native loop {why}", explicit=backend == "native",
                      absent=not native.AVAILABLE)
    run.meta["backend"] = chosen
    return chosen


def _announce(meta: dict, reason: str, explicit: bool, absent: bool) -> None:
    """Say the Python loop runs instead of the native one.

    A warning when the native loop was asked for; else a notice, once per process, when the
    native core is not built.
    """
    meta["backend_notice"] = reason
    message = f"wmm: {reason}; running the Python loop"
    if explicit:
        warnings.warn(message, stacklevel=4)
    elif absent and not _NOTICE_GIVEN:
        _NOTICE_GIVEN.append(True)
        notice(message)


# --------------------------------------------------------------------------- execute
def _execute(run: _Run, chosen: str, recorder: Recorder,
             report: Progress) -> tuple[str, BaseException | None]:
    """Run the chosen loop; return its status and cause (the exception that stopped it)."""
    try:
        if chosen == "native":
            return _run_native(run, recorder, report)
        if run.integration.mode == "solve_ivp":
            _run_solve_ivp(run, recorder)
        else:
            _run_steps(run, recorder, report)
    except (KeyboardInterrupt, Exception) as exc:
        return _status_of(exc)
    return "completed", None


#: The status a run ends with for each exception a loop raises, in order.
_STATUSES: tuple[tuple[type[BaseException] | tuple[type[BaseException], ...], str], ...] = (
    (KeyboardInterrupt, "interrupted"),
    (SingularJacobianError, "singular"),
    ((Diverged, FloatingPointError, np.linalg.LinAlgError, OverflowError), "diverged"),
    (Exception, "error"),  # a failing plant, sensor or actuator: the record is kept
)


def _status_of(exc: BaseException) -> tuple[str, BaseException]:
    """The status and cause of an exception that stopped a run (:data:`_STATUSES`).

    A controller's own exception comes tagged: its cause is what stopped the run.
    """
    if isinstance(exc, ControllerFailed):
        inner = exc.__cause__
        if isinstance(inner, SingularJacobianError):
            return "singular", inner
        return "controller-error", inner if inner is not None else exc
    return next(status for kinds, status in _STATUSES if isinstance(exc, kinds)), exc


def _run_steps(run: _Run, recorder: Recorder, report: Progress) -> None:
    """The Python loop: truth, measurement, law, record, actuator, plant, once per period."""
    robot, controller, plant, sensor, actuator = (run.robot, run.controller, run.plant,
                                                  run.sensor, run.actuator)
    torque = checked(run.law, robot.nu_size, run.limits)
    plant.reset(run.q, run.nu)
    sensor.reset(run.steps, run.dt)
    actuator.reset(run.steps, run.dt)
    exact_sensor = sensor.exact
    model = getattr(controller, "robot", None) or robot
    estimates = controller.observe if isinstance(controller, Controller) else None
    shared = exact_sensor and model is robot  # one state serves the record and the law
    continuous = run.integration.mode == "continuous"
    for k in range(run.steps + 1):
        t = k * run.dt
        q_true, nu_true = plant.q, plant.nu
        check_envelope(q_true, nu_true, run.limits, t)
        truth = State(robot, q_true, nu_true)
        recorder.record(k, t, truth, plant.observe())
        if exact_sensor:
            q_m, nu_m = q_true, nu_true
        else:
            q_m, nu_m = sensor.measure(k, q_true, nu_true)
            assert recorder.q_measured is not None and recorder.nu_measured is not None
            recorder.q_measured[k], recorder.nu_measured[k] = q_m, nu_m
        tau_commanded = torque(t, q_m, nu_m, truth if shared else None)
        _record_tasks(recorder, k, t, truth, estimates)
        tau = actuator.apply(k, tau_commanded)
        recorder.record_torques(k, tau_commanded, tau)
        if k == run.steps:
            break
        if continuous:  # the model plant (_check_mode), the law in every RK4 stage
            cast(ModelPlant, plant).step(lambda s, qs, nus: torque(s, qs, nus), run.dt)
        else:
            plant.step(tau, run.dt)
        report(k + 1)


def _record_tasks(recorder: Recorder, k: int, t: float, truth: State,
                  estimates: Callable[[], dict] | None) -> None:
    """Record the stack's terms at the truth, and the law's estimates.

    After the law: its reference is evaluated, and its terms reused, there first. A failure
    here is the law's.
    """
    try:
        recorder.record_tasks(k, t, truth)
        if estimates is not None:
            recorder.record_series(k, estimates())
    except Exception as exc:
        raise ControllerFailed(str(exc)) from exc


#: The law's series of the native loop's record, by the law's kind.
_NATIVE_SERIES = {"integral": "integral_state", "observer": "disturbance_estimate",
                  "adaptive": "payload_estimate"}


def _run_native(run: _Run, recorder: Recorder,
                report: Progress) -> tuple[str, BaseException | None]:
    """Run the loop in C++ and put its record into ``recorder``.

    Returns the status and cause: the exceptions the Python loop would have raised.
    """
    from wmm.sim import native

    # a law and a plant the core runs: native.unsupported() said so
    controller, sensor = cast(Controller, run.controller), run.sensor
    run.plant.reset(run.q, run.nu)
    shared = sensor.exact and controller.robot is run.robot
    in_python = native.runs_in_python(controller)
    law = native_callback(controller, recorder.record_series) if in_python else None
    out, raised = native.run(run.robot, controller, run.plant, sensor, run.actuator, run.q,
                             run.nu, run.steps, run.dt, run.limits, shared, law,
                             continuous=run.integration.mode == "continuous")
    measured = not sensor.exact
    recorder.adopt({"q_pin": out.q, "q_measured": out.q_measured if measured else None,
                    "nu_measured": out.nu_measured if measured else None, "t": out.t,
                    "nu": out.nu, "tau": out.tau, "tau_commanded": out.tau_commanded,
                    "x": out.x, "xd": out.xd, "error": out.error}, out.count)
    observe = getattr(run.plant, "native_observations", None)
    if observe is not None and out.observed.size:
        recorder.observed.update(observe(out.observed))
    if in_python:
        run.meta["law_in"] = "python"
    else:
        spec = controller.native_spec()
        assert spec is not None  # not in Python: described
        series = _NATIVE_SERIES.get(spec.kind)
        split = getattr(controller, "native_series", None)  # a law's record, by name
        if split is not None and out.count:
            recorder.observed.update(split(out.law_series))
        elif series is not None and out.count:
            recorder.observed[series] = out.law_series
    if out.status == "completed":
        report(run.steps)
        return "completed", None
    if out.status == "law-raised":
        assert raised is not None  # the record says the law raised: here is what
        if law is not None and law.after is not None and out.count - 1 > law.recorded[0]:
            with contextlib.suppress(Exception):  # the sample it stopped in: what it holds
                recorder.record_series(out.count - 1, controller.observe())
        return _status_of(raised)
    return out.status, _native_cause(out)


def _native_cause(out) -> BaseException:
    """The exception the Python loop would have raised where the native loop stopped."""
    if out.status == "interrupted":
        kind = Terminated if out.interrupt_type == "Terminated" else KeyboardInterrupt
        return kind(out.message)
    if out.status == "singular":
        return SingularJacobianError(out.condition, out.limit, out.what)
    if out.status == "controller-error" and out.what.startswith("qp:"):  # a QP not solved
        level, _, status = out.what[3:].partition("\n")
        return QPSolverError(level, status, {})
    if out.status == "controller-error":
        return np.linalg.LinAlgError(out.message)
    return Diverged(out.message)


def _run_solve_ivp(run: _Run, recorder: Recorder) -> None:
    """Continuous-time control integrated adaptively; the samples at ``k dt`` recorded."""
    robot = run.robot
    torque = checked(run.law, robot.nu_size, run.limits)
    t_eval = np.arange(run.steps + 1) * run.dt
    times, configurations, velocities, failure = solve_ivp_run(
        robot, lambda t, qs, nus: torque(t, qs, nus), run.q, run.nu, t_eval,
        run.integration.rtol, run.integration.atol)
    for k, (t, qk, nuk) in enumerate(zip(times, configurations, velocities, strict=True)):
        state = State(robot, qk, nuk)
        recorder.record(k, float(t), state, {})
        tau = torque(float(t), qk, nuk, state)
        recorder.record_tasks(k, float(t), state)
        recorder.record_torques(k, tau, tau)
    if failure is not None:
        raise Diverged(failure)


# --------------------------------------------------------------------------- finish
def _finish(run: _Run, chosen: str, recorder: Recorder, report: Progress, status: str,
            cause: BaseException | None, raise_on_failure: bool) -> Result:
    """Complete the record, add the parts' checks and the cause; raise if asked to."""
    controller = run.controller
    failed = status != "completed"
    if not failed and report.error is not None:
        status, cause = "error", report.error
    observe = controller.observe if chosen == "python" and isinstance(controller,
                                                                      Controller) else None
    recorder.complete(run.robot, run.q, run.nu, observe)
    meta = {**run.meta, **run.plant.checks()}
    for part in (run.sensor, run.actuator):
        checks = part.checks()
        if checks:
            meta[type(part).__name__.lower()] = checks
    if status == "completed":
        return recorder.result({**meta, "status": status}, run.has_reference)
    message = _describe(status, cause, recorder) if failed else ""
    if status == "diverged":
        message += _conditioning(controller, recorder)
    message = report.describe(message, failed)
    result = recorder.result({**meta, "status": status, "cause": message,
                              "failed_at": recorder.time}, run.has_reference)
    if not raise_on_failure:
        return result
    error_type = SimulationInterrupted if status == "interrupted" else SimulationError
    raise error_type(recorder.time, cause, result, status, message) from cause


def _conditioning(controller: object, recorder: Recorder) -> str:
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


def _describe(status: str, cause: BaseException | None, recorder: Recorder) -> str:
    text = str(cause) if cause is not None and str(cause) else type(cause).__name__
    if status == "interrupted":
        return f"interrupted by {cause}" if str(cause) else "interrupted (Ctrl-C)"
    if status == "singular" and recorder.count:
        last = recorder.q_pin[recorder.count - 1:recorder.count]
        qp = recorder.robot.coordinates.paper_from_configurations(last)[0]
        return f"{text} at qp = {np.array2string(qp, precision=5)}"
    if status in ("controller-error", "error"):
        return f"{type(cause).__name__}: {text}"
    return text


__all__ = ["BACKENDS", "MODES", "DivergenceLimits", "Integration", "simulate"]
