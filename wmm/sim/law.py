"""The law as the loop calls it: ``law(t, q, nu, state) -> tau``, its output checked.

A controller's exceptions come out tagged (:class:`ControllerFailed`, the cause chained), and
its torques are refused unless they are ``nu_size`` real numbers under the torque ceiling.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, cast

import numpy as np

from wmm.control.controller import Controller
from wmm.dynamics.state import State
from wmm.exceptions import InvalidArgumentError, SingularJacobianError
from wmm.model.robot import MobileManipulator
from wmm.sim.divergence import Diverged, DivergenceLimits

if TYPE_CHECKING:
    import numpy.typing as npt


class ControllerFailed(Exception):
    """An exception raised by the controller (the loop's own; the cause is chained)."""


def as_law(controller: object, robot: MobileManipulator) -> Callable:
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


def checked(law: Callable, size: int, limits: DivergenceLimits) -> Callable:
    """Wrap the law: tag its exceptions and check the torques it returns."""
    max_torque = limits.max_torque

    def torque(t: float, q: np.ndarray, nu: np.ndarray, state=None) -> np.ndarray:
        try:
            tau = law(t, q, nu, state)
        except (KeyboardInterrupt, SingularJacobianError):
            raise
        except Exception as exc:
            raise ControllerFailed(str(exc)) from exc
        if tau.__class__ is not np.ndarray or tau.dtype != np.float64 or tau.shape != (size,):
            tau = as_torques(tau, size, t)
        peak = abs(tau).max()
        if not peak <= max_torque:  # also NaN
            what = "non-finite torques" if not math.isfinite(peak) else (
                f"a torque of {peak:.3g} N m, over the ceiling max_torque = {max_torque:.3g}")
            raise Diverged(f"the controller returned {what} at t = {t:.6g} s")
        return tau
    return torque


def as_torques(tau: object, size: int, t: float) -> np.ndarray:
    """Return a law's output as ``size`` real torques, or raise naming what it returned."""
    what = None
    if np.iscomplexobj(cast("npt.ArrayLike", tau)):  # refused, not truncated to its real part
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
    raise ControllerFailed(message) from InvalidArgumentError(message)


__all__ = ["ControllerFailed", "as_law", "as_torques", "checked"]
