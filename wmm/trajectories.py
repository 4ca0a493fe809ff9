"""Desired task trajectories ``x_d(t)`` with exact first and second derivatives.

A trajectory is any callable ``traj(t) -> (xd, xd_dot, xd_ddot)``, each of shape ``(5,)``:
``[x_E, y_E, z_E, x_C, y_C]`` [m], [m/s], [m/s^2]. The ones here are frozen dataclasses with
analytic derivatives; :func:`check_trajectory` validates a user's callable.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from wmm._validation import check_positive
from wmm.exceptions import InvalidArgumentError

Reference = tuple[np.ndarray, np.ndarray, np.ndarray]
Trajectory = Callable[[float], Reference]


@dataclass(frozen=True)
class PaperLine:
    """The paper's eq. (16): both points on straight lines along x at constant speed.

    .. math::

        x_d(t) = [v t, y_E, z_E, v t, y_C]

    Attributes:
        speed: Speed v along x [m/s].
        ee_y: End-effector y [m].
        ee_z: End-effector height [m].
        platform_y: Platform point C's y [m].
    """

    speed: float = 0.2
    ee_y: float = 1.0
    ee_z: float = 0.5
    platform_y: float = 0.5

    def __call__(self, t: float) -> Reference:
        """Return ``(xd, xd_dot, xd_ddot)`` at time ``t`` [s]."""
        s = self.speed * t
        xd = np.array([s, self.ee_y, self.ee_z, s, self.platform_y])
        xd_dot = np.array([self.speed, 0.0, 0.0, self.speed, 0.0])
        return xd, xd_dot, np.zeros(5)


@dataclass(frozen=True)
class Circle:
    r"""The platform point C on a circle, the end effector on a concentric one inside it.

    C starts at ``start`` heading along +x and turns left (counter-clockwise) around the
    centre ``start + (0, radius)``; E keeps ``offset`` closer to the centre at ``height``.

    .. math::

        \theta(t) = -\pi/2 + (v / R) t, \quad
        C_d = c + R (\cos\theta, \sin\theta), \quad
        E_d = c + (R - o) (\cos\theta, \sin\theta), \; z_E = h

    Attributes:
        radius: Radius R of C's circle [m].
        speed: Speed v of C [m/s].
        offset: Radial distance o from C's circle in to E's [m].
        height: End-effector height h [m].
        start: Starting point of C [m].
    """

    radius: float = 1.5
    speed: float = 0.2
    offset: float = 0.5
    height: float = 0.5
    start: tuple[float, float] = (0.0, 0.5)

    def __post_init__(self) -> None:
        check_positive("Circle.radius", self.radius)
        check_positive("Circle.speed", self.speed)
        if not 0.0 <= self.offset < self.radius:
            raise InvalidArgumentError(
                f"Circle.offset: expected 0 <= offset < radius, got {self.offset!r}")

    def __call__(self, t: float) -> Reference:
        """Return ``(xd, xd_dot, xd_ddot)`` at time ``t`` [s]."""
        w = self.speed / self.radius
        theta = -math.pi / 2 + w * t
        c, s = math.cos(theta), math.sin(theta)
        cx, cy = self.start[0], self.start[1] + self.radius
        xd, xd_dot, xd_ddot = np.zeros(5), np.zeros(5), np.zeros(5)
        for rows, radius in (((0, 1), self.radius - self.offset), ((3, 4), self.radius)):
            xd[list(rows)] = cx + radius * c, cy + radius * s
            xd_dot[list(rows)] = -radius * w * s, radius * w * c
            xd_ddot[list(rows)] = -radius * w * w * c, -radius * w * w * s
        xd[2] = self.height
        return xd, xd_dot, xd_ddot


@dataclass(frozen=True)
class FigureEight:
    r"""C on a lemniscate of Gerono; E above it at a fixed world offset, bobbing in height.

    .. math::

        C_d = s + (a \sin\omega t, \; b \sin 2\omega t), \quad
        E_d = C_d + o, \quad z_E = h + \Delta z \sin \omega t, \quad \omega = 2\pi / T

    Both points trace figure-eights (E's in 3-D).

    Attributes:
        half_length: Half-width a along x [m].
        half_width: Half-height b along y [m].
        period: Period T of one figure-eight [s].
        offset: World offset o of E from C in the plane [m].
        height: Mean end-effector height h [m].
        bob: Height amplitude Delta z [m].
        start: Crossing point s of the figure-eight [m].
    """

    half_length: float = 1.0
    half_width: float = 0.5
    period: float = 40.0
    offset: tuple[float, float] = (0.0, 0.5)
    height: float = 0.5
    bob: float = 0.1
    start: tuple[float, float] = (0.0, 0.5)

    def __post_init__(self) -> None:
        check_positive("FigureEight.period", self.period)

    def __call__(self, t: float) -> Reference:
        """Return ``(xd, xd_dot, xd_ddot)`` at time ``t`` [s]."""
        w = 2 * math.pi / self.period
        a, b = self.half_length, self.half_width
        s1, c1 = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        platform = np.array([self.start[0] + a * s1, self.start[1] + b * s2])
        platform_dot = np.array([a * w * c1, 2 * b * w * c2])
        platform_ddot = np.array([-a * w * w * s1, -4 * b * w * w * s2])
        xd = np.concatenate((platform + self.offset, [self.height + self.bob * s1], platform))
        xd_dot = np.concatenate((platform_dot, [self.bob * w * c1], platform_dot))
        xd_ddot = np.concatenate((platform_ddot, [-self.bob * w * w * s1], platform_ddot))
        return xd, xd_dot, xd_ddot


def paper_line() -> PaperLine:
    """Return the paper's desired trajectory, eq. (16)."""
    return PaperLine()


def circle(**kwargs: float) -> Circle:
    """Return a :class:`Circle` (keyword arguments are its fields)."""
    return Circle(**kwargs)


def figure_eight(**kwargs: float) -> FigureEight:
    """Return a :class:`FigureEight` (keyword arguments are its fields)."""
    return FigureEight(**kwargs)


#: Named trajectories, as the command line knows them.
TRAJECTORIES: dict[str, Callable[[], Trajectory]] = {
    "line": paper_line,
    "circle": circle,
    "figure-eight": figure_eight,
}


def evaluate(trajectory: Trajectory, t: float, dim: int = 5) -> Reference:
    """Evaluate ``trajectory(t)`` and check that it returns three finite ``(dim,)`` arrays.

    Raises:
        InvalidArgumentError: Naming the time and what was wrong with the output.
    """
    try:
        out = trajectory(t)
        parts = tuple(out)
    except TypeError as exc:
        raise InvalidArgumentError(
            f"trajectory: expected traj(t) -> (xd, xd_dot, xd_ddot), got an error at t = {t}: "
            f"{exc}") from exc
    if len(parts) != 3:
        raise InvalidArgumentError(
            f"trajectory: at t = {t} returned {len(parts)} items, expected 3 "
            "(xd, xd_dot, xd_ddot)")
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
