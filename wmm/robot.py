"""A differential-drive mobile manipulator on Pinocchio: model, frames and coordinates."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from wmm import drive as drive_mod
from wmm import dynamics
from wmm._validation import as_vector, check_positive
from wmm.exceptions import InvalidArgumentError, RobotDescriptionError
from wmm.params import PaperParameters

#: Name of the frame added at C, a distance d ahead of the axle midpoint P.
C_FRAME = "C"
#: Task dimension: end-effector position (3) and the platform point C in the plane (2).
TASK_DIM = 5
_UNIT_TOLERANCE = 1e-9


def _frame_id(model: pin.Model, name: str, argument: str) -> int:
    if not model.existFrame(name):
        known = [f.name for f in model.frames][:40]
        raise RobotDescriptionError(f"{argument}: no frame named {name!r} in the model; "
                                    f"frames include {known}")
    return model.getFrameId(name)


def _joint_id(model: pin.Model, name: str, argument: str) -> int:
    if not model.existJointName(name):
        raise RobotDescriptionError(f"{argument}: no joint named {name!r} in the model; "
                                    f"joints are {list(model.names)[1:]}")
    return model.getJointId(name)


class MobileManipulator:
    """A wheeled mobile manipulator: a planar root at P, two drive wheels and an arm.

    Coordinates. Pinocchio's configuration ``q`` starts with the planar root joint
    ``[x_P, y_P, cos(phi), sin(phi)]`` whose velocity ``[v_x, v_y, omega]`` is expressed in the
    platform frame; the wheel joints and the arm joints follow in URDF order. The paper's
    coordinates are ``qp = [x_C, y_C, phi, joint positions]`` (the wheel angles left out), and
    the independent velocities are ``nu = [omega_R, omega_L, joint rates]`` [rad/s, m/s].

    Attributes:
        model: The Pinocchio model the terms come from (with the frame ``C`` added).
        data: Its data, used by every method (not thread-safe).
        visual_model: Visual geometry, or None.
        collision_model: Collision geometry, or None.
        d: Distance from P forward to C [m].
        wheel_radius: Rolling radius of the (left, right) wheels [m].
        half_track: Half the distance between the wheels [m].
        ee_frame: Name of the end-effector frame.
        max_condition: Largest condition number of J accepted when inverting it.
    """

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
            ee_frame: End-effector frame name.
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
                the model does not support, or wheels that do not form a differential drive.
            InvalidArgumentError: Non-positive wheel radius or half-track, negative d.
        """
        if model.njoints < 2 or model.joints[1].shortname() != "JointModelPlanar":
            raise RobotDescriptionError("model: joint 1 must be a JointModelPlanar at the axle "
                                        "midpoint P (load the URDF with pin.JointModelPlanar())")
        self.name = name
        self.d = float(d)
        if not np.isfinite(self.d) or self.d < 0.0:
            raise InvalidArgumentError(f"d: expected a finite distance >= 0 [m], got {d!r}")
        self.max_condition = check_positive("max_condition", max_condition)
        if len(wheels) != 2:
            raise RobotDescriptionError(
                f"wheels: expected (left, right) joint names, got {wheels!r}")
        wheel_ids = tuple(_joint_id(model, w, "wheels") for w in wheels)
        for wheel_name, joint_id in zip(wheels, wheel_ids, strict=True):
            if model.joints[joint_id].nv != 1:
                raise RobotDescriptionError(f"wheels: joint {wheel_name!r} is not a revolute "
                                            "wheel joint (nv = 1)")
        self.wheel_radius = self._wheel_radii(wheel_radius, wheel_ids, collision_model)

        self.model = model.copy()
        if self.model.existFrame(C_FRAME):
            raise RobotDescriptionError(f"model: already has a frame named {C_FRAME!r}")
        root_frame = self.model.getFrameId(self.model.names[1])
        self.model.addFrame(pin.Frame(C_FRAME, 1, root_frame,
                                      pin.SE3(np.eye(3), np.array([self.d, 0.0, 0.0])),
                                      pin.FrameType.OP_FRAME))
        self.data = self.model.createData()
        self.visual_model = visual_model
        self.collision_model = collision_model
        self.ee_frame = ee_frame
        self._frame_ids = (_frame_id(self.model, ee_frame, "ee_frame"),
                           self.model.getFrameId(C_FRAME))

        self._wheels = tuple(drive_mod.Wheel(j, r)
                             for j, r in zip(wheel_ids, self.wheel_radius, strict=True))
        q0 = pin.neutral(self.model)
        self.half_track = self._check_half_track(half_track, q0)
        self._drive = drive_mod.derive_drive(self.model, self.data, q0, self._wheels)
        self._S = self._drive.S
        self._S.flags.writeable = False
        #: Fast evaluation of the terms for hot loops (inputs not validated).
        self.workspace = dynamics.Workspace(self.model, self.data, self._S, self._frame_ids)

        # Joints other than the root and the wheels: the paper's theta_i.
        self._arm_joints = [j for j in range(2, self.model.njoints) if j not in wheel_ids]
        for j in self._arm_joints:
            joint = self.model.joints[j]
            if joint.nv != 1 or joint.nq not in (1, 2):
                raise RobotDescriptionError(
                    f"model: joint {self.model.names[j]!r} ({joint.shortname()}) is not "
                    "supported; use revolute, continuous or prismatic joints")
        self._arm_idx_v = np.array([self.model.joints[j].idx_v for j in self._arm_joints], int)
        # Joints whose configuration holds a cos/sin pair: planar (nq 4, nv 3), continuous.
        self._unit_joints = [j.id for j in self.model.joints[1:] if j.nq - j.nv == 1]
        self._unit_pairs = np.array([self.model.joints[j].idx_q + self.model.joints[j].nq - 2
                                     for j in self._unit_joints], dtype=int)
        self._pair_sums = np.zeros((len(self._unit_pairs), self.model.nq))  # cos^2 + sin^2
        for row, start in enumerate(self._unit_pairs):
            self._pair_sums[row, start:start + 2] = 1.0

    # ------------------------------------------------------------------ construction
    @staticmethod
    def _wheel_radii(wheel_radius: float | tuple[float, float] | None,
                     wheel_ids: tuple[int, ...],
                     collision_model: pin.GeometryModel | None) -> tuple[float, float]:
        if wheel_radius is None:
            return tuple(_radius_from_geometry(collision_model, j) for j in wheel_ids)
        radii = np.broadcast_to(np.asarray(wheel_radius, dtype=float), (2,))
        return tuple(check_positive("wheel_radius", r) for r in radii)

    def _check_half_track(self, half_track: float | None, q0: np.ndarray) -> float:
        pin.forwardKinematics(self.model, self.data, q0)
        base_inverse = self.data.oMi[1].inverse()
        y = [(base_inverse * self.data.oMi[w.joint_id]).translation[1] for w in self._wheels]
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
            locked_joints: Joints to lock, with their positions [rad or m], removed with
                ``pin.buildReducedModel``.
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
                differential-drive mobile manipulator.
        """
        path = Path(urdf_path)
        if not path.is_file():
            raise RobotDescriptionError(f"urdf_path: no such file {str(path)!r}")
        # package:// paths resolve against the given directories, then the URDF's ancestors
        # (which finds example-robot-data's meshes beside its URDFs).
        dirs = [str(p) for p in (*(package_dirs or []), *path.resolve().parents)]
        try:
            model, collision, visual = pin.buildModelsFromUrdf(
                str(path), package_dirs=dirs, root_joint=pin.JointModelPlanar(),
                root_joint_name="root_joint")
        except ValueError as exc:  # e.g. a mesh that package_dirs does not lead to
            raise RobotDescriptionError(f"urdf_path: {path.name} could not be loaded: {exc} "
                                        f"(package_dirs: {dirs})") from exc
        if locked_joints:
            q_ref = pin.neutral(model)
            ids = []
            for name, value in locked_joints.items():
                joint_id = _joint_id(model, name, "locked_joints")
                joint = model.joints[joint_id]
                if joint.nq == 1:
                    q_ref[joint.idx_q] = float(value)
                else:
                    q_ref[joint.idx_q:joint.idx_q + 2] = np.cos(value), np.sin(value)
                ids.append(joint_id)
            model, (collision, visual) = pin.buildReducedModel(model, [collision, visual],
                                                               ids, q_ref)
        return cls(model, ee_frame=ee_frame, wheels=wheels, d=d, wheel_radius=wheel_radius,
                   half_track=half_track, visual_model=visual, collision_model=collision,
                   max_condition=max_condition, name=path.stem)

    # ------------------------------------------------------------------ sizes, S, A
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
        return self._S.shape[1]

    @property
    def task_dim(self) -> int:
        """Number of task coordinates (5)."""
        return TASK_DIM

    @property
    def paper_size(self) -> int:
        """Size of the paper's coordinates ``qp`` (3 + arm joints)."""
        return 3 + len(self._arm_joints)

    @property
    def joint_names(self) -> list[str]:
        """Names of the joints after ``phi`` in the paper's coordinates (the arm, in order)."""
        return [self.model.names[j] for j in self._arm_joints]

    def check_q(self, q: object) -> np.ndarray:
        """Validate a configuration and return it as a float array.

        Raises:
            InvalidArgumentError: On a wrong shape, a non-finite value, or a cos/sin pair
                that is not unit length.
        """
        return self._check_q(q)

    @property
    def drive_independent_v(self) -> np.ndarray:
        """Index in Pinocchio's ``v`` of each entry of ``nu``."""
        return self._drive.independent_v

    @property
    def frame_ids(self) -> tuple[int, int]:
        """Frame indices of the end effector E and of the point C."""
        return self._frame_ids

    def S(self, q: np.ndarray | None = None) -> np.ndarray:
        """Return the null space ``S`` ``(nv, nu_size)`` of the rolling constraints: ``v = S nu``.

        In Pinocchio's coordinates (platform-frame base velocity) S is constant; ``q`` is
        checked when given.
        """
        if q is not None:
            self._check_q(q)
        return self._S

    def A(self, q: np.ndarray) -> np.ndarray:
        """Return the independent rolling constraints ``A(q)`` ``(3, nv)``: ``A v = 0``.

        Evaluated from the wheels' contact-point Jacobians at ``q``, in the platform frame.
        """
        stacked = drive_mod.contact_jacobians(self.model, self.data, self._check_q(q),
                                              self._wheels)
        return stacked[self._drive.rows]

    def velocity_from_paper(self, qp: np.ndarray) -> np.ndarray:
        """Return the matrix ``V(qp)`` with ``v_nowheel = V qpdot``.

        ``v_nowheel`` is Pinocchio's velocity without the wheel rates; with
        ``C = P + d (cos phi, sin phi)``: ``[v_x, v_y] = R(phi)^T (Cdot - d phidot (-sin, cos))``.
        """
        qp = as_vector("qp", qp, self.paper_size)
        c, s = np.cos(qp[2]), np.sin(qp[2])
        V = np.eye(self.paper_size)
        V[:2, :2] = [[c, s], [-s, c]]
        V[1, 2] = -self.d
        return V

    def _nowheel_v(self) -> np.ndarray:
        return np.concatenate((np.arange(3), self._arm_idx_v))

    def S_paper(self, qp: np.ndarray) -> np.ndarray:
        """Return S in the paper's coordinates ``(paper_size, nu_size)``: ``qpdot = S_paper nu``."""
        V = self.velocity_from_paper(qp)
        return np.linalg.solve(V, self._S[self._nowheel_v()])

    def A_paper(self, qp: np.ndarray) -> np.ndarray:
        """Return the paper's constraint ``A(qp)`` ``(1, paper_size)``: ``A qpdot = 0``.

        It is minus the platform's lateral velocity at P written in the paper's coordinates:
        the native no-sideslip row mapped through ``V(qp)``. For the differential drive this
        is ``[sin phi, -cos phi, d, 0, ...]``.
        """
        V = self.velocity_from_paper(qp)
        lateral = self._drive.A[self._drive.lateral_rows][:, self._nowheel_v()]
        return -lateral @ V

    # ------------------------------------------------------------------ coordinates
    def _check_q(self, q: object) -> np.ndarray:
        q = as_vector("q", q, self.nq)
        squared_norms = self._pair_sums.dot(q * q)
        if abs(squared_norms - 1.0).max() > 2 * _UNIT_TOLERANCE:
            bad = int(np.argmax(abs(squared_norms - 1.0)))
            start = int(self._unit_pairs[bad])
            raise InvalidArgumentError(
                f"q: the cos/sin pair q[{start}:{start + 2}] of joint "
                f"{self.model.names[self._unit_joints[bad]]!r} must have unit length, "
                f"got {np.sqrt(squared_norms[bad])!r}")
        return q

    def check_state(self, q: object, nu: object) -> tuple[np.ndarray, np.ndarray]:
        """Validate a state ``(q, nu)`` and return it as float arrays.

        Raises:
            InvalidArgumentError: On a wrong shape, a non-finite value, or a cos/sin pair
                that is not unit length.
        """
        return self._check_q(q), as_vector("nu", nu, self.nu_size)

    def q_from_paper(self, qp: np.ndarray, wheel_angles: tuple[float, float] = (0.0, 0.0)
                     ) -> np.ndarray:
        """Return Pinocchio's configuration for the paper's coordinates.

        Args:
            qp: ``[x_C, y_C, phi, joint positions]`` [m, rad].
            wheel_angles: ``(left, right)`` wheel angles [rad], which the paper leaves out.

        Returns:
            ``q`` ``(nq,)``.
        """
        qp = as_vector("qp", qp, self.paper_size)
        wheel_angles = as_vector("wheel_angles", wheel_angles, 2)
        q = pin.neutral(self.model)
        c, s = np.cos(qp[2]), np.sin(qp[2])
        q[:4] = qp[0] - self.d * c, qp[1] - self.d * s, c, s
        for wheel, angle in zip(self._wheels, wheel_angles, strict=True):
            self._set_joint(q, wheel.joint_id, angle)
        for joint_id, value in zip(self._arm_joints, qp[3:], strict=True):
            self._set_joint(q, joint_id, value)
        return q

    def _set_joint(self, q: np.ndarray, joint_id: int, value: float) -> None:
        joint = self.model.joints[joint_id]
        if joint.nq == 1:
            q[joint.idx_q] = value
        else:
            q[joint.idx_q:joint.idx_q + 2] = np.cos(value), np.sin(value)

    def _get_joint(self, q: np.ndarray, joint_id: int) -> float:
        joint = self.model.joints[joint_id]
        if joint.nq == 1:
            return float(q[joint.idx_q])
        return float(np.arctan2(q[joint.idx_q + 1], q[joint.idx_q]))

    def paper_from_q(self, q: np.ndarray) -> np.ndarray:
        """Return the paper's coordinates ``[x_C, y_C, phi, joint positions]`` of ``q``."""
        return self.paper_from_configurations(self._check_q(q)[None])[0]

    def paper_from_configurations(self, Q: np.ndarray) -> np.ndarray:
        """Return the paper's coordinates of each row of ``Q`` ``(N, nq)``: ``(N, paper_size)``.

        The rows are not validated (see :meth:`paper_from_q` for one checked configuration).
        """
        Q = np.asarray(Q, dtype=float)
        if Q.ndim != 2 or Q.shape[1] != self.nq:
            raise InvalidArgumentError(f"Q: expected shape (N, {self.nq}), got {Q.shape}")
        phi = np.arctan2(Q[:, 3], Q[:, 2])
        out = np.empty((Q.shape[0], self.paper_size))
        out[:, 0] = Q[:, 0] + self.d * np.cos(phi)
        out[:, 1] = Q[:, 1] + self.d * np.sin(phi)
        out[:, 2] = phi
        for i, j in enumerate(self._arm_joints):
            joint = self.model.joints[j]
            column = Q[:, joint.idx_q]
            if joint.nq == 2:
                column = np.arctan2(Q[:, joint.idx_q + 1], column)
            out[:, 3 + i] = column
        return out

    def wheel_angles(self, q: np.ndarray) -> np.ndarray:
        """Return the ``(left, right)`` wheel angles [rad] of ``q``."""
        q = self._check_q(q)
        return np.array([self._get_joint(q, w.joint_id) for w in self._wheels])

    def chart_from_q(self, q: np.ndarray) -> np.ndarray:
        """Return minimal coordinates ``z`` ``(nv,)``: ``[x_P, y_P, phi, joint positions]``.

        Every joint after the root has one degree of freedom, so ``z[idx_v]`` is its angle
        (or position); the wheel angles are included. Used by the ``solve_ivp`` reference.
        """
        q = self._check_q(q)
        z = np.empty(self.nv)
        z[:3] = q[0], q[1], np.arctan2(q[3], q[2])
        for j in range(2, self.model.njoints):
            z[self.model.joints[j].idx_v] = self._get_joint(q, j)
        return z

    def q_from_chart(self, z: np.ndarray) -> np.ndarray:
        """Return Pinocchio's configuration for minimal coordinates ``z`` (see chart_from_q)."""
        q = np.empty(self.nq)
        q[:4] = z[0], z[1], np.cos(z[2]), np.sin(z[2])
        for j in range(2, self.model.njoints):
            self._set_joint(q, j, z[self.model.joints[j].idx_v])
        return q

    def chart_rate(self, z: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Return ``zdot`` for Pinocchio's velocity ``v``: the platform velocity in the world."""
        zdot = v.copy()
        c, s = np.cos(z[2]), np.sin(z[2])
        zdot[0] = c * v[0] - s * v[1]
        zdot[1] = s * v[0] + c * v[1]
        return zdot

    def task_position(self, q: np.ndarray) -> np.ndarray:
        """Return the task vector ``x = [x_E, y_E, z_E, x_C, y_C]`` [m] at ``q``."""
        return self.workspace.task_position(self._check_q(q))

    def q_neutral(self) -> np.ndarray:
        """Return Pinocchio's neutral configuration (a valid ``q``)."""
        return pin.neutral(self.model)

    def velocity(self, nu: np.ndarray) -> np.ndarray:
        """Return Pinocchio's velocity ``v = S nu``."""
        return self._S @ as_vector("nu", nu, self.nu_size)

    # ------------------------------------------------------------------ terms
    def full_dynamics(self, q: np.ndarray, v: np.ndarray) -> dynamics.FullDynamics:
        """Return H, C, G of the full model in Pinocchio's coordinates (see ``wmm.dynamics``)."""
        q = self._check_q(q)
        return dynamics.full_dynamics(self.model, self.data, q, as_vector("v", v, self.nv))

    def task_jacobian_q(self, q: np.ndarray) -> np.ndarray:
        """Return the full-model task Jacobian ``J_q`` ``(5, nv)``: ``xdot = J_q v``."""
        return dynamics.task_jacobian_q(self.model, self.data, self._check_q(q), self._frame_ids)

    def reduced_dynamics(self, q: np.ndarray, nu: np.ndarray) -> dynamics.ReducedDynamics:
        """Return ``Hbar, Cbar, Gbar`` of eq. (8) at ``(q, nu)``."""
        q, nu = self.check_state(q, nu)
        return dynamics.reduced_dynamics(self.model, self.data, self._S, q, nu)

    def task(self, q: np.ndarray, nu: np.ndarray) -> dynamics.Task:
        """Return ``x``, ``J = J_q S`` and ``Jdot nu`` at ``(q, nu)``."""
        return self.workspace.task(*self.check_state(q, nu))

    def task_jacobian_derivative(self, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """Return ``Jdot`` ``(5, nu_size)``, the time derivative of ``J`` along ``nu``."""
        q, nu = self.check_state(q, nu)
        return dynamics.task_jacobian_derivative(self.model, self.data, self._S, q, nu,
                                                 self._frame_ids)

    def operational_space(self, q: np.ndarray, nu: np.ndarray) -> dynamics.OperationalSpace:
        """Return ``H~, C~, G~`` of eq. (9).

        Raises:
            SingularJacobianError: If J is singular or too ill-conditioned.
        """
        reduced = self.reduced_dynamics(q, nu)
        task = self.task(q, nu)
        Jdot = self.task_jacobian_derivative(q, nu)
        return dynamics.operational_space(reduced, task.J, Jdot, self.max_condition)

    def forward_dynamics(self, q: np.ndarray, nu: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Return ``nudot = Hbar^-1 (tau - Cbar nu - Gbar)`` [rad/s^2]."""
        q, nu = self.check_state(q, nu)
        return self.workspace.forward_dynamics(q, nu, as_vector("tau", tau, self.nu_size))

    def control_terms(self, q: np.ndarray, nu: np.ndarray) -> dynamics.ControlTerms:
        """Return ``Hbar``, ``Cbar nu + Gbar``, ``x``, ``J``, ``Jdot nu`` in one pass (copies)."""
        q, nu = self.check_state(q, nu)
        return dynamics.ControlTerms(*(a.copy() for a in self.workspace.control_terms(q, nu)))

    def reduced_gravity(self, q: np.ndarray) -> np.ndarray:
        """Return ``Gbar = S^T G(q)`` [N m]."""
        return self.workspace.gravity(self._check_q(q))


def _radius_from_geometry(collision_model: pin.GeometryModel | None, joint_id: int) -> float:
    """Return the wheel radius from the collision cylinder or sphere on ``joint_id``."""
    if collision_model is not None:
        for geometry in collision_model.geometryObjects:
            if geometry.parentJoint != joint_id:
                continue
            shape = geometry.geometry
            if hasattr(shape, "radius"):
                return check_positive("wheel_radius", float(shape.radius))
    raise RobotDescriptionError(
        "wheel_radius: not given, and the wheel has no collision cylinder or sphere to read "
        "it from; pass wheel_radius=")


def paper_robot(params: PaperParameters | None = None, max_condition: float = 1e8,
                links: int = 3) -> MobileManipulator:
    """Return the paper's robot, loaded from ``urdf/wmm.urdf``.

    Args:
        params: Parameters; when given and different from the paper's, the URDF is generated
            from them instead of read from the checked-in file.
        max_condition: Largest condition number of J accepted when inverting it.
        links: Arm links; other than 3 gives a longer (redundant) chain on the same drive,
            generated by :func:`wmm.urdf_gen.paper_urdf`.

    Returns:
        The robot, with ``d``, ``r`` and ``b`` from the parameters and gravity ``params.gravity``.
    """
    from wmm.urdf_gen import EE_FRAME, WHEEL_JOINTS, paper_urdf

    p = params if params is not None else PaperParameters()
    path = paper_urdf_path()
    if p == PaperParameters() and path is not None and links == 3:
        model = pin.buildModelFromUrdf(str(path), pin.JointModelPlanar(), "root_joint")
        text = path.read_text()
    else:
        text = paper_urdf(p, links)
        model = pin.buildModelFromXML(text, pin.JointModelPlanar(), "root_joint")
    visual = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL)
    model.gravity = pin.Motion(np.array([0.0, 0.0, -p.gravity]), np.zeros(3))
    return MobileManipulator(model, ee_frame=EE_FRAME, wheels=WHEEL_JOINTS, d=p.d,
                             wheel_radius=p.r, half_track=p.b, visual_model=visual,
                             max_condition=max_condition,
                             name="wmm_paper" if links == 3 else f"wmm_chain_{links}")


def paper_urdf_path() -> Path | None:
    """Return the path of ``wmm.urdf``: inside the installed package, or the source tree's."""
    for candidate in (Path(__file__).resolve().parent / "urdf" / "wmm.urdf",
                      Path(__file__).resolve().parent.parent / "urdf" / "wmm.urdf"):
        if candidate.is_file():
            return candidate
    return None


#: TIAGo's actuated joints that stay in the model; every other movable joint is locked.
TIAGO_JOINTS = ("wheel_left_joint", "wheel_right_joint", "torso_lift_joint",
                *(f"arm_{i}_joint" for i in range(1, 8)))
#: A comfortable arm posture of TIAGo (torso 0.15 m), away from every joint limit [m, rad].
TIAGO_POSTURE = {"torso_lift_joint": 0.15, "arm_1_joint": 1.0, "arm_2_joint": 0.3,
                 "arm_3_joint": -1.0, "arm_4_joint": 1.6, "arm_5_joint": 0.0,
                 "arm_6_joint": 0.4, "arm_7_joint": 0.0}


def example_robot_data_share() -> Path:
    """Return the ``share`` directory of the installed ``example-robot-data`` distribution.

    Version 6 ships the robots as data only (no Python module): they are found from the
    distribution's file list, never from a fixed path.

    Raises:
        RobotDescriptionError: If the package is not installed or holds no robots.
    """
    from importlib import metadata

    try:
        distribution = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError as exc:
        raise RobotDescriptionError(
            "example-robot-data: the package is not installed (pip install example-robot-data); "
            "it provides the TIAGo URDF and meshes") from exc
    marker = "example-robot-data/robots/tiago_description/robots/tiago.urdf"
    for file in distribution.files or ():
        if str(file).replace("\\", "/").endswith(marker):
            return Path(distribution.locate_file(file)).parents[4]
    raise RobotDescriptionError(
        f"example-robot-data {distribution.version}: no {marker} among its files")


def tiago(hand: bool = False, d: float = 0.2, max_condition: float = 1e8) -> MobileManipulator:
    """Return PAL Robotics' TIAGo from ``example-robot-data``, as a mobile manipulator.

    The planar root sits at ``base_footprint`` (the axle midpoint on the ground); the drive is
    read from the URDF (wheel radius 0.0985 m from the collision cylinders, half-track from
    the wheel joints); the head (and the hand's fingers) are locked at zero, leaving the two
    wheels, the torso lift and the 7 arm joints: 10 independent velocities.

    The task point C is ``d = 0.2`` m ahead of the axle: inside the footprint (radius about
    0.27 m), far enough ahead that the platform rows of J stay well conditioned
    (``det J`` scales with d) without asking large yaw rates for lateral motions of C.

    Args:
        hand: Load ``tiago.urdf`` (with the hand, fingers locked) instead of
            ``tiago_no_hand.urdf``.
        d: Distance from the axle forward to C [m].
        max_condition: Largest condition number accepted when inverting task matrices.
    """
    share = example_robot_data_share()
    name = "tiago.urdf" if hand else "tiago_no_hand.urdf"
    path = share / "example-robot-data" / "robots" / "tiago_description" / "robots" / name
    movable = [joint.get("name") for joint in ElementTree.parse(path).getroot().iter("joint")
               if joint.get("type") not in ("fixed", None)]
    locked = {name: 0.0 for name in movable if name not in TIAGO_JOINTS}
    robot = MobileManipulator.from_urdf(
        path, ee_frame="arm_tool_link", wheels=("wheel_left_joint", "wheel_right_joint"),
        locked_joints=locked, d=d, package_dirs=[share], max_condition=max_condition)
    robot.name = "tiago" if hand else "tiago_no_hand"
    return robot
