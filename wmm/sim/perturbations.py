"""Everything a run can be perturbed by, in one place, and the loop parts it makes.

:class:`Perturbations` gathers the model mismatch (:mod:`wmm.sim.mismatch`), the actuators
(saturation, rate limit, lag: :class:`wmm.sim.actuators.Motors`), the sensors (noise,
quantization, delay: :class:`wmm.sim.sensors.RobotSensor`) and the disturbances
(:mod:`wmm.sim.disturbances`). Every field defaults to "off"; random ones take a seed.
:meth:`Perturbations.parts` turns them, for a nominal robot and a plant name, into the true
robot, the plant, the sensor and the actuator that ``wmm.simulate`` takes.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

from wmm import registry
from wmm.exceptions import InvalidArgumentError
from wmm.sim.actuators import Actuator, ExactActuator, Motors
from wmm.sim.disturbances import Wrench
from wmm.sim.mismatch import Mismatch
from wmm.sim.sensors import ExactSensor, RobotSensor, Sensor

if TYPE_CHECKING:
    from wmm.model.robot import MobileManipulator
    from wmm.sim.plants import Plant

#: The built-in plants (``wmm.registry.names("plants")`` lists every registered one).
PLANTS = ("model", "mujoco")


def _plant_check(value: object) -> str | None:
    from wmm.sim.plants.base import Plant

    if isinstance(value, type) and issubclass(value, Plant):
        return None
    return (f"is {value!r}, not a plant class (a subclass of wmm.sim.plants.Plant, built as "
            "cls(robot, disturbances=(), **plant_options))")


def plant_class(name: str) -> type[Plant]:
    """Return the plant registered as ``name`` (or named ``module:attr``).

    A plant class is built as ``cls(robot, disturbances=(), **plant_options)``.

    Raises:
        wmm.registry.RegistryError: An unknown name (the known ones listed), an import that
            fails (naming the module, the attribute and the error), or an object that is not
            a plant class.
    """
    if not isinstance(name, str):
        raise InvalidArgumentError(f"plant: expected a plant's name, got {name!r}")
    return registry.get("plants", name, _plant_check)


def check_plant_options(name: str, cls: Callable[..., Any], options: dict) -> None:
    """Refuse options that the plant's constructor does not take, naming them.

    Raises:
        InvalidArgumentError: An option the signature lacks (a ``**options`` takes any).
    """
    if not options:
        return
    parameters = inspect.signature(cls).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values()):
        return
    known = [key for key, p in parameters.items() if key not in ("robot", "disturbances")
             and p.kind is not inspect.Parameter.VAR_POSITIONAL]
    unknown = sorted(key for key in options if key not in known)
    if unknown:
        takes = f"it takes {', '.join(known)}" if known else "it takes none"
        raise InvalidArgumentError(f"plant_options: the {name} plant has no option "
                                   f"{', '.join(map(repr, unknown))}; {takes}")


class Parts(NamedTuple):
    """The loop's parts for one perturbed run.

    Attributes:
        truth: The true robot (the plant's; the controller keeps the nominal one).
        plant: The plant simulating the truth.
        sensor: What the controller sees.
        actuator: What the plant receives.
    """

    truth: MobileManipulator
    plant: Plant
    sensor: Sensor
    actuator: Actuator


@dataclass(frozen=True)
class Perturbations:
    """How a run departs from the ideal one; every default is "off".

    Attributes:
        mismatch: The true robot against the controller's model.
        effort_limit: Saturation: None, ``"urdf"`` or limits [N m].
        rate_limit: Torque rate limit [N m/s], or None.
        motor_lag: First-order motor time constant [s], or None.
        position_noise: Position noise sigma [m, rad].
        rate_noise: Rate noise sigma [rad/s, m/s].
        quantization: Encoder resolution [rad].
        delay: Measurement delay [control periods].
        seed: Seed of the noise.
        disturbances: Wrenches on the true robot's frames over time windows.
    """

    mismatch: Mismatch = field(default_factory=Mismatch)
    effort_limit: object = None
    rate_limit: float | None = None
    motor_lag: float | None = None
    position_noise: float = 0.0
    rate_noise: float = 0.0
    quantization: float = 0.0
    delay: int = 0
    seed: int = 0
    disturbances: tuple[Wrench, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.mismatch, Mismatch):
            raise InvalidArgumentError(f"mismatch: expected a wmm.sim.mismatch.Mismatch, got "
                                       f"{self.mismatch!r}")
        object.__setattr__(self, "disturbances", tuple(self.disturbances))
        for wrench in self.disturbances:
            if not isinstance(wrench, Wrench):
                raise InvalidArgumentError(f"disturbances: expected wmm.sim.disturbances.Wrench "
                                           f"objects, got {wrench!r}")
        if isinstance(self.effort_limit, (int, float)) and not (
                math.isfinite(self.effort_limit) and self.effort_limit > 0):
            raise InvalidArgumentError(f"effort_limit: expected a positive limit [N m], got "
                                       f"{self.effort_limit!r}")

    @property
    def actuated(self) -> bool:
        """Whether the actuators differ from exact ones."""
        return (self.effort_limit is not None or self.rate_limit is not None
                or self.motor_lag is not None)

    @property
    def sensed(self) -> bool:
        """Whether the sensor differs from an exact one."""
        return bool(self.position_noise or self.rate_noise or self.quantization or self.delay)

    def parts(self, robot: MobileManipulator, plant: str = "model",
              plant_options: dict | None = None, plants: dict | None = None) -> Parts:
        """Return the true robot, plant, sensor and actuator for the nominal ``robot``.

        Args:
            robot: The nominal robot (the controller's).
            plant: A registered plant (``"model"``, ``"mujoco"``, or one of
                ``wmm.registry.names("plants")``) or ``module:attr``: a class built as
                ``cls(robot, disturbances=(), **plant_options)``.
            plant_options: Keyword arguments of the plant (the MuJoCo plant's ``friction``...).
            plants: A cache of plants (and their true robots) to reuse across runs, keyed by
                the robot, plant, options, mismatch and disturbances; a plant restarts from
                scratch at each run's ``reset``. None builds a new one.

        Raises:
            InvalidArgumentError: A bad plant name or option, naming it (an unknown name or
                one that does not import: :class:`wmm.registry.RegistryError`).
        """
        cls: Callable[..., Plant] = plant_class(plant)  # built as cls(robot, disturbances...)
        if plant == "model" and plant_options:
            raise InvalidArgumentError(f"plant_options: the model plant takes none, got "
                                       f"{sorted(plant_options)}")
        check_plant_options(plant, cls, plant_options or {})
        # the robot itself (kept alive by the cache), not its id, which a new robot may reuse
        key = (robot, plant, repr(sorted((plant_options or {}).items())),
               repr(self.mismatch.describe()), self.disturbances)
        physics = plants.get(key) if plants is not None else None
        if physics is None:
            truth = self.mismatch.apply(robot)
            options: dict[str, Any] = dict(plant_options or {})
            physics = cls(truth, disturbances=self.disturbances, **options)
            if plants is not None:
                plants[key] = physics
        truth = physics.robot
        sensor = (RobotSensor(truth, self.position_noise, self.rate_noise, self.quantization,
                              self.delay, self.seed) if self.sensed else ExactSensor())
        actuator = (Motors(truth, self.effort_limit, self.rate_limit, self.motor_lag)
                    if self.actuated else ExactActuator())
        return Parts(truth, physics, sensor, actuator)

    def describe(self) -> dict:
        """A JSON-ready description."""
        return {"mismatch": self.mismatch.describe(), "effort_limit": self.effort_limit,
                "rate_limit": self.rate_limit, "motor_lag": self.motor_lag,
                "position_noise": self.position_noise, "rate_noise": self.rate_noise,
                "quantization": self.quantization, "delay": self.delay, "seed": self.seed,
                "disturbances": [{"frame": w.frame, "force": list(w.force),
                                  "torque": list(w.torque), "start": w.start, "end": w.end}
                                 for w in self.disturbances]}
