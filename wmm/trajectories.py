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


@dataclass(frozen=True)
class PaperLine:
    """The paper's eq. (16): both points on straight lines along x at constant speed.

    .. math::

        x_d(t) = [x_E + v t, y_E, z_E, v t, y_C]

    Attributes:
        speed: Speed v along x [m/s].
        ee_y: End-effector y [m].
        ee_z: End-effector height [m].
        platform_y: Platform point C's y [m].
        ee_x: End-effector lead along x over C [m] (0 in the paper).
        ramp: Time T to reach the speed from rest [s], with the smooth profile
            ``v (1 - cos(pi t / T)) / 2``; 0 (the paper) starts at full speed.
    """

    speed: float = 0.2
    ee_y: float = 1.0
    ee_z: float = 0.5
    platform_y: float = 0.5
    ee_x: float = 0.0
    ramp: float = 0.0

    def __post_init__(self) -> None:
        _check_ramp("PaperLine", self.ramp)
        _freeze(self, start=np.array([self.ee_x, self.ee_y, self.ee_z, 0.0, self.platform_y]),
                rate=np.array([self.speed, 0.0, 0.0, self.speed, 0.0]), zero=np.zeros(5))

    def __call__(self, t: float) -> Reference:
        """Return ``(xd, xd_dot, xd_ddot)`` at time ``t`` [s] (read-only once at speed)."""
        if t >= self.ramp:
            return self._start + self._rate * (t - 0.5 * self.ramp), self._rate, self._zero
        s, s_dot, s_ddot = _ramped_time(t, self.ramp)
        return self._start + self._rate * s, self._rate * s_dot, self._rate * s_ddot


@dataclass(frozen=True)
class Circle:
    r"""The platform point C on a circle, the end effector on a concentric one.

    C starts at ``start`` heading along +x and turns left (counter-clockwise) around the
    centre ``start + (0, radius)``; E is ``offset`` closer to the centre (farther out when
    negative), ``lead`` ahead in angle, at ``height``.

    .. math::

        \theta = -\pi/2 + (v / R)\, s(t), \quad
        C_d = c + R (\cos\theta, \sin\theta), \quad
        E_d = c + (R - o) (\cos(\theta + \delta), \sin(\theta + \delta)), \; z_E = h

    with ``s(t) = t``, or a smooth start from rest over ``ramp`` seconds.

    Attributes:
        radius: Radius R of C's circle [m].
        speed: Speed v of C [m/s].
        offset: Radial distance o from C's circle in to E's [m] (negative: outside).
        height: End-effector height h [m].
        start: Starting point of C [m].
        lead: Angle delta by which E leads C [rad].
        ramp: Time to reach the speed from rest [s]; 0 starts at full speed.
    """

    radius: float = 1.5
    speed: float = 0.2
    offset: float = 0.5
    height: float = 0.5
    start: tuple[float, float] = (0.0, 0.5)
    lead: float = 0.0
    ramp: float = 0.0

    def __post_init__(self) -> None:
        check_positive("Circle.radius", self.radius)
        check_positive("Circle.speed", self.speed)
        if not self.offset < self.radius:
            raise InvalidArgumentError(
                f"Circle.offset: expected offset < radius, got {self.offset!r}")
        _check_ramp("Circle", self.ramp)
        w = self.speed / self.radius
        radii = np.array([self.radius - self.offset] * 2 + [0.0] + [self.radius] * 2)
        centre = np.array([self.start[0], self.start[1] + self.radius, self.height,
                           self.start[0], self.start[1] + self.radius])
        _freeze(self, w=w, radii=radii, centre=centre, radii_w=radii * w,
                radii_w2=-radii * w * w)

    def __call__(self, t: float) -> Reference:
        """Return ``(xd, xd_dot, xd_ddot)`` at time ``t`` [s]."""
        s, s_dot, s_ddot = _ramped_time(t, self.ramp)
        w = self._w
        theta = -math.pi / 2 + w * s
        c, sn = math.cos(theta), math.sin(theta)
        ce, se = math.cos(theta + self.lead), math.sin(theta + self.lead)
        cs = np.array((ce, se, 0.0, c, sn))
        sc = np.array((-se, ce, 0.0, -sn, c))
        if s_dot == 1.0:  # at speed: fewer operations
            return self._centre + self._radii * cs, self._radii_w * sc, self._radii_w2 * cs
        rate, acceleration = w * s_dot, w * s_ddot
        radii = self._radii
        return (self._centre + radii * cs, radii * sc * rate,
                radii * (sc * acceleration - cs * (rate * rate)))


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
        w = 2 * math.pi / self.period
        a, b, ox, oy = self.half_length, self.half_width, *self.offset
        sx, sy = self.start
        # x_d = base + first * sin(w t) + second * sin(2 w t)
        _freeze(self, w=w, base=np.array([sx + ox, sy + oy, self.height, sx, sy]),
                first=np.array([a, 0.0, self.bob, a, 0.0]),
                second=np.array([0.0, b, 0.0, 0.0, b]))

    def __call__(self, t: float) -> Reference:
        """Return ``(xd, xd_dot, xd_ddot)`` at time ``t`` [s]."""
        w = self._w
        s1, c1 = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        first, second = self._first, self._second
        return (self._base + first * s1 + second * s2, first * (w * c1) + second * (2 * w * c2),
                first * (-w * w * s1) + second * (-4 * w * w * s2))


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
