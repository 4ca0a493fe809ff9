r"""Where a wheeled platform touches the ground, and how a ground wrench splits over it.

The contacts are found from the robot's geometry: each drive wheel touches the floor under
its centre, and a caster is a sphere fixed to the platform whose bottom lies on the floor
(:func:`find_casters`, the search the MuJoCo plant builds its casters from). Positions are
in the platform frame, at P (the axle midpoint, on the ground): ``x`` forward, ``y`` left,
all contacts at ``z = 0``. Order: right wheel, left wheel, casters in the order found.

:class:`GroundContacts` holds the constant linear map from the total ground wrench at P,
``W = [Fx, Fy, Fz, Mx, My, Mz]`` (platform axes, ground on robot), to the contact forces
``[f_long_R, f_long_L, f_lat_R, f_lat_L, N_R, N_L, N_casters...]``:

- **In-plane** (the wheels; casters roll and swivel, so they carry no tangential force):
  ``J_b^T f = [Fx, Fy, Mz]`` with ``J_b`` the base columns of the wheels' contact-point
  Jacobians (:func:`wmm.model.drive.contact_jacobians`). For a differential drive,
  ``f_long_L = (Fx - Mz/b)/2``, ``f_long_R = (Fx + Mz/b)/2``, ``f_lat_L + f_lat_R = Fy``.
  The split of the lateral sum between the wheels is a squeeze along the axle, invisible to
  rigid-body mechanics; the rule here is the **equal split** ``f_lat_R = f_lat_L = Fy/2``
  (what MuJoCo does while both wheels stick).
- **Normal**: ``G N = [Fz, Mx, My]`` with ``G = [1 ... 1; y_1 ... y_n; -x_1 ... -x_n]``.
  With three contacts (the paper's robot) ``N = G^{-1} [Fz, Mx, My]``: statically
  determinate. With more (TIAGo: two wheels and four casters) the loads are those of a
  rigid platform on vertical springs ``kappa_k`` (a compliant floor, or suspensions):
  ``N = K G^T (G K G^T)^{-1} [Fz, Mx, My]``, the loads that minimise
  ``sum N_k^2 / kappa_k``. The default stiffness is uniform (``kappa_k`` equal: the least
  norm loads).

How far the normals can be trusted: with three contacts, to the inertial parameters of the
model. With more, only ``(Fz, Mx, My)``, i.e. the centre of pressure
``(-My/Fz, Mx/Fz)``, is determined by the dynamics; each contact's share depends on the
stiffnesses and on the floor's flatness: a contact ``e`` higher than its neighbours takes
about ``kappa e`` more (MuJoCo's floor: 2e8 N/m, so 1 um is 200 N before redistribution).
Against the MuJoCo plant, whose soft contacts are such springs with stiffnesses
proportional to the inverse effective mass of each geom's body (an artefact of its solver,
not a property of the robot), uniform stiffness is off by up to 48 N on TIAGo; the plant's
stiffnesses (:attr:`wmm.sim.plants.mujoco.MuJoCoPlant.contacts`) match it to 1e-3 N at rest.
A real robot needs identified stiffnesses (``ground_contacts(robot, stiffness=...)``).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from wmm.exceptions import InvalidArgumentError, RobotDescriptionError
from wmm.model import drive as drive_mod

if TYPE_CHECKING:
    from wmm.model.robot import MobileManipulator

#: A sphere on the platform whose bottom is this close to the floor is a caster [m].
GROUND_TOLERANCE = 1e-3
#: Rows of the contact-force vector: longitudinal (right, left), lateral (right, left),
#: then the normals (right, left, casters...).
LONGITUDINAL, LATERAL, NORMAL = slice(0, 2), slice(2, 4), slice(4, None)

_DEFAULT: weakref.WeakKeyDictionary[MobileManipulator, GroundContacts] = (
    weakref.WeakKeyDictionary())


def _geometry(robot: MobileManipulator) -> tuple[pin.GeometryModel | None, str]:
    """The geometry the casters are searched in: collision, else visual, and its name."""
    if robot.collision_model is not None:
        return robot.collision_model, "collision"
    return robot.visual_model, "visual"


def find_casters(robot: MobileManipulator) -> list[tuple[float, float, float]]:
    """Return the spheres on the platform whose bottom touches the floor: the casters.

    Read from the collision geometry (or the visual one when there is none): a sphere whose
    parent joint is the platform's and whose centre is its radius above the floor, within
    :data:`GROUND_TOLERANCE`.

    Returns:
        ``(x, y, radius)`` of each caster in the platform frame [m], in geometry order.
    """
    geometry, _ = _geometry(robot)
    casters: list[tuple[float, float, float]] = []
    if geometry is None:
        return casters
    for item in geometry.geometryObjects:
        shape = item.geometry
        if item.parentJoint != 1 or type(shape).__name__ != "Sphere":
            continue
        centre = item.placement.translation
        if abs(centre[2] - shape.radius) < GROUND_TOLERANCE:
            casters.append((float(centre[0]), float(centre[1]), float(shape.radius)))
    return casters


def _caster_names(robot: MobileManipulator) -> list[str]:
    """The geometry names of the casters :func:`find_casters` finds, in its order."""
    geometry, _ = _geometry(robot)
    if geometry is None:
        return []
    return [item.name for item in geometry.geometryObjects
            if item.parentJoint == 1 and type(item.geometry).__name__ == "Sphere"
            and abs(item.placement.translation[2] - item.geometry.radius) < GROUND_TOLERANCE]


def _searched_links(robot: MobileManipulator) -> str:
    """The links on the platform whose geometry the caster search read, for messages."""
    geometry, kind = _geometry(robot)
    if geometry is None:
        return "the robot has no collision or visual geometry to search"
    links = sorted({robot.model.frames[item.parentFrame].name
                    for item in geometry.geometryObjects if item.parentJoint == 1})
    return (f"searched the {kind} geometry of the links fixed to the platform: "
            f"{', '.join(links) if links else '(none)'}")


@dataclass(frozen=True, eq=False)
class GroundContacts:
    """The ground contacts of a platform and the map from the ground wrench to their forces.

    Build it with :func:`ground_contacts`. Compared by identity (a state caches the contact
    forces of each contact set it was asked about).

    Attributes:
        names: A label per contact: ``right wheel``, ``left wheel``, then the casters'
            geometry names.
        points: ``(x, y)`` of each contact in the platform frame ``(n, 2)`` [m].
        stiffness: Vertical stiffness of each contact ``(n,)`` [N/m]; only the ratios
            matter (they choose the loads when more than three contacts share them).
        wrench_to_forces: ``(4 + n, 6)``: forces ``[f_long_R, f_long_L, f_lat_R, f_lat_L,
            N_R, N_L, N_casters...]`` [N] ``= wrench_to_forces @ [Fx, Fy, Fz, Mx, My, Mz]``
            (ground on robot at P, platform axes [N, N m]).
    """

    names: tuple[str, ...]
    points: np.ndarray
    stiffness: np.ndarray
    wrench_to_forces: np.ndarray

    @property
    def size(self) -> int:
        """Number of contacts (two wheels and the casters)."""
        return len(self.names)

    @property
    def support(self) -> np.ndarray:
        """``G`` ``(3, n)``: ``[Fz, Mx, My] = G @ normals`` (contacts at ``z = 0``)."""
        return np.vstack((np.ones(self.size), self.points[:, 1], -self.points[:, 0]))

    def with_stiffness(self, stiffness: object) -> GroundContacts:
        """Return these contacts with other vertical stiffnesses ``(n,)`` [N/m]."""
        return _build(self.names, self.points, self._in_plane(), stiffness)

    def _in_plane(self) -> np.ndarray:
        return self.wrench_to_forces[:4][:, [0, 1, 5]]


def _check_stiffness(stiffness: object, size: int) -> np.ndarray:
    try:
        array = np.array(stiffness, dtype=float)
    except (TypeError, ValueError):
        array = np.empty(0)
    if array.shape != (size,) or not np.all(np.isfinite(array)) or np.any(array <= 0):
        raise InvalidArgumentError(f"stiffness: expected {size} positive finite stiffnesses "
                                   f"[N/m] (right wheel, left wheel, casters), got "
                                   f"{stiffness!r}")
    return array


def _check_casters(casters: object) -> list[tuple[float, float, float]]:
    message = (f"casters: expected a sequence of (x, y, radius) in the platform frame [m] "
               f"with radius > 0, got {casters!r}")
    if isinstance(casters, (str, bytes)) or not isinstance(casters, Sequence):
        raise InvalidArgumentError(message)
    out = []
    for caster in casters:
        try:
            x, y, radius = (float(value) for value in caster)
        except (TypeError, ValueError):
            raise InvalidArgumentError(message) from None
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(radius)
                and radius > 0):
            raise InvalidArgumentError(message)
        out.append((x, y, radius))
    return out


def _build(names: tuple[str, ...], points: np.ndarray, in_plane: np.ndarray,
           stiffness: object) -> GroundContacts:
    """The contacts with their normal-load map, from the in-plane one and the stiffnesses."""
    size = len(names)
    kappa = _check_stiffness(stiffness, size)
    support = np.vstack((np.ones(size), points[:, 1], -points[:, 0]))
    weighted = kappa[:, None] * support.T
    load = weighted @ np.linalg.inv(support @ weighted)
    forces = np.zeros((4 + size, 6))
    forces[:4][:, [0, 1, 5]] = in_plane
    forces[4:][:, [2, 3, 4]] = load
    points = points.copy()
    for array in (points, kappa, forces):
        array.flags.writeable = False
    return GroundContacts(names, points, kappa, forces)


def _wheel_points(robot: MobileManipulator) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) of the wheels' contacts (right, left) and the in-plane map ``(4, 3)``."""
    model = robot.model
    data = model.createData()
    q0 = pin.neutral(model)
    left, right = (drive_mod.Wheel(j, r) for j, r in zip(robot.wheel_ids, robot.wheel_radius,
                                                          strict=True))
    pin.forwardKinematics(model, data, q0)
    base = data.oMi[1].inverse()
    points = np.array([(base * data.oMi[w.joint_id]).translation[:2] for w in (right, left)])
    stacked = drive_mod.contact_jacobians(model, data, q0, (left, right))
    # rows [long_L, lat_L, long_R, lat_R] -> [long_R, long_L, lat_R, lat_L]
    base_rows = stacked[[2, 0, 3, 1]][:, list(drive_mod.BASE_V)]
    equations = np.vstack((base_rows.T, [0.0, 0.0, 1.0, -1.0]))  # and f_lat_R = f_lat_L
    if np.linalg.matrix_rank(equations) < 4:
        raise RobotDescriptionError(
            "ground contacts: the wheels' contact forces do not follow from the platform's "
            "in-plane wrench (the wheels' contact Jacobians have rank "
            f"{np.linalg.matrix_rank(base_rows)} on the platform)")
    return points, np.linalg.inv(equations)[:, :3]


def ground_contacts(robot: MobileManipulator, casters: object = None,
                    stiffness: object = None) -> GroundContacts:
    """Return the robot's ground contacts: its drive wheels, then its casters.

    Args:
        robot: The robot.
        casters: ``(x, y, radius)`` of each caster in the platform frame [m]; None finds
            them in the geometry (:func:`find_casters`).
        stiffness: Vertical stiffness of each contact (right wheel, left wheel, casters)
            [N/m]; None gives every contact the same (the least-norm loads).

    Returns:
        The contacts; the default call is computed once per robot.

    Raises:
        RobotDescriptionError: If the contacts cannot carry a platform (no caster found, or
            all contacts on one line), naming the links searched and what a caster is.
        InvalidArgumentError: A malformed ``casters`` or ``stiffness``.
    """
    default = casters is None and stiffness is None
    if default:
        cached = _DEFAULT.get(robot)
        if cached is not None:
            return cached
    found = casters is None
    spheres = find_casters(robot) if found else _check_casters(casters)
    caster_names = _caster_names(robot) if found else [f"caster {k}" for k in
                                                       range(len(spheres))]
    wheels, in_plane = _wheel_points(robot)
    points = np.vstack((wheels, np.array([(x, y) for x, y, _ in spheres]).reshape(-1, 2)))
    support = np.vstack((np.ones(len(points)), points[:, 1], -points[:, 0]))
    if np.linalg.matrix_rank(support, tol=1e-9) < 3:
        where = (_searched_links(robot) if found else "the casters given")
        raise RobotDescriptionError(
            f"ground contacts: robot {robot.name!r} stands on its drive wheels and "
            f"{len(spheres)} caster(s) {[(round(x, 4), round(y, 4)) for x, y, _ in spheres]}, "
            f"all on one line: nothing carries the moment about it. The casters are found "
            f"as spheres on a link fixed to the platform whose centre is their radius above "
            f"the floor (within {GROUND_TOLERANCE * 1e3:g} mm); {where}. Add such a "
            "<collision><geometry><sphere radius=\"r\"/></geometry></collision> off the "
            "axle, or pass casters=((x, y, radius), ...)")
    names = ("right wheel", "left wheel", *caster_names)
    contacts = _build(names, points, in_plane,
                      np.ones(len(names)) if stiffness is None else stiffness)
    if default:
        _DEFAULT[robot] = contacts
    return contacts
