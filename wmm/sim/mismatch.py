r"""Model mismatch: the plant's truth differs from the model the controller inverts.

A :class:`Mismatch` describes the true robot relative to the controller's nominal one:

- ``mass_scale``: each body's mass and rotational inertia times a factor (one for all, or
  one per joint name), as a denser or lighter body;
- ``inertia_scale``: the rotational inertias alone times a factor;
- ``payload``: a point mass at an offset in the end-effector frame, unknown to the
  controller;
- ``wheel_radius_error``: the true wheel radius is ``r (1 + error)``;
- ``half_track_error``: the true wheels are ``error`` [m] farther from the centre line.

:meth:`Mismatch.apply` returns the true robot: for the paper's robot it is generated from
scaled :class:`~wmm.model.params.PaperParameters` (with the payload added to link 3), for any other
robot the changes are applied to its ``pin.Model``. The controller keeps the nominal robot.
The default, ``Mismatch()``, changes nothing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, cast

import numpy as np
import pinocchio as pin

from wmm._validation import as_vector, check_positive
from wmm.exceptions import InvalidArgumentError, RobotDescriptionError

if TYPE_CHECKING:
    from wmm.model.robot import MobileManipulator


@dataclass(frozen=True)
class Payload:
    """A point mass carried by the end effector.

    Attributes:
        mass: Its mass [kg], >= 0.
        offset: Its position in the end-effector frame [m]; at the frame's origin by default.
        frame: The frame it is fixed to; the robot's end-effector frame when None.
    """

    mass: float = 0.0
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame: str | None = None

    def __post_init__(self) -> None:
        try:
            mass = float(self.mass)
        except (TypeError, ValueError) as exc:
            raise InvalidArgumentError(f"payload: expected a mass [kg], got "
                                       f"{self.mass!r}") from exc
        if not (math.isfinite(mass) and mass >= 0):
            raise InvalidArgumentError(f"payload: expected a mass >= 0 [kg], got {self.mass!r}")
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "offset", tuple(as_vector("payload offset", self.offset, 3)))

    def inertia(self, robot: MobileManipulator) -> tuple[int, pin.Inertia]:
        """Return the joint the payload rides on and its inertia in that joint's frame.

        Raises:
            RobotDescriptionError: If the frame is not in the robot.
        """
        name = self.frame if self.frame is not None else robot.ee_frame
        if not robot.model.existFrame(name):
            raise RobotDescriptionError(f"payload: no frame named {name!r} in "
                                        f"{robot.name or 'the robot'}")
        frame = robot.model.frames[robot.model.getFrameId(name)]
        lever = frame.placement.act(np.array(self.offset))
        return frame.parentJoint, pin.Inertia(self.mass, lever, np.zeros((3, 3)))


@dataclass(frozen=True)
class Mismatch:
    """How the true robot differs from the controller's model (see the module docstring).

    Attributes:
        mass_scale: Factor on every body's mass and inertia, or ``{joint name: factor}``.
        inertia_scale: Factor on every body's rotational inertia.
        payload: An unknown payload at the end effector.
        wheel_radius_error: Relative error of the wheel radius [-].
        half_track_error: Error of the half-track [m].
    """

    mass_scale: float | Mapping[str, float] = 1.0
    inertia_scale: float = 1.0
    payload: Payload = field(default_factory=Payload)
    wheel_radius_error: float = 0.0
    half_track_error: float = 0.0

    def __post_init__(self) -> None:
        scales = (self.mass_scale.values() if isinstance(self.mass_scale, Mapping)
                  else [self.mass_scale])
        for value in scales:
            check_positive("mass_scale", value)
        check_positive("inertia_scale", self.inertia_scale)
        if not isinstance(self.payload, Payload):
            raise InvalidArgumentError(f"payload: expected a wmm.sim.mismatch.Payload, got "
                                       f"{self.payload!r}")
        for name in ("wheel_radius_error", "half_track_error"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise InvalidArgumentError(f"{name}: expected a finite number, got {value!r}")
        if self.wheel_radius_error <= -1.0:
            raise InvalidArgumentError(f"wheel_radius_error: expected > -1 (a positive radius), "
                                       f"got {self.wheel_radius_error!r}")

    @property
    def none(self) -> bool:
        """Whether this mismatch changes nothing."""
        return self == Mismatch()

    def _scale_of(self, joint: str) -> float:
        if isinstance(self.mass_scale, Mapping):
            return float(self.mass_scale.get(joint, 1.0))
        return float(self.mass_scale)

    def paper_parameters(self, params):
        """The paper's parameters scaled by this mismatch (masses, inertias, r, b)."""
        if isinstance(self.mass_scale, Mapping):
            link = {"m0": "root_joint", "m1": "joint1", "m2": "joint2", "m3": "joint3"}
            masses = {k: getattr(params, k) * self._scale_of(j) for k, j in link.items()}
            inertia = {f"j{k[1]}": getattr(params, f"j{k[1]}") * self._scale_of(j)
                       * self.inertia_scale for k, j in link.items()}
        else:
            masses = {f"m{i}": getattr(params, f"m{i}") * self.mass_scale for i in range(4)}
            inertia = {f"j{i}": getattr(params, f"j{i}") * self.mass_scale * self.inertia_scale
                       for i in range(4)}
        return replace(params, **masses, **inertia, r=params.r * (1 + self.wheel_radius_error),
                       b=params.b + self.half_track_error)

    def apply(self, robot: MobileManipulator) -> MobileManipulator:
        """Return the true robot: ``robot`` changed by this mismatch.

        ``robot`` itself when the mismatch changes nothing.

        Raises:
            RobotDescriptionError: A scale for a joint the robot lacks, or a payload frame
                it lacks.
        """
        if self.none:
            return robot
        if isinstance(self.mass_scale, Mapping):
            unknown = [j for j in self.mass_scale if not robot.model.existJointName(j)]
            if unknown:
                raise RobotDescriptionError(f"mass_scale: no joints named {unknown} in "
                                            f"{robot.name or 'the robot'}")
        params = getattr(robot, "paper_parameters", None)
        if params is not None:
            from wmm.model.robots import paper_robot

            true = paper_robot(self.paper_parameters(params), robot.max_condition,
                               robot.links)
            return self._with_payload(true, true.source_model())
        model = robot.source_model()
        for j in range(1, model.njoints):
            inertia = model.inertias[j]
            scale = self._scale_of(model.names[j])
            model.inertias[j] = pin.Inertia(inertia.mass * scale, inertia.lever,
                                            inertia.inertia * scale * self.inertia_scale)
        if self.half_track_error:
            for side, j in zip((1.0, -1.0), robot.wheel_ids, strict=True):
                placement = model.jointPlacements[j]
                placement.translation = placement.translation + np.array(
                    [0.0, side * self.half_track_error, 0.0])
                model.jointPlacements[j] = placement
        true = robot.derive(model=model, wheel_radius=cast("tuple[float, float]", tuple(
            r * (1 + self.wheel_radius_error) for r in robot.wheel_radius)))
        return self._with_payload(true, model)

    def _with_payload(self, robot: MobileManipulator, model: pin.Model) -> MobileManipulator:
        if self.payload.mass == 0.0:
            return robot
        joint, inertia = self.payload.inertia(robot)
        model.inertias[joint] = model.inertias[joint] + inertia
        return robot.derive(model=model)

    def describe(self) -> dict:
        """A JSON-ready description."""
        scale = dict(self.mass_scale) if isinstance(self.mass_scale, Mapping) else \
            self.mass_scale
        return {"mass_scale": scale, "inertia_scale": self.inertia_scale,
                "payload": {"mass": self.payload.mass, "offset": list(self.payload.offset),
                            "frame": self.payload.frame},
                "wheel_radius_error": self.wheel_radius_error,
                "half_track_error": self.half_track_error}
