"""Circles: C on one, E on a concentric one."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from wmm._validation import check_positive
from wmm.exceptions import InvalidArgumentError
from wmm.specs import TrajectorySpec
from wmm.trajectories.base import Reference, _check_ramp, _freeze, _ramped_time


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

    if TYPE_CHECKING:  # the constants __post_init__ stores (_freeze), not fields
        _w: float = field(init=False)
        _radii: np.ndarray = field(init=False)
        _centre: np.ndarray = field(init=False)
        _radii_w: np.ndarray = field(init=False)
        _radii_w2: np.ndarray = field(init=False)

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

    def native_spec(self) -> TrajectorySpec:
        """The native core's circle: its rate, lead, radii and centre, and the ramp."""
        return TrajectorySpec("circle", ramp=float(self.ramp), w=float(self._w),
                              lead=float(self.lead), a=self._radii, b=self._centre,
                              c=self._radii_w, d=self._radii_w2)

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




def circle(**kwargs: Any) -> Circle:
    """Return a :class:`Circle` (keyword arguments are its fields)."""
    return Circle(**kwargs)
