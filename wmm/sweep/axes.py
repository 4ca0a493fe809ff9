"""The parameters a study can vary: gains, perturbations and plant options, by name.

Each :class:`Axis` knows its type, its admissible values, its units, which controllers it
applies to, and where its value goes in a run (a controller gain, a
:class:`~wmm.perturbations.Perturbations` field, a MuJoCo plant option). A run of a
controller that an axis does not apply to records the axis as missing (null), so that a
grid over ``ki`` does not repeat the computed-torque runs once per value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: The computed-torque family: the laws that take the task-space gains kp, kd [1/s^2, 1/s].
COMPUTED_TORQUE_FAMILY = ("computed-torque", "integral", "observer", "adaptive")


@dataclass(frozen=True)
class Axis:
    """One parameter of a study.

    Attributes:
        name: Its name in the spec and its column in the table.
        kind: ``"float"``, ``"int"`` or ``"limit"`` (a positive number or ``"urdf"``).
        lower: Smallest admissible value.
        strict: Whether ``lower`` itself is excluded.
        units: Units, for the docs and the report.
        target: Where the value goes: ``"gain"``, ``"mismatch"``, ``"payload"``,
            ``"perturbation"``, ``"disturbance"``, ``"seed"`` or ``"plant"``.
        option: The keyword it becomes (the name when empty).
        controllers: The controllers it applies to (all when empty).
        plants: The plants it applies to (all when empty).
        description: One line.
    """

    name: str
    kind: str
    lower: float
    strict: bool
    units: str
    target: str
    option: str = ""
    controllers: tuple[str, ...] = ()
    plants: tuple[str, ...] = ()
    description: str = ""

    @property
    def keyword(self) -> str:
        """The keyword argument the value becomes."""
        return self.option or self.name

    def applies(self, controller: str) -> bool:
        """Whether a run of ``controller`` uses this axis."""
        return not self.controllers or controller in self.controllers

    def check(self, value: object) -> str | None:
        """Return why ``value`` is not admissible, or None when it is."""
        if self.kind == "limit" and value == "urdf":
            return None
        if self.kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                return f"expected an integer, got {value!r}"
        elif isinstance(value, bool) or not isinstance(value, (int, float)):
            expected = "a number or \"urdf\"" if self.kind == "limit" else "a number"
            return f"expected {expected}, got {value!r}"
        if not math.isfinite(value):
            return f"expected a finite number, got {value!r}"
        if value < self.lower or (self.strict and value == self.lower):
            return f"expected {'>' if self.strict else '>='} {self.lower:g}, got {value!r}"
        return None


_CT = COMPUTED_TORQUE_FAMILY
_AXES = (
    Axis("kp", "float", 0.0, True, "1/s^2", "gain", controllers=_CT,
         description="task stiffness of the computed-torque family"),
    Axis("kd", "float", 0.0, True, "1/s", "gain", controllers=_CT,
         description="task damping of the computed-torque family"),
    Axis("ki", "float", 0.0, True, "1/s^3", "gain", controllers=("integral",),
         description="integral gain"),
    Axis("observer_gain", "float", 0.0, True, "1/s", "gain",
         controllers=("observer", "adaptive"), description="momentum observer bandwidth"),
    Axis("pd_kp", "float", 0.0, True, "N/m", "gain", option="kp", controllers=("pd-gravity",),
         description="PD + gravity stiffness"),
    Axis("pd_kd", "float", 0.0, True, "N s/m", "gain", option="kd",
         controllers=("pd-gravity",), description="PD + gravity damping"),
    Axis("rate_gain", "float", 0.0, True, "1/s", "gain", option="kp",
         controllers=("kinematic",), description="resolved-rate position gain"),
    Axis("velocity_gain", "float", 0.0, True, "N m s/rad", "gain", option="kd",
         controllers=("kinematic",), description="resolved-rate velocity gain"),
    Axis("payload", "float", 0.0, False, "kg", "payload", option="mass",
         description="unknown payload at the end effector"),
    Axis("payload_x", "float", -math.inf, False, "m", "payload",
         description="payload offset along the end effector's x"),
    Axis("payload_y", "float", -math.inf, False, "m", "payload",
         description="payload offset along the end effector's y"),
    Axis("payload_z", "float", -math.inf, False, "m", "payload",
         description="payload offset along the end effector's z"),
    Axis("mass_scale", "float", 0.0, True, "-", "mismatch",
         description="true masses and inertias over the model's"),
    Axis("inertia_scale", "float", 0.0, True, "-", "mismatch",
         description="true rotational inertias over the model's"),
    Axis("wheel_radius_error", "float", -1.0, True, "-", "mismatch",
         description="relative error of the wheel radius"),
    Axis("half_track_error", "float", -math.inf, False, "m", "mismatch",
         description="error of the half-track"),
    Axis("effort_limit", "limit", 0.0, True, "N m", "perturbation",
         description="torque saturation (a number, or \"urdf\")"),
    Axis("rate_limit", "float", 0.0, True, "N m/s", "perturbation",
         description="torque rate limit"),
    Axis("motor_lag", "float", 0.0, True, "s", "perturbation",
         description="first-order motor time constant"),
    Axis("position_noise", "float", 0.0, False, "m, rad", "perturbation",
         description="position noise sigma"),
    Axis("rate_noise", "float", 0.0, False, "rad/s", "perturbation",
         description="rate noise sigma"),
    Axis("quantization", "float", 0.0, False, "rad", "perturbation",
         description="encoder resolution"),
    Axis("delay", "int", 0, False, "periods", "perturbation",
         description="measurement delay"),
    Axis("seed", "int", 0, False, "-", "seed", description="seed of the sensor noise"),
    Axis("ee_force_x", "float", -math.inf, False, "N", "disturbance",
         description="world x force on the end effector"),
    Axis("ee_force_y", "float", -math.inf, False, "N", "disturbance",
         description="world y force on the end effector"),
    Axis("ee_force_z", "float", -math.inf, False, "N", "disturbance",
         description="world z force on the end effector"),
    Axis("disturbance_start", "float", 0.0, False, "s", "disturbance",
         description="when the end-effector force starts"),
    Axis("disturbance_end", "float", 0.0, True, "s", "disturbance",
         description="when it stops (never when absent)"),
    Axis("friction", "float", 0.0, True, "-", "plant", plants=("mujoco",),
         description="MuJoCo wheel-floor friction coefficient"),
    Axis("wheel_mass", "float", 0.0, True, "kg", "plant", plants=("mujoco",),
         description="MuJoCo wheel mass"),
    Axis("wheel_width", "float", 0.0, False, "m", "plant", plants=("mujoco",),
         description="MuJoCo wheel contact width (0: one contact point)"),
)

#: Every axis, by name.
AXES: dict[str, Axis] = {axis.name: axis for axis in _AXES}
