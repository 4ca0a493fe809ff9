"""The law as the loop calls it: ``law(t, q, nu, state) -> tau``, its output checked.

A controller's exceptions come out tagged (:class:`ControllerFailed`, the cause chained), and
its torques are refused unless they are ``nu_size`` real numbers under the torque ceiling.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple, cast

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


#: float64's dtype: a dtype is compared by identity (comparing with ``np.float64`` converts).
_FLOAT64 = np.dtype(np.float64)


def checked(law: Callable, size: int, limits: DivergenceLimits) -> Callable:
    """Wrap the law: tag its exceptions and check the torques it returns."""
    max_torque = limits.max_torque
    shape = (size,)

    def torque(t: float, q: np.ndarray, nu: np.ndarray, state=None) -> np.ndarray:
        try:
            tau = law(t, q, nu, state)
        except Exception as exc:
            failure = _failed(exc)
            if failure is exc:  # a singular J, as it is
                raise
            raise failure from exc
        if tau.__class__ is not np.ndarray or tau.dtype is not _FLOAT64 or tau.shape != shape:
            tau = as_torques(tau, size, t)
        for value in tau.tolist():  # a few floats: faster than NumPy's reductions
            if not -max_torque <= value <= max_torque:  # also NaN
                _over_the_ceiling(tau, max_torque, t)
        return tau
    return torque


def _over_the_ceiling(tau: np.ndarray, max_torque: float, t: float) -> None:
    peak = float(abs(tau).max())
    what = "non-finite torques" if not math.isfinite(peak) else (
        f"a torque of {peak:.3g} N m, over the ceiling max_torque = {max_torque:.3g}")
    raise Diverged(f"the controller returned {what} at t = {t:.6g} s")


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


class NativeLaw(NamedTuple):
    """A law written in Python as the native loop calls it (:func:`native_callback`).

    Once per period the core fills the array of the current views (``views()`` gives new
    ones: the array's writable handle, then the state, the stack's terms, ``Hbar``,
    ``Cbar nu + Gbar``, ``Gbar``, ``J^-1`` or None, and every object handed to the law),
    enters ``{keys[0]: Hbar, keys[1]: Cbar nu + Gbar, keys[2]: Gbar, (keys[3], t): terms}``
    as the state's cache and ``J`` with its inverse in ``factored``, and calls
    ``compute(t, state)``. While the reference counts of what the law was handed are those
    before the call, the next call refills the same array; otherwise it gets new views. An
    exception of the law is ``failed(exc)``; torques that are not ``nu_size`` float64 in an
    ndarray (``ndarray``, ``float64``) are ``torques(tau, t)``; ``after(k)`` (or None)
    records the law's estimates, and ``recorded[0]`` is the last sample it recorded.
    """

    views: Callable[[], tuple]
    compute: Callable[[float, State], np.ndarray]
    keys: tuple
    factored: dict
    failed: Callable[[BaseException], BaseException]
    torques: Callable[[object, float], np.ndarray]
    after: Callable[[int], None] | None
    ndarray: type
    float64: np.dtype
    recorded: list[int]


def _failed(exc: BaseException) -> BaseException:
    """What a law's exception stops the run with, on either loop (:func:`checked`)."""
    if not isinstance(exc, Exception) or isinstance(exc, SingularJacobianError):
        return exc  # KeyboardInterrupt and the like, and a singular J: as they are
    failure = ControllerFailed(str(exc))
    failure.__cause__ = exc
    return failure


def native_callback(controller: Controller,
                    record: Callable[[int, dict], None] | None) -> NativeLaw:
    """The law as the native loop calls it, once per period, with terms computed in C++.

    The core fills one array with the measured state's ``q``, ``nu``, ``v``, ``Hbar``,
    ``Cbar nu + Gbar``, ``Gbar``, the law's stack (value, target, error, its rate, ``J``
    and drift) and, when ``J`` is square, ``J^-1`` and its condition number, and hands
    ``controller.compute`` a :class:`~wmm.dynamics.state.State` on read-only views of it,
    with those already computed (:class:`NativeLaw`): the law's code reads
    ``self.tasks.compute(state, t)``, ``terms.mass_matrix(state)`` and
    ``terms.factor_task_jacobian(task.jacobian, ...)`` as on the Python loop, and makes no
    Pinocchio or LAPACK call for them. The core checks the torques against the ceiling
    (``max_torque``, in the run's description).

    The array, its views, the state and the stack's terms serve the next call too while the
    law keeps no reference to any of them; when it keeps one, what it kept keeps its values
    and the next call gets new ones. ``record(k, estimates)`` gets the law's
    :meth:`~Controller.observe` after each call.
    """
    from wmm.dynamics.terms import BIAS, FACTORED, GRAVITY, HBAR
    from wmm.tasks import TaskTerms

    model = controller.robot
    assert model is not None
    as_law(controller, model)  # refuses what the Python loop refuses
    stack = getattr(controller, "tasks", None)
    assert stack is not None  # the native loop runs task-space laws only
    dim, n = stack.dim, model.nu_size
    square = dim == n
    sizes = [model.nq, n, model.nv, n * n, n, n, dim, dim, dim, dim, dim * n, dim,
             dim * dim + 1 if square else 0]
    ends = np.cumsum(sizes).tolist()
    (q_, nu_, v_, H_, h_, g_, value_, target_, error_, rate_, J_, drift_, inverse_) = [
        slice(a, b) for a, b in zip([0, *ends[:-1]], ends, strict=True)]
    size, trusted = ends[-1], State.trusted

    def views() -> tuple:
        """A new array (its writable handle first), its read-only views, the state."""
        copy = np.zeros(size)
        fill = copy.view()
        copy.flags.writeable = False
        state = trusted(model, copy[q_], copy[nu_], copy[v_])
        terms = TaskTerms(copy[value_], copy[target_], copy[error_], copy[rate_],
                          copy[J_].reshape(dim, n), copy[drift_])
        H, h, g = copy[H_].reshape(n, n), copy[h_], copy[g_]
        inverse = copy[inverse_][:-1].reshape(dim, dim) if square else None
        watched: tuple = (copy, state, terms, state.q, state.nu, state.v, H, h, g, *terms)
        if inverse is not None:  # (None's count moves with everyone's use of None)
            watched += (inverse,)
        return fill, state, terms, H, h, g, inverse, watched

    after, recorded = None, [-1]
    if record is not None and type(controller).observe is not Controller.observe:
        observe = controller.observe

        def after(k: int) -> None:
            record(k, observe())
            recorded[0] = k
    return NativeLaw(views, controller.compute, (HBAR, BIAS, GRAVITY, id(stack)), FACTORED,
                     _failed, lambda tau, t: as_torques(tau, n, t), after, np.ndarray,
                     _FLOAT64, recorded)


__all__ = ["ControllerFailed", "NativeLaw", "as_law", "as_torques", "checked",
           "native_callback"]
