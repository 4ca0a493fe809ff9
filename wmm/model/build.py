"""Building the Pinocchio model of a mobile manipulator: URDF, locked joints, checks.

Everything here runs once, when a robot is loaded, and refuses a description that cannot be
a differential-drive mobile manipulator, naming the joint, link or argument: a missing file,
unknown joints, non-finite locked positions, ``<inertial>`` elements that are not numbers
(urdfdom drops those, leaving the link massless), negative masses, inertias that are not
positive semi-definite or break the triangle inequalities, joint types the model does not
support, wheels whose axes are not one horizontal axle across the direction of travel, and
wheels that do not stand on one floor.

The URDF is read twice: by urdfdom (through Pinocchio) for the model, and here, with a parser
that refuses entity declarations and external entities, for the checks urdfdom does not make.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NoReturn
from xml.etree import ElementTree
from xml.parsers import expat

import numpy as np
import pinocchio as pin

from wmm._validation import check_positive
from wmm.exceptions import InvalidArgumentError, RobotDescriptionError

#: Relative tolerance of the inertia checks (URDF numbers are often rounded).
_INERTIA_TOLERANCE = 1e-9
#: Tolerance on the wheel axes' components [unit vector].
_AXIS_TOLERANCE = 1e-6
#: Tolerance on the height of the wheels' contact points [m].
_HEIGHT_TOLERANCE = 1e-6
#: A decimal number as urdfdom reads one (no nan, no inf, no hex, no digit separators).
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
#: The attributes of an ``<inertial>``: element -> (attribute, required, count, units).
_INERTIAL = (("origin", "xyz", False, 3, "m"), ("origin", "rpy", False, 3, "rad"),
             ("mass", "value", True, 1, "kg"),
             *(("inertia", name, True, 1, "kg m^2")
               for name in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")))


def joint_id(model: pin.Model, name: str, argument: str) -> int:
    """Return the id of joint ``name``, or raise naming ``argument`` and the known joints."""
    if not isinstance(name, str) or not model.existJointName(name):
        raise RobotDescriptionError(f"{argument}: no joint named {name!r} in the model; "
                                    f"joints are {list(model.names)[1:]}")
    return model.getJointId(name)


def frame_id(model: pin.Model, name: str, argument: str) -> int:
    """Return the id of frame ``name``, or raise naming ``argument``."""
    if not isinstance(name, str) or not model.existFrame(name):
        known = [f.name for f in model.frames][:40]
        raise RobotDescriptionError(f"{argument}: no frame named {name!r} in the model; "
                                    f"frames include {known}")
    return model.getFrameId(name)


class _Refused(Exception):
    """An entity declaration or reference met while parsing (internal)."""


def parse_xml(path: Path) -> tuple[ElementTree.Element, dict[ElementTree.Element, int]]:
    """Parse an XML file with no entity expansion; return its root and each element's line.

    The file may have a DOCTYPE, but no entity declarations (internal or external, the
    "billion laughs" and external-entity attacks) and no external references.

    Raises:
        RobotDescriptionError: Naming the file and line of the malformed XML or the entity.
    """
    builder = ElementTree.TreeBuilder()
    lines: dict[ElementTree.Element, int] = {}
    parser = expat.ParserCreate()
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)

    def refuse(*args: object) -> NoReturn:
        raise _Refused(f"line {parser.CurrentLineNumber}: entity declarations and external "
                       "entities are refused")

    def start(tag: str, attributes: dict) -> None:
        lines[builder.start(tag, attributes)] = parser.CurrentLineNumber

    parser.EntityDeclHandler = refuse
    parser.UnparsedEntityDeclHandler = refuse
    parser.ExternalEntityRefHandler = refuse
    parser.StartElementHandler = start
    parser.EndElementHandler = builder.end
    parser.CharacterDataHandler = builder.data
    try:
        with open(path, "rb") as f:
            parser.ParseFile(f)
    except _Refused as exc:
        raise RobotDescriptionError(f"urdf_path: {path.name}, {exc}") from None
    except expat.ExpatError as exc:
        raise RobotDescriptionError(f"urdf_path: {path.name} is not well-formed XML: "
                                    f"{exc}") from None
    except OSError as exc:
        raise RobotDescriptionError(f"urdf_path: cannot read {str(path)!r}: "
                                    f"{exc.strerror or exc}") from None
    return builder.close(), lines


def check_inertials(root: ElementTree.Element, where: str,
                    lines: Mapping[ElementTree.Element, int] | None = None) -> None:
    """Refuse ``<inertial>`` elements urdfdom cannot read (it drops them silently).

    Every link's inertial needs a ``<mass value>`` and an ``<inertia>`` with its six
    moments, and may have an ``<origin>``; each value must be a finite decimal number with no
    spaces around it (three of them, separated by spaces, for ``xyz`` and ``rpy``).

    Args:
        root: The URDF's ``<robot>`` element.
        where: The file's name, for the messages.
        lines: Each element's line (:func:`parse_xml`), for the messages.

    Raises:
        RobotDescriptionError: Naming the file, line, link and attribute.
    """
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        name = link.get("name", "?")
        for tag, attribute, required, count, units in _INERTIAL:
            element = inertial.find(tag)
            line = (lines or {}).get(element if element is not None else inertial, "?")
            at = f"urdf_path: {where}, line {line}: link {name!r}"
            if element is None:
                if required:
                    raise RobotDescriptionError(f"{at}: <inertial> has no <{tag}>; urdfdom "
                                                "would load the link without mass")
                continue
            text = element.get(attribute)
            if text is None:
                if required:
                    raise RobotDescriptionError(f"{at}: <{tag}> has no {attribute}= attribute")
                continue
            parts = [text] if count == 1 else [p for p in text.split(" ") if p]  # as urdfdom
            if len(parts) != count or not all(_NUMBER.fullmatch(p) for p in parts) or not all(
                    math.isfinite(float(p)) for p in parts):
                expected = "a finite number" if count == 1 else f"{count} finite numbers"
                raise RobotDescriptionError(
                    f"{at}: <inertial><{tag} {attribute}={text!r}>: expected {expected} "
                    f"[{units}]; urdfdom would load the link without mass")


def _check_package_dirs(package_dirs: object) -> list[str]:
    """The ``package_dirs`` as strings, or raise naming the argument."""
    if package_dirs is None:
        return []
    if isinstance(package_dirs, (str, bytes, os.PathLike)) or not isinstance(
            package_dirs, Sequence):
        raise InvalidArgumentError(f"package_dirs: expected a list of directories, got "
                                   f"{package_dirs!r}" + (" (put one directory in a list)" if
                                                          isinstance(package_dirs,
                                                                     (str, os.PathLike))
                                                          else ""))
    dirs = []
    for i, entry in enumerate(package_dirs):
        if not isinstance(entry, (str, os.PathLike)):
            raise InvalidArgumentError(f"package_dirs[{i}]: expected a directory path, got "
                                       f"{entry!r}")
        if not Path(entry).is_dir():
            raise InvalidArgumentError(f"package_dirs[{i}]: no such directory {str(entry)!r}")
        dirs.append(str(entry))
    return dirs


def load_urdf(urdf_path: str | Path, locked_joints: Mapping[str, float] | None = None,
              package_dirs: Sequence[str | Path] | None = None
              ) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel, str]:
    """Load a URDF with a planar root joint at its root link; lock the given joints.

    Args:
        urdf_path: Path of the URDF file.
        locked_joints: Joint positions [rad or m] to lock (removed with
            ``pin.buildReducedModel``).
        package_dirs: Directories for ``package://`` mesh paths (the URDF's ancestor
            directories are searched after them).

    Returns:
        ``(model, collision_model, visual_model, name)``.

    Raises:
        RobotDescriptionError: A missing or unreadable file, an ``<inertial>`` that is not
            numbers, an unknown locked joint, or a non-finite locked position.
        InvalidArgumentError: ``urdf_path``, ``locked_joints`` or ``package_dirs`` of the
            wrong type, or a package directory that does not exist.
    """
    if not isinstance(urdf_path, (str, os.PathLike)):
        raise InvalidArgumentError(f"urdf_path: expected a file path, got {urdf_path!r}")
    if locked_joints is not None and not isinstance(locked_joints, Mapping):
        raise InvalidArgumentError(f"locked_joints: expected a mapping of joint names to "
                                   f"positions, got {locked_joints!r}")
    given = _check_package_dirs(package_dirs)
    path = Path(urdf_path)
    if not path.is_file():
        raise RobotDescriptionError(f"urdf_path: no such file {str(path)!r}")
    root, lines = parse_xml(path)
    check_inertials(root, path.name, lines)
    dirs = [*given, *(str(p) for p in path.resolve().parents)]
    try:
        model, collision, visual = pin.buildModelsFromUrdf(
            str(path), package_dirs=dirs, root_joint=pin.JointModelPlanar(),
            root_joint_name="root_joint")
    except (ValueError, RuntimeError) as exc:  # e.g. a mesh that package_dirs does not reach
        raise RobotDescriptionError(f"urdf_path: {path.name} could not be loaded: {exc} "
                                    f"(package_dirs: {dirs})") from exc
    if locked_joints:
        model, (collision, visual) = lock_joints(model, [collision, visual], locked_joints)
    return model, collision, visual, path.stem


def lock_joints(model: pin.Model, geometries: list[pin.GeometryModel],
                locked_joints: Mapping[str, float]) -> tuple[pin.Model, list]:
    """Remove joints from the model at the given positions.

    Raises:
        RobotDescriptionError: An unknown joint, or a position that is not a finite number.
    """
    q_ref = pin.neutral(model)
    ids = []
    for name, value in locked_joints.items():
        index = joint_id(model, name, "locked_joints")
        try:
            position = float(value)
        except (TypeError, ValueError) as exc:
            raise RobotDescriptionError(f"locked_joints[{name!r}]: expected a number, got "
                                        f"{value!r}") from exc
        if not math.isfinite(position):
            raise RobotDescriptionError(f"locked_joints[{name!r}]: expected a finite position, "
                                        f"got {value!r}")
        joint = model.joints[index]
        if joint.nq == 1:
            q_ref[joint.idx_q] = position
        elif joint.nq == 2:
            q_ref[joint.idx_q:joint.idx_q + 2] = math.cos(position), math.sin(position)
        else:
            raise RobotDescriptionError(f"locked_joints[{name!r}]: only one-degree-of-freedom "
                                        f"joints can be locked ({joint.shortname()})")
        ids.append(index)
    reduced, geometries = pin.buildReducedModel(model, geometries, ids, q_ref)
    return reduced, list(geometries)


def check_root(model: pin.Model) -> None:
    """Require joint 1 to be the planar root joint.

    Raises:
        RobotDescriptionError: If it is not.
    """
    if model.njoints < 2 or model.joints[1].shortname() != "JointModelPlanar":
        raise RobotDescriptionError("model: joint 1 must be a JointModelPlanar at the axle "
                                    "midpoint P (load the URDF with pin.JointModelPlanar())")


def check_inertias(model: pin.Model) -> None:
    """Refuse negative masses and inertias no rigid body can have.

    Each body's rotational inertia about its centre of mass must be symmetric positive
    semi-definite with principal moments obeying the triangle inequalities
    ``I1 + I2 >= I3``; a body with mass must have a positive mass, and the robot a positive
    total mass.

    Raises:
        RobotDescriptionError: Naming the body (its joint) and the offending value.
    """
    total = 0.0
    for index in range(1, model.njoints):
        inertia = model.inertias[index]
        mass, rotational = float(inertia.mass), np.array(inertia.inertia)
        body = f"the body on joint {model.names[index]!r}"
        if not math.isfinite(mass) or mass < 0.0:
            raise RobotDescriptionError(f"inertial: {body} has mass {mass!r} kg; masses must "
                                        "be finite and >= 0")
        if not np.all(np.isfinite(rotational)):
            raise RobotDescriptionError(f"inertial: {body} has a non-finite inertia")
        scale = max(1.0, float(np.abs(rotational).max()))
        if np.abs(rotational - rotational.T).max() > _INERTIA_TOLERANCE * scale:
            raise RobotDescriptionError(f"inertial: {body} has a non-symmetric inertia")
        moments = np.linalg.eigvalsh(rotational)
        tolerance = _INERTIA_TOLERANCE * scale
        if moments[0] < -tolerance:
            raise RobotDescriptionError(
                f"inertial: {body} has an inertia that is not positive semi-definite "
                f"(principal moments {moments} kg m^2)")
        if moments[0] + moments[1] < moments[2] - tolerance:
            raise RobotDescriptionError(
                f"inertial: {body} breaks the triangle inequality of its principal moments "
                f"({moments[0]:.4g} + {moments[1]:.4g} < {moments[2]:.4g} kg m^2): no rigid "
                "body has this inertia")
        total += mass
    if not total > 0.0:
        raise RobotDescriptionError("inertial: the robot has no mass")


def check_joints(model: pin.Model, joint_ids: Sequence[int]) -> None:
    """Require one-degree-of-freedom revolute, continuous or prismatic joints.

    Raises:
        RobotDescriptionError: Naming the joint of another type.
    """
    for j in joint_ids:
        joint = model.joints[j]
        if joint.nv != 1 or joint.nq not in (1, 2):
            raise RobotDescriptionError(
                f"model: joint {model.names[j]!r} ({joint.shortname()}) is not supported; use "
                "revolute, continuous or prismatic joints")


def wheel_axes(model: pin.Model, data: pin.Data, wheel_ids: Sequence[int]) -> list[np.ndarray]:
    """Return each wheel's rotation axis in the platform frame (unit vectors).

    Raises:
        RobotDescriptionError: A wheel joint that is not a rotation, or whose axis is not
            horizontal and across the direction of travel (the platform's y axis), or two
            axes that are not parallel.
    """
    q = pin.neutral(model)
    pin.computeJointJacobians(model, data, q)
    axes = []
    for index in wheel_ids:
        name = model.names[index]
        jacobian = pin.getJointJacobian(model, data, index, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        axis = jacobian[3:, model.joints[index].idx_v]
        norm = float(np.linalg.norm(axis))
        if norm < 0.5:
            raise RobotDescriptionError(f"wheels: joint {name!r} does not rotate (a prismatic "
                                        "joint?); a wheel joint is revolute or continuous")
        axis = axis / norm
        if abs(axis[2]) > _AXIS_TOLERANCE:
            raise RobotDescriptionError(
                f"wheels: the axis of {name!r} is not horizontal (platform-frame axis "
                f"{np.round(axis, 6).tolist()}); a drive wheel turns about a horizontal axle")
        if abs(axis[0]) > _AXIS_TOLERANCE:
            raise RobotDescriptionError(
                f"wheels: the axis of {name!r} is not perpendicular to the direction of travel "
                f"(platform x; axis {np.round(axis, 6).tolist()}); a differential drive's "
                "wheels turn about the platform's y axis")
        axes.append(axis)
    if len(axes) == 2 and np.linalg.norm(np.cross(*axes)) > _AXIS_TOLERANCE:
        raise RobotDescriptionError("wheels: the two wheel axes are not parallel")
    return axes


def check_wheel_heights(model: pin.Model, data: pin.Data, wheel_ids: Sequence[int],
                        radii: Sequence[float]) -> None:
    """Require the drive wheels to touch one floor: equal axle height minus radius.

    Heights are those of the wheel joints above the platform frame at the neutral
    configuration [m].

    Raises:
        RobotDescriptionError: Naming both wheels, their axle heights, radii and contacts.
    """
    pin.forwardKinematics(model, data, pin.neutral(model))
    base = data.oMi[1].inverse()
    heights = [float((base * data.oMi[j]).translation[2]) for j in wheel_ids]
    contacts = [h - r for h, r in zip(heights, radii, strict=True)]
    if abs(contacts[0] - contacts[1]) > _HEIGHT_TOLERANCE:
        names = [model.names[j] for j in wheel_ids]
        raise RobotDescriptionError(
            f"wheels: {names[0]!r} and {names[1]!r} do not stand on one floor: their axles are "
            f"{heights[0]:.6g} and {heights[1]:.6g} m above the platform frame and their radii "
            f"{radii[0]:.6g} and {radii[1]:.6g} m, so they touch the ground at "
            f"{contacts[0]:.6g} and {contacts[1]:.6g} m; a differential drive's wheels have "
            "their axles at one height (or radii that make up the difference)")


def wheel_radius_from_geometry(collision_model: pin.GeometryModel | None, index: int,
                               name: str) -> float:
    """Return a wheel's radius from its collision cylinder or sphere [m].

    Raises:
        RobotDescriptionError: Naming the wheel joint when it has no such geometry.
    """
    if collision_model is not None:
        for geometry in collision_model.geometryObjects:
            if geometry.parentJoint != index:
                continue
            shape = geometry.geometry
            if hasattr(shape, "radius"):
                return check_positive("wheel_radius", float(shape.radius))
    raise RobotDescriptionError(
        f"wheel_radius: not given, and the wheel joint {name!r} has no collision cylinder or "
        "sphere to read it from; pass wheel_radius=")


def moved_by(model: pin.Model, frame: int, joint_ids: Sequence[int]) -> bool:
    """Whether frame ``frame`` moves with at least one of the joints ``joint_ids``."""
    joint = model.frames[frame].parentJoint
    targets = set(joint_ids)
    while joint > 0:
        if joint in targets:
            return True
        joint = model.parents[joint]
    return False
