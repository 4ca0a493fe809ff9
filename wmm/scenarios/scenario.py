"""A scenario: robot, initial state, trajectory, task stack, controller options, duration.

A :class:`Scenario` is a recipe; :meth:`Scenario.setup` makes it concrete (:class:`Setup`)
and :meth:`Scenario.run` runs it with a law found by name through :mod:`wmm.registry`.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from wmm import paper, registry
from wmm.control.controller import Controller
from wmm.exceptions import InvalidArgumentError
from wmm.sim.perturbations import Perturbations
from wmm.tasks import TaskStack

if TYPE_CHECKING:
    from wmm.io.result import Result
    from wmm.model.robot import MobileManipulator
    from wmm.trajectories import Trajectory


def _law_check(value: object) -> str | None:
    if isinstance(value, type) and issubclass(value, Controller):
        return None
    return (f"is {value!r}, not a controller class (a subclass of wmm.control.Controller, "
            "built as cls(robot, trajectory, tasks=..., **gains))")


def controller_class(name: str) -> type[Controller]:
    """Return the law registered as ``name`` (or named ``module:attr``).

    Raises:
        wmm.registry.RegistryError: An unknown name, an import that fails, or an object
            that is not a controller class.
    """
    return registry.get("controllers", name, _law_check)


def _names_class(name: str, cls: type) -> bool:
    """Whether ``name`` names the law ``cls`` (a name that does not resolve names none)."""
    try:
        return controller_class(name) is cls
    except registry.RegistryError:
        return False


def default_transient(transient: float, duration: float) -> float:
    """The after-transient window's start for a run: the scenario's, within the run's first half.

    ``min(transient, duration / 2)``: a run shorter than twice the scenario's transient still
    has its second half after the transient, so its ``*_after_transient`` metrics are never
    empty.

    Args:
        transient: The scenario's start of the window [s]
            (:attr:`wmm.scenarios.Scenario.transient`).
        duration: The run's length [s].

    Returns:
        The start of the window [s].
    """
    return min(transient, duration / 2)


#: A law's arguments that a scenario gives, not its user.
_GIVEN = ("self", "robot", "trajectory", "tasks")


def law_parameters(law: type[Controller]) -> dict[str, inspect.Parameter]:
    """A law's keyword parameters (its gains and options), by name.

    Followed up the class's bases while an ``__init__`` passes ``**options`` on, so a
    variant's parameters include those of the law it extends.
    """
    out: dict[str, inspect.Parameter] = {}
    for cls in law.__mro__:
        init = cls.__dict__.get("__init__")
        if init is None:
            continue
        forwards = False
        for name, parameter in inspect.signature(init).parameters.items():
            if parameter.kind is inspect.Parameter.VAR_KEYWORD:
                forwards = True
            elif parameter.kind is not inspect.Parameter.VAR_POSITIONAL and name not in _GIVEN:
                out.setdefault(name, parameter)
        if not forwards:
            break
    return out


def check_law_parameters(name: str, law: type[Controller], parameters: dict) -> None:
    """Refuse parameters the law's signature lacks, naming the law and the parameter.

    Raises:
        InvalidArgumentError: A parameter the law does not take.
    """
    known = law_parameters(law)
    for key in parameters:
        if key not in known:
            raise InvalidArgumentError(
                f"{key}: law {name!r} has no parameter {key!r}; its parameters are "
                f"{', '.join(known) or 'none'}")


def takes(law: Callable[..., Controller], parameter: str) -> bool:
    """Whether a law's constructor takes ``parameter`` (by name)."""
    try:
        return parameter in inspect.signature(law).parameters
    except (TypeError, ValueError):
        return False


def uses_effort_limit(law: Callable[..., Controller]) -> bool:
    """Whether a law takes the actuators' effort limits (``effort_limit=``).

    Such laws use them for anti-windup, to know the torque the motors really give, or (the
    ``qp`` law) as the torque bounds they respect.
    """
    return takes(law, "effort_limit")


class Setup(NamedTuple):
    """A scenario made concrete: what ``wmm.simulate`` and a controller need.

    Attributes:
        robot: The robot.
        q0: Initial configuration ``(nq,)``.
        nu0: Initial independent velocities ``(nu_size,)``.
        trajectory: The reference of the stack's position rows.
        tasks: The task stack (unbound).
    """

    robot: MobileManipulator
    q0: np.ndarray
    nu0: np.ndarray
    trajectory: Trajectory
    tasks: TaskStack


@dataclass(frozen=True)
class Scenario:
    """A named experiment.

    Attributes:
        name: Its name, e.g. ``paper-line``.
        description: One line on what it shows.
        robot: Builds the robot.
        initial: The initial paper coordinates ``qp0`` of a robot (velocities are zero).
        trajectory: Builds the reference.
        tasks: Builds the task stack of a robot.
        controller_options: Extra keyword arguments per controller name (e.g. a posture);
            those under ``"*"`` go to every law whose signature takes them.
        duration: Length of the run [s].
        dt: Control period [s].
        transient: Start of the after-transient window of the summary [s].
        bounds: Error bounds after the transient by task name [task units], where a source
            gives them (the paper).
        effort_limit: The actuators' effort limits (``"urdf"``, a number or one per ``nu``
            entry [N m, N]) or None: a run's motors saturate there unless its perturbations
            say otherwise, and the laws that take ``effort_limit`` are told them.
    """

    name: str
    description: str
    robot: Callable[[], MobileManipulator]
    initial: Callable[[MobileManipulator], np.ndarray]
    trajectory: Callable[[], Trajectory]
    tasks: Callable[[MobileManipulator], TaskStack] = paper.paper_stack
    controller_options: Callable[[MobileManipulator], Mapping[str, dict]] = (
        lambda robot: {})
    duration: float = 40.0
    dt: float = 1e-3
    transient: float = 10.0
    bounds: Mapping[str, float] = field(default_factory=dict)
    effort_limit: object = None

    def setup(self, robot: MobileManipulator | None = None) -> Setup:
        """Return the robot (built, or the one given), initial state, trajectory and tasks."""
        robot = robot if robot is not None else self.robot()
        q0 = paper.q_from_paper(robot, self.initial(robot))
        return Setup(robot, q0, np.zeros(robot.nu_size), self.trajectory(), self.tasks(robot))

    def controller(self, name: str = "computed-torque", setup: Setup | None = None,
                   model: MobileManipulator | None = None, **overrides: object) -> Controller:
        """Return controller ``name`` of this scenario (its options, then ``overrides``).

        Args:
            name: A registered law (:mod:`wmm.registry`) or ``module:attr``.
            setup: The scenario's setup (built when None).
            model: The controller's own robot model, when it differs from the truth.
            overrides: Gains and options passed to the controller.
        """
        # built as law(robot, trajectory, tasks=..., **options): the laws' contract
        law: Callable[..., Controller] = controller_class(name)
        setup = setup if setup is not None else self.setup()
        robot = model if model is not None else setup.robot
        options = {**self.options_for(name, robot), **overrides}
        if self.effort_limit is not None and uses_effort_limit(law):
            options.setdefault("effort_limit", self.effort_limit)
        if takes(law, "dt"):  # a law planning over the control period (qp's joint limits)
            options.setdefault("dt", self.dt)
        return law(robot, setup.trajectory, tasks=setup.tasks, **options)

    def options_for(self, name: str, robot: MobileManipulator) -> dict:
        """The options this scenario gives law ``name`` on ``robot``.

        Those under ``"*"`` that the law's signature takes, then those under its name, or
        under another name of the same class (``impedance`` and ``mylab.laws:Impedance``).
        """
        table = self.controller_options(robot)
        cls = controller_class(name)
        known = law_parameters(cls)
        shared = {key: value for key, value in table.get("*", {}).items() if key in known}
        own = table.get(name)
        if own is None:
            own = next((values for key, values in table.items()
                        if key not in ("*", name) and _names_class(key, cls)), {})
        return {**shared, **own}

    def meta(self) -> dict:
        """The scenario's entries for a result's metadata (name, bounds)."""
        return {"scenario": self.name, "bounds": dict(self.bounds)}

    def run(self, controller: str = "computed-torque", perturbations: Perturbations | None = None,
            plant: str = "model", plant_options: dict | None = None,
            duration: float | None = None, dt: float | None = None,
            gains: dict | None = None, setup: Setup | None = None, plants: dict | None = None,
            **simulate_options: Any) -> Result:
        """Run this scenario with a controller on a perturbed plant; return the result.

        The controller keeps the scenario's nominal robot; the plant simulates the true one
        (``perturbations.mismatch``). The motors saturate at the perturbations' effort limits,
        or the scenario's when those give none. The laws that take ``effort_limit``
        (integral, observer, adaptive: anti-windup and the torque the motors really give; qp:
        its torque bounds) are told them, and a law that takes ``dt`` the run's period. The
        run's status says how it ended (no exception for a run that stops early, unless
        ``raise_on_failure=True`` is passed).

        Args:
            controller: A registered law (:mod:`wmm.registry`) or ``module:attr``.
            perturbations: What departs from the ideal run (nothing when None).
            plant: ``"model"`` or ``"mujoco"``.
            plant_options: Options of the MuJoCo plant (``friction``, ``wheel_mass``...).
            duration: Length [s]; the scenario's when None.
            dt: Control period [s]; the scenario's when None.
            gains: Keyword arguments of the controller (its gains).
            setup: The scenario's setup, when already built (its robot is reused).
            plants: A cache of plants to reuse across runs (see ``Perturbations.parts``).
            **simulate_options: Further arguments of ``wmm.simulate``.
        """
        from wmm.sim.loop import simulate

        perturbations = perturbations if perturbations is not None else Perturbations()
        if perturbations.effort_limit is None and self.effort_limit is not None:
            perturbations = replace(perturbations, effort_limit=self.effort_limit)
        setup = setup if setup is not None else self.setup()
        options = dict(gains or {})
        law_class = controller_class(controller)
        if uses_effort_limit(law_class) and perturbations.effort_limit is not None:
            options.setdefault("effort_limit", perturbations.effort_limit)
        if takes(law_class, "dt"):
            options.setdefault("dt", self.dt if dt is None else dt)
        law = self.controller(controller, setup, **options)
        parts = perturbations.parts(setup.robot, plant, plant_options, plants)
        simulate_options.setdefault("raise_on_failure", False)
        meta = {**self.meta(), "perturbations": perturbations.describe(),
                **simulate_options.pop("meta", {})}
        return simulate(parts.truth, law, setup.q0, setup.nu0,
                        self.duration if duration is None else duration,
                        self.dt if dt is None else dt, plant=parts.plant, sensor=parts.sensor,
                        actuator=parts.actuator, meta=meta, **simulate_options)
