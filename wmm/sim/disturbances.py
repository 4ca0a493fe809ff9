"""External disturbances on the plant: a wrench on a frame over a time window.

A :class:`Wrench` pushes a frame of the true robot (the end effector, the platform point C)
with a world-aligned force [N] and torque [N m] while ``start <= t < end``. The model plant
adds the generalized force ``S^T J_frame^T [f; m]`` (``J_frame`` world-aligned at the frame's
origin) to the torques; the MuJoCo plant applies the same wrench to the frame's body. The
controller is not told.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np

from wmm._validation import as_vector
from wmm.exceptions import InvalidArgumentError, RobotDescriptionError


@dataclass(frozen=True)
class Wrench:
    """A world-aligned wrench on a frame over ``[start, end)``.

    Attributes:
        frame: The frame pushed (``"ee"`` and ``"platform"`` name the robot's end effector
            and its point C).
        force: Force at the frame's origin, world axes [N].
        torque: Torque, world axes [N m].
        start: When it starts [s].
        end: When it stops [s].
    """

    frame: str
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start: float = 0.0
    end: float = math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", tuple(as_vector("disturbance force", self.force, 3)))
        object.__setattr__(self, "torque", tuple(as_vector("disturbance torque", self.torque,
                                                           3)))
        if not (math.isfinite(self.start) and self.start >= 0 and self.end > self.start):
            raise InvalidArgumentError(f"disturbance: expected 0 <= start < end [s], got "
                                       f"{self.start!r}, {self.end!r}")

    def frame_id(self, robot) -> int:
        """The frame's id in ``robot``.

        Raises:
            RobotDescriptionError: If the robot has no such frame.
        """
        name = {"ee": robot.ee_frame, "platform": robot.c_frame}.get(self.frame, self.frame)
        if not robot.model.existFrame(name):
            raise RobotDescriptionError(f"disturbance: no frame named {name!r} in "
                                        f"{robot.name or 'the robot'}")
        return robot.model.getFrameId(name)

    def native_spec(self, robot) -> dict:
        """The native loop's wrench: its frame on ``robot``, its components and window."""
        return {"frame": self.frame_id(robot), "wrench": self.wrench, "start": float(self.start),
                "end": float(self.end) if math.isfinite(self.end) else 1e300}

    def active(self, t: float) -> bool:
        """Whether it acts at time ``t``."""
        return self.start <= t < self.end

    @property
    def wrench(self) -> np.ndarray:
        """``[force, torque]`` (6,)."""
        return np.array([*self.force, *self.torque])


def parse(text: str) -> Wrench:
    """Parse ``TARGET:fx,fy,fz[,tx,ty,tz][@start,end]`` (TARGET ``ee``, ``platform`` or a frame).

    Raises:
        InvalidArgumentError: Naming what is malformed.
    """
    try:
        target, rest = text.split(":", 1)
        values, _, window = rest.partition("@")
        numbers = [float(v) for v in values.split(",")]
        start, end = (0.0, math.inf) if not window else (float(v) for v in window.split(","))
    except ValueError as exc:
        raise InvalidArgumentError(f"disturbance: expected TARGET:fx,fy,fz[,tx,ty,tz]"
                                   f"[@start,end], got {text!r}") from exc
    if len(numbers) not in (2, 3, 6):
        raise InvalidArgumentError(f"disturbance: expected 2, 3 or 6 numbers (force, then "
                                   f"torque), got {len(numbers)} in {text!r}")
    force = [*numbers, 0.0][:3] if len(numbers) == 2 else numbers[:3]
    torque = numbers[3:6] if len(numbers) == 6 else [0.0, 0.0, 0.0]
    return Wrench(target, cast("tuple[float, float, float]", tuple(force)),  # 3 each
                  cast("tuple[float, float, float]", tuple(torque)), start, end)
