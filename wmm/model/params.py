"""Physical parameters of the paper's wheeled mobile manipulator."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from wmm.exceptions import InvalidArgumentError


@dataclass(frozen=True)
class PaperParameters:
    """Parameters of the three-link mobile manipulator of the paper (section 4).

    Lengths are in [m], masses in [kg], inertias in [kg m^2]. The mass distribution
    follows ``docs/model.md``: the platform's centre of mass is at the arm mount C, link 1
    is a body on the yaw axis, links 2 and 3 are slender rods.

    Attributes:
        r: Drive-wheel radius [m].
        b: Half the distance between the drive wheels [m].
        d: Distance from the wheel-axle midpoint P forward to the arm mount C [m].
        l1: Height of joint 2 above C [m].
        l2: Length of link 2 [m].
        l3: Length of link 3 [m].
        r1: Height of link 1's centre of mass above C [m].
        r2: Distance from joint 2 to link 2's centre of mass [m].
        r3: Distance from joint 3 to link 3's centre of mass [m].
        m0: Platform mass [kg].
        m1: Link 1 mass [kg].
        m2: Link 2 mass [kg].
        m3: Link 3 mass [kg].
        j0: Platform inertia about the vertical axis through C [kg m^2].
        j1: Link 1 inertia about the yaw axis [kg m^2].
        j2: Link 2 inertia about the axes perpendicular to it, at its centre of mass
            [kg m^2].
        j3: Link 3 inertia about the axes perpendicular to it, at its centre of mass
            [kg m^2].
        gravity: Magnitude of gravity, acting along -z [m/s^2].
    """

    r: float = 0.1
    b: float = 0.3
    d: float = 0.3
    l1: float = 0.5
    l2: float = 0.35
    l3: float = 0.35
    r1: float = 0.25
    r2: float = 0.175
    r3: float = 0.175
    m0: float = 50.0
    m1: float = 4.0
    m2: float = 3.5
    m3: float = 3.5
    j0: float = 1.417
    j1: float = 0.03
    j2: float = 0.036
    j3: float = 0.036
    gravity: float = 9.81

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InvalidArgumentError(
                    f"PaperParameters.{field.name}: expected a real number, got {value!r}"
                )
            if not math.isfinite(value):
                raise InvalidArgumentError(
                    f"PaperParameters.{field.name}: expected a finite number, got {value!r}"
                )
        for name in ("r", "b", "l1", "l2", "l3", "m0", "m1", "m2", "m3"):
            if getattr(self, name) <= 0.0:
                raise InvalidArgumentError(
                    f"PaperParameters.{name}: expected a positive value, "
                    f"got {getattr(self, name)!r}"
                )
        for name in ("d", "r1", "r2", "r3", "j0", "j1", "j2", "j3", "gravity"):
            if getattr(self, name) < 0.0:
                raise InvalidArgumentError(
                    f"PaperParameters.{name}: expected a non-negative value, "
                    f"got {getattr(self, name)!r}"
                )
