"""The robot's joint limits, per independent velocity: what its URDF or its user says."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from wmm._validation import as_positive_gains
from wmm.exceptions import InvalidArgumentError

if TYPE_CHECKING:
    from wmm.model.robot import MobileManipulator


def effort_limits(robot: MobileManipulator, limit: object) -> np.ndarray:
    """Return per-``nu`` effort limits [N m, N] from ``"urdf"``, a number or ``nu_size`` numbers.

    Raises:
        InvalidArgumentError: For limits that are not positive, or a URDF without finite
            effort limits on some joint (naming it).
    """
    if isinstance(limit, str):
        if limit != "urdf":
            raise InvalidArgumentError(f"effort_limit: expected 'urdf', a number or "
                                       f"{robot.nu_size} numbers, got {limit!r}")
        limits = np.array([robot.model.effortLimit[v] for v in robot.independent_v])
        bad = [robot.model.names[j] for j in range(2, robot.model.njoints)
               if not (np.isfinite(robot.model.effortLimit[robot.model.joints[j].idx_v])
                       and robot.model.effortLimit[robot.model.joints[j].idx_v] > 0)]
        if bad:
            raise InvalidArgumentError(f"effort_limit: the URDF gives no positive finite effort "
                                       f"limit for {bad}")
        return limits
    return as_positive_gains("effort_limit", limit, robot.nu_size)


__all__ = ["effort_limits"]
