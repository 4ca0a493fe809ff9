"""A differential-drive mobile manipulator on Pinocchio: the model, its drive, its sizes.

:class:`MobileManipulator` puts together what :mod:`wmm.model.build` builds (the checked
``pin.Model`` with the frame C), what :mod:`wmm.model.drive` derives (the constant null space
S of the rolling constraints) and the conversions of :mod:`wmm.model.coordinates`. It imports
nothing above the model: states are :class:`wmm.dynamics.State`, the terms come from
:mod:`wmm.dynamics.terms`, the task rows from :mod:`wmm.tasks`, and the paper's own
coordinates and task from :mod:`wmm.paper`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np
import pinocchio as pin

from wmm._validation import as_vector, check_positive
from wmm.exceptions import InvalidArgumentError, RobotDescriptionError
from wmm.model import build as model_mod
from wmm.model import drive as drive_mod
from wmm.model.coordinates import Coordinates

if TYPE_CHECKING:
    from wmm.model.params import PaperParameters

#: Name of the frame added at C, a distance d ahead of the axle midpoint P.
C_FRAME = "C"


def _check_wheels(wheels: object) -> None:
    """Require ``(left, right)`` joint names."""
    if (isinstance(wheels, (str, bytes)) or not isinstance(wheels, Sequence)
            or len(wheels) != 2 or not all(isinstance(w, str) for w in wheels)):
        raise RobotDescriptionError(
            f"wheels: expected (left, right) joint names, got {wheels!r}")


class MobileManipulator:
    """A wheeled mobile manipulator: a planar root at P, two drive wheels and an arm.

    Coordinates: Pinocchio's ``q`` (planar root ``[x_P, y_P, cos phi, sin phi]`` with a
    platform-frame velocity, then the joints in model order), the paper's
    ``qp = [x_C, y_C, phi, arm joints]`` and the independent velocities
    ``nu = [omega_R, omega_L, arm joint rates]`` [rad/s, m/s]; see :mod:`wmm.model.coordinates`.

    Attributes:
        name: A name for messages and results.
        model: The Pinocchio model (with the frame ``C`` added).
        visual_model: Visual geometry, or None.
        collision_model: Collision geometry, or None.
        d: Distance from P forward to C [m].
        wheel_radius: Rolling radius of the (left, right) wheels [m].
        half_track: Half the distance between the wheels [m].
        ee_frame: Name of the end-effector frame.
        c_frame: Name of the frame of the platform point C.
        max_condition: Largest condition number of a task matrix accepted when inverting it.
        coordinates: Conversions between q, qp and the chart.
        drive: The rolling constraints and their null space (:class:`wmm.model.drive.Drive`).
        S_matrix: The constant null space ``(nv, nu_size)`` (read-only).
        ST_matrix: Its transpose, contiguous (read-only).
        independent_v: Index in Pinocchio's ``v`` of each entry of ``nu``.
        arm_joint_ids: Joints after the root other than the wheels (the paper's theta_i).
        wheel_ids: ``(left, right)`` wheel joint ids.
    """

    # Only the robots of wmm.model.robots.paper_robot have these (read them with getattr):
    # the parameters and the number of links they were generated from.
    paper_parameters: PaperParameters
    links: int

    def __init__(
        self,
        model: pin.Model,
        *,
        ee_frame: str,
        wheels: tuple[str, str],
        d: float,
        wheel_radius: float | tuple[float, float] | None = None,
        half_track: float | None = None,
        visual_model: pin.GeometryModel | None = None,
        collision_model: pin.GeometryModel | None = None,
        max_condition: float = 1e8,
        name: str = "",
    ) -> None:
        """Build the robot from a Pinocchio model whose first joint is planar.

        Args:
            model: Model whose joint 1 is a ``JointModelPlanar`` at the axle midpoint P.
            ee_frame: End-effector frame name (a frame the arm moves).
            wheels: ``(left, right)`` drive-wheel joint names.
            d: Distance from P forward to the task point C [m].
            wheel_radius: Wheel radius [m], one value or ``(left, right)``; read from the
                wheels' collision cylinders or spheres when None.
            half_track: Half-track b [m]; checked against the wheel placements when given.
            visual_model: Visual geometry of ``model``.
            collision_model: Collision geometry of ``model``.
            max_condition: Largest condition number of J accepted when inverting it.
            name: A name for messages.

        Raises:
            RobotDescriptionError: Unknown frame or joint names, no planar root, joint types
                the model does not support, impossible masses or inertias, an end effector
                the arm does not move, or wheels that do not form a differential drive.
            InvalidArgumentError: Non-positive wheel radius or half-track, negative d.
        """
        model_mod.check_root(model)
        model_mod.check_inertias(model)
        self.name = name
        try:
            self.d = float(d)
        except (TypeError, ValueError) as exc:
            raise InvalidArgumentError(f"d: expected a distance [m], got {d!r}") from exc
        if not np.isfinite(self.d) or self.d < 0.0:
            raise InvalidArgumentError(f"d: expected a finite distance >= 0 [m], got {d!r}")
        self.max_condition = check_positive("max_condition", max_condition)
        _check_wheels(wheels)
        self.wheel_ids = cast("tuple[int, int]", tuple(  # two: _check_wheels
            model_mod.joint_id(model, w, "wheels") for w in wheels))
        for wheel_name, index in zip(wheels, self.wheel_ids, strict=True):
            if model.joints[index].nv != 1:
                raise RobotDescriptionError(f"wheels: joint {wheel_name!r} is not a revolute "
                                            "wheel joint (nv = 1)")
        self.wheel_radius: tuple[float, float]
        if wheel_radius is None:
            self.wheel_radius = cast("tuple[float, float]", tuple(
                model_mod.wheel_radius_from_geometry(collision_model, index, wheel_name)
                for wheel_name, index in zip(wheels, self.wheel_ids, strict=True)))
        else:
            try:
                radii = np.broadcast_to(np.asarray(wheel_radius, dtype=float), (2,))
            except (TypeError, ValueError):
                raise InvalidArgumentError(f"wheel_radius: expected a radius [m] or (left, "
                                           f"right) radii, got {wheel_radius!r}") from None
            self.wheel_radius = cast("tuple[float, float]", tuple(
                check_positive("wheel_radius", r) for r in radii))

        self._source = dict(model=model.copy(), ee_frame=ee_frame, wheels=tuple(wheels),
                            d=self.d, visual_model=visual_model,
                            collision_model=collision_model, max_condition=self.max_condition)
        self.model = model.copy()
        if self.model.existFrame(C_FRAME):
            raise RobotDescriptionError(f"model: already has a frame named {C_FRAME!r}")
        root_frame = self.model.getFrameId(self.model.names[1])
        self.model.addFrame(pin.Frame(C_FRAME, 1, root_frame,
                                      pin.SE3(np.eye(3), np.array([self.d, 0.0, 0.0])),
                                      pin.FrameType.OP_FRAME))
        self.c_frame = C_FRAME
        data = self.model.createData()  # for the checks below; states bring their own
        self.visual_model = visual_model
        self.collision_model = collision_model

        self.arm_joint_ids = [j for j in range(2, self.model.njoints) if j not in self.wheel_ids]
        model_mod.check_joints(self.model, self.arm_joint_ids)
        model_mod.wheel_axes(self.model, data, self.wheel_ids)
        model_mod.check_wheel_heights(self.model, data, self.wheel_ids, self.wheel_radius)
        self.ee_frame = ee_frame
        ee = model_mod.frame_id(self.model, ee_frame, "ee_frame")
        if not model_mod.moved_by(self.model, ee, self.arm_joint_ids):
            raise RobotDescriptionError(
                f"ee_frame: frame {ee_frame!r} is not moved by any arm joint (it hangs on "
                f"{self.model.names[self.model.frames[ee].parentJoint]!r}); choose a frame of "
                "the arm")
        self._frame_ids = (ee, self.model.getFrameId(C_FRAME))

        self._wheels = cast("tuple[drive_mod.Wheel, drive_mod.Wheel]", tuple(
            drive_mod.Wheel(j, r) for j, r in zip(self.wheel_ids, self.wheel_radius, strict=True)))
        q0 = pin.neutral(self.model)
        self.half_track = self._check_half_track(half_track, q0, data)
        self.drive = drive_mod.derive_drive(self.model, data, q0, self._wheels)
        self.S_matrix = np.ascontiguousarray(self.drive.S)
        self.ST_matrix = np.ascontiguousarray(self.drive.S.T)
        self.S_matrix.flags.writeable = self.ST_matrix.flags.writeable = False
        self.independent_v = self.drive.independent_v
        self.zero_v = np.zeros(self.model.nv)
        self.zero_v.flags.writeable = False
        self.coordinates = Coordinates(self.model, self.d, self.wheel_ids, self.arm_joint_ids)

    def _check_half_track(self, half_track: float | None, q0: np.ndarray,
                          data: pin.Data) -> float:
        pin.forwardKinematics(self.model, data, q0)
        base_inverse = data.oMi[1].inverse()
        y = [(base_inverse * data.oMi[w.joint_id]).translation[1] for w in self._wheels]
        measured = 0.5 * (y[0] - y[1])
        if measured <= 0.0:
            raise RobotDescriptionError(
                f"wheels: the left wheel must be at +y of the platform and the right at -y, got "
                f"y = {y[0]:.4g} and {y[1]:.4g} [m]")
        if half_track is not None:
            given = check_positive("half_track", half_track)
            if abs(given - measured) > 1e-9:
                raise RobotDescriptionError(
                    f"half_track: given {given:.6g} m, but the wheels in the model are "
                    f"{measured:.6g} m from the platform's centre line")
        return measured

    @classmethod
    def from_urdf(
        cls,
        urdf_path: str | Path,
        ee_frame: str,
        wheels: tuple[str, str],
        locked_joints: Mapping[str, float] | None = None,
        d: float = 0.0,
        wheel_radius: float | tuple[float, float] | None = None,
        half_track: float | None = None,
        package_dirs: Sequence[str | Path] | None = None,
        max_condition: float = 1e8,
    ) -> MobileManipulator:
        """Load a mobile manipulator from a URDF whose root link is the platform at P.

        Args:
            urdf_path: Path of the URDF file.
            ee_frame: End-effector frame name.
            wheels: ``(left, right)`` drive-wheel joint names.
            locked_joints: Joints to lock, with their positions [rad or m].
            d: Distance from P forward to the task point C [m].
            wheel_radius: Wheel radius [m]; read from the collision geometry when None.
            half_track: Half-track [m]; checked against the URDF when given.
            package_dirs: Directories for ``package://`` mesh paths (the URDF's ancestor
                directories are searched after them).
            max_condition: Largest condition number of J accepted when inverting it.

        Returns:
            The robot.

        Raises:
            RobotDescriptionError: If the file is missing or does not describe a usable
                differential-drive mobile manipulator, or ``wheels`` is not two joint names.
            InvalidArgumentError: An argument of the wrong type (``package_dirs`` a string,
                ``locked_joints`` not a mapping...), naming it.
        """
        _check_wheels(wheels)
        model, collision, visual, name = model_mod.load_urdf(urdf_path, locked_joints,
                                                              package_dirs)
        return cls(model, ee_frame=ee_frame, wheels=wheels, d=d, wheel_radius=wheel_radius,
                   half_track=half_track, visual_model=visual, collision_model=collision,
                   max_condition=max_condition, name=name)

    def source_model(self) -> pin.Model:
        """Return a copy of the model this robot was built from (before the frame C)."""
        return self._source["model"].copy()

    def derive(self, *, model: pin.Model | None = None,
               wheel_radius: float | tuple[float, float] | None = None,
               name: str | None = None) -> MobileManipulator:
        """Return a robot like this one with another source model or wheel radius.

        Args:
            model: A changed copy of :meth:`source_model` (inertias, joint placements).
            wheel_radius: Another wheel radius [m]; this robot's when None.
            name: Its name; this robot's when None.
        """
        source = self._source
        return MobileManipulator(
            model if model is not None else source["model"], ee_frame=source["ee_frame"],
            wheels=source["wheels"], d=source["d"],
            wheel_radius=wheel_radius if wheel_radius is not None else self.wheel_radius,
            visual_model=source["visual_model"], collision_model=source["collision_model"],
            max_condition=source["max_condition"], name=self.name if name is None else name)

    # ------------------------------------------------------------------ sizes and names
    @property
    def nq(self) -> int:
        """Size of Pinocchio's configuration vector."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Size of Pinocchio's velocity vector."""
        return self.model.nv

    @property
    def nu_size(self) -> int:
        """Number of independent velocities ``nu`` (2 wheels + arm joints)."""
        return self.S_matrix.shape[1]

    @property
    def paper_size(self) -> int:
        """Size of the paper's coordinates ``qp`` (3 + arm joints)."""
        return self.coordinates.paper_size

    @property
    def joint_names(self) -> list[str]:
        """Names of the arm joints, in the order of ``qp[3:]`` and ``nu[2:]``."""
        return [self.model.names[j] for j in self.arm_joint_ids]

    @property
    def effort_units(self) -> list[str]:
        """The unit of each entry of ``tau``: ``N`` for a prismatic joint, else ``N m``."""
        model = self.model
        by_v = {model.joints[j].idx_v: model.joints[j].shortname() for j in range(1, model.njoints)}
        return ["N" if "JointModelP" in by_v.get(v, "") else "N m" for v in self.independent_v]

    @property
    def frame_ids(self) -> tuple[int, int]:
        """Frame indices of the end effector E and of the point C."""
        return self._frame_ids

    # ------------------------------------------------------------------ states
    def check_q(self, q: object) -> np.ndarray:
        """Validate a configuration and return it as a float array (see Coordinates)."""
        return self.coordinates.check_q(q)

    def check_state(self, q: object, nu: object) -> tuple[np.ndarray, np.ndarray]:
        """Validate ``(q, nu)`` and return them as float arrays.

        Raises:
            InvalidArgumentError: On a wrong shape, a non-finite value, or a cos/sin pair
                that is not unit length.
        """
        return self.coordinates.check_q(q), as_vector("nu", nu, self.nu_size)

    def q_neutral(self) -> np.ndarray:
        """Return Pinocchio's neutral configuration (a valid ``q``)."""
        return pin.neutral(self.model)

    # ------------------------------------------------------------------ the drive: S, A
    def S(self, q: np.ndarray | None = None) -> np.ndarray:
        """Return the null space ``S`` ``(nv, nu_size)`` of the rolling constraints: ``v = S nu``.

        In Pinocchio's coordinates (platform-frame base velocity) S is constant; ``q`` is
        checked when given.
        """
        if q is not None:
            self.check_q(q)
        return self.S_matrix

    def A(self, q: np.ndarray) -> np.ndarray:
        """Return the independent rolling constraints ``A(q)`` ``(3, nv)``: ``A v = 0``.

        Evaluated from the wheels' contact-point Jacobians at ``q``, in the platform frame.
        """
        stacked = drive_mod.contact_jacobians(self.model, self.model.createData(),
                                              self.check_q(q), self._wheels)
        return stacked[self.drive.rows]

    # ------------------------------------------------------------------ coordinates
    def wheel_angles(self, q: np.ndarray) -> np.ndarray:
        """Return the ``(left, right)`` wheel angles [rad] of ``q``."""
        q = self.check_q(q)
        return np.array([self.coordinates.joint_position(q, j) for j in self.wheel_ids])

    def __repr__(self) -> str:
        return (f"MobileManipulator({self.name!r}, nq={self.nq}, nv={self.nv}, "
                f"nu={self.nu_size}, ee_frame={self.ee_frame!r}, d={self.d})")

