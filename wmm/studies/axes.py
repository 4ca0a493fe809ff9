"""The parameters a study can vary: gains, perturbations and plant options, by name.

Each :class:`Axis` knows its type, its admissible values, its units, which controllers it
applies to, and where its value goes in a run (a controller gain, a
:class:`~wmm.sim.perturbations.Perturbations` field, a MuJoCo plant option). A run of a
controller that an axis does not apply to records the axis as missing (null), so that a
grid over ``ki`` does not repeat the computed-torque runs once per value.

Every axis has a physical range, ``lower`` to ``upper``, checked for every value of a spec
before any run starts. The ranges are generous (far beyond any robot the scenarios model)
but finite: a value outside them makes every run fail (a payload of 1e308 kg overflows the
inertias, a delay of 1e12 periods overflows the native loop's counter) or measures nothing
(a saturation above the loop's torque ceiling of 1e6 N m never binds).

================== ==================== =========
axis               range                units
================== ==================== =========
kp                 (0, 1e+09]           1/s^2
kd                 (0, 1e+09]           1/s
ki                 (0, 1e+09]           1/s
observer_gain      (0, 1e+09]           1/s
pd_kp              (0, 1e+09]           N/m
pd_kd              (0, 1e+09]           N s/m
rate_gain          (0, 1e+09]           1/s
velocity_gain      (0, 1e+09]           1/s
payload            [0, 10000]           kg
payload_x          [-100, 100]          m
payload_y          [-100, 100]          m
payload_z          [-100, 100]          m
mass_scale         (0, 1000]            -
inertia_scale      (0, 1000]            -
wheel_radius_error (-1, 10]             -
half_track_error   [-10, 10]            m
effort_limit       (0, 1e+06] or "urdf" N m
rate_limit         (0, 1e+12]           N m/s
motor_lag          (0, 1000]            s
position_noise     [0, 10]              m, rad
rate_noise         [0, 1000]            rad/s
quantization       [0, 6.28319]         rad
delay              [0, 1e+07]           periods
seed               [0, 9.22337e+18]     -
ee_force_x         [-1e+06, 1e+06]      N
ee_force_y         [-1e+06, 1e+06]      N
ee_force_z         [-1e+06, 1e+06]      N
disturbance_start  [0, inf)             s
disturbance_end    (0, inf)             s
friction           (0, 100]             -
wheel_mass         (0, 1000]            kg
wheel_width        [0, 1]               m
================== ==================== =========

(6.28319 is 2 pi, one turn; 9.22337e+18 is 2^63 - 1, the largest TOML integer.) Two
ranges depend on the run, and the spec checks them too: a delay must be shorter than
the run (``duration / dt`` periods), and ``half_track_error`` must leave a positive
half-track ``b`` of the scenario's robot.
"""

from __future__ import annotations

import inspect
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

#: The computed-torque family: the laws that take the task-space gains kp, kd [1/s^2, 1/s].
COMPUTED_TORQUE_FAMILY = ("computed-torque", "integral", "observer", "adaptive")


@dataclass(frozen=True)
class Axis:
    """One parameter of a study.

    Attributes:
        name: Its name in the spec and its column in the table.
        kind: ``"float"``, ``"int"``, ``"limit"`` (a positive number or ``"urdf"``), and
            for a law's own parameters also ``"bool"``, ``"str"`` or ``"any"`` (a number, a
            boolean or a string: a parameter whose type the law does not say).
        lower: Smallest admissible value.
        strict: Whether ``lower`` itself is excluded.
        units: Units, for the docs and the report.
        target: Where the value goes: ``"gain"``, ``"mismatch"``, ``"payload"``,
            ``"perturbation"``, ``"disturbance"``, ``"seed"`` or ``"plant"``.
        option: The keyword it becomes (the name when empty).
        controllers: The controllers it applies to (all when empty).
        plants: The plants it applies to (all when empty).
        description: One line.
        upper: Largest admissible value (included).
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
    upper: float = math.inf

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
        if self.kind in ("bool", "str") or (self.kind == "any" and (
                isinstance(value, (bool, str)) or not isinstance(value, (int, float)))):
            return self._check_other(value)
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
        if value > self.upper:
            return f"expected <= {self.upper:g}, got {value!r}"
        return None

    def _check_other(self, value: object) -> str | None:
        """Why ``value`` does not suit a boolean, string or untyped axis, or None."""
        if self.kind == "bool":
            return None if isinstance(value, bool) else f"expected true or false, got {value!r}"
        if self.kind == "str":
            return None if isinstance(value, str) else f"expected a string, got {value!r}"
        if isinstance(value, (bool, str)):
            return None
        return f"expected a number, a boolean or a string, got {value!r}"

    @property
    def range(self) -> str:
        """Its admissible values in words, e.g. ``(0, 1e+04]`` (as the module's table)."""
        if self.kind in ("bool", "str", "any"):
            return {"bool": "true or false", "str": "a string",
                    "any": "a number, boolean or string"}[self.kind]
        upper = f"{self.upper:g}]" if math.isfinite(self.upper) else "inf)"
        text = f"{'(' if self.strict else '['}{self.lower:g}, {upper}"
        return f"{text} or \"urdf\"" if self.kind == "limit" else text

    @property
    def symmetric(self) -> bool:
        """Whether its range is ``[-a, a]`` (a normal draw may suit it)."""
        return self.lower == -self.upper


_CT = COMPUTED_TORQUE_FAMILY
#: The largest gain of a study, in the gain's units: far beyond any stable sampled loop.
GAIN_MAX = 1e9
#: The largest torque saturation [N m]: the loop's divergence ceiling (``max_torque``).
EFFORT_MAX = 1e6
#: The largest end-effector force [N].
FORCE_MAX = 1e6
_AXES = (
    Axis("kp", "float", 0.0, True, "1/s^2", "gain", controllers=_CT, upper=GAIN_MAX,
         description="task stiffness of the computed-torque family"),
    Axis("kd", "float", 0.0, True, "1/s", "gain", controllers=_CT, upper=GAIN_MAX,
         description="task damping of the computed-torque family"),
    Axis("ki", "float", 0.0, True, "1/s", "gain", controllers=("integral",),
         upper=GAIN_MAX, description="integral gain"),
    Axis("observer_gain", "float", 0.0, True, "1/s", "gain",
         controllers=("observer", "adaptive"), upper=GAIN_MAX,
         description="momentum observer bandwidth"),
    Axis("pd_kp", "float", 0.0, True, "N/m", "gain", option="kp", controllers=("pd-gravity",),
         upper=GAIN_MAX, description="PD + gravity stiffness"),
    Axis("pd_kd", "float", 0.0, True, "N s/m", "gain", option="kd",
         controllers=("pd-gravity",), upper=GAIN_MAX, description="PD + gravity damping"),
    Axis("rate_gain", "float", 0.0, True, "1/s", "gain", option="kp",
         controllers=("resolved-rate",), upper=GAIN_MAX,
         description="resolved-rate position gain"),
    Axis("velocity_gain", "float", 0.0, True, "1/s", "gain", option="kd",
         controllers=("resolved-rate",), upper=GAIN_MAX,
         description="resolved-rate velocity gain"),
    Axis("payload", "float", 0.0, False, "kg", "payload", option="mass", upper=1e4,
         description="unknown payload at the end effector"),
    Axis("payload_x", "float", -100.0, False, "m", "payload", upper=100.0,
         description="payload offset along the end effector's x"),
    Axis("payload_y", "float", -100.0, False, "m", "payload", upper=100.0,
         description="payload offset along the end effector's y"),
    Axis("payload_z", "float", -100.0, False, "m", "payload", upper=100.0,
         description="payload offset along the end effector's z"),
    Axis("mass_scale", "float", 0.0, True, "-", "mismatch", upper=1e3,
         description="true masses and inertias over the model's"),
    Axis("inertia_scale", "float", 0.0, True, "-", "mismatch", upper=1e3,
         description="true rotational inertias over the model's"),
    Axis("wheel_radius_error", "float", -1.0, True, "-", "mismatch", upper=10.0,
         description="relative error of the wheel radius"),
    Axis("half_track_error", "float", -10.0, False, "m", "mismatch", upper=10.0,
         description="error of the half-track (the true half-track stays > 0)"),
    Axis("effort_limit", "limit", 0.0, True, "N m", "perturbation", upper=EFFORT_MAX,
         description="torque saturation (a number, or \"urdf\")"),
    Axis("rate_limit", "float", 0.0, True, "N m/s", "perturbation", upper=1e12,
         description="torque rate limit"),
    Axis("motor_lag", "float", 0.0, True, "s", "perturbation", upper=1e3,
         description="first-order motor time constant"),
    Axis("position_noise", "float", 0.0, False, "m, rad", "perturbation", upper=10.0,
         description="position noise sigma"),
    Axis("rate_noise", "float", 0.0, False, "rad/s", "perturbation", upper=1e3,
         description="rate noise sigma"),
    Axis("quantization", "float", 0.0, False, "rad", "perturbation", upper=math.tau,
         description="encoder resolution"),
    Axis("delay", "int", 0, False, "periods", "perturbation", upper=10_000_000,
         description="measurement delay (shorter than the run)"),
    Axis("seed", "int", 0, False, "-", "seed", upper=2**63 - 1,
         description="seed of the sensor noise"),
    Axis("ee_force_x", "float", -FORCE_MAX, False, "N", "disturbance", upper=FORCE_MAX,
         description="world x force on the end effector"),
    Axis("ee_force_y", "float", -FORCE_MAX, False, "N", "disturbance", upper=FORCE_MAX,
         description="world y force on the end effector"),
    Axis("ee_force_z", "float", -FORCE_MAX, False, "N", "disturbance", upper=FORCE_MAX,
         description="world z force on the end effector"),
    Axis("disturbance_start", "float", 0.0, False, "s", "disturbance",
         description="when the end-effector force starts"),
    Axis("disturbance_end", "float", 0.0, True, "s", "disturbance",
         description="when it stops (never when absent)"),
    Axis("friction", "float", 0.0, True, "-", "plant", plants=("mujoco",), upper=100.0,
         description="MuJoCo wheel-floor friction coefficient"),
    Axis("wheel_mass", "float", 0.0, True, "kg", "plant", plants=("mujoco",), upper=1e3,
         description="MuJoCo wheel mass"),
    Axis("wheel_width", "float", 0.0, False, "m", "plant", plants=("mujoco",), upper=1.0,
         description="MuJoCo wheel contact width (0: one contact point)"),
)

#: Every axis, by name.
AXES: dict[str, Axis] = {axis.name: axis for axis in _AXES}

#: The laws the built-in axes name; a built-in gain axis applies to any other law whose
#: signature has a parameter of the axis's name.
BUILTIN_LAWS = tuple(dict.fromkeys(c for axis in _AXES for c in axis.controllers))
_RANGE = re.compile(r"^\s*([\[(])\s*([^,\s]+)\s*,\s*([^\])\s]+)\s*([\])])\s*$")
_KINDS = {"float": "float", "int": "int", "bool": "bool", "str": "str"}


class LawParameterError(ValueError):
    """A law's declared units or range of a parameter that cannot be read."""


def parse_range(text: object) -> tuple[float, bool, float]:
    """Read ``"(0, 1e6]"``-style text: ``(lower, lower excluded, upper)``.

    The upper end is always included when finite (``inf)`` leaves it open).

    Raises:
        LawParameterError: Text that is no such interval.
    """
    match = _RANGE.match(text) if isinstance(text, str) else None
    if match is None:
        raise LawParameterError(f"expected an interval like \"(0, 1e6]\" or \"[0, inf)\", "
                                f"got {text!r}")
    left, low, high, right = match.groups()
    try:
        lower, upper = float(low), float(high)
    except ValueError:
        raise LawParameterError(f"expected numbers at the ends of {text!r}") from None
    if not lower <= upper or math.isnan(lower):
        raise LawParameterError(f"expected lower <= upper in {text!r}")
    if right == ")" and math.isfinite(upper):
        raise LawParameterError(f"the upper end of {text!r} is included: write "
                                f"{left}{low}, {high}]")
    return lower, left == "(", upper


def _kind(parameter: inspect.Parameter) -> str:
    """A parameter's kind: from its annotation, else from its default."""
    annotation = parameter.annotation
    if isinstance(annotation, type):
        annotation = annotation.__name__
    if isinstance(annotation, str):
        parts = {p.strip() for p in annotation.replace("Optional[", "").rstrip("]").split("|")}
        parts.discard("None")
        if len(parts) == 1 and next(iter(parts)) in _KINDS:
            return _KINDS[next(iter(parts))]
    default = parameter.default
    if isinstance(default, bool):
        return "bool"
    if isinstance(default, int):
        return "int"
    if isinstance(default, float):
        return "float"
    if isinstance(default, str):
        return "str"
    return "any"


def _declared(law: type, attribute: str) -> Mapping[str, Any]:
    value = getattr(law, attribute, None) or {}
    if not isinstance(value, Mapping):
        raise LawParameterError(f"{law.__name__}.{attribute}: expected a mapping of parameter "
                                f"names, got {value!r}")
    return value


def law_axis(name: str, law: type, parameter: inspect.Parameter,
             controllers: tuple[str, ...]) -> Axis:
    """The axis of a law's own parameter ``name`` (a gain the built-in axes do not name).

    Its kind comes from the parameter's annotation (``float``, ``int``, ``bool``, ``str``)
    or else its default; its units and range from the law's optional class attributes
    ``parameter_units = {"stiffness": "N/m"}`` and ``parameter_ranges = {"stiffness":
    "(0, 1e6]"}``; a number without a declared range need only be finite.

    Raises:
        LawParameterError: A declared range that cannot be read.
    """
    kind = _kind(parameter)
    units = str(_declared(law, "parameter_units").get(name, ""))
    declared = _declared(law, "parameter_ranges").get(name)
    lower, strict, upper = -math.inf, False, math.inf
    if declared is not None:
        try:
            lower, strict, upper = parse_range(declared)
        except LawParameterError as exc:
            raise LawParameterError(f"{law.__name__}.parameter_ranges[{name!r}]: "
                                    f"{exc}") from None
    return Axis(name, kind, lower, strict, units, "gain", controllers=controllers, upper=upper,
                description=f"parameter of {', '.join(controllers)}")


def extend(axis: Axis, controllers: tuple[str, ...]) -> Axis:
    """``axis`` applying to ``controllers`` as well (laws whose signature has its name)."""
    return replace(axis, controllers=tuple(dict.fromkeys((*axis.controllers, *controllers))))
