"""The paper's eq. (16): straight lines at constant speed."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from wmm.specs import TrajectorySpec
from wmm.trajectories.base import Reference, _check_ramp, _freeze, _ramped_time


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

    if TYPE_CHECKING:  # the constants __post_init__ stores (_freeze), not fields
        _start: np.ndarray = field(init=False)
        _rate: np.ndarray = field(init=False)
        _zero: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        _check_ramp("PaperLine", self.ramp)
        _freeze(self, start=np.array([self.ee_x, self.ee_y, self.ee_z, 0.0, self.platform_y]),
                rate=np.array([self.speed, 0.0, 0.0, self.speed, 0.0]), zero=np.zeros(5))

    def native_spec(self) -> TrajectorySpec:
        """The native core's line: its start, rate and ramp."""
        return TrajectorySpec("line", ramp=float(self.ramp), a=self._start, b=self._rate)

    def __call__(self, t: float) -> Reference:
        """Return ``(xd, xd_dot, xd_ddot)`` at time ``t`` [s] (read-only once at speed)."""
        if t >= self.ramp:
            return self._start + self._rate * (t - 0.5 * self.ramp), self._rate, self._zero
        s, s_dot, s_ddot = _ramped_time(t, self.ramp)
        return self._start + self._rate * s, self._rate * s_dot, self._rate * s_ddot




def paper_line() -> PaperLine:
    """Return the paper's desired trajectory, eq. (16)."""
    return PaperLine()
