"""The native core: the same terms, laws, model plant and closed loop, compiled (C++).

``wmm._native`` is a nanobind extension built by ``pip install`` against the pin wheel's
libpinocchio (``src/native``, ``CMakeLists.txt``). This module is its typed Python API: it
describes a robot, a task stack, a trajectory, a law and the loop's parts to the extension,
validates every argument the way the Python path does, and says, for any run, whether the
native loop implements it (:func:`unsupported`). The Python path stays the reference: the
tests compare the two function by function.

Built without a compiler (``pip install -e . --config-settings=cmake.define.WMM_NATIVE=OFF``)
the extension is absent, :data:`AVAILABLE` is False, and the Python path serves everything.
"""

from __future__ import annotations

import contextlib
import dataclasses
import threading
from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np

from wmm._validation import as_vector
from wmm.control.controller import Controller
from wmm.exceptions import InvalidArgumentError
from wmm.sim.actuators import Actuator, Motors
from wmm.sim.plants.base import Plant
from wmm.sim.plants.model import ModelPlant
from wmm.sim.sensors import Sensor
from wmm.tasks import TaskStack

if TYPE_CHECKING:
    from wmm.sim.law import NativeLaw
    from wmm.specs import LawSpec, TaskSpec, TrajectorySpec

try:
    import wmm._native as _native  # as a module, for the type checker too
except ImportError as exc:  # built with WMM_NATIVE=OFF, or no compiler at install
    _native = None
    REASON = f"needs the native core, which is not built ({exc})"
else:
    REASON = ""
#: Whether the native core is built and importable.
AVAILABLE = _native is not None

_SUPPORTED_JOINTS = {"JointModelPlanar", "JointModelRX", "JointModelRY", "JointModelRZ",
                     "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelPX",
                     "JointModelPY", "JointModelPZ", "JointModelRevoluteUnaligned",
                     "JointModelRevoluteUnboundedUnaligned", "JointModelPrismaticUnaligned"}


class Unsupported(Exception):
    """The native core does not implement this (the message says what)."""


# --------------------------------------------------------------------------- descriptions
def _spec(class_name: str, /, **fields: object):
    """A ``_native.<class_name>`` with ``fields`` set; a value it cannot take is refused."""
    spec = getattr(_native, class_name)()
    for name, value in fields.items():
        setattr(spec, name, value)
    return spec


def model_spec(robot) -> _native.ModelSpec:
    """Describe a robot's model joint by joint and frame by frame, with S and its arm."""
    model = robot.model
    joints = []
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname()
        if kind not in _SUPPORTED_JOINTS:
            raise Unsupported(f"has no joint of type {kind} ({model.names[j]!r})")
        placement, inertia = model.jointPlacements[j], model.inertias[j]
        axis = (np.array(model.joints[j].extract().axis, dtype=float) if "Unaligned" in kind
                else np.array([0.0, 0.0, 1.0]))
        joints.append(_spec("JointSpec", kind=kind, name=model.names[j],
                            parent=int(model.parents[j]), rotation=np.array(placement.rotation),
                            translation=np.array(placement.translation), axis=axis,
                            mass=float(inertia.mass), lever=np.array(inertia.lever),
                            inertia=np.array(inertia.inertia)))
    frames = [_spec("FrameSpec", name=f.name, parent_joint=int(f.parentJoint),
                    parent_frame=int(f.parentFrame), type=int(f.type),
                    rotation=np.array(f.placement.rotation),
                    translation=np.array(f.placement.translation)) for f in model.frames[1:]]
    arm = [model.joints[j] for j in robot.arm_joint_ids]
    after_root = [model.joints[j] for j in range(2, model.njoints)]
    return _spec("ModelSpec", joints=joints, frames=frames, gravity=np.array(model.gravity.linear),
                 S=np.array(robot.S_matrix), arm_idx_q=[a.idx_q for a in arm],
                 arm_nq=[a.nq for a in arm], joint_idx_q=[a.idx_q for a in after_root],
                 joint_nq=[a.nq for a in after_root])


def _typed(spec: TaskSpec | TrajectorySpec | LawSpec, kinds: object = None):
    """The core's typed structure of a description of :mod:`wmm.specs` (same name, fields)."""
    fields = {}
    for field in dataclasses.fields(spec):
        value = getattr(spec, field.name)
        if value is None:
            continue  # the core's default: none
        if field.name == "kind":
            value = getattr(kinds, value)
        elif isinstance(value, tuple):
            value = [int(v) for v in value]
        fields[field.name] = value
    return _spec(type(spec).__name__, **fields)


def _described(part: object, what: str):
    """``part.native_spec()``, or :class:`Unsupported` naming the part when it has none."""
    describe = getattr(part, "native_spec", None)
    spec = describe() if callable(describe) else None
    if spec is None:
        name = getattr(part, "name", None) if what == "law" else None
        raise Unsupported(f"has no {what} {name or repr(part)}"
                          + (" (computed torque, integral, observer and qp only)"
                             if what == "law" else ""))
    return spec


def task_specs(stack: TaskStack) -> list[_native.TaskSpec]:
    """Describe a bound stack's tasks, in order (each through its ``native_spec``)."""
    return [_typed(_described(task, "task"), _native.TaskKind) for task in stack.tasks]


def trajectory_spec(trajectory) -> _native.TrajectorySpec:
    """Describe a trajectory through its ``native_spec`` (None: no reference)."""
    if trajectory is None:
        return _spec("TrajectorySpec", kind=_native.TrajectoryKind.none)
    describe = getattr(trajectory, "native_spec", None)
    if not callable(describe):
        raise Unsupported(f"has no trajectory {type(trajectory).__name__} (a Python callable)")
    return _typed(describe(), _native.TrajectoryKind)


def runs_in_python(controller) -> bool:
    """Whether the native loop calls this law in Python: it has no native description.

    Such a law gets, once per period, a state whose terms (``Hbar``, ``Cbar nu + Gbar``,
    ``Gbar``, and its stack's) were computed in C++ (:func:`wmm.sim.law.native_callback`).
    """
    describe = getattr(controller, "native_spec", None)
    return not callable(describe) or describe() is None


def law_spec(controller) -> _native.LawSpec:
    """Describe a law through its ``native_spec``, with its gains and limits as they are now.

    A law that runs in Python (:func:`runs_in_python`) gets a stand-in the core never calls.
    """
    if runs_in_python(controller):
        ones = np.ones(controller.tasks.dim)
        return _spec("LawSpec", kind=_native.LawKind.computed_torque, kp=ones, kd=ones,
                     max_condition=float(controller.robot.max_condition))
    return _typed(_described(controller, "law"), _native.LawKind)


def _control_specs(controller) -> tuple:
    """The tasks, the trajectory and the law as ``controller`` has them now.

    Described again for every run and every reset: a controller's gains, its tasks' targets
    and its stack's trajectory are plain attributes a user may change between runs.
    """
    tasks = controller.tasks
    return task_specs(tasks), trajectory_spec(tasks.trajectory), law_spec(controller)


#: Guards every controller's pools of engines (taken and given back by concurrent runs).
_LOCK = threading.Lock()


class _Engines:
    """The native engines of one controller on one plant robot, lent to one run at a time.

    An engine holds the law's state, its stacks' and its plant's, which a run changes while
    other threads run (the interpreter's lock released, or handed over while a law written in
    Python runs): two runs of one controller in two threads must not share one. A run
    borrows an idle engine (:func:`_borrowed`), or a new one when every engine is busy, and
    gives it back; a single thread reuses one engine run after run. The robots' descriptions
    are built once, with the pool; the control part is the one each run takes.
    """

    def __init__(self, controller, plant_robot) -> None:
        self.plant_robot = plant_robot
        self.models = (model_spec(controller.robot), model_spec(plant_robot))
        self.idle: list = []
        self.built = 0

    def take(self, control: tuple):
        """Return an idle engine or a new one, configured with ``control`` (_control_specs)."""
        with _LOCK:
            engine = self.idle.pop() if self.idle else None
        if engine is None:
            engine = _native.Engine(*self.models, *control)
            with _LOCK:
                self.built += 1
            return engine
        try:
            engine.configure(*control)
        except BaseException:
            self.give_back(engine)
            raise
        return engine

    def give_back(self, engine) -> None:
        """Make ``engine`` idle again."""
        with _LOCK:
            self.idle.append(engine)


def _engines(controller, plant_robot) -> _Engines:
    """The pool of ``controller``'s engines on ``plant_robot`` (kept on the controller)."""
    key = id(plant_robot)
    with _LOCK:
        cache = controller.__dict__.setdefault("_native_engines", {})
        pool = cache.get(key)
        if pool is not None and pool.plant_robot is plant_robot:
            return pool
    pool = _Engines(controller, plant_robot)  # Unsupported, outside the lock
    with _LOCK:
        current = cache.get(key)
        if current is not None and current.plant_robot is plant_robot:
            return current  # another thread's, built meanwhile
        cache[key] = pool
    return pool


def _engine(controller, plant_robot):
    """Return an engine of ``controller`` on ``plant_robot`` for the caller's use alone."""
    return _engines(controller, plant_robot).take(_control_specs(controller))


@contextlib.contextmanager
def _borrowed(controller, plant_robot, control: tuple) -> Iterator:
    """Lend an engine of ``controller`` on ``plant_robot``, configured with ``control``."""
    pool = _engines(controller, plant_robot)
    engine = pool.take(control)
    try:
        yield engine
    finally:
        pool.give_back(engine)


def unsupported(controller, robot, plant: Plant, sensor: Sensor, actuator: Actuator,
                mode: str) -> str | None:
    """Why the native loop cannot run this combination, or None when it can.

    Each part says whether the core implements it (its ``native_spec`` is not None).
    """
    if not AVAILABLE:
        return REASON
    if mode not in ("zoh", "continuous"):
        return f"runs modes 'zoh' and 'continuous' only, not {mode!r}"
    for part, what in ((plant, "plant"), (sensor, "sensor"), (actuator, "actuator")):
        if part.native_spec() is None:
            return f"has no {what} {type(part).__name__}" + (
                " (the model and MuJoCo plants only)" if what == "plant" else "")
    why = _plant_unsupported(plant, robot)
    if why is not None:
        return why
    if (not isinstance(controller, Controller) or getattr(controller, "tasks", None) is None
            or controller.robot is None):  # a function with such attributes is still one
        return "runs task-space laws only, not a plain function"
    if mode == "continuous" and runs_in_python(controller):
        return ("runs mode 'continuous' with the laws it implements only, not one written in "
                "Python")
    try:
        pool = _engines(controller, robot)
        control = _control_specs(controller)  # as it is now: refused here when unsupported
        if not pool.built:  # the first engine, built now
            pool.give_back(pool.take(control))
    except Unsupported as exc:
        return str(exc)
    return None


def _plant_unsupported(plant: Plant, robot) -> str | None:
    """Why the core cannot step this plant, or None when it can.

    A model plant of another robot than the run's (the core's plant is the run's robot), a
    MuJoCo plant the core was built without, or of another version.
    """
    if isinstance(plant, ModelPlant) and plant.robot is not robot:
        return (f"steps a model plant of the run's own robot only, not of another robot "
                f"({plant.robot.name!r})")
    spec = plant.native_spec()
    if spec is None or "mujoco" not in spec:
        return None
    if not _native.mujoco_compiled():
        return "has no MuJoCo plant (the core was built without MuJoCo's headers)"
    import mujoco

    if mujoco.mj_version() != _native.mujoco_header_version():
        return (f"has no MuJoCo plant of version {mujoco.mj_version()} (the core was built "
                f"with MuJoCo {_native.mujoco_header_version()})")
    return None


# --------------------------------------------------------------------------- per state
class NativeController:
    """A controller's terms and law, and a model plant, in C++, one state at a time.

    It takes the controller's description (gains, tasks, trajectory) when built and at each
    :meth:`reset` (not at each call: a call costs a few microseconds).

    Args:
        controller: Computed torque, its integral law or its observer, on a task stack.
        plant_robot: The robot of the plant (the controller's when None).

    Raises:
        Unsupported: If the native core lacks the law, a task or the trajectory.
        InvalidArgumentError: On malformed states, as the Python path.
    """

    def __init__(self, controller, plant_robot=None) -> None:
        if not AVAILABLE:
            raise Unsupported(REASON)
        if runs_in_python(controller):  # the loop calls such a law; one state has no loop
            raise Unsupported(f"has no law {getattr(controller, 'name', controller)!r} one "
                              "state at a time (it runs in Python)")
        self.controller = controller
        self.robot = controller.robot
        self.plant_robot = plant_robot if plant_robot is not None else controller.robot
        self.engine = _engine(controller, self.plant_robot)  # its own: no run shares it

    def control_terms(self, q: np.ndarray, nu: np.ndarray, t: float):
        """Return ``(Hbar, Cbar nu + Gbar, TaskTerms)`` at ``(q, nu)`` and time ``t``."""
        from wmm.tasks import TaskTerms

        H, h, value, target, error, rate, J, drift = self._checked(
            self.engine.control_terms, self.robot, q, nu, float(t))
        return H, h, TaskTerms(value, target, error, rate, J, drift)

    def torque(self, q: np.ndarray, nu: np.ndarray, t: float) -> np.ndarray:
        """Return the law's torques at ``(q, nu)`` and ``t`` (stateful laws: call reset)."""
        try:  # the direct call first: the wrapper costs a tenth of the step
            return self.engine.torque(q, nu, t)
        except (TypeError, InvalidArgumentError):
            return self._checked(self.engine.torque, self.robot, q, nu, float(t))

    def reset(self) -> None:
        """Reset the law's state (an integrator, an observer).

        The engine takes the controller's description (gains, tasks, trajectory) as it is now.
        """
        self.engine.configure(*_control_specs(self.controller))

    def forward_dynamics(self, q: np.ndarray, nu: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Return the plant's ``nudot``."""
        return self._checked(self.engine.forward_dynamics, self.plant_robot, q, nu, tau=tau)

    def rk4_step(self, q: np.ndarray, nu: np.ndarray, tau: np.ndarray, dt: float,
                 t: float = 0.0, disturbances=()) -> tuple[np.ndarray, np.ndarray]:
        """Return one RK4 step of the model plant under held torques."""
        return self._checked(self.engine.rk4_step, self.plant_robot, q, nu, float(t),
                             float(dt), _disturbances(self.plant_robot, disturbances), tau=tau)

    @staticmethod
    def _checked(method, robot, q, nu, *rest, tau=None):
        """Call ``method(q, nu[, tau], *rest)``, with the Python path's messages on refusal.

        The core checks the arrays (shapes, finite values, cos/sin pairs); when it refuses
        them, the Python path's checks run and raise their own message.
        """
        head = (q, nu) if tau is None else (q, nu, tau)
        try:
            return method(*head, *rest)
        except (TypeError, InvalidArgumentError):
            q, nu = robot.check_state(q, nu)
            head = (q, nu) if tau is None else (q, nu, as_vector("tau", tau, robot.nu_size))
            return method(*head, *rest)


def _disturbances(robot, wrenches) -> list[_native.DisturbanceSpec]:
    return [_spec("DisturbanceSpec", **w.native_spec(robot)) for w in wrenches]


# --------------------------------------------------------------------------- the loop
def run(robot, controller, plant: Plant, sensor: Sensor, actuator: Actuator,
        q: np.ndarray, nu: np.ndarray, steps: int, dt: float, limits, shared: bool,
        law: NativeLaw | None = None, continuous: bool = False
        ) -> tuple[_native.RunOutput, BaseException | None]:
    """Run the closed loop in C++; return its record.

    The run takes the controller's description as it is now (_control_specs). The sensor's
    noise is drawn in Python (``sensor.reset``) so both loops see the same. With ``law`` (a
    law written in Python, :func:`wmm.sim.law.native_callback`), the core calls it once per
    period and holds the interpreter's lock for the run (the interpreter hands it to other
    threads while the law's code runs); the record's status ``law-raised`` then says it
    raised, and the exception returned beside the record is what it raised. ``continuous``
    evaluates the law in every RK4 stage (mode ``"continuous"``: the model plant, exact parts,
    a law the core implements).
    """
    if sensor.exact is False:
        sensor.reset(steps, dt)
    actuator.reset(steps, dt)
    plant_part, sensor_part, actuator_part = (plant.native_spec(), sensor.native_spec(),
                                              actuator.native_spec())
    # each part has one: unsupported() said so
    assert plant_part is not None and sensor_part is not None and actuator_part is not None
    parts = {**plant_part, **sensor_part, **actuator_part}
    parts["disturbances"] = [_spec("DisturbanceSpec", **d) for d in parts["disturbances"]]
    if "mujoco" in parts:  # the plant's own model and data, stepped at dt / substeps
        getattr(plant, "set_period")(float(dt))  # noqa: B009 - the MuJoCo plant's own
        mujoco = dict(parts["mujoco"])
        mujoco["truth"] = model_spec(mujoco["truth"])
        parts["mujoco"] = _spec("MujocoSpec", **mujoco)
    spec = _spec("RunSpec", steps=int(steps), dt=float(dt), q0=np.array(q), nu0=np.array(nu),
                 max_torque=float(limits.max_torque), max_rate=float(limits.max_rate),
                 max_distance=float(limits.max_distance), shared=bool(shared),
                 continuous=bool(continuous), **parts)
    raised = None
    with _borrowed(controller, robot, _control_specs(controller)) as engine:
        if law is None:
            out = engine.run(spec)
        else:
            out, raised = engine.run_with_law(spec, law)
    if isinstance(plant, ModelPlant):
        plant.max_lateral_velocity = out.max_lateral_velocity
    if isinstance(actuator, Motors):
        actuator.saturated_steps = out.saturated_steps
    return out, raised


def check_shapes(name: str, array: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Return ``array`` as a C-contiguous float64 array of ``shape``, or raise naming it."""
    try:
        out = np.ascontiguousarray(array, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name}: expected real numbers of shape {shape}") from exc
    if out.shape != shape:
        raise InvalidArgumentError(f"{name}: expected shape {shape}, got {out.shape}")
    if not np.all(np.isfinite(out)):
        raise InvalidArgumentError(f"{name}: expected finite values")
    return out


__all__ = ["AVAILABLE", "REASON", "NativeController", "Unsupported", "run", "unsupported"]
