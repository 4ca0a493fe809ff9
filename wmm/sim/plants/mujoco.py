r"""MuJoCo as the plant: a free-floating platform whose wheels roll on a floor by friction.

The law was derived from the reduced model, where the no-slip constraints hold exactly.
Here they do not: the platform is a free body, the wheels are spheres in frictional contact
with a plane, the casters are frictionless spheres, and the arm's bodies, masses, inertias
and joints come from the same Pinocchio model the controller uses (so the paper's robot and
TIAGo both work). What the reduced model lacks, and this plant has:

- wheel mass and inertia (the paper's wheels are massless; default 1 kg discs), and inertia
  padding where MuJoCo refuses a zero principal moment: a model mismatch, listed by
  :attr:`MuJoCoPlant.mismatch` and carried by :attr:`MuJoCoPlant.truth`;
- slip, lateral and longitudinal, from finite friction and contact softness;
- contact forces, sinkage and platform tilt.

The plant reports what a robot measures: the platform's planar pose at P (from the free
body's position and heading ``atan2(R[1,0], R[0,0])``) and the wheel and joint encoders
(hinge angles and rates, relative to the parent body). :meth:`MuJoCoPlant.observe` gives the
truth besides. A bad acceleration (MuJoCo warns and would reset silently) or a non-finite
state ends the run as diverged, and so does a control MuJoCo would zero as too large; its
warnings are collected, never written to
``MUJOCO_LOG.TXT``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from wmm._files import atomic_write, check_file_target
from wmm._validation import check_positive
from wmm.dynamics import State
from wmm.dynamics.contacts import contact_forces
from wmm.exceptions import InvalidArgumentError, RobotDescriptionError, WmmError
from wmm.log import notice
from wmm.model.contacts import GroundContacts, find_casters, ground_contacts
from wmm.sim.disturbances import Wrench
from wmm.sim.plants.base import Plant

if TYPE_CHECKING:
    from wmm.model.robot import MobileManipulator

#: Integrators by name.
INTEGRATORS = ("implicitfast", "implicit", "euler", "rk4")
#: Friction cones by name.
CONES = ("pyramidal", "elliptic")


class MuJoCoMissingError(WmmError, ImportError):
    """The optional MuJoCo dependency is not installed."""


def _mujoco():
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - the test environment has it
        raise MuJoCoMissingError("plant: the MuJoCo plant needs the mujoco package: "
                                 "pip install 'wmm[mujoco]'") from exc
    return mujoco


_WARNINGS: list[str] = []


def _library(mujoco: object) -> str:
    """The path of the libmujoco the ``mujoco`` module loaded (the native loop calls it)."""
    import glob
    import os

    folder = os.path.dirname(getattr(mujoco, "__file__", "") or "")
    named = os.path.join(folder, f"libmujoco.so.{getattr(mujoco, '__version__', '')}")
    if os.path.exists(named):
        return named
    found = sorted(glob.glob(os.path.join(folder, "libmujoco.so*")))
    return found[0] if found else named


def _collect_warning(message: str) -> None:
    """MuJoCo's warning handler: keep the message; never write MUJOCO_LOG.TXT."""
    _WARNINGS.append(message)


@dataclass(frozen=True)
class MuJoCoParameters:
    """Parameters of the MuJoCo plant, each with a default that tracks the paper's run.

    Attributes:
        friction: Sliding friction coefficient of wheel on floor [-].
        wheel_mass: Mass of each drive wheel [kg]; None keeps the model's when it has one and
            uses 1 kg otherwise (the paper's wheels are massless: a mismatch).
        wheel_width: Width of the wheels' contact [m]: 0 gives a sphere (one contact point,
            as the model assumes); > 0 a cylinder of that width, which touches at two rim
            points and scrubs when turning.
        substeps: MuJoCo steps per control period (timestep = dt / substeps).
        integrator: One of ``implicitfast``, ``implicit``, ``euler``, ``rk4``.
        solref: Contact ``(timeconst [s], dampratio)``.
        solimp: Contact impedance ``(dmin, dmax, width [m], midpoint, power)``.
        padding: Smallest principal moment of inertia a body gets [kg m^2].
        casters: ``(x, y, radius)`` of frictionless caster spheres in the platform frame [m];
            None finds them in the robot's geometry (spheres on the platform touching the
            floor, :func:`wmm.model.contacts.find_casters`).
        cone: MuJoCo's friction cone, ``pyramidal`` (MuJoCo's default: four edges with
            world-aligned tangents, ``|f_x| + |f_y| <= mu N`` in world axes) or
            ``elliptic`` (the Coulomb cone ``|f_t| <= mu N``).
    """

    friction: float = 1.0
    wheel_mass: float | None = None
    wheel_width: float = 0.0
    substeps: int = 2
    integrator: str = "implicitfast"
    solref: tuple[float, float] = (0.005, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.99, 0.999, 1e-4, 0.5, 2.0)
    padding: float = 1e-6
    casters: tuple[tuple[float, float, float], ...] | None = field(default=None)
    cone: str = "pyramidal"

    def __post_init__(self) -> None:
        check_positive("MuJoCoParameters.friction", self.friction)
        if self.wheel_mass is not None:
            check_positive("MuJoCoParameters.wheel_mass", self.wheel_mass)
        if not (math.isfinite(self.wheel_width) and self.wheel_width >= 0):
            raise InvalidArgumentError(f"MuJoCoParameters.wheel_width: expected a width >= 0 "
                                       f"[m], got {self.wheel_width!r}")
        if (isinstance(self.substeps, bool) or not isinstance(self.substeps, int)
                or self.substeps < 1):
            raise InvalidArgumentError(f"MuJoCoParameters.substeps: expected an integer >= 1, "
                                       f"got {self.substeps!r}")
        if self.integrator not in INTEGRATORS:
            raise InvalidArgumentError(f"MuJoCoParameters.integrator: expected one of "
                                       f"{INTEGRATORS}, got {self.integrator!r}")
        if len(self.solref) != 2 or len(self.solimp) != 5:
            raise InvalidArgumentError("MuJoCoParameters.solref, solimp: expected 2 and 5 "
                                       "numbers")
        for name in ("solref", "solimp"):
            for value in getattr(self, name):
                check_positive(f"MuJoCoParameters.{name}", value)
        check_positive("MuJoCoParameters.padding", self.padding)
        if self.cone not in CONES:
            raise InvalidArgumentError(f"MuJoCoParameters.cone: expected one of {CONES}, got "
                                       f"{self.cone!r}")


def _disc(mass: float, radius: float, width: float) -> np.ndarray:
    """Inertia about the centre of a disc whose axis is y [kg m^2]."""
    axial = 0.5 * mass * radius ** 2
    across = mass * (3 * radius ** 2 + width ** 2) / 12.0
    return np.diag([across, axial, across])


def _joint_axes(model: pin.Model) -> dict[int, tuple[str, np.ndarray]]:
    """Each one-dof joint's kind (hinge or slide) and axis in its own frame."""
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    out = {}
    for j in range(2, model.njoints):
        column = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL)[
            :, model.joints[j].idx_v]
        linear, angular = column[:3], column[3:]
        if np.linalg.norm(angular) > 0.5:
            out[j] = ("hinge", angular / np.linalg.norm(angular))
        else:
            out[j] = ("slide", linear / np.linalg.norm(linear))
    return out


def _set_options(spec, mujoco, robot: MobileManipulator, params: MuJoCoParameters) -> None:
    """The model's name, compiler (explicit inertias, automatic limits), integrator, gravity."""
    spec.modelname = f"wmm_{robot.name or 'robot'}"
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.autolimits = True
    spec.option.integrator = {
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
        "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
        "euler": mujoco.mjtIntegrator.mjINT_EULER,
        "rk4": mujoco.mjtIntegrator.mjINT_RK4}[params.integrator]
    spec.option.gravity = np.array(robot.model.gravity.linear)
    spec.option.cone = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL,
                        "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}[params.cone]


def _soft_contact(geom, params: MuJoCoParameters) -> None:
    """The contact softness of the parameters, ``solref`` and ``solimp``."""
    geom.solref, geom.solimp = list(params.solref), list(params.solimp)


def _add_floor(spec, mujoco, params: MuJoCoParameters) -> None:
    """The floor: an infinite plane with the wheels' friction."""
    floor = spec.worldbody.add_geom()
    floor.name, floor.type = "floor", mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [0.0, 0.0, 1.0]
    floor.friction = [params.friction, 0.005, 0.0001]
    floor.condim = 3
    _soft_contact(floor, params)


def _add_body(parent, model: pin.Model, j: int):
    """Joint ``j``'s body under ``parent``: its placement and explicit inertia."""
    placement = model.jointPlacements[j] if j > 1 else pin.SE3.Identity()
    body = parent.add_body()
    body.name = model.names[j] + "_body"
    body.pos = placement.translation.copy()
    body.quat = pin.Quaternion(placement.rotation).coeffs()[[3, 0, 1, 2]]
    inertia = model.inertias[j]
    body.explicitinertial = True
    body.mass = float(inertia.mass)
    body.ipos = inertia.lever.copy()
    tensor = inertia.inertia
    body.fullinertia = [tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1],
                        tensor[0, 2], tensor[1, 2]]
    return body


def _add_casters(platform, mujoco, casters: Sequence[tuple[float, float, float]],
                 params: MuJoCoParameters) -> None:
    """Frictionless massless spheres ``(x, y, radius)`` [m] on the platform, on the floor."""
    for index, (x, y, radius) in enumerate(casters):
        geom = platform.add_geom()
        geom.name, geom.type = f"caster_{index}", mujoco.mjtGeom.mjGEOM_SPHERE
        geom.size = [radius, 0.0, 0.0]
        geom.pos = [x, y, radius]
        geom.condim, geom.priority, geom.friction = 1, 1, [0.0, 0.0, 0.0]
        _soft_contact(geom, params)
        geom.mass = 0.0


def _add_motored_joint(spec, body, mujoco, name: str, kind: str, axis: np.ndarray) -> None:
    """A hinge or slide joint ``name`` on ``body``, and its unlimited motor ``motor_name``."""
    joint = body.add_joint()
    joint.name = name
    joint.type = (mujoco.mjtJoint.mjJNT_HINGE if kind == "hinge"
                  else mujoco.mjtJoint.mjJNT_SLIDE)
    joint.axis = axis
    motor = spec.add_actuator()
    motor.name, motor.target = f"motor_{name}", name
    motor.trntype = mujoco.mjtTrn.mjTRN_JOINT
    motor.ctrllimited = False
    motor.gear = [1.0, 0, 0, 0, 0, 0]


def _add_wheel(body, mujoco, name: str, radius: float, params: MuJoCoParameters) -> None:
    """The wheel's massless contact geometry: a sphere, or a cylinder of ``wheel_width``."""
    geom = body.add_geom()
    geom.name = f"wheel_{name}"
    if params.wheel_width > 0:
        geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        geom.size = [radius, 0.5 * params.wheel_width, 0.0]
        geom.quat = pin.Quaternion(pin.exp3(np.array([-np.pi / 2, 0, 0]))).coeffs(
        )[[3, 0, 1, 2]]  # cylinder axis z -> the wheel's y axle
    else:
        geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
        geom.size = [radius, 0.0, 0.0]
    geom.friction = [params.friction, 0.005, 0.0001]
    geom.condim = 3
    _soft_contact(geom, params)
    geom.mass = 0.0


def _numbers(values: Sequence[float] | np.ndarray) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


#: The attributes of each kind of element that hold numbers (MjSpec's names are MJCF's).
_NUMERIC = {"body": ("pos", "quat"),
            "geom": ("pos", "quat", "size", "friction", "solref", "solimp", "margin", "gap",
                     "solmix"),
            "site": ("pos", "quat", "size"),
            "joint": ("pos", "axis", "range", "damping", "armature", "frictionloss")}


#: Placements and axes, written even where MuJoCo's writer leaves them out.
_ALWAYS = ("pos", "quat", "axis")


def _rewrite(element, source, attributes: tuple[str, ...]) -> None:
    """Write ``element``'s numeric attributes from ``source`` (a spec element) in full."""
    for attribute in attributes:
        text = element.get(attribute)
        if text is not None:  # as many numbers as MuJoCo wrote (a cylinder's size: 2 of 3)
            count = len(text.split())
            element.set(attribute, _numbers(np.ravel(getattr(source, attribute))[:count]))
        elif attribute in _ALWAYS and element.get("type") != "free":
            # left out when it is the default within the writer's digits (an axis 1e-16
            # off z): written anyway, as given
            element.set(attribute, _numbers(getattr(source, attribute)))


def _rewrite_inertial(inertial, body) -> None:
    """A body's inertia as the spec's ``fullinertia``, diagonalised as it was for the plant."""
    full = np.asarray(body.fullinertia, dtype=float)
    inertial.set("pos", _numbers(body.ipos))
    inertial.set("mass", _numbers([body.mass]))
    if np.all(np.isfinite(full)):
        for attribute in ("quat", "diaginertia"):
            inertial.attrib.pop(attribute, None)
        inertial.set("fullinertia", _numbers(full))


def _full_precision(root, spec, m) -> None:
    """Rewrite the numbers of MuJoCo's XML ``root`` in full, from what ``spec`` was given.

    The values the spec was built with, not the compiled ones: compiling them again then
    gives the same model (a compiled axis or quaternion, normalised once more, would differ
    in its last bits).
    """
    for tag, attributes in _NUMERIC.items():
        find = getattr(spec, tag)
        for element in root.iter(tag):
            name = element.get("name")
            source = find(name) if name is not None else None
            if source is None:
                continue
            _rewrite(element, source, attributes)
            if tag == "body":
                for inertial in element.findall("inertial"):
                    _rewrite_inertial(inertial, source)
    option = root.find("option")
    if option is None:
        option = ET.SubElement(root, "option")
    option.set("timestep", repr(float(m.opt.timestep)))
    option.set("gravity", _numbers(m.opt.gravity))


class MuJoCoPlant(Plant):
    """The robot in MuJoCo, on a floor, driven by motors on the wheels and arm joints.

    Args:
        robot: The robot (its Pinocchio model gives the bodies, joints and inertias).
        parameters: The plant's parameters; :class:`MuJoCoParameters` defaults when None.
        **overrides: Fields of :class:`MuJoCoParameters` to change, e.g. ``friction=0.5``.

    Attributes:
        model: The compiled ``mujoco.MjModel``.
        data: Its ``mujoco.MjData``.
        truth: A Pinocchio model with the inertias MuJoCo simulates (wheels, padding).
        truth_robot: The robot with those inertias, a
            :class:`~wmm.model.robot.MobileManipulator` whose model is ``truth``.
        contacts: The truth robot's ground contacts
            (:class:`~wmm.model.contacts.GroundContacts`) with MuJoCo's floor stiffness, the
            model behind the ``*_model`` contact series; None when the robot's casters
            cannot be found (no such series then).
        mismatch: What MuJoCo has that the robot's model lacks, by body, [kg, kg m^2].

    The ``disturbances`` (:mod:`wmm.sim.disturbances`) push the frames' bodies over their windows.

    Raises:
        RobotDescriptionError: A wheel whose radius cannot be read (naming the joint).
        InvalidArgumentError: A parameter that is not positive and finite (naming it).
    """

    def __init__(self, robot: MobileManipulator, parameters: MuJoCoParameters | None = None,
                 disturbances: Sequence[Wrench] = (), **overrides: object) -> None:
        mujoco = _mujoco()
        base = parameters if parameters is not None else MuJoCoParameters()
        if overrides:
            fields_ = {**base.__dict__, **overrides}
            base = MuJoCoParameters(**fields_)
        self.parameters = params = base
        self.robot = robot
        self.disturbances = [(w, w.frame_id(robot)) for w in disturbances]
        for joint, radius in zip(robot.wheel_ids, robot.wheel_radius, strict=True):
            if not (math.isfinite(radius) and radius > 0):
                raise RobotDescriptionError(
                    f"wheels: the wheel joint {robot.model.names[joint]!r} has no radius to "
                    f"read (got {radius!r} m); give wheel_radius when loading the robot")
        self.truth, self.mismatch = self._truth_model(robot, params)
        added = {body: values for body, values in self.mismatch.items() if "mass" in values}
        if added:
            notice("the MuJoCo plant adds to the model what MuJoCo needs: " + ", ".join(
                f"{body} +{values['mass']:g} kg" for body, values in added.items()))
        mujoco.set_mju_user_warning(_collect_warning)
        spec = self._spec(mujoco, robot, params)
        self.model = spec.compile()
        self._mjspec = spec  # for save_xml
        self.data = mujoco.MjData(self.model)
        self._mujoco = mujoco
        self._bad_kinds = [mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                           mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADCTRL]
        self._dt: float | None = None
        self._joint_address = {j: (self.model.joint(robot.model.names[j]).qposadr[0],
                                   self.model.joint(robot.model.names[j]).dofadr[0])
                               for j in range(2, robot.model.njoints)}
        self._nu_dof = np.array([self._joint_address[self._joint_of_v(v)][1]
                                 for v in robot.independent_v[:]])
        self._wheel_bodies = [self.model.body(robot.model.names[j] + "_body").id
                              for j in robot.wheel_ids]
        self._geom_names = [self.model.geom(i).name for i in range(self.model.ngeom)]
        self._floor = self.model.geom("floor").id
        self._slot = self._contact_slots()
        self._q = self._nu = np.zeros(0)
        self._tau = np.zeros(robot.nu_size)
        self.truth_robot = self._truth_robot(robot)
        self.contacts = self._model_contacts(params)
        self._warnings = 0
        self.t, self.steps = 0.0, 0

    # ------------------------------------------------------------------ building
    @staticmethod
    def _truth_model(robot: MobileManipulator, params: MuJoCoParameters
                     ) -> tuple[pin.Model, dict[str, dict]]:
        """The robot's model with MuJoCo's inertias: wheel masses, and padding."""
        model = robot.model.copy()
        mismatch: dict[str, dict] = {}
        for j in range(1, model.njoints):
            name = model.names[j]
            inertia = model.inertias[j]
            mass, lever, rotational = inertia.mass, inertia.lever.copy(), inertia.inertia.copy()
            if j in robot.wheel_ids:
                radius = robot.wheel_radius[robot.wheel_ids.index(j)]
                wheel_mass = params.wheel_mass
                if wheel_mass is None:
                    wheel_mass = mass if mass > 0 else 1.0
                if wheel_mass != mass:
                    width = params.wheel_width if params.wheel_width > 0 else 0.04
                    mass, lever, rotational = wheel_mass, np.zeros(3), _disc(wheel_mass, radius,
                                                                            width)
                    mismatch[name] = {"mass": float(mass - inertia.mass),
                                      "inertia": np.diag(rotational).tolist()}
            moments = np.linalg.eigvalsh(rotational) if mass > 0 else np.zeros(3)
            if mass <= 0:
                mass = params.padding
                mismatch.setdefault(name, {})["mass"] = float(params.padding)
            if moments.min() < params.padding:
                added = params.padding - moments.min()
                rotational = rotational + added * np.eye(3)
                mismatch.setdefault(name, {})["padding"] = float(added)
            model.inertias[j] = pin.Inertia(float(mass), lever, rotational)
        return model, mismatch

    def _spec(self, mujoco, robot: MobileManipulator, params: MuJoCoParameters):
        """The MuJoCo model: the floor, then the truth model's bodies, joints and motors."""
        spec = mujoco.MjSpec()
        _set_options(spec, mujoco, robot, params)
        _add_floor(spec, mujoco, params)
        model = self.truth
        bodies = {0: spec.worldbody}
        axes = _joint_axes(model)
        casters = params.casters if params.casters is not None else find_casters(robot)
        for j in range(1, model.njoints):
            name = model.names[j]
            bodies[j] = body = _add_body(bodies[model.parents[j]], model, j)
            if j == 1:
                body.add_freejoint().name = name
                _add_casters(body, mujoco, casters, params)
                continue
            _add_motored_joint(spec, body, mujoco, name, *axes[j])
            if j in robot.wheel_ids:
                radius = robot.wheel_radius[robot.wheel_ids.index(j)]
                _add_wheel(body, mujoco, name, radius, params)
        for frame, site_name in ((robot.ee_frame, "ee"), (robot.c_frame, "C")):
            index = model.getFrameId(frame)
            parent = model.frames[index].parentJoint
            site = bodies[parent].add_site()
            site.name = site_name
            site.pos = model.frames[index].placement.translation.copy()
        return spec

    def _truth_robot(self, robot: MobileManipulator) -> MobileManipulator:
        """The robot with the inertias MuJoCo simulates (:attr:`truth`), as a robot."""
        source = robot.source_model()
        for j in range(1, source.njoints):
            source.inertias[j] = self.truth.inertias[j]
        return robot.derive(model=source)

    def _contact_slots(self) -> dict[int, int]:
        """The contact slot (right wheel, left wheel, casters...) of each robot geom."""
        slots = {self.model.geom(f"wheel_{self.robot.model.names[j]}").id: k
                 for k, j in enumerate(self.robot.wheel_ids[::-1])}
        for i, name in enumerate(self._geom_names):
            if name.startswith("caster_"):
                slots[i] = 2 + int(name.split("_")[1])
        return slots

    def _floor_stiffness(self, size: int) -> np.ndarray | None:
        """Each contact's vertical stiffness in MuJoCo's soft contact [N/m], or None.

        MuJoCo's contact at rest is a spring: each constraint row pushes ``K I |depth| / R``
        (``efc_KBIP``, ``efc_R``), and a contact's rows add up to its normal force. Read from
        the robot standing level 1 um deep in the floor (the regulariser ``R`` comes from the
        bodies' inverse weights at ``qpos0``, so it does not change as the robot moves).
        """
        mujoco, m = self._mujoco, self.model
        d = mujoco.MjData(m)
        d.qpos[2] = -1e-6
        mujoco.mj_forward(m, d)
        kappa = np.zeros(size)
        pyramidal = m.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
        for i in range(d.ncon):
            contact = d.contact[i]
            slot = self._slot.get(int(contact.geom[1] if contact.geom[0] == self._floor
                                      else contact.geom[0]))
            if slot is None or contact.efc_address < 0:
                continue
            rows = 2 * (contact.dim - 1) if pyramidal and contact.dim > 1 else contact.dim
            for row in range(contact.efc_address, contact.efc_address + rows):
                kappa[slot] += d.efc_KBIP[row, 0] * d.efc_KBIP[row, 2] / d.efc_R[row]
        return kappa if np.all(kappa > 0) else None

    def _model_contacts(self, params: MuJoCoParameters) -> GroundContacts | None:
        """The truth robot's ground contacts with MuJoCo's floor stiffness, or None."""
        try:
            contacts = ground_contacts(self.truth_robot, casters=params.casters)
        except RobotDescriptionError as exc:
            notice(f"the MuJoCo plant records no model contact forces: {exc}")
            return None
        kappa = self._floor_stiffness(contacts.size)
        if kappa is None:
            notice("the MuJoCo plant could not read its floor stiffness; the model's contact "
                   "forces assume a uniform one")
            return contacts
        return contacts.with_stiffness(kappa)

    def _joint_of_v(self, v_index: int) -> int:
        for j in range(2, self.robot.model.njoints):
            if self.robot.model.joints[j].idx_v == v_index:
                return j
        raise RobotDescriptionError(f"model: no joint moves v[{v_index}]")

    # ------------------------------------------------------------------ running
    def reset(self, q0: np.ndarray, nu0: np.ndarray) -> None:
        """Put the platform on the floor at ``(q0, nu0)``, rolling without slip, at time 0.

        The platform starts sunk into the floor as far as it rests there (:meth:`_settle`):
        its contacts carry the robot's weight from the first step, as they would on a robot
        that stood before the run, whatever the law's first torque.
        """
        mujoco, m, d = self._mujoco, self.model, self.data
        q0, nu0 = self.robot.check_state(q0, nu0)
        mujoco.mj_resetData(m, d)
        phi = math.atan2(q0[3], q0[2])
        d.qpos[:3] = q0[0], q0[1], 0.0
        d.qpos[3:7] = math.cos(phi / 2), 0.0, 0.0, math.sin(phi / 2)
        coordinates = self.robot.coordinates
        for j, (qadr, _) in self._joint_address.items():
            d.qpos[qadr] = coordinates.joint_position(q0, j)
        self._settle(phi)
        v = self.robot.S_matrix.dot(nu0)
        d.qvel[:3] = math.cos(phi) * v[0] - math.sin(phi) * v[1], \
            math.sin(phi) * v[0] + math.cos(phi) * v[1], 0.0
        d.qvel[3:6] = 0.0, 0.0, v[2]
        for j, (_, dadr) in self._joint_address.items():
            d.qvel[dadr] = v[self.robot.model.joints[j].idx_v]
        mujoco.mj_forward(m, d)
        self._tau = np.zeros(self.robot.nu_size)
        self._warnings = self._bad_count()
        self.t, self.steps = 0.0, 0
        self._dt = None
        self._read()

    def _settle(self, phi: float) -> None:
        """Sink and tilt the platform at heading ``phi`` [rad] to where its contacts hold it.

        MuJoCo's contacts are springs: a body resting on the floor is sunk into it by its
        load over the contact's stiffness (about 1 um here). Started touching but not sunk,
        the platform falls into the floor over the first steps while the contacts carry
        nothing, and any torque on the wheels spins them on a floor that holds nothing back
        (0.095 m/s of slip in the first 1 ms on ``paper-line``). Here the platform's height
        and its roll and pitch are solved (Newton's method on ``mj_inverse`` at rest) so that
        the contacts carry the robot at rest: no force and no roll or pitch moment is left
        on the free body at zero velocity and acceleration (on the wheels alone, with no
        caster, nothing holds the pitch: the height only). The arm's joints are where the
        state puts them; the result does not depend on the torques. The platform is left
        tilted by the few urad at which its contacts balance (3 urad on ``paper-line``).
        """
        mujoco, m, d = self._mujoco, self.model, self.data
        probe = mujoco.MjData(m)
        probe.qpos[:] = d.qpos
        turn = np.array([math.cos(phi / 2), 0.0, 0.0, math.sin(phi / 2)])
        weight = float(np.sum(m.body_mass)) * float(np.linalg.norm(m.opt.gravity))

        def residual(unknowns: np.ndarray) -> np.ndarray:
            z, roll, pitch = unknowns
            tilt, quat = np.zeros(4), np.zeros(4)
            mujoco.mju_axisAngle2Quat(tilt, np.array([roll, pitch, 0.0]) / max(
                math.hypot(roll, pitch), 1e-300), math.hypot(roll, pitch))
            mujoco.mju_mulQuat(quat, turn, tilt)
            probe.qpos[2], probe.qpos[3:7] = z, quat
            probe.qvel[:], probe.qacc[:] = 0.0, 0.0
            mujoco.mj_inverse(m, probe)
            return np.array(probe.qfrc_inverse[2:5])  # world z force, body x and y moments

        kappa = self.contacts.stiffness.sum() if self.contacts is not None else 2e8
        unknowns = np.array([-weight / kappa, 0.0, 0.0])
        steps = np.array([1e-9, 1e-8, 1e-8])
        # on its wheels alone (no caster found) nothing holds the pitch: the height only
        solved = 3 if self.contacts is not None and self.contacts.size >= 3 else 1
        for _ in range(30):
            r = residual(unknowns)[:solved]
            if np.abs(r).max() <= 1e-9 * weight:
                break
            jacobian = np.column_stack([(residual(unknowns + np.eye(3)[k] * steps[k])[:solved]
                                         - r) / steps[k] for k in range(solved)])
            try:
                unknowns[:solved] -= np.linalg.solve(jacobian, r)
            except np.linalg.LinAlgError:  # no contact responds: leave it where it was
                unknowns[:] = 0.0
                break
        residual(unknowns)
        d.qpos[2:7] = probe.qpos[2:7]

    def step(self, tau: np.ndarray, dt: float) -> None:
        """Hold ``tau`` on the motors for ``dt`` (``substeps`` MuJoCo steps).

        Raises:
            FloatingPointError: A bad acceleration warning (MuJoCo would reset silently) or a
                non-finite state: the run diverged.
        """
        mujoco, m, d = self._mujoco, self.model, self.data
        self.set_period(dt)
        d.ctrl[:] = tau[self._actuator_order()]
        self._tau = np.array(tau, dtype=float)
        self._push(self.t)
        for _ in range(self.parameters.substeps):
            mujoco.mj_step(m, d)
            count = self._bad_count()
            if count != self._warnings:
                self._warnings = count
                raise FloatingPointError(
                    f"MuJoCo reported a bad value at t = {d.time:.6g} s (it would reset the "
                    f"state, or zero the controls, and carry on): "
                    f"{_WARNINGS[-1] if _WARNINGS else ''}")
        if not np.all(np.isfinite(d.qpos)) or not np.all(np.isfinite(d.qvel)):
            raise FloatingPointError(f"MuJoCo's state is no longer finite at t = {d.time:.6g} s")
        self.steps += 1
        self.t = self.steps * dt
        mujoco.mj_kinematics(m, d)  # mj_step leaves positions at the pre-step state
        mujoco.mj_comPos(m, d)
        self._read()

    def _push(self, t: float) -> None:
        """Apply the active disturbances for this period (at each frame, on its body)."""
        d = self.data
        d.xfrc_applied[:] = 0.0
        for wrench, frame in self.disturbances:
            if not wrench.active(t):
                continue
            joint = self.robot.model.frames[frame].parentJoint
            body = self.model.body(self.robot.model.names[joint] + "_body").id
            point = d.xpos[body] + d.xmat[body].reshape(3, 3) @ \
                self.robot.model.frames[frame].placement.translation
            force, torque = np.array(wrench.force), np.array(wrench.torque)
            d.xfrc_applied[body, :3] += force
            d.xfrc_applied[body, 3:] += torque + np.cross(point - d.xipos[body], force)

    def _bad_count(self) -> int:
        """How many bad position, velocity, acceleration or control warnings MuJoCo gave."""
        warnings = self.data.warning
        return sum(int(warnings[kind].number) for kind in self._bad_kinds)

    def _actuator_order(self) -> np.ndarray:
        """Index into ``tau`` (nu order) of each actuator's joint."""
        order = getattr(self, "_order", None)
        if order is None:
            column_of_v = {int(v): i for i, v in enumerate(self.robot.independent_v)}
            order = np.empty(self.model.nu, dtype=int)
            for a in range(self.model.nu):
                joint = self.model.actuator(a).trnid[0]
                name = self.model.joint(joint).name
                order[a] = column_of_v[self.robot.model.joints[
                    self.robot.model.getJointId(name)].idx_v]
            self._order = order
        return order

    def _read(self) -> None:
        """The robot's measured state from MuJoCo's: pose at P, encoder angles and rates."""
        d, robot = self.data, self.robot
        w, x, y, z = d.qpos[3:7]
        heading = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))  # R[1,0], R[0,0]
        q = pin.neutral(robot.model)
        q[:4] = d.qpos[0], d.qpos[1], math.cos(heading), math.sin(heading)
        for j, (qadr, _) in self._joint_address.items():
            robot.coordinates.set_joint(q, j, float(d.qpos[qadr]))
        nu = np.array(d.qvel[self._nu_dof])
        q.flags.writeable = nu.flags.writeable = False
        self._q, self._nu = q, nu

    @property
    def q(self) -> np.ndarray:
        """The measured configuration (platform pose at P, encoder angles)."""
        return self._q

    @property
    def nu(self) -> np.ndarray:
        """The measured independent velocities (wheel and joint encoder rates)."""
        return self._nu

    # ------------------------------------------------------------------ the truth
    def observe(self) -> dict[str, np.ndarray]:
        """What the reduced model lacks, now, and the model's contact forces beside MuJoCo's.

        Everything is read at the state the plant reports (one ``mj_forward`` there, with
        the torque held over the last period; it leaves the simulation unchanged).

        Returns:
            ``slip_lateral`` [m/s]: P's sideways velocity in the platform frame;
            ``slip_longitudinal`` [m/s] ``(right, left)``: ``r omega`` minus the ground speed
            of each wheel's centre along the heading; ``contact_normal`` [N] ``(right, left,
            casters...)``, and MuJoCo's frictional forces on the wheels in the platform's
            axes, ``contact_longitudinal`` and ``contact_lateral`` [N] ``(right, left)``;
            ``tilt`` [rad]: the platform's z axis from the vertical; ``ee_world`` [m]: the end
            effector's true world position. Beside them, the same forces as the model
            predicts them, ``contact_normal_model``, ``contact_longitudinal_model`` and
            ``contact_lateral_model``: :func:`wmm.dynamics.contacts.contact_forces` of
            :attr:`truth_robot` at the reported state under the torque MuJoCo holds, with
            MuJoCo's floor stiffness (:attr:`contacts`) and the equal lateral split.
        """
        mujoco, m, d = self._mujoco, self.model, self.data
        mujoco.mj_forward(m, d)
        R = d.xmat[1].reshape(3, 3)
        velocity = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, 1, velocity, 1)  # platform frame
        lateral = velocity[4]
        heading = R[:, 0]
        longitudinal = np.empty(2)
        for k, (body, joint) in enumerate(zip(self._wheel_bodies[::-1], self.robot.wheel_ids[::-1],
                                              strict=True)):
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, body, velocity, 0)
            radius = self.robot.wheel_radius[self.robot.wheel_ids.index(joint)]
            spin = d.qvel[self._joint_address[joint][1]]
            longitudinal[k] = radius * spin - velocity[3:].dot(heading)
        normals, tangential = self._contact_forces()
        out = {"slip_lateral": np.array(lateral), "slip_longitudinal": longitudinal,
               "contact_normal": normals, "contact_longitudinal": tangential[:2, 0],
               "contact_lateral": tangential[:2, 1],
               "tilt": np.array(math.acos(max(-1.0, min(1.0, R[2, 2])))),
               "ee_world": np.array(d.site("ee").xpos)}
        if self.contacts is not None:
            model = contact_forces(State(self.truth_robot, self._q, self._nu), tau=self._tau,
                                   contacts=self.contacts)
            out.update(contact_normal_model=model.normal,
                       contact_longitudinal_model=model.longitudinal,
                       contact_lateral_model=model.lateral)
        return out

    def _contact_forces(self) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's floor forces on the robot by contact slot (right, left, casters...).

        Returns:
            The normals ``(n,)`` [N] (push-apart, summed over a geom's contacts) and the
            tangential forces ``(n, 2)`` [N] along the platform's heading and its left.
        """
        mujoco, m, d = self._mujoco, self.model, self.data
        size = 2 + len(self._slot) - len(self.robot.wheel_ids)
        normals, tangential = np.zeros(size), np.zeros((size, 2))
        R = d.xmat[1].reshape(3, 3)
        norm = math.hypot(R[0, 0], R[1, 0])
        cos, sin = R[0, 0] / norm, R[1, 0] / norm
        force = np.zeros(6)
        for i in range(d.ncon):
            contact = d.contact[i]
            first, second = int(contact.geom[0]), int(contact.geom[1])
            if self._floor not in (first, second):
                continue
            robot_geom, sign = (second, 1.0) if first == self._floor else (first, -1.0)
            slot = self._slot.get(robot_geom)
            if slot is None:
                continue
            mujoco.mj_contactForce(m, d, i, force)
            normals[slot] += force[0]
            world = sign * contact.frame.reshape(3, 3).T.dot(force[:3])  # on the robot
            tangential[slot] += (cos * world[0] + sin * world[1],
                                 -sin * world[0] + cos * world[1])
        return normals, tangential

    # ------------------------------------------------------------------ output
    def save_xml(self, path: str | Path) -> Path:
        """Write the plant's MuJoCo model as an MJCF file that steps as the plant does.

        The file is MuJoCo's own XML of the model (``MjSpec.to_xml``) with every number
        MuJoCo compiled written in full (its writer keeps 6 digits: 0.707107 for a quaternion's
        1/sqrt 2): the placements, inertias, geometry, contact parameters, joint axes and the
        options, the timestep the plant steps with (``dt / substeps`` once a period is set)
        included. ``mujoco.MjModel.from_xml_path`` of it gives the plant's model, and equal
        controls step it as the plant's (the disturbances, pushed through ``xfrc_applied``,
        are not part of a model). Written whole or not at all.

        Args:
            path: The file to write (``.xml``).

        Returns:
            The path written.

        Raises:
            InvalidArgumentError: If ``path`` is something other than a regular file (a
                link, a directory, a FIFO) or its directory does not exist.
        """
        target = check_file_target(path, "save_xml path")
        spec, m = self._mjspec, self.model
        spec.option.timestep = float(m.opt.timestep)  # the writer leaves out default values
        root = ET.fromstring(spec.to_xml())
        _full_precision(root, spec, m)
        ET.indent(root)
        text = ET.tostring(root, encoding="unicode") + "\n"
        return atomic_write(target, lambda f: f.write(text.encode()))

    # ------------------------------------------------------------------ the native loop
    def native_spec(self) -> dict | None:
        """The native loop's MuJoCo plant: where MuJoCo's model and data are, how to read them.

        The core steps this plant's own model and data (after :meth:`reset`), through the
        library the ``mujoco`` module loaded; :meth:`native_observations` turns what it
        observed per sample into this plant's series.
        """
        if type(self) is not MuJoCoPlant:
            return None
        robot, m = self.robot, self.model
        joints = list(self._joint_address.items())
        right_left = list(robot.wheel_ids[::-1])
        slots = {f"wheel_{robot.model.names[j]}": i for i, j in enumerate(right_left)}
        geom_slot = [slots.get(name, 2 + int(name.split("_")[1]) if name.startswith("caster_")
                               else -1) for name in self._geom_names]
        bodies = [m.body(robot.model.names[robot.model.frames[frame].parentJoint] + "_body").id
                  for _, frame in self.disturbances]
        points = [np.array(robot.model.frames[frame].placement.translation)
                  for _, frame in self.disturbances]
        return {"mujoco": {
            "library": _library(self._mujoco), "model": m._address, "data": self.data._address,
            "substeps": self.parameters.substeps,
            "actuator_tau": [int(i) for i in self._actuator_order()],
            "joint_qpos": [int(qadr) for _, (qadr, _) in joints],
            "joint_idx_q": [robot.model.joints[j].idx_q for j, _ in joints],
            "joint_nq": [robot.model.joints[j].nq for j, _ in joints],
            "nu_dof": [int(i) for i in self._nu_dof],
            "wheel_body": [self._wheel_bodies[robot.wheel_ids.index(j)] for j in right_left],
            "wheel_dof": [int(self._joint_address[j][1]) for j in right_left],
            "wheel_radius": [robot.wheel_radius[robot.wheel_ids.index(j)] for j in right_left],
            "geom_slot": geom_slot, "floor_geom": self._geom_names.index("floor"),
            "normals": 2 + sum(name.startswith("caster_") for name in self._geom_names),
            "ee_site": self.data.site("ee").id, "bad_warnings": [int(k) for k in self._bad_kinds],
            "disturbance_body": bodies, "disturbance_point": points,
            # the model's contact forces: the robot with MuJoCo's inertias, its contact map
            "truth": self.truth_robot,
            "wrench_to_forces": (np.zeros((0, 6)) if self.contacts is None
                                 else np.array(self.contacts.wrench_to_forces))},
            "disturbances": [w.native_spec(robot) for w, _ in self.disturbances]}

    def set_period(self, dt: float) -> None:
        """Make MuJoCo's timestep ``dt / substeps`` (the native loop steps with it)."""
        if self._dt != dt:
            self.model.opt.timestep = dt / self.parameters.substeps
            self._dt = dt

    def native_observations(self, observed: np.ndarray) -> dict[str, np.ndarray]:
        """This plant's series from the native loop's observations ``(samples, columns)``."""
        n = 2 + sum(name.startswith("caster_") for name in self._geom_names)
        out = {"slip_lateral": observed[:, 0], "slip_longitudinal": observed[:, 1:3],
               "contact_normal": observed[:, 3:3 + n],
               "contact_longitudinal": observed[:, 3 + n:5 + n],
               "contact_lateral": observed[:, 5 + n:7 + n], "tilt": observed[:, 7 + n],
               "ee_world": observed[:, 8 + n:11 + n]}
        if self.contacts is not None:  # the model's: [f_long R L, f_lat R L, normals]
            model = observed[:, 11 + n:]
            out.update(contact_longitudinal_model=model[:, 0:2],
                       contact_lateral_model=model[:, 2:4], contact_normal_model=model[:, 4:])
        return out

    def checks(self) -> dict:
        """MuJoCo's warnings during the run, and what the plant adds to the model."""
        return {"mujoco_warnings": len(_WARNINGS), "mismatch": self.mismatch,
                "mujoco": {k: (list(v) if isinstance(v, tuple) else v)
                           for k, v in self.parameters.__dict__.items()}}
