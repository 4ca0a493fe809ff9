"""Everything a run can be perturbed by, in one place, and the loop parts it makes.

:class:`Perturbations` gathers the model mismatch (:mod:`wmm.sim.mismatch`), the actuators
(saturation, rate limit, lag: :class:`wmm.sim.actuators.Motors`), the sensors (noise,
quantization, delay: :class:`wmm.sim.sensors.RobotSensor`) and the disturbances
(:mod:`wmm.sim.disturbances`). Every field defaults to "off"; random ones take a seed.
:meth:`Perturbations.parts` turns them, for a nominal robot and a plant name, into the true
robot, the plant, the sensor and the actuator that ``wmm.simulate`` takes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

from wmm.exceptions import InvalidArgumentError
from wmm.sim.actuators import Actuator, ExactActuator, Motors
from wmm.sim.disturbances import Wrench
from wmm.sim.mismatch import Mismatch
from wmm.sim.sensors import ExactSensor, RobotSensor, Sensor

if TYPE_CHECKING:
    from wmm.model.robot import MobileManipulator
    from wmm.sim.plants import Plant

PLANTS = ("model", "mujoco")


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
            plant: ``"model"`` or ``"mujoco"``.
            plant_options: Options of the MuJoCo plant.
            plants: A cache of plants (and their true robots) to reuse across runs, keyed by
                the robot, plant, options, mismatch and disturbances; a plant restarts from
                scratch at each run's ``reset``. None builds a new one.

        Raises:
            InvalidArgumentError: A bad plant name or option, naming it.
        """
        if plant not in PLANTS:
            raise InvalidArgumentError(f"plant: expected one of {PLANTS}, got {plant!r}")
        if plant == "model" and plant_options:
            raise InvalidArgumentError(f"plant_options: the model plant takes none, got "
                                       f"{sorted(plant_options)}")
        # the robot itself (kept alive by the cache), not its id, which a new robot may reuse
        key = (robot, plant, repr(sorted((plant_options or {}).items())),
               repr(self.mismatch.describe()), self.disturbances)
        physics = plants.get(key) if plants is not None else None
        if physics is None:
            truth = self.mismatch.apply(robot)
            if plant == "mujoco":
                from wmm.sim.plants.mujoco import MuJoCoPlant

                physics = MuJoCoPlant(truth, disturbances=self.disturbances,
                                      **(plant_options or {}))
            else:
                from wmm.sim.plants import ModelPlant

                physics = ModelPlant(truth, self.disturbances)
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
