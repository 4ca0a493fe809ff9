"""What a trajectory is, how its output is checked, and the smooth start from rest."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from wmm.exceptions import InvalidArgumentError

Reference = tuple[np.ndarray, np.ndarray, np.ndarray]
Trajectory = Callable[[float], Reference]


def _freeze(instance: object, **arrays: object) -> None:
    """Store precomputed read-only constants on a frozen dataclass as ``_name``."""
    for name, value in arrays.items():
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
        object.__setattr__(instance, f"_{name}", value)


def _ramped_time(t: float, ramp: float) -> tuple[float, float, float]:
    """Return ``(s, sdot, sddot)`` of the time warp that starts a motion smoothly from rest.

    ``sdot = (1 - cos(pi t / T)) / 2`` for ``t < T`` and 1 after, so a path followed at
    ``s(t)`` reaches its speed in ``T`` with continuous acceleration; ``T = 0``: ``s = t``.
    """
    if t >= ramp or ramp == 0.0:
        return t - 0.5 * ramp, 1.0, 0.0
    w = math.pi / ramp
    return 0.5 * (t - math.sin(w * t) / w), 0.5 * (1.0 - math.cos(w * t)), 0.5 * w * math.sin(w * t)


def _check_ramp(owner: str, ramp: float) -> None:
    if not (isinstance(ramp, (int, float)) and math.isfinite(ramp) and ramp >= 0.0):
        raise InvalidArgumentError(f"{owner}.ramp: expected a time >= 0 [s], got {ramp!r}")


def evaluate(trajectory: Trajectory, t: float, dim: int = 5) -> Reference:
    """Evaluate ``trajectory(t)`` and check that it returns three finite ``(dim,)`` arrays.

    Raises:
        InvalidArgumentError: Naming the time and what was wrong with the output.
    """
    try:
        out = trajectory(t)
    except TypeError as exc:
        raise InvalidArgumentError(
            f"trajectory: expected traj(t) -> (xd, xd_dot, xd_ddot), got an error at t = {t}: "
            f"{exc}") from exc
    try:
        xd, xd_dot, xd_ddot = out
    except (TypeError, ValueError) as exc:
        count = len(out) if hasattr(out, "__len__") else "no"
        raise InvalidArgumentError(
            f"trajectory: at t = {t} returned {count} items, expected 3 (xd, xd_dot, xd_ddot)"
        ) from exc
    if (xd.__class__ is np.ndarray and xd_dot.__class__ is np.ndarray
            and xd_ddot.__class__ is np.ndarray and xd.shape == xd_dot.shape == xd_ddot.shape
            == (dim,) and math.isfinite(xd.dot(xd) + xd_dot.dot(xd_dot) + xd_ddot.dot(xd_ddot))):
        return xd, xd_dot, xd_ddot  # the common case, checked with few operations
    return _checked_reference((xd, xd_dot, xd_ddot), t, dim)


def _checked_reference(parts: tuple, t: float, dim: int) -> Reference:
    arrays = []
    for name, part in zip(("xd", "xd_dot", "xd_ddot"), parts, strict=True):
        array = np.asarray(part, dtype=float)
        if array.shape != (dim,):
            raise InvalidArgumentError(
                f"trajectory: at t = {t}, {name} has shape {array.shape}, expected ({dim},)")
        if not np.all(np.isfinite(array)):
            raise InvalidArgumentError(f"trajectory: at t = {t}, {name} is not finite: {array}")
        arrays.append(array)
    return arrays[0], arrays[1], arrays[2]
