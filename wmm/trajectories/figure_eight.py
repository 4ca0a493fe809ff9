"""Figure-eights for both points."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from wmm._validation import check_positive
from wmm.specs import TrajectorySpec
from wmm.trajectories.base import Reference, _freeze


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

    if TYPE_CHECKING:  # the constants __post_init__ stores (_freeze), not fields
        _w: float = field(init=False)
        _base: np.ndarray = field(init=False)
        _first: np.ndarray = field(init=False)
        _second: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        check_positive("FigureEight.period", self.period)
        w = 2 * math.pi / self.period
        a, b, ox, oy = self.half_length, self.half_width, *self.offset
        sx, sy = self.start
        # x_d = base + first * sin(w t) + second * sin(2 w t)
        _freeze(self, w=w, base=np.array([sx + ox, sy + oy, self.height, sx, sy]),
                first=np.array([a, 0.0, self.bob, a, 0.0]),
                second=np.array([0.0, b, 0.0, 0.0, b]))

    def native_spec(self) -> TrajectorySpec:
        """The native core's figure-eight: its rate and its two harmonics."""
        return TrajectorySpec("figure_eight", w=float(self._w), a=self._base, b=self._first,
                              c=self._second)

    def __call__(self, t: float) -> Reference:
        """Return ``(xd, xd_dot, xd_ddot)`` at time ``t`` [s]."""
        w = self._w
        s1, c1 = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        first, second = self._first, self._second
        return (self._base + first * s1 + second * s2, first * (w * c1) + second * (2 * w * c2),
                first * (-w * w * s1) + second * (-4 * w * w * s2))




def figure_eight(**kwargs: Any) -> FigureEight:
    """Return a :class:`FigureEight` (keyword arguments are its fields)."""
    return FigureEight(**kwargs)
