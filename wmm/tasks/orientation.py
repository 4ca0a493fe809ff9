"""The orientation task: a frame's rotation error ``log3(R_d^T R)``."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from wmm._validation import as_vector
from wmm.exceptions import InvalidArgumentError
from wmm.trajectories import Reference

if TYPE_CHECKING:
    from wmm.dynamics.state import State
    from wmm.model.robot import MobileManipulator
from wmm.specs import TaskSpec
from wmm.tasks.task import Task, TaskTerms

#: ``t -> (R_d, omega_d, omegadot_d)``: a desired orientation, world angular velocity and
#: angular acceleration [rad/s, rad/s^2].
OrientationReference = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


def _beta_gamma(theta: float) -> tuple[float, float]:
    r"""``beta(theta)`` of ``Jlog3 = I + [e]/2 + beta [e]^2`` and ``gamma = beta' / theta``."""
    if theta < 0.5:  # series: the closed forms cancel badly near zero
        t2 = theta * theta
        beta = 1 / 12 + t2 * (1 / 720 + t2 * (1 / 30240 + t2 * (1 / 1209600 + t2 * (
            1 / 47900160 + t2 * 691 / 1307674368000))))
        gamma = 1 / 360 + t2 * (1 / 7560 + t2 * (1 / 201600 + t2 * (1 / 5987520 + t2 * (
            691 / 130767436800 + t2 / 6227020800))))
        return beta, gamma
    half_cot = 1.0 / math.tan(0.5 * theta)
    beta = 1.0 / theta ** 2 - half_cot / (2.0 * theta)
    beta_prime = (-2.0 / theta ** 3
                  + (theta / math.sin(0.5 * theta) ** 2 + 2.0 * half_cot) / (4.0 * theta ** 2))
    return beta, beta_prime / theta


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]))


class FrameOrientation(Task):
    r"""A frame's world orientation, against a held, fixed or moving target.

    With ``R_e = R_d^T R`` and the world angular velocity ``omega = J_{q,ang} S nu``:

    .. math::

        e = \log_3(R_d^T R), \quad
        \dot e = A(e)\, R^T (\omega - \omega_d), \quad A = J_{\log_3}(R_e),

    so ``J = A R^T J_{q,ang} S`` (world-aligned angular rows mapped into the error) and

    .. math::

        b = \dot A\, R^T (\omega - \omega_d)
            + A R^T (\omega \times \omega_d + \dot J_{ang} \nu - \dot\omega_d).

    The error's components are along the frame's own axes (``log3(R_e)`` is the rotation
    vector of ``R_e``, in the target's axes and equally in the frame's). ``axes`` keeps some
    of its rows: the others are left free. Two rows zero leave exactly a rotation about the
    third axis: with ``axes="xy"``, ``e = 0`` means ``R_d^T R = R_z(\theta)``, so the frame's
    z axis is the target's (a tool's axis held, say vertical, its spin about it free), and
    ``axes="yz"`` holds the x axis. One row alone (``axes="z"``) is a component of the
    rotation vector, not an angle of the frame's.

    Args:
        frame: Frame name.
        target: None holds the orientation of the first call after a reset; a rotation
            matrix ``(3, 3)`` holds that one; a callable ``t -> (R_d, omega_d, omegadot_d)``
            tracks a moving reference (world angular velocity and acceleration).
        axes: Rows of the error to keep, in order: distinct letters of ``"xyz"``, the
            frame's axes.
        name: Label suffix (labels ``rx_<name>``...); the frame name by default.
        title: Name for figures and tables.
        weight: Weight inside its priority level (positive; default 1).
        priority: Priority level, an integer >= 0 (0, the default, is the highest).
    """

    units = "rad"
    _frame_index: int  # set when bound
    _held: np.ndarray | None  # the held orientation; None until the first call after reset

    def __init__(self, frame: str, target: np.ndarray | OrientationReference | None = None,
                 name: str | None = None, title: str | None = None, axes: str = "xyz", *,
                 weight: float = 1.0, priority: int = 0) -> None:
        super().__init__(name if name is not None else str(frame), title, weight=weight,
                         priority=priority)
        if (not isinstance(axes, str) or not axes or any(a not in "xyz" for a in axes)
                or len(set(axes)) != len(axes)):
            raise InvalidArgumentError(f"FrameOrientation.axes: expected distinct letters of "
                                       f"'xyz', got {axes!r}")
        self.frame, self.axes = frame, axes
        #: The kept rows of the error (None: all three, in order).
        self.rows = None if axes == "xyz" else np.array(["xyz".index(a) for a in axes])
        self.dim = len(axes)
        self.labels = tuple(f"r{a}_{self.name}" for a in axes)
        if target is not None and not callable(target):
            target = _rotation("FrameOrientation.target", target)
        self.target = target

    def _resolve(self, robot: MobileManipulator) -> None:
        self._frame_index = self._frame_id(robot, self.frame)

    def reset(self) -> None:
        """Forget the held orientation: the next call holds its own."""
        self._held = None

    def _reference(self, t: float, R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        target = self.target
        if target is None:
            if self._held is None:
                self._held = R
            return self._held, _ZERO3, _ZERO3
        if not callable(target):
            return target, _ZERO3, _ZERO3
        try:
            R_d, omega_d, omegadot_d = target(t)
        except (TypeError, ValueError) as exc:
            raise InvalidArgumentError(f"{self!r}.target: expected t -> (R_d, omega_d, "
                                       f"omegadot_d), got an error at t = {t}: {exc}") from exc
        return (_rotation(f"{self!r}.target(t={t})", R_d),
                as_vector(f"{self!r}.target omega_d", omega_d, 3),
                as_vector(f"{self!r}.target omegadot_d", omegadot_d, 3))

    def compute(self, state: State, t: float, reference: Reference | None) -> TaskTerms:
        """Return the orientation error terms (see the class)."""
        frame_id = self._frame_index
        R = state.frame_placement(frame_id)[0]
        R_d, omega_d, omegadot_d = self._reference(t, R)
        J_ang = state.frame_jacobian(frame_id)[3:]
        R_e = R_d.T.dot(R)
        e = pin.log3(R_e)
        A = pin.Jlog3(R_e)
        omega = J_ang.dot(state.nu)
        w = R.T.dot(omega - omega_d)
        e_dot = A.dot(w)
        theta = math.sqrt(e.dot(e))
        beta, gamma = _beta_gamma(theta)
        # (d/dt A) w along e_dot, from A = I + [e]/2 + beta(theta) [e]^2.
        ew = _cross(e, w)
        A_dot_w = (0.5 * _cross(e_dot, w) + gamma * e.dot(e_dot) * _cross(e, ew)
                   + beta * (_cross(e_dot, ew) + _cross(e, _cross(e_dot, w))))
        rest = R.T.dot(_cross(omega, omega_d) + state.frame_drift(frame_id)[3:] - omegadot_d)
        rows = self.rows
        if rows is None:
            return TaskTerms(pin.log3(R), pin.log3(R_d), e, e_dot, A.dot(R.T).dot(J_ang),
                             A_dot_w + A.dot(rest))
        return TaskTerms(pin.log3(R)[rows], pin.log3(R_d)[rows], e[rows], e_dot[rows],
                         A[rows].dot(R.T).dot(J_ang), (A_dot_w + A.dot(rest))[rows])

    def native_spec(self) -> TaskSpec | None:
        """The native core's orientation rows: a held or fixed target (None for a function)."""
        if callable(self.target):
            return None
        rows = tuple("xyz".index(a) for a in self.axes)
        if self.target is None:
            return TaskSpec("orientation", frame=self._frame_index, rows=rows, held=True)
        return TaskSpec("orientation", frame=self._frame_index, rows=rows, held=False,
                        target=np.array(self.target))

    def describe(self) -> dict:
        """Return a JSON-ready description, with the frame (and the axes when not all)."""
        out = {**super().describe(), "frame": self.frame}
        return out if self.axes == "xyz" else {**out, "axes": self.axes}

    def __repr__(self) -> str:
        if self.axes == "xyz":
            return f"FrameOrientation({self.frame!r})"
        return f"FrameOrientation({self.frame!r}, axes={self.axes!r})"


_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False


def _rotation(name: str, value: object) -> np.ndarray:
    try:
        R = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name}: expected a rotation matrix, got {value!r}") from exc
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise InvalidArgumentError(f"{name}: expected a finite (3, 3) rotation matrix, got "
                                   f"shape {R.shape}")
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0:
        raise InvalidArgumentError(f"{name}: expected a rotation matrix (R^T R = I, det 1)")
    return R
