"""Where a run is declared diverged: its envelope of state and torque."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm._validation import check_positive
from wmm.exceptions import InvalidArgumentError


@dataclass(frozen=True)
class DivergenceLimits:
    """Where a run is declared diverged, checked at every sample.

    Attributes:
        max_torque: Largest commanded torque magnitude [N m, N] accepted.
        max_rate: Largest independent velocity magnitude [rad/s, m/s].
        max_distance: Largest distance of P from the origin along x or y [m].
    """

    max_torque: float = 1e6
    max_rate: float = 1e4
    max_distance: float = 1e4

    def __post_init__(self) -> None:
        for name in ("max_torque", "max_rate", "max_distance"):
            check_positive(f"DivergenceLimits.{name}", getattr(self, name))


class Diverged(Exception):
    """The state or the torque left the envelope (the loop's own; a run ends ``diverged``)."""


def check_envelope(q: np.ndarray, nu: np.ndarray, limits: DivergenceLimits, t: float) -> None:
    """Raise :class:`Diverged` when the true state is outside the envelope at ``t``."""
    distance, rate = max(abs(q[0]), abs(q[1])), abs(nu).max()
    if not (distance <= limits.max_distance and rate <= limits.max_rate):
        raise Diverged(
            f"the state left its envelope at t = {t:.6g} s: |x_P|, |y_P| up to {distance:.3g} m "
            f"(max_distance {limits.max_distance:.3g}), |nu| up to {rate:.3g} (max_rate "
            f"{limits.max_rate:.3g})")


def check_start(q: np.ndarray, nu: np.ndarray, limits: DivergenceLimits) -> None:
    """Refuse an initial state outside the envelope: that run would keep nothing."""
    distance, rate = max(abs(q[0]), abs(q[1])), float(abs(nu).max())
    if not distance <= limits.max_distance:
        raise InvalidArgumentError(
            f"q0: P starts {distance:.3g} m from the origin along x or y, outside the "
            f"divergence envelope (max_distance {limits.max_distance:.3g} m)")
    if not rate <= limits.max_rate:
        raise InvalidArgumentError(
            f"nu0: |nu| starts at {rate:.3g}, outside the divergence envelope (max_rate "
            f"{limits.max_rate:.3g})")


__all__ = ["Diverged", "DivergenceLimits", "check_envelope", "check_start"]
