r"""Simulation of the constrained dynamics in closed loop: time, integrator, record.

The plant is the reduced model of eq. (8) with ``v = S nu``, so the no-slip constraints hold
by construction:

.. math::

    \dot q = q \oplus S \nu, \qquad \dot\nu = \bar H^{-1}(q) (\tau - \bar C \nu - \bar G).

Modes:

- ``"zoh"`` (default): the controller runs once per period ``dt`` and its torque is held
  (zero-order hold), the digital controller; one RK4 step per period.
- ``"continuous"``: the controller is evaluated inside every RK4 stage (continuous-time
  control, as in the paper's MATLAB setting).
- ``"solve_ivp"``: continuous-time control integrated by ``scipy.integrate.solve_ivp``
  (adaptive, tight tolerances) in minimal coordinates, for reference accuracy.

The RK4 step works on the configuration manifold: classical RK4 in the exponential chart
``q = q_k \oplus u`` centred at the step's start (Runge-Kutta-Munthe-Kaas), with the chart
velocity ``\dot u = J_r(u)^{-1} S \nu`` and every stage configuration from ``pin.integrate``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from wmm._io import atomic_write
from wmm._validation import check_positive
from wmm.exceptions import InvalidArgumentError, SimulationError, WmmError
from wmm.robot import MobileManipulator
from wmm.trajectories import Trajectory

Mode = Literal["zoh", "continuous", "solve_ivp"]
MODES: tuple[str, ...] = ("zoh", "continuous", "solve_ivp")
TorqueFunction = Callable[[float, np.ndarray, np.ndarray], np.ndarray]

#: The arrays of ``results.npz``, in order.
ARRAYS = ("t", "q", "nu", "tau", "x", "xd", "q_pin")
#: The paper's reported bounds after the transient [m]: end effector, platform.
PAPER_BOUNDS = {"end effector": 0.02, "platform": 0.001}
TASK_LABELS = ("x_E", "y_E", "z_E", "x_C", "y_C")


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
    """
    r1, r2, th = u.tolist()  # Python floats: scalar arithmetic without numpy overhead
    w1, w2, w3 = w.tolist()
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
    det = s * s + cp * cp
    return (s * y1 - cp * y2) / det, (cp * y1 + s * y2) / det, w3


class CoordinateSummary(NamedTuple):
    """Tracking-error statistics of one task coordinate.

    Attributes:
        label: Coordinate name (``x_E`` ... ``y_C``).
        max: Largest absolute error over the run [m].
        rms: Root-mean-square error over the run [m].
        final: Absolute error at the last sample [m].
        max_after_transient: Largest absolute error for ``t >= transient`` [m].
        bound: The paper's bound for this coordinate after the transient [m].
    """

    label: str
    max: float
    rms: float
    final: float
    max_after_transient: float
    bound: float


@dataclass(frozen=True)
class Result:
    """A recorded run.

    Attributes:
        t: Sample times ``(N,)`` [s].
        q: Paper coordinates ``(N, 3 + joints)``: ``[x_C, y_C, phi, joint positions]``.
        nu: Independent velocities ``(N, nu_size)``.
        tau: Torques ``(N, nu_size)`` [N m]; ``tau[k]`` applies on ``[t_k, t_{k+1})``, the last
            row is the controller's output at ``t_N``.
        x: Task vector ``(N, 5)`` [m].
        xd: Desired task vector ``(N, 5)`` [m] (NaN without a trajectory).
        q_pin: Pinocchio configurations ``(N, nq)``.
        meta: Run information: robot, controller, mode, dt, status, and the largest lateral
            velocity of P over a step, ``max_lateral_velocity`` [m/s] (a check: zero by
            construction up to integration error).
    """

    t: np.ndarray
    q: np.ndarray
    nu: np.ndarray
    tau: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    q_pin: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def error(self) -> np.ndarray:
        """Tracking error ``e = x - x_d`` ``(N, 5)`` [m]."""
        return self.x - self.xd

    @property
    def completed(self) -> bool:
        """Whether the run reached its end."""
        return self.meta.get("status", "completed") == "completed"

    def summary(self, transient: float = 10.0) -> list[CoordinateSummary]:
        """Return per-coordinate error statistics, ``max_after_transient`` for t >= transient."""
        error = np.abs(self.error)
        after = self.t >= transient
        rows = []
        for i, label in enumerate(TASK_LABELS):
            bound = PAPER_BOUNDS["end effector" if i < 3 else "platform"]
            late = error[after, i]
            rows.append(CoordinateSummary(
                label, float(error[:, i].max()), float(np.sqrt(np.mean(error[:, i] ** 2))),
                float(error[-1, i]), float(late.max()) if late.size else math.nan, bound))
        return rows

    def save(self, directory: str | Path, plots: bool = True, transient: float = 10.0) -> Path:
        """Write ``results.npz``, ``summary.json`` and (unless told not to) the figures.

        Every file is written under a temporary name and moved into place, so an existing
        file is replaced whole or not at all.

        Args:
            directory: Output directory (created if needed).
            plots: Whether to write the PNG figures.
            transient: Start of the after-transient window of the summary [s].

        Returns:
            The directory.
        """
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        arrays = {name: getattr(self, name) for name in ARRAYS}
        atomic_write(out / "results.npz", lambda f: np.savez(f, **arrays))
        summary = {**self.meta, "transient": transient,
                   "errors": [row._asdict() for row in self.summary(transient)]}
        atomic_write(out / "summary.json",
                      lambda f: f.write(json.dumps(summary, indent=2).encode()))
        if plots and len(self.t) > 1:
            from wmm import plots as plots_mod

            plots_mod.save_figures(self, out, transient)
        return out

    @classmethod
    def load(cls, path: str | Path) -> Result:
        """Load a result from ``results.npz`` (or its directory), with ``summary.json``."""
        path = Path(path)
        if path.is_dir():
            path = path / "results.npz"
        if not path.is_file():
            raise InvalidArgumentError(f"path: no results file {str(path)!r}")
        with np.load(path) as data:
            missing = [name for name in ARRAYS if name not in data]
            if missing:
                raise InvalidArgumentError(f"path: {str(path)!r} lacks the arrays {missing}")
            arrays = {name: data[name] for name in ARRAYS}
        meta_path = path.with_name("summary.json")
        meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
        meta.pop("errors", None)
        return cls(**arrays, meta=meta)


class _Plant:
    """The reduced dynamics of one robot, with a RK4 step on the manifold."""

    #: RK4 weights of the four stages.
    WEIGHTS = np.array([1.0, 2.0, 2.0, 1.0]) / 6.0

    def __init__(self, robot: MobileManipulator) -> None:
        self.model = robot.model
        self.S = robot.S()
        self.nv = robot.nv
        self.acceleration = robot.workspace.forward_dynamics
        # Stage slopes of the state y = [u, nu], u the chart coordinates of q.
        self.slopes = np.zeros((4, robot.nv + robot.nu_size))

    def rk4_step(self, t: float, q: np.ndarray, nu: np.ndarray, dt: float,
                 torque: TorqueFunction) -> tuple[np.ndarray, np.ndarray]:
        """One RK4 step of ``y = [u, nu]`` in the chart ``q (+) u`` centred at ``q``.

        The chart velocity is ``udot = Jr(u)^-1 S nu``: ``S nu`` but for the planar root's
        block (the other joints have one degree of freedom each, an abelian group).
        """
        nv, model, integrate, slopes = self.nv, self.model, pin.integrate, self.slopes
        S, acceleration = self.S, self.acceleration
        y0 = np.concatenate((np.zeros(nv), nu))
        slopes[0, :nv] = v = S.dot(nu)  # Jr(0) = I
        slopes[0, nv:] = acceleration(q, nu, torque(t, q, nu), v)
        for stage, fraction in ((1, 0.5), (2, 0.5), (3, 1.0)):
            y = y0 + slopes[stage - 1] * (fraction * dt)
            u, nu_stage = y[:nv], y[nv:]
            q_stage = integrate(model, q, u)
            row = slopes[stage]
            row[:nv] = v = S.dot(nu_stage)
            row[0], row[1], _ = planar_dexp_inv(u[:3], v[:3])
            row[nv:] = acceleration(q_stage, nu_stage,
                                    torque(t + fraction * dt, q_stage, nu_stage), v)
        y = y0 + self.WEIGHTS.dot(slopes) * dt
        return integrate(model, q, y[:nv]), y[nv:]


def _checked_torque(controller: TorqueFunction, size: int) -> TorqueFunction:
    """Wrap the controller's law with a check of the torques it returns.

    A controller's ``compute`` is called when it has one: the simulator's states need no
    re-validation.
    """
    law = getattr(controller, "compute", controller)

    def torque(t: float, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        tau = law(t, q, nu)
        if tau.__class__ is not np.ndarray or tau.shape != (size,):
            tau = np.asarray(tau, dtype=float)
            if tau.shape != (size,):
                raise InvalidArgumentError(
                    f"controller: returned torques of shape {tau.shape} at t = {t:.6g} s, "
                    f"expected ({size},)")
        if not math.isfinite(tau.sum()):  # NaN or inf in any entry
            raise WmmError(f"controller returned non-finite torques at t = {t:.6g} s: {tau}")
        return tau
    return torque


def _held(tau: np.ndarray) -> TorqueFunction:
    """The zero-order hold: the same torque at every stage of the step."""
    return lambda t, q, nu: tau


def _step_count(duration: float, dt: float) -> int:
    duration = check_positive("duration", duration)
    dt = check_positive("dt", dt)
    steps = duration / dt
    n = round(steps)
    if n < 1 or abs(steps - n) > 1e-9 * max(1.0, steps):
        raise InvalidArgumentError(
            f"dt: {dt!r} s does not divide duration {duration!r} s ({steps:.6g} steps); "
            "choose dt = duration / N")
    return n


def simulate(
    robot: MobileManipulator,
    controller: TorqueFunction,
    q0: np.ndarray,
    nu0: np.ndarray,
    duration: float = 40.0,
    dt: float = 1e-3,
    mode: Mode = "zoh",
    trajectory: Trajectory | None = None,
    progress: bool | Callable[[int, int], None] = False,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> Result:
    """Simulate ``robot`` in closed loop with ``controller`` from ``(q0, nu0)``.

    Args:
        robot: The plant.
        controller: ``tau = controller(t, q, nu)`` (a :class:`controllers.Controller`).
        q0: Initial Pinocchio configuration ``(nq,)``.
        nu0: Initial independent velocities ``(nu_size,)``.
        duration: Length of the run [s].
        dt: Sample (and, for the RK4 modes, integration) period [s]; must divide duration.
        mode: ``"zoh"``, ``"continuous"`` or ``"solve_ivp"`` (see the module docstring).
        trajectory: Desired trajectory recorded as ``xd``; the controller's own when None.
        progress: Show a progress bar (True), or a callback ``progress(step, steps)``.
        rtol: Relative tolerance of ``solve_ivp``.
        atol: Absolute tolerance of ``solve_ivp``.

    Returns:
        The recorded run.

    Raises:
        InvalidArgumentError: On a bad argument (shapes, dt not dividing duration, mode).
        SimulationError: If the run stops early (singular Jacobian, non-finite state, a
            failing controller); its ``result`` holds the samples recorded until then.
    """
    q, nu = robot.check_state(q0, nu0)
    steps = _step_count(duration, dt)
    if mode not in MODES:
        raise InvalidArgumentError(f"mode: expected one of {MODES}, got {mode!r}")
    if trajectory is None:
        trajectory = getattr(controller, "trajectory", None)
    torque = _checked_torque(controller, robot.nu_size)
    recorder = _Recorder(robot, steps + 1, trajectory, dt)
    meta = {"robot": robot.name, "mode": mode, "dt": dt, "duration": duration,
            "controller": getattr(controller, "name", type(controller).__name__)}
    report = _progress_reporter(progress, steps)
    t = 0.0
    try:
        if mode == "solve_ivp":
            _run_solve_ivp(robot, torque, q, nu, steps, dt, recorder, rtol, atol, report)
        else:
            plant = _Plant(robot)
            held = mode == "zoh"
            for k in range(steps + 1):
                t = k * dt
                recorder.record(k, t, q, nu)
                tau = recorder.tau[k] = torque(t, q, nu)
                if k == steps:
                    break
                stage_torque = _held(tau) if held else torque
                q_next, nu = plant.rk4_step(t, q, nu, dt, stage_torque)
                if not math.isfinite(q_next.sum() + nu.sum()):  # NaN or inf anywhere
                    raise WmmError("the state is no longer finite")
                recorder.lateral(q, q_next)
                q = q_next
                report(k + 1)
    except (WmmError, np.linalg.LinAlgError, FloatingPointError) as exc:
        status = f"failed at t = {recorder.time:.6g} s: {exc}"
        result = recorder.result({**meta, "status": status})
        raise SimulationError(recorder.time, exc, result) from exc
    finally:
        report(None)
    return recorder.result({**meta, "status": "completed"})


class _Recorder:
    """Preallocated arrays of a run; a partial result keeps the samples recorded so far."""

    def __init__(self, robot: MobileManipulator, n: int, trajectory: Trajectory | None,
                 dt: float) -> None:
        self.robot, self.trajectory, self.dt = robot, trajectory, dt
        self.t = np.full(n, np.nan)
        self.q_pin = np.full((n, robot.nq), np.nan)
        self.nu = np.full((n, robot.nu_size), np.nan)
        self.tau = np.full((n, robot.nu_size), np.nan)
        self.count = 0
        self.time = 0.0
        self.max_lateral = 0.0

    def record(self, k: int, t: float, q: np.ndarray, nu: np.ndarray) -> None:
        """Record the state of sample ``k``; its torque goes into ``self.tau[k]``."""
        self.t[k], self.q_pin[k], self.nu[k] = t, q, nu
        self.count, self.time = k + 1, t

    def lateral(self, q: np.ndarray, q_next: np.ndarray) -> None:
        """Track the lateral motion of P over a step, in the platform frame [m/s]."""
        step = pin.difference(self.robot.model, q, q_next)
        self.max_lateral = max(self.max_lateral, abs(step[1]) / self.dt)

    def result(self, meta: dict) -> Result:
        n = self.count
        robot = self.robot
        q_pin = self.q_pin[:n].copy()
        x = np.empty((n, robot.task_dim))
        for k in range(n):
            x[k] = robot.workspace.task_position(q_pin[k])
        xd = np.full((n, robot.task_dim), np.nan)
        if self.trajectory is not None:
            for k in range(n):
                xd[k] = self.trajectory(self.t[k])[0]
        q_paper = robot.paper_from_configurations(q_pin)
        meta = {**meta, "max_lateral_velocity": self.max_lateral, "samples": n}
        return Result(self.t[:n].copy(), q_paper, self.nu[:n].copy(), self.tau[:n].copy(), x,
                      xd, q_pin, meta)


def _run_solve_ivp(robot: MobileManipulator, torque: TorqueFunction, q: np.ndarray,
                   nu: np.ndarray, steps: int, dt: float, recorder: _Recorder, rtol: float,
                   atol: float, report: Callable[[int | None], None]) -> None:
    """Continuous-time control integrated adaptively in minimal coordinates."""
    S, acceleration = robot.S(), robot.workspace.forward_dynamics
    nv = robot.nv
    t_eval = np.arange(steps + 1) * dt

    def rhs(t: float, state: np.ndarray) -> np.ndarray:
        z, velocity = state[:nv], state[nv:]
        qz = robot.q_from_chart(z)
        v = S.dot(velocity)
        return np.concatenate((robot.chart_rate(z, v),
                               acceleration(qz, velocity, torque(t, qz, velocity), v)))

    state0 = np.concatenate((robot.chart_from_q(q), nu))
    solution = solve_ivp(rhs, (0.0, t_eval[-1]), state0, method="DOP853", t_eval=t_eval,
                         rtol=rtol, atol=atol)
    previous = None
    for k in range(solution.t.size):
        qk, velocity = robot.q_from_chart(solution.y[:nv, k]), solution.y[nv:, k]
        recorder.record(k, float(solution.t[k]), qk, velocity)
        recorder.tau[k] = torque(float(solution.t[k]), qk, velocity)
        if previous is not None:
            recorder.lateral(previous, qk)
        previous = qk
    report(steps)
    if solution.status != 0:
        raise WmmError(f"solve_ivp: {solution.message}")


def _progress_reporter(progress: bool | Callable[[int, int], None], steps: int
                       ) -> Callable[[int | None], None]:
    """Return ``report(step)``; ``report(None)`` closes. Updates about every 1 %."""
    if progress is False:
        return lambda step: None
    every = max(1, steps // 100)
    if callable(progress):
        def callback(step: int | None) -> None:
            if step is not None and (step % every == 0 or step == steps):
                progress(step, steps)
        return callback
    from tqdm import tqdm

    bar = tqdm(total=steps, unit="step", desc="simulating", leave=False, disable=None)

    def update(step: int | None) -> None:
        if step is None:
            bar.close()
        elif step % every == 0 or step == steps:
            bar.n = step
            bar.refresh()
    return update


__all__ = ["MODES", "CoordinateSummary", "Result", "planar_dexp_inv", "simulate"]
