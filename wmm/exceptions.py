"""Exceptions raised by wmm, all under :class:`WmmError`."""

from __future__ import annotations

from typing import Any


class WmmError(Exception):
    """Base class for every exception raised by wmm."""


class InvalidArgumentError(WmmError, ValueError):
    """An argument has the wrong shape, type or value.

    The message names the argument and what was expected.
    """


class RobotDescriptionError(WmmError, ValueError):
    """A URDF or drive description does not describe a usable mobile manipulator.

    Raised for unknown frame or joint names, missing drive wheels, or joint types the
    model does not support.
    """


class SingularJacobianError(WmmError, ArithmeticError):
    """The task Jacobian is singular (or too ill-conditioned to invert).

    Attributes:
        condition_number: Estimated condition number of the matrix (``inf`` when exactly
            singular).
        limit: The largest condition number that was accepted.
    """

    def __init__(self, condition_number: float, limit: float, what: str = "task Jacobian J"):
        self.condition_number = float(condition_number)
        self.limit = float(limit)
        super().__init__(
            f"{what} is singular: condition number {self.condition_number:.3g} exceeds the "
            f"limit {self.limit:.3g}"
        )


class QPSolverError(WmmError, ArithmeticError):
    """A quadratic program of a QP law was not solved (not a conflict: a solver failure).

    Every QP of the ``qp`` law's cascade is feasible by construction, so this means that the
    solver and its fallbacks all failed the optimality check. The loop ends the run as
    ``controller-error`` with this exception as its cause.

    Attributes:
        level: The level of the cascade that failed, in words.
        status: The solver's last status (e.g. ``PROXQP_MAX_ITER_REACHED``).
        residuals: The KKT residuals of the last candidate, by name.
    """

    def __init__(self, level: str, status: str, residuals: dict[str, float]):
        self.level, self.status = level, status
        self.residuals = dict(residuals)
        text = ", ".join(f"{k} {v:.2g}" for k, v in self.residuals.items())
        super().__init__(f"{level}: not solved (solver status {status}; KKT residuals of "
                         f"the last candidate: {text or 'none'})")


class SimulationError(WmmError, RuntimeError):
    """A simulation stopped before its end.

    Attributes:
        time: Simulation time of the last recorded sample [s].
        cause: The exception that stopped it.
        result: The partial result recorded up to ``time`` (a :class:`wmm.Result`), with
            ``result.status`` and ``result.meta["cause"]``.
        status: ``interrupted``, ``controller-error``, ``diverged``, ``singular`` or ``error``.
    """

    def __init__(self, time: float, cause: BaseException | None, result: Any,
                 status: str = "error", message: str | None = None):
        self.time = float(time)
        self.cause = cause
        self.result = result
        self.status = status
        super().__init__(f"simulation stopped at t = {self.time:.6g} s ({status}): "
                         f"{message if message is not None else cause}")


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised where the program is, cleaned up as on Ctrl-C.

    The CLI's signal handlers raise it.
    """


class SimulationInterrupted(SimulationError, KeyboardInterrupt):
    """A simulation interrupted by Ctrl-C (or a signal the CLI turns into one).

    It is a KeyboardInterrupt, so ``except KeyboardInterrupt`` still catches it, and it
    carries the partial result like any :class:`SimulationError`.
    """
